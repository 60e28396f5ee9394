"""Exact volumes and faces of random bounded cells against scipy/qhull (SPEC §2, §8),
and the batch API against the single-cell calls."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt
from _reference import qhull_faces, qhull_volume, random_cell, tied

VOLUME_TOL = 1e-12


def _stack(cells):
    R = np.vstack(cells)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in cells])])
    return R, offsets


def test_random_cells_cover_n_4_to_30(random_cells):
    ns = sorted({len(c) for c in random_cells})
    assert len(random_cells) >= 300
    assert ns == list(range(4, 31))


def test_volumes_vs_qhull(random_cells):
    errors = []
    for R in random_cells:
        ref = qhull_volume(R)
        v = vt.cell_volume(R)
        errors.append(abs(v - ref) / ref)
    worst = max(errors)
    print(f"largest relative volume error vs qhull over {len(errors)} cells: {worst:.3e}")
    assert worst <= VOLUME_TOL, f"cell {int(np.argmax(errors))}: relative error {worst:.3e}"


def test_geometry_volume_and_status_vs_qhull(random_cells):
    for R in random_cells[::3]:
        g = vt.cell_geometry(R)
        assert g.status == "bounded"
        assert g.volume == pytest.approx(qhull_volume(R), rel=VOLUME_TOL)
        assert g.volume == pytest.approx(vt.cell_volume(R), rel=1e-15)


def test_engines_agree(random_cells):
    for R in random_cells[::9]:
        ref = qhull_volume(R)
        for engine in vt.ENGINES:
            assert vt.cell_volume(R, engine=engine) == pytest.approx(ref, rel=VOLUME_TOL)
            assert vt.cell_geometry(R, engine=engine).volume == pytest.approx(ref, rel=VOLUME_TOL)


def test_face_areas_and_centroids_vs_qhull(random_cells):
    """Face areas and centroids against qhull's vertices grouped by plane; n_faces is the
    number of planes carrying a face."""
    worst_a = worst_c = 0.0
    for R in random_cells[::2]:
        areas, cents = qhull_faces(R)
        g = vt.cell_geometry(R)
        scale = np.max(np.linalg.norm(R, axis=1))
        worst_a = max(worst_a, np.max(np.abs(g.face_areas - areas)) / scale**2)
        worst_c = max(worst_c, np.max(np.abs(g.face_centroids - cents)) / scale)
        assert g.n_faces == int(np.count_nonzero(areas > 1e-9 * scale**2))
        # non-faces: exact zeros, never NaN
        assert np.all(np.isfinite(g.face_areas)) and np.all(np.isfinite(g.face_centroids))
        assert np.all(g.face_centroids[areas == 0] == 0.0)
        # SPEC (E5): V = 1/3 sum_k |r_k| A_k for tied f
        assert g.volume == pytest.approx(np.sum(np.linalg.norm(R, axis=1) * areas) / 3, rel=1e-11)
    print(f"largest face-area error {worst_a:.2e}, centroid error {worst_c:.2e} (relative to the cell scale)")
    assert worst_a <= 1e-11
    assert worst_c <= 1e-9


def test_general_f_volumes_vs_qhull():
    """General f with the origin inside (f_k > 0 unrelated to |r_k|^2)."""
    rng = np.random.default_rng(11)
    worst = 0.0
    for i in range(60):
        n = 4 + i % 27
        U = random_cell(rng, n, rmin=1.0, rmax=1.0)
        R = U * rng.uniform(0.1, 10.0, size=(n, 1))          # arbitrary row lengths
        f = np.linalg.norm(R, axis=1) * rng.uniform(0.5, 1.5, size=n)  # distances 0.5..1.5
        ref = qhull_volume(R, f)
        g = vt.cell_geometry(R, f)
        assert g.status == "bounded"
        assert vt.cell_volume(R, f) == pytest.approx(g.volume, rel=1e-15)
        worst = max(worst, abs(g.volume - ref) / ref)
        areas, cents = qhull_faces(R, f)
        np.testing.assert_allclose(g.face_areas, areas, rtol=0, atol=1e-11 * areas.max())
        np.testing.assert_allclose(g.face_centroids, cents, rtol=0, atol=1e-9 * 1.5)
    assert worst <= VOLUME_TOL


def test_general_f_equal_to_tied(random_cells):
    for R in random_cells[::7]:
        assert vt.cell_volume(R, tied(R)) == pytest.approx(vt.cell_volume(R), rel=1e-13)


def test_translation_moves_origin_outside():
    """Translating a cell by t gives f' = f + R t (general f); V, face areas unchanged,
    centroids shifted by t, even when the origin ends up outside the cell (SPEC §3.6)."""
    rng = np.random.default_rng(5)
    for i in range(30):
        R = random_cell(rng, 5 + i % 20)
        f = tied(R)
        t = rng.normal(size=3)
        t *= rng.uniform(0.5, 4.0) * np.max(np.linalg.norm(R, axis=1)) / np.linalg.norm(t)
        ft = f + R @ t
        ref = qhull_volume(R)  # the translated cell's volume, by qhull on the untranslated one
        g0 = vt.cell_geometry(R)
        g = vt.cell_geometry(R, ft)
        assert g.status == "bounded"
        assert g.volume == pytest.approx(ref, rel=1e-11)
        assert qhull_volume(R, ft, interior=t) == pytest.approx(ref, rel=1e-11)
        np.testing.assert_allclose(g.face_areas, g0.face_areas, rtol=0, atol=1e-11)
        faces = g0.face_areas > 0
        np.testing.assert_allclose(g.face_centroids[faces], g0.face_centroids[faces] + t, rtol=0, atol=1e-10)


def test_batch_identical_to_single(random_cells):
    cells = list(random_cells)
    R, offsets = _stack(cells)
    vols = vt.cell_volumes(R, offsets)
    assert vols.shape == (len(cells),)
    single = np.array([vt.cell_volume(c) for c in cells])
    assert np.array_equal(vols, single)

    geo = vt.cell_geometries(R, offsets)
    assert len(geo) == len(cells)
    assert np.array_equal(geo.offsets, offsets)
    assert geo.face_areas.shape == (len(R),) and geo.gradient.shape == (len(R), 3)
    for c, cell in enumerate(cells):
        a, b = geo.cell(c), vt.cell_geometry(cell)
        assert a.volume == b.volume and a.status == b.status == "bounded" and a.n_faces == b.n_faces
        for name in ("face_areas", "face_centroids", "gradient", "gradient_R", "gradient_f"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert np.array_equal(geo.gradient[offsets[c]:offsets[c + 1]], b.gradient)
    assert np.array_equal(geo.volumes, vols)
    assert list(geo.status) == ["bounded"] * len(cells)


def test_batch_threads_bitwise_identical(random_cells):
    cells = list(random_cells)
    R, offsets = _stack(cells)
    f = tied(R) * 1.1
    for ff in (None, f):
        v1 = vt.cell_volumes(R, offsets, ff, threads=1)
        v2 = vt.cell_volumes(R, offsets, ff, threads=2)
        v7 = vt.cell_volumes(R, offsets, ff, threads=7)
        vd = vt.cell_volumes(R, offsets, ff)
        assert np.array_equal(v1, v2) and np.array_equal(v1, v7) and np.array_equal(v1, vd)
        g1 = vt.cell_geometries(R, offsets, ff, threads=1)
        g2 = vt.cell_geometries(R, offsets, ff, threads=2)
        for name in ("volumes", "n_faces", "face_areas", "face_centroids", "gradient",
                     "gradient_R", "gradient_f"):
            assert np.array_equal(getattr(g1, name), getattr(g2, name)), name
        assert np.array_equal(g1.status, g2.status)


def test_batch_mixed_statuses_and_empty_cells():
    """Bounded, unbounded, empty and zero-row cells in one batch, each as if alone."""
    from _reference import cube
    C = cube()
    cells = [C, C[:5], np.zeros((0, 3)), 2 * C, C[:1]]
    R, offsets = _stack(cells)
    f = tied(R)
    first = offsets[3]                 # cell 3 has rows +-e_i (tied f = 1) ...
    f[first] = -1.0                    # ... row 0 becomes x <= -1,
    f[first + 1] = -3.0                # row 1 becomes x >= 3: disjoint, P empty
    geo = vt.cell_geometries(R, offsets, f, threads=2)
    assert list(geo.status) == ["bounded", "unbounded", "unbounded", "empty", "unbounded"]
    np.testing.assert_allclose(geo.volumes[:1], [1.0], rtol=1e-14)
    assert geo.volumes[1] == np.inf and geo.volumes[2] == np.inf and geo.volumes[4] == np.inf
    assert geo.volumes[3] == 0.0
    for c in range(len(cells)):
        one = vt.cell_geometry(cells[c], f[offsets[c]:offsets[c + 1]])
        got = geo.cell(c)
        assert got.status == one.status
        assert np.array_equal(got.volume, one.volume)
        assert np.array_equal(got.gradient, one.gradient, equal_nan=True)
    assert np.all(np.isnan(geo.cell(1).gradient)) and np.all(geo.cell(3).gradient == 0)


def test_input_conversions():
    """Lists, float32, non-contiguous and Fortran-ordered arrays are accepted as values."""
    from _reference import bcc
    R = bcc()
    ref = vt.cell_volume(R)
    assert vt.cell_volume(R.tolist()) == ref
    assert vt.cell_volume(np.asfortranarray(R)) == ref
    wide = np.zeros((len(R), 6))
    wide[:, ::2] = R
    assert vt.cell_volume(wide[:, ::2]) == ref
    assert vt.cell_volume((2 * R).astype(np.int64)) == pytest.approx(8 * ref, rel=1e-14)
    assert vt.cell_volume(R.astype(np.float32)) == pytest.approx(ref, rel=1e-6)
    R2 = np.vstack([R, R])
    assert np.array_equal(vt.cell_volumes(R2, [0, 14, 28]), [ref, ref])
    assert np.array_equal(vt.cell_volumes(R2, np.array([0, 14, 28], dtype=np.int32)), [ref, ref])
    assert np.array_equal(vt.cell_volumes(R2, np.array([0.0, 14.0, 28.0])), [ref, ref])


def _translated_cells(D, count, seed):
    """Random cells (size ~ 1) translated by |t| = D: general f' = |r|^2 + R t, the origin
    at distance ~ D from the cell."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        R = random_cell(rng, 5 + i % 15)
        t = rng.normal(size=3)
        t *= D / np.linalg.norm(t)
        yield R, tied(R) + R @ t


@pytest.mark.parametrize("D", [3.0, 10.0])
def test_origin_outside_at_moderate_distance(D):
    worst = 0.0
    for R, f in _translated_cells(D, 30, 21):
        ref = qhull_volume(R)  # translation does not change the volume
        worst = max(worst, abs(vt.cell_volume(R, f) - ref) / ref)
    assert worst <= 1e-12


@pytest.mark.parametrize("D", [1e3, 1e4, 1e5, 1e6])
def test_origin_far_outside(D):
    """Rounding f = |r|^2 + R t to doubles moves the planes by ~ u D, so an error of a few
    u D / L is unavoidable (L ~ 1 here); allow 1000 times that."""
    worst = 0.0
    for R, f in _translated_cells(D, 40, 21):
        ref = qhull_volume(R)
        worst = max(worst, abs(vt.cell_volume(R, f) - ref) / ref)
    assert worst <= 1000 * np.finfo(float).eps * D, worst
