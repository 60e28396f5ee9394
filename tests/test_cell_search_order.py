"""The cell search beyond the fast path and on inputs where the order of the candidates is
degenerate: cells with more faces than the engines' fixed capacity (vt.MAX_ROWS, the heap
path) against voro++ and finite differences; lattices with tiny jitter (planes through
vertices, many equal distances), duplicated images, walls and radical radii against voro++."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt
from _voro import voro_volumes


def rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1)


def sphere_cluster(m, centre=5.0, radius=1.0):
    """A particle at the centre of m points on a sphere (spherical Fibonacci): its cell has
    m faces."""
    k = np.arange(m) + 0.5
    z = 1 - 2 * k / m
    r = np.sqrt(1 - z * z)
    phi = k * np.pi * (3 - np.sqrt(5))
    pts = np.column_stack([r * np.cos(phi), r * np.sin(phi), z]) * radius
    return np.vstack([[0.0, 0.0, 0.0], pts]) + centre


@pytest.mark.parametrize("m", [200, 300])
def test_more_faces_than_max_rows_take_the_heap_path(voro_bin, m):
    assert m > vt.MAX_ROWS
    x = sphere_cluster(m)
    L = 10.0
    cells = vt.ParticleCells(x, 0.0, box=vt.Box(L), radical=False)
    ref = voro_volumes(voro_bin, x, 0.0, (0, 0, 0), (L, L, L), (1, 1, 1), radical=False)
    assert cells.status[0] == "bounded"
    assert cells.n_faces[0] == m
    assert rel(cells.volumes, ref).max() < 1e-10
    # Every face lies at distance 1/2 from the centre: V = (1/3) (1/2) sum of the areas.
    f = cells.faces
    mine = f.particle == 0
    assert mine.sum() == m
    assert f.area[mine].sum() / 6 == pytest.approx(cells.volumes[0], rel=1e-12)
    # Face centroids lie on their planes: (c - x_0) . n = 1/2.
    c = f.centroid[mine] - x[0]
    assert np.abs(np.einsum("ij,ij->i", c, f.normal[mine]) - 0.5).max() < 1e-12


def test_heap_path_derivatives_match_finite_differences():
    m = 200
    x = sphere_cluster(m)
    L = 10.0
    cells = vt.ParticleCells(x, 0.0, box=vt.Box(L), radical=False)
    D = cells.derivatives
    h = 1e-6
    for j in (0, 7, 150):
        sel = (D.i == 0) & (D.j == j)
        assert sel.sum() == 1
        g = D.dV_dx[sel][0]
        for l in range(3):
            xp, xm = x.copy(), x.copy()
            xp[j, l] += h
            xm[j, l] -= h
            vp = vt.ParticleCells(xp, 0.0, box=vt.Box(L), radical=False, faces=False, derivatives=False).volumes[0]
            vm = vt.ParticleCells(xm, 0.0, box=vt.Box(L), radical=False, faces=False, derivatives=False).volumes[0]
            assert g[l] == pytest.approx((vp - vm) / (2 * h), abs=1e-7)


def test_contact_mode_with_more_contacts_than_max_rows(voro_bin):
    """Contact mode: every touching neighbour is a row, 200 of them."""
    m = 200
    x = sphere_cluster(m)
    a = np.full(m + 1, 0.55)  # every sphere point touches the centre (distance 1 < 1.1)
    L = 10.0
    cells = vt.ParticleCells(x, a, box=vt.Box(L), neighbors="contact")
    ref = voro_volumes(voro_bin, x, a, (0, 0, 0), (L, L, L), (1, 1, 1), radical=True)
    assert cells.n_faces[0] == m
    assert rel(cells.volumes[0], ref[0]) < 1e-10


def lattice(kind, m, jitter, rng):
    base = {"sc": [[0, 0, 0]], "fcc": [[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]]}[kind]
    g = np.array([[i, j, k] for i in range(m) for j in range(m) for k in range(m)], dtype=float)
    x = (g[:, None, :] + np.array(base, dtype=float)[None]).reshape(-1, 3) + 0.25
    return x + rng.uniform(-1, 1, x.shape) * jitter, float(m)


@pytest.mark.parametrize("kind", ["sc", "fcc"])
@pytest.mark.parametrize("jitter", [0.0, 1e-13, 1e-11, 1e-6])
def test_lattices_with_tiny_jitter_match_voro(voro_bin, kind, jitter):
    rng = np.random.default_rng(3)
    x, L = lattice(kind, 4, jitter, rng)
    cells = vt.ParticleCells(x, 0.0, box=vt.Box(L), radical=False, threads=2)
    assert cells.complete.all()
    # The lattice's cell (1 / atoms per unit cube), moved by the jitter at first order; the
    # sum tiles the box (the core snaps planes within its tolerance, 1e-9, SPEC §3.8).
    exact = 1.0 / (1 if kind == "sc" else 4)
    assert np.abs(cells.volumes / exact - 1).max() <= 100 * jitter + 1e-12
    assert abs(cells.volumes.sum() / L ** 3 - 1) < 1e-9
    if jitter == 0.0 or jitter >= 1e-6:  # voro++'s own tolerance (1e-11 of its cell) misreads jitters in between
        ref = voro_volumes(voro_bin, x, 0.0, (0, 0, 0), (L, L, L), (1, 1, 1), radical=False)
        assert rel(cells.volumes, ref).max() < 1e-9
    one = vt.ParticleCells(x, 0.0, box=vt.Box(L), radical=False, threads=1)
    assert np.array_equal(one.volumes, cells.volumes)  # nothing depends on the thread count


def test_images_of_a_tiny_box_and_radical_radii_match_voro(voro_bin):
    """Several images of every particle at equal distances (a box of 3 particles)."""
    rng = np.random.default_rng(8)
    box = vt.Box((1.0, 1.1, 0.9))
    x = rng.uniform(0, 1, (3, 3)) * box.lengths
    a = np.array([0.2, 0.3, 0.25])
    cells = vt.ParticleCells(x, a, box=box, cutoff=3.0)
    ref = voro_volumes(voro_bin, x, a, (0, 0, 0), box.lengths, (1, 1, 1), radical=True)
    assert rel(cells.volumes, ref).max() < 1e-10


def test_walls_and_radical_radii_match_voro(voro_bin):
    rng = np.random.default_rng(5)
    n, L = 300, 6.0
    x = rng.uniform(0, L, (n, 3))
    a = rng.uniform(0.2, 0.5, n)
    box = vt.Box(L, periodic=(True, True, False))
    cells = vt.ParticleCells(x, a, box=box)
    ref = voro_volumes(voro_bin, x, a, (0, 0, 0), (L, L, L), (1, 1, 0), radical=True)
    full = ref > 0
    assert np.array_equal(cells.volumes > 0, full)
    assert rel(cells.volumes[full], ref[full]).max() < 1e-10


def _point_set(kind, rng):
    """(positions, radii, box, radical, voro++ periodic flags) of a small test system."""
    if kind == "random":
        return rng.uniform(0, 7, (343, 3)), 0.0, vt.Box(7.0), False, (1, 1, 1)
    if kind in ("dense-mono", "dense-poly"):  # a jittered FCC packing of touching-ish spheres
        x, L = lattice("fcc", 4, 0.0, rng)
        x = x + rng.normal(0, 0.06, x.shape)
        a = np.full(len(x), 0.35) if kind == "dense-mono" else rng.uniform(0.25, 0.42, len(x))
        return x, a, vt.Box(L), True, (1, 1, 1)
    if kind.startswith(("sc", "fcc", "bcc")):
        name, jitter = kind.split(":")
        base = "fcc" if name == "fcc" else "sc"
        x, L = lattice(base, 4, 0.0, rng)
        if name == "bcc":
            x = np.vstack([x, x + 0.5])
        return x + rng.uniform(-1, 1, x.shape) * float(jitter), 0.0, vt.Box(L), False, (1, 1, 1)
    if kind == "tiny-box":  # several images of every particle (and of itself) are neighbours
        box = vt.Box((1.0, 1.1, 0.9))
        return rng.uniform(0, 1, (4, 3)) * box.lengths, np.array([0.2, 0.3, 0.25, 0.1]), box, True, (1, 1, 1)
    assert kind == "walls"  # box faces along z as walls, one centre on a wall
    x = rng.uniform(0, 5, (125, 3))
    x[0, 2] = 0.0
    return x, rng.uniform(0.1, 0.3, 125), vt.Box(5.0, periodic=(True, True, False)), True, (1, 1, 0)


@pytest.mark.parametrize("kind", ["random", "dense-mono", "dense-poly", "sc:0", "sc:1e-13", "sc:1e-7", "fcc:0",
                                  "fcc:1e-13", "fcc:1e-7", "bcc:0", "bcc:1e-13", "bcc:1e-7", "tiny-box", "walls"])
def test_fast_session_matches_the_reference_session_and_voro(voro_bin, kind):
    """The cell search clips with the filtered engine's session (engine "auto") or with the
    clip engine's (engine "clip", the reference path): the same cells, faces and derivatives
    to rounding, and voro++'s volumes."""
    rng = np.random.default_rng(11)
    x, a, box, radical, periodic = _point_set(kind, rng)
    cutoff = 3.0 if kind == "tiny-box" else None
    fast = vt.ParticleCells(x, a, box=box, radical=radical, cutoff=cutoff, engine="auto", threads=2)
    ref = vt.ParticleCells(x, a, box=box, radical=radical, cutoff=cutoff, engine="clip", threads=1)
    assert fast.complete.all() and ref.complete.all()
    assert np.array_equal(fast.status, ref.status)
    assert rel(fast.volumes, ref.volumes).max() < 1e-12
    assert np.array_equal(fast.n_faces, ref.n_faces)
    assert np.array_equal(fast.faces.neighbor, ref.faces.neighbor)
    assert np.abs(fast.faces.area - ref.faces.area).max() < 1e-12 * np.abs(ref.faces.area).max()
    assert np.array_equal(fast.derivatives.j, ref.derivatives.j)
    assert np.abs(fast.derivatives.dV_dx - ref.derivatives.dV_dx).max() < 1e-11 * np.abs(ref.derivatives.dV_dx).max()
    L = np.asarray(box.lengths, dtype=float) * np.ones(3)
    voro = voro_volumes(voro_bin, fast.positions, a, (0, 0, 0), L, periodic, radical=radical)
    if kind.endswith(":1e-13"):  # voro++'s own tolerance (1e-11 of its cell) misreads such jitter
        voro = ref.volumes
    assert rel(fast.volumes, voro).max() < 1e-9


def _assert_same_cells(fast, ref, area_tolerance=1e-12):
    """The filtered engine's session and the reference session: the same status, faces and
    neighbours, volumes to 1e-12 relative, face areas to area_tolerance of the largest."""
    assert np.array_equal(fast.status, ref.status)
    bounded = np.isfinite(ref.volumes)
    assert np.array_equal(np.isfinite(fast.volumes), bounded)
    assert rel(fast.volumes[bounded], ref.volumes[bounded]).max() < 1e-12
    assert np.array_equal(fast.n_faces, ref.n_faces)
    assert np.array_equal(fast.faces.neighbor, ref.faces.neighbor)
    assert np.abs(fast.faces.area - ref.faces.area).max() <= area_tolerance * np.abs(ref.faces.area).max()


@pytest.mark.parametrize("kind,cell_volume", [("sc", 1.0), ("fcc", 0.25), ("bcc", 0.5)])
@pytest.mark.parametrize("jitter", [0.0, 1e-13, 1e-7])
def test_fast_session_on_rotated_lattices_matches_the_reference_and_the_closed_form(kind, cell_volume, jitter):
    """A block of lattice points turned to a generic frame (no plane along an axis), open
    system: the interior cells are the lattice's (volume 1 / atoms per unit cube), the
    outer ones unbounded, in both sessions alike."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    m = 5 if kind == "fcc" else 6
    x0, _ = lattice("sc" if kind == "bcc" else kind, m, 0.0, rng)
    x0 -= 0.25
    if kind == "bcc":
        x0 = np.vstack([x0, x0 + 0.5])
    x0 = x0 + rng.uniform(-1, 1, x0.shape) * jitter
    Q = Rotation.random(random_state=7).as_matrix()
    x = x0 @ Q.T + 10.0
    fast = vt.ParticleCells(x, 0.0, radical=False, engine="auto", threads=2)
    ref = vt.ParticleCells(x, 0.0, radical=False, engine="clip", threads=1)
    assert fast.complete.all() and ref.complete.all()
    _assert_same_cells(fast, ref)
    # Every neighbour within 1.25 lattice constants present: the full lattice cell.
    lo, hi = x0.min(axis=0) + 1.25 - 1e-6, x0.max(axis=0) - 1.25 + 1e-6
    inner = np.all((x0 >= lo) & (x0 <= hi), axis=1)
    assert inner.sum() >= 8
    assert rel(fast.volumes[inner], cell_volume).max() <= 100 * jitter + 1e-12
    assert np.all(fast.status[~np.isfinite(ref.volumes)] == "unbounded")


def test_fast_session_on_near_duplicate_points_matches_the_reference_and_voro(voro_bin):
    """Pairs of points 1e-6 spacings apart (far above the coincident test, 1e-8 of the
    spacing): each pair's cells share a face across the bisector, which nearly halves the
    pair's cell; and exactly coincident points are an error naming the pair."""
    rng = np.random.default_rng(12)
    L = 6.0
    x = rng.uniform(0, L, (200, 3))
    twins = x[:30] + rng.normal(size=(30, 3)) * 1e-6 / np.sqrt(3)
    x = np.vstack([x, twins])
    fast = vt.ParticleCells(x, 0.0, box=vt.Box(L), radical=False, engine="auto", threads=2)
    ref = vt.ParticleCells(x, 0.0, box=vt.Box(L), radical=False, engine="clip", threads=1)
    assert fast.complete.all() and ref.complete.all()
    # A twin's plane lies 5e-7 from the centre and its face spans the pair's cell: the two
    # engines place its vertices by different formulas, and on such a face their rounding
    # differs by up to ~1e-11 of the largest area (measured 5e-12), not the 1e-12 of generic
    # cells (the volumes still agree to 1e-12).
    _assert_same_cells(fast, ref, area_tolerance=1e-10)
    voro = voro_volumes(voro_bin, fast.positions, 0.0, (0, 0, 0), (L, L, L), (1, 1, 1), radical=False)
    assert rel(fast.volumes, voro).max() < 1e-8
    assert abs(fast.volumes.sum() / L ** 3 - 1) < 1e-12
    with pytest.raises(ValueError, match="coincid"):
        vt.ParticleCells(np.vstack([x, x[:1]]), 0.0, box=vt.Box(L), radical=False)
