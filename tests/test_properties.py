"""Property tests (hypothesis): invariance under row permutation, rotation, scaling and
redundant planes far outside; translation with general f."""
from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import vorotrack as vt
from _reference import qhull_vertices, random_cell, tied

seeds = st.integers(0, 2**32 - 1)
sizes = st.integers(4, 30)


def _cell(seed, n):
    rng = np.random.default_rng(seed)
    return random_cell(rng, n) * 10.0 ** rng.uniform(-1, 1)


def _close(a, b, rel):
    return abs(a - b) <= rel * abs(b)


def _assert_rows_close(A, B, rel):
    np.testing.assert_allclose(A, B, rtol=0, atol=rel * max(np.max(np.abs(B)), 1e-300))


def _assert_moments_close(ga, gb, cb, rel):
    """Face moments A_k c_k of ga against those of gb with centroids cb: the centroid of a
    tiny face is ill-conditioned (noise / area), its moment is not."""
    _assert_rows_close(ga.face_areas[:, None] * ga.face_centroids, gb.face_areas[:, None] * cb, rel)


@given(seeds, sizes, st.data())
def test_row_permutation(seed, n, data):
    R = _cell(seed, n)
    perm = np.array(data.draw(st.permutations(range(n))))
    g, gp = vt.cell_geometry(R), vt.cell_geometry(R[perm])
    assert _close(gp.volume, g.volume, 1e-13)
    assert gp.n_faces == g.n_faces
    _assert_rows_close(gp.gradient, g.gradient[perm], 1e-11)
    _assert_rows_close(gp.face_areas, g.face_areas[perm], 1e-11)
    _assert_rows_close(gp.face_areas[:, None] * gp.face_centroids,
                       (g.face_areas[:, None] * g.face_centroids)[perm], 1e-10)


quaternions = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: sum(x * x for x in q) > 1e-3)


@given(seeds, sizes, quaternions)
def test_rotation(seed, n, q):
    R = _cell(seed, n)
    Q = Rotation.from_quat(q).as_matrix()
    g, gr = vt.cell_geometry(R), vt.cell_geometry(R @ Q.T)
    assert _close(gr.volume, g.volume, 1e-12)
    assert gr.n_faces == g.n_faces
    _assert_rows_close(gr.gradient, g.gradient @ Q.T, 1e-10)      # G(R Q^T) = G(R) Q^T
    _assert_rows_close(gr.face_areas, g.face_areas, 1e-10)
    _assert_moments_close(gr, g, g.face_centroids @ Q.T, 1e-10)


@given(seeds, sizes, st.floats(1e-3, 1e3))
def test_scaling(seed, n, s):
    """V(sR) = s^3 V(R), A(sR) = s^2 A, G(sR) = s^2 G, c(sR) = s c; general f: f -> s^2 f."""
    R = _cell(seed, n)
    g, gs = vt.cell_geometry(R), vt.cell_geometry(s * R)
    assert _close(gs.volume, s**3 * g.volume, 1e-13)
    assert _close(vt.cell_volume(s * R), s**3 * vt.cell_volume(R), 1e-13)
    _assert_rows_close(gs.gradient, s**2 * g.gradient, 1e-12)
    _assert_rows_close(gs.face_areas, s**2 * g.face_areas, 1e-12)
    _assert_rows_close(gs.face_areas[:, None] * gs.face_centroids,
                       s**3 * g.face_areas[:, None] * g.face_centroids, 1e-12)
    f = tied(R) * 1.3
    assert _close(vt.cell_volume(s * R, s**2 * f), s**3 * vt.cell_volume(R, f), 1e-13)


unit_vectors = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(
    lambda v: sum(x * x for x in v) > 1e-2)


@given(seeds, sizes, unit_vectors, st.floats(1.5, 100.0), st.data())
def test_redundant_plane_far_outside(seed, n, direction, factor, data):
    """A plane beyond the circumscribed ball (radius from qhull's vertices) changes
    nothing: same volume, same rows elsewhere, zero row for the new plane."""
    R = _cell(seed, n)
    radius = np.max(np.linalg.norm(qhull_vertices(R), axis=1))
    u = np.array(direction) / np.linalg.norm(direction)
    where = data.draw(st.integers(0, n))
    R2 = np.insert(R, where, factor * radius * u, axis=0)
    others = np.arange(n + 1) != where
    # Lasserre sees the far plane only as constraints that never bind: rounding-level
    # agreement.  The clip engine (auto) may cut its starting box with it, which changes
    # the order of the vertex interpolations: agreement to the engines' 1e-12.
    for engine, rtol in (("lasserre", 1e-14), ("auto", 1e-12)):
        g, g2 = vt.cell_geometry(R, engine=engine), vt.cell_geometry(R2, engine=engine)
        assert _close(g2.volume, g.volume, rtol)
        assert _close(vt.cell_volume(R2, engine=engine), vt.cell_volume(R, engine=engine), rtol)
        assert g2.n_faces == g.n_faces
        for name in ("gradient", "face_areas", "face_centroids", "gradient_R", "gradient_f"):
            _assert_rows_close(getattr(g2, name)[others], getattr(g, name), 10 * rtol)
            assert np.all(getattr(g2, name)[where] == 0.0), name


@given(seeds, sizes, unit_vectors, st.floats(0.0, 3.0))
def test_translation_general_f(seed, n, direction, dist):
    """P + t = {R x <= f + R t}: same volume and areas, centroids moved by t, whether or
    not the origin stays inside."""
    R = _cell(seed, n)
    scale = np.max(np.linalg.norm(R, axis=1))
    t = dist * scale * np.array(direction) / np.linalg.norm(direction)
    f = tied(R)
    g, gt = vt.cell_geometry(R, f), vt.cell_geometry(R, f + R @ t)
    assert gt.status == "bounded"
    assert _close(gt.volume, g.volume, 1e-11)
    _assert_rows_close(gt.face_areas, g.face_areas, 1e-10)
    faces = g.face_areas > 0
    np.testing.assert_allclose((gt.face_areas[:, None] * gt.face_centroids)[faces],
                               (g.face_areas[:, None] * (g.face_centroids + t))[faces],
                               rtol=0, atol=1e-10 * np.max(g.face_areas) * scale * (1 + dist))
    # dV/df does not depend on where the origin is; dV/dR does (through the centroids)
    _assert_rows_close(gt.gradient_f, g.gradient_f, 1e-10)


@given(seeds, sizes)
def test_batch_equals_single(seed, n):
    rng = np.random.default_rng(seed)
    cells = [random_cell(rng, int(k)) for k in rng.integers(4, n + 1, size=5)]
    R = np.vstack(cells)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in cells])])
    assert np.array_equal(vt.cell_volumes(R, offsets, threads=2),
                          [vt.cell_volume(c) for c in cells])
