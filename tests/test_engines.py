"""The fast clip engine against the Lasserre reference, and both against exact references:
generic random cells, degenerate and near-degenerate ones, every status."""
import numpy as np
import pytest

import vorotrack as vt
from _reference import bcc, cube, exact_volume, fcc, hcp, qhull_volume, random_cell, rotation, sc26, sc_second_shell, tied

ENGINES = ("lasserre", "clip", "fast")
PER_CELL = ("face_areas", "face_centroids", "gradient", "gradient_R", "gradient_f")


def _both(R, f=None):
    return [vt.cell_geometry(R, f, engine=e) for e in ENGINES[:2]]


#: The filtered engine settles a cell in its own box (cell vertices next to the box solved
#: from their planes), clip in its tight box: both round differently.  Volume relative;
#: per-row outputs relative to the cell's largest entry (as clip against Lasserre on
#: degenerate cells).
FAST_VOLUME_RTOL, FAST_ROW_RTOL = 1e-12, 1e-9


def _assert_fast_is_clip(R, f=None):
    """The filtered engine builds clip's polytope or hands the cell to clip: same status and
    faces, outputs equal to rounding."""
    c, q = (vt.cell_geometry(R, f, engine=e) for e in ("clip", "fast"))
    assert c.status == q.status and c.n_faces == q.n_faces
    if not np.isfinite(c.volume):
        assert np.array_equal(c.volume, q.volume, equal_nan=True)
    else:
        assert abs(q.volume - c.volume) <= FAST_VOLUME_RTOL * abs(c.volume), (q.volume, c.volume)
    for name in PER_CELL:
        a, b = getattr(c, name), getattr(q, name)
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        ok = ~np.isnan(a)
        scale = np.max(np.abs(a[ok]), initial=0.0)
        assert np.all(np.abs(a[ok] - b[ok]) <= FAST_ROW_RTOL * scale), name


def _assert_engines_agree(R, f=None, vol_rtol=1e-12, grad_rtol=1e-10):
    _assert_fast_is_clip(R, f)
    a, b = _both(R, f)
    assert a.status == b.status
    if a.status != "bounded":
        assert np.isinf(a.volume) == np.isinf(b.volume) and (a.volume == b.volume or np.isinf(a.volume))
        return a
    assert abs(a.volume - b.volume) <= vol_rtol * a.volume, (a.volume, b.volume)
    scale = np.max(np.abs(a.gradient))
    np.testing.assert_allclose(b.gradient, a.gradient, rtol=0, atol=grad_rtol * scale)
    np.testing.assert_allclose(b.gradient_f, a.gradient_f, rtol=0, atol=grad_rtol * np.max(np.abs(a.gradient_f)))
    np.testing.assert_allclose(b.face_areas, a.face_areas, rtol=0, atol=grad_rtol * np.max(a.face_areas))
    return a


@pytest.mark.parametrize("seed", range(4))
def test_generic_random_cells(seed):
    rng = np.random.default_rng(100 + seed)
    for n in list(range(4, 33)) + [40, 48, 56, 64]:
        for _ in range(3):
            _assert_engines_agree(random_cell(rng, n))


@pytest.mark.parametrize("seed", range(3))
def test_generic_random_general_f(seed):
    """General f, origin inside, on the boundary and outside."""
    rng = np.random.default_rng(200 + seed)
    for n in range(4, 40, 3):
        R = random_cell(rng, n)
        t = rng.normal(size=3) * rng.choice([0.0, 0.3, 1.0, 3.0])
        _assert_engines_agree(R, tied(R) + R @ t)


@pytest.mark.parametrize("seed", range(3))
def test_isotropic_cells_every_status(seed):
    """Isotropic directions with few rows are often unbounded: identical status always."""
    rng = np.random.default_rng(300 + seed)
    statuses = set()
    for n in range(1, 16):
        for _ in range(20):
            d = rng.normal(size=(n, 3))
            R = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(0.45, 0.5, size=(n, 1))
            statuses.add(_assert_engines_agree(R).status)
    assert statuses == {"bounded", "unbounded"}


LATTICES = {"cube": (cube, 1.0), "fcc": (fcc, 2.0), "bcc": (bcc, 4.0), "sc26": (sc26, 1.0),
            "sc_second_shell": (sc_second_shell, None), "hcp": (hcp, None)}


@pytest.mark.parametrize("name", sorted(LATTICES))
def test_lattices_rotated_and_duplicated(name):
    make, volume = LATTICES[name]
    R = make()
    ref = volume if volume is not None else qhull_volume(R)
    for seed in range(25):
        Q = rotation(seed)
        Rr = R @ Q.T
        dup = np.vstack([Rr, Rr[seed % len(Rr)]])  # one duplicated plane
        for cell in (Rr, dup):
            a = _assert_engines_agree(cell, vol_rtol=1e-13, grad_rtol=1e-9)
            for g in _both(cell):
                assert abs(g.volume - ref) <= 1e-12 * ref


@pytest.mark.parametrize("jitter", [1e-12, 1e-10, 1e-9, 1e-8, 1e-6])
@pytest.mark.parametrize("name", ["fcc", "bcc", "sc26"])
def test_jitter_near_the_tolerance(name, jitter):
    """Each engine within 1e-8 of the exact volume of the jittered doubles (rational
    reference), same status."""
    make, _ = LATTICES[name]
    rng = np.random.default_rng(int(jitter * 1e13) % 1000 + len(name))
    for seed in range(6):
        R = make() @ rotation(seed).T
        R = R * (1 + jitter * rng.uniform(-1, 1, size=R.shape))
        ref = exact_volume(R)
        _assert_fast_is_clip(R)
        a, b = _both(R)
        assert a.status == b.status == "bounded"
        for g in (a, b):
            assert abs(g.volume - ref) <= 1e-8 * ref, (g.volume, ref)


def test_touching_planes_and_special_statuses():
    c = cube()
    cases = [
        (np.vstack([c, [[1.5, 0, 1.5]]]), None, 1.0),        # redundant, antiparallel in 2-D
        (np.vstack([c, [[0.5, 0.5, 0.0]]]), None, 1.0),       # touching along an edge
        (np.vstack([c, [[0.5, 0.5, 0.5]]]), None, 1.0),       # touching at a vertex
        (c[:2], None, np.inf),                                # slab
        (c[:1], None, np.inf),                                # half-space
        (np.array([[1.0, 0, 0], [-1.0, 0, 0]]), np.array([-1.0, -1.0]), 0.0),  # empty
        (np.array([[1.0, 0, 0], [-1.0, 0, 0]] + c[2:].tolist()), np.array([1.0, -1.0, .25, .25, .25, .25]), 0.0),  # flat
    ]
    for R, f, volume in cases:
        for Q in (np.eye(3), rotation(3)):
            _assert_fast_is_clip(R @ Q.T, f)
            a, b = _both(R @ Q.T, f)
            assert a.status == b.status
            assert a.volume == pytest.approx(volume, rel=1e-12) if np.isfinite(volume) else np.isinf(a.volume)
            assert b.volume == pytest.approx(volume, rel=1e-12) if np.isfinite(volume) else np.isinf(b.volume)


def test_auto_is_fast_bitwise_and_clip_to_rounding():
    """auto runs the filtered engine (same bits); clip's outputs agree to rounding."""
    rng = np.random.default_rng(5)
    cells = [random_cell(rng, n) for n in range(4, 30)]
    R = np.vstack(cells)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in cells])])
    a = vt.cell_geometries(R, offsets, engine="auto")
    b = vt.cell_geometries(R, offsets, engine="fast")
    c = vt.cell_geometries(R, offsets, engine="clip")
    for name in ("volumes", "face_areas", "face_centroids", "gradient", "gradient_R", "gradient_f"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    np.testing.assert_allclose(b.volumes, c.volumes, rtol=FAST_VOLUME_RTOL, atol=0)
    for name in ("face_areas", "face_centroids", "gradient", "gradient_R", "gradient_f"):
        x, y = getattr(b, name), getattr(c, name)
        assert np.max(np.abs(x - y)) <= FAST_ROW_RTOL * np.max(np.abs(y)), name
    assert not np.array_equal(b.volumes, c.volumes)  # the fast path really ran (it rounds differently)


@pytest.mark.parametrize("engine", ENGINES)
def test_batch_bitwise_identical_for_any_thread_count(engine):
    rng = np.random.default_rng(6)
    cells = [random_cell(rng, int(n)) for n in rng.integers(4, 25, size=400)]
    R = np.vstack(cells)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in cells])])
    ref = vt.cell_geometries(R, offsets, engine=engine, threads=1)
    for threads in (2, 3, None):
        got = vt.cell_geometries(R, offsets, engine=engine, threads=threads)
        for name in ("volumes", "face_areas", "gradient", "gradient_f"):
            assert np.array_equal(getattr(got, name), getattr(ref, name)), (threads, name)


def test_engine_argument_is_validated():
    with pytest.raises(ValueError, match="engine"):
        vt.cell_volume(cube(), engine="voro++")


def test_outputs_on_request():
    """cell_geometries(outputs=...) computes only what is asked for, with the same values."""
    rng = np.random.default_rng(9)
    cells = [random_cell(rng, n) for n in range(4, 20)]
    R = np.vstack(cells)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in cells])])
    full = vt.cell_geometries(R, offsets, threads=1)
    for outputs in [("gradient",), ("face_areas", "gradient"), ("face_centroids",), (), "gradient_f"]:
        got = vt.cell_geometries(R, offsets, threads=1, outputs=outputs)
        wanted = (outputs,) if isinstance(outputs, str) else outputs
        assert np.array_equal(got.volumes, full.volumes) and np.array_equal(got.status, full.status)
        assert np.array_equal(got.n_faces, full.n_faces)
        for name in PER_CELL:
            if name in wanted:
                assert np.array_equal(getattr(got, name), getattr(full, name)), name
            else:
                assert getattr(got, name) is None and getattr(got.cell(0), name) is None, name
    with pytest.raises(ValueError, match="unknown output 'volume'"):
        vt.cell_geometries(R, offsets, outputs=("volume",))
    with pytest.raises(TypeError, match="outputs must be None or a sequence"):
        vt.cell_geometries(R, offsets, outputs=3)
