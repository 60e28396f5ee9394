"""Per-particle cells from positions and radii (vorotrack.ParticleCells, SPEC §7).

References are independent of vorotrack: freud's Voronoi (voro++ underneath, float32
positions, so inputs are made float32-exact), voro++'s containers through a small C++
program (tests/cpp/voro_volumes.cpp, compiled here against Debian's voro++-dev), scipy's
qhull, closed-form geometry, and central finite differences.
"""
from __future__ import annotations

import math
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

import vorotrack as vt
from _voro import voro_volumes

HERE = Path(__file__).resolve().parent


# -- references --------------------------------------------------------------------------
def freud_volumes(pos, box: vt.Box):
    """freud's Voronoi volumes (periodic boxes only; freud's box is centred on the origin)."""
    import freud
    lx, ly, lz = box.lengths
    xy, xz, yz = box.tilt
    fbox = freud.box.Box(lx, ly, lz, xy / ly, xz / lz, yz / lz)
    centre = box.lo + box.matrix @ np.full(3, 0.5)
    v = freud.locality.Voronoi()
    v.compute((fbox, np.asarray(pos - centre, dtype=np.float32)))
    return np.asarray(v.volumes, dtype=float)


def f32(x):
    """Float32-exact coordinates (freud stores positions in single precision)."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


def fcc(n, a=1.0):
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    g = np.array([[i, j, k] for i in range(n) for j in range(n) for k in range(n)], dtype=float)
    return ((g[:, None, :] + base[None]).reshape(-1, 3)) * a


def rel(a, b):
    return np.abs(np.asarray(a) / np.asarray(b) - 1.0)


# -- equal radii against freud -------------------------------------------------------------
@pytest.mark.parametrize("engine", sorted(set(vt.ENGINES) - {"auto"}))
def test_random_periodic_equal_radii_match_freud(engine):
    rng = np.random.default_rng(11)
    L = 8.0
    box = vt.Box(L, lo=(-L / 2,) * 3)
    x = f32(rng.uniform(-L / 2, L / 2, (600, 3)))
    cells = vt.ParticleCells(x, 0.3, box=box, cutoff=1.2, threads=2, engine=engine)  # grown per cell
    assert np.all(cells.complete) and np.all(cells.status == "bounded")
    ref = freud_volumes(x, box)
    assert rel(cells.volumes, ref).max() < 1e-10
    assert abs(cells.volumes.sum() / L ** 3 - 1) < 1e-12
    check = cells.partition
    assert check is not None and abs(check.relative_error) < 1e-12 and check.domain_volume == L ** 3


def test_fcc_jitter_1e3_matches_freud():
    rng = np.random.default_rng(12)
    n, a = 6, 1.0
    d = a / math.sqrt(2)
    L = n * a
    box = vt.Box(L, lo=(-L / 2,) * 3)
    x = f32(fcc(n, a) - L / 2 + 0.25 + rng.uniform(-1, 1, (4 * n ** 3, 3)) * 1e-3 * d)
    assert len(x) >= 500
    cells = vt.ParticleCells(x, d / 2, box=box, threads=2)
    ref = freud_volumes(x, box)
    assert rel(cells.volumes, ref).max() < 1e-10
    assert abs(cells.volumes.sum() / L ** 3 - 1) < 1e-12


ENGINES = sorted(set(vt.ENGINES) - {"auto"})


@pytest.mark.parametrize("engine", ENGINES)
def test_fcc_jitter_1e9(engine):
    """Jitter 1e-9 d is below float32 resolution (freud) and at voro++'s own tolerance, so
    the reference is geometry: to first order (the error is O(jitter^2)), V_i = a^3/4 +
    sum_k (1/2) G_k . (dx_j - dx_i) with G_k = (a/2) r_k for the rhombic dodecahedron (SPEC
    §4.7: G_k = r_k at a = 2; G scales like a^2, E43).  The per-cell agreement is limited by
    the core's snapping tolerance (SPEC §3.8)."""
    rng = np.random.default_rng(13)
    n, a = 6, 1.0
    d = a / math.sqrt(2)
    L = n * a
    p = fcc(n, a) + 0.25
    dx = rng.uniform(-1, 1, p.shape) * 1e-9 * d
    cells = vt.ParticleCells(p + dx, d / 2, box=vt.Box(L), threads=2, engine=engine)
    index = {tuple(np.round(q * 2).astype(int) % (2 * n)): k for k, q in enumerate(p - 0.25)}
    offsets = np.array([[s1, s2, 0] for s1 in (1, -1) for s2 in (1, -1)]) * 0.5 * a
    offsets = np.vstack([np.roll(offsets, s, axis=1) for s in range(3)])  # the 12 nearest
    ref = np.full(len(p), a ** 3 / 4)
    for i, q in enumerate(p - 0.25):
        for off in offsets:
            j = index[tuple(np.round((q + off) * 2).astype(int) % (2 * n))]
            ref[i] += 0.5 * (a / 2) * (off / 2) @ (dx[j] - dx[i])
    assert rel(cells.volumes, ref).max() < 1e-8
    # The jitter's own effect (~1e-9 relative) is resolved, not snapped away.
    effect = np.abs(ref - a ** 3 / 4)
    assert np.median(np.abs(cells.volumes - ref) / effect) < 0.01
    assert abs(cells.volumes.sum() / L ** 3 - 1) < 1e-12
    # freud on the same float32-rounded positions (a near-lattice with sub-ulp jitter).
    box = vt.Box(L, lo=(-L / 2,) * 3)
    x32 = f32(p + dx - L / 2)
    c32 = vt.ParticleCells(x32, d / 2, box=box, threads=2, engine=engine)
    assert rel(c32.volumes, freud_volumes(x32, box)).max() < 1e-8


def test_triclinic_periodic_matches_freud_and_voro(voro_bin):
    rng = np.random.default_rng(14)
    box = vt.Box((8.0, 7.0, 7.5), tilt=(1.5, -0.75, 0.5))
    s = rng.uniform(0, 1, (600, 3))
    x = f32(s @ box.matrix.T)
    cells = vt.ParticleCells(x, 0.25, box=box, threads=2)
    assert abs(cells.volumes.sum() / box.volume - 1) < 1e-12
    assert rel(cells.volumes, voro_volumes(voro_bin, cells.positions, 0.25, (0, 0, 0), box.lengths, (1, 1, 1),
                                           radical=False, tilt=box.tilt)).max() < 1e-10
    xc = f32(x - box.matrix @ np.full(3, 0.5))
    cc = vt.ParticleCells(xc, 0.25, box=vt.Box(box.lengths, lo=-(box.matrix @ np.full(3, 0.5)), tilt=box.tilt),
                          threads=2)
    assert rel(cc.volumes, freud_volumes(xc, cc.box)).max() < 1e-10


def test_small_box_many_images(voro_bin):
    """A cutoff larger than the box: every image within it is a separate neighbour."""
    rng = np.random.default_rng(15)
    box = vt.Box((1.0, 1.3, 0.9))
    x = rng.uniform(0, 1, (5, 3)) * box.lengths
    cells = vt.ParticleCells(x, 0.1, box=box, cutoff=2.5)
    ref = voro_volumes(voro_bin, x, 0.1, (0, 0, 0), box.lengths, (1, 1, 1), radical=False)
    assert rel(cells.volumes, ref).max() < 1e-10
    assert abs(cells.volumes.sum() / box.volume - 1) < 1e-12
    f = cells.faces
    assert np.any(f.neighbor == f.particle)  # faces with images of the particle itself
    one = vt.ParticleCells([[0.2, 0.3, 0.4]], 0.1, box=box)
    assert one.volumes[0] == pytest.approx(box.volume, rel=1e-13)


# -- unequal radii: radical (power) cells against voro++ --------------------------------------
def test_radical_periodic_matches_voro_container_poly(voro_bin):
    rng = np.random.default_rng(21)
    L = 8.0
    x = rng.uniform(0, L, (600, 3))
    a = rng.uniform(0.2, 0.6, 600)
    cells = vt.ParticleCells(x, a, box=vt.Box(L), threads=2)
    ref = voro_volumes(voro_bin, x, a, (0, 0, 0), (L, L, L), (1, 1, 1), radical=True)
    full = ref > 0
    assert np.array_equal(cells.volumes == 0, ~full)  # the same empty power cells
    assert np.all(cells.status[~full] == "empty")
    assert rel(cells.volumes[full], ref[full]).max() < 1e-10
    assert abs(cells.volumes.sum() / L ** 3 - 1) < 1e-12


def test_radical_walls_of_open_box_match_voro(voro_bin):
    rng = np.random.default_rng(22)
    box = vt.Box((6.0, 5.0, 4.0), lo=(-1.0, 0.0, 2.0), periodic=(False, True, False))
    x = box.lo + rng.uniform(0, 1, (400, 3)) * box.lengths
    a = rng.uniform(0.1, 0.4, 400)
    cells = vt.ParticleCells(x, a, box=box, threads=2)
    ref = voro_volumes(voro_bin, x, a, box.lo, box.hi, (0, 1, 0), radical=True)
    full = ref > 0
    assert np.array_equal(cells.volumes == 0, ~full)
    assert rel(cells.volumes[full], ref[full]).max() < 1e-10
    assert abs(cells.partition.relative_error) < 1e-12


def test_untied_rows_where_the_centre_is_outside_its_cell(voro_bin):
    """A small particle close to a large one: lambda <= 0, the untied form (SPEC E48)."""
    rng = np.random.default_rng(23)
    L = 4.0
    x = rng.uniform(0, L, (60, 3))
    a = np.full(60, 0.2)
    x[1] = x[0] + [0.3, 0.0, 0.0]
    a[0] = 0.8  # lambda for row 0 of cell 1: (0.09 + 0.04 - 0.64) / 0.18 / 2 < 0
    cells = vt.ParticleCells(x, a, box=vt.Box(L))
    ref = voro_volumes(voro_bin, x, a, (0, 0, 0), (L, L, L), (1, 1, 1), radical=True)
    full = ref > 0
    assert np.array_equal(cells.volumes == 0, ~full)
    assert rel(cells.volumes[full], ref[full]).max() < 1e-10


# -- walls ------------------------------------------------------------------------------------
def _triangular_prism():
    """The triangle (0,0), (4,0), (1,3) in x-y, z in [0, 2.5]: area 6, volume 15."""
    tri = np.array([[0.0, 0.0], [4.0, 0.0], [1.0, 3.0]])
    walls = []
    for k in range(3):
        p, q = tri[k], tri[(k + 1) % 3]
        e = q - p
        n = np.array([e[1], -e[0], 0.0])  # outward for a counter-clockwise triangle
        walls.append(vt.PlaneWall((p[0], p[1], 0.0), n))
    walls += [vt.PlaneWall((0, 0, 0), (0, 0, -1)), vt.PlaneWall((0, 0, 2.5), (0, 0, 1))]
    return tri, walls, 6.0 * 2.5


def test_prism_of_plane_walls_partition(voro_bin):
    rng = np.random.default_rng(31)
    tri, walls, volume = _triangular_prism()
    u = rng.uniform(0, 1, (800, 2))
    flip = u.sum(axis=1) > 1
    u[flip] = 1 - u[flip]
    xy = tri[0] + u[:, :1] * (tri[1] - tri[0]) + u[:, 1:] * (tri[2] - tri[0])
    x = np.column_stack([xy, rng.uniform(0, 2.5, 800)])
    cells = vt.ParticleCells(x, 0.05, walls=walls, threads=2)  # open system closed by walls
    assert np.all(cells.status == "bounded")
    assert abs(cells.volumes.sum() / volume - 1) < 1e-10
    assert cells.partition.domain_volume == pytest.approx(volume, rel=1e-13)
    # voro++ with the same planes (a container around the prism, its walls cutting nothing).
    planes = [(*w._spec()[0], w._spec()[1]) for w in walls]
    ref = voro_volumes(voro_bin, x, 0.05, (-1, -1, -1), (5, 4, 3.5), (0, 0, 0), radical=False, planes=planes)
    assert rel(cells.volumes, ref).max() < 1e-10
    # The same prism periodic along z: two walls fewer, same volume per period.
    cz = vt.ParticleCells(x, 0.05, box=vt.Box((10, 10, 2.5), lo=(-3, -3, 0), periodic=(False, False, True)),
                          walls=walls[:3], threads=2)
    assert abs(cz.volumes.sum() / volume - 1) < 1e-10
    assert abs(cz.partition.relative_error) < 1e-10


def test_cylinder_wall_matches_voro_wall_cylinder(voro_bin):
    rng = np.random.default_rng(32)
    Rc, H = 3.0, 6.0
    pts = []
    while len(pts) < 500:
        q = rng.uniform([-Rc, -Rc, 0], [Rc, Rc, H])
        if 0.05 < math.hypot(q[0], q[1]) < Rc:
            pts.append(q)
    x = np.array(pts) + [0.5, -0.25, 0.0]
    box = vt.Box.from_bounds((-Rc - 1, -Rc - 1.5, 0), (Rc + 2, Rc + 1, H), periodic=False)
    wall = vt.CylinderWall((0.5, -0.25, 0.0), (0, 0, 2.0), Rc)
    cells = vt.ParticleCells(x, 0.1, box=box, walls=[wall], threads=2)
    ref = voro_volumes(voro_bin, x, 0.1, box.lo, box.hi, (0, 0, 0), radical=False,
                       cylinders=[(0.5, -0.25, 0.0, 0, 0, 1, Rc)])
    assert rel(cells.volumes, ref).max() < 1e-10
    assert cells.partition is None and "cylinder" in cells.partition_note
    f = cells.faces
    assert np.any(f.neighbor == -7)  # the wall's faces carry its id


def test_tilted_cylinder_matches_voro(voro_bin):
    rng = np.random.default_rng(33)
    axis = np.array([1.0, 0.5, 2.0]) / np.linalg.norm([1.0, 0.5, 2.0])
    Rc = 2.0
    pts = []
    while len(pts) < 300:
        q = rng.uniform(-4, 4, 3)
        rho = np.linalg.norm(q - (q @ axis) * axis)
        if 0.1 < rho < Rc - 1e-3:
            pts.append(q)
    x = np.array(pts)
    box = vt.Box.from_bounds((-4, -4, -4), (4, 4, 4), periodic=False)
    cells = vt.ParticleCells(x, 0.1, box=box, walls=[vt.CylinderWall((0, 0, 0), axis, Rc)], threads=2)
    ref = voro_volumes(voro_bin, x, 0.1, box.lo, box.hi, (0, 0, 0), radical=False,
                       cylinders=[(0, 0, 0, *axis, Rc)])
    assert rel(cells.volumes, ref).max() < 1e-10


# -- open systems -----------------------------------------------------------------------------
def test_open_system_matches_qhull():
    from scipy.spatial import ConvexHull, Voronoi

    rng = np.random.default_rng(41)
    x = rng.uniform(0, 5, (300, 3))
    cells = vt.ParticleCells(x, 0.2, threads=2)
    vor = Voronoi(x)
    for i in range(len(x)):
        reg = vor.regions[vor.point_region[i]]
        if -1 in reg:
            assert cells.status[i] == "unbounded" and cells.volumes[i] == math.inf
        else:
            assert cells.status[i] == "bounded"
            assert cells.volumes[i] == pytest.approx(ConvexHull(vor.vertices[reg]).volume, rel=1e-10)
    assert np.all(cells.complete)
    assert cells.partition is None


# -- derivatives ------------------------------------------------------------------------------
def _fd_positions(x, a, kwargs, picks, h=1e-6):
    out = []
    for j, l in picks:
        xp, xm = x.copy(), x.copy()
        xp[j, l] += h
        xm[j, l] -= h
        vp = vt.ParticleCells(xp, a, faces=False, derivatives=False, **kwargs).volumes
        vm = vt.ParticleCells(xm, a, faces=False, derivatives=False, **kwargs).volumes
        with np.errstate(invalid="ignore"):  # inf - inf for unbounded contact cells
            out.append((vp - vm) / (2 * h))
    return np.array(out)


def _fd_radii(x, a, kwargs, picks, h=1e-6):
    out = []
    for j in picks:
        ap, am = a.copy(), a.copy()
        ap[j] += h
        am[j] -= h
        vp = vt.ParticleCells(x, ap, faces=False, derivatives=False, **kwargs).volumes
        vm = vt.ParticleCells(x, am, faces=False, derivatives=False, **kwargs).volumes
        with np.errstate(invalid="ignore"):  # inf - inf for unbounded contact cells
            out.append((vp - vm) / (2 * h))
    return np.array(out)


def _random_cylinder_system(rng, n=50, Rc=2.0):
    pts = []
    while len(pts) < n:
        q = rng.uniform([-Rc, -Rc, 0], [Rc, Rc, 4])
        if 0.2 < math.hypot(q[0], q[1]) < Rc - 0.05:
            pts.append(q)
    return np.array(pts)


_SYSTEMS = {
    "periodic-radical": lambda rng: (rng.uniform(0, 4, (60, 3)), rng.uniform(0.2, 0.5, 60),
                                     dict(box=vt.Box(4.0))),
    "triclinic-radical": lambda rng: (rng.uniform(0, 4, (60, 3)), rng.uniform(0.2, 0.5, 60),
                                      dict(box=vt.Box(4.0, tilt=(0.6, -0.4, 0.3)))),
    "periodic-bisector": lambda rng: (rng.uniform(0, 4, (60, 3)), rng.uniform(0.2, 0.5, 60),
                                      dict(box=vt.Box(4.0), radical=False)),
    "cylinder-radical": lambda rng: (_random_cylinder_system(rng), rng.uniform(0.1, 0.3, 50),
                                     dict(box=vt.Box.from_bounds((-3, -3, 0), (3, 3, 4), periodic=(False, False, True)),
                                          walls=[vt.CylinderWall((0, 0, 0), (0, 0, 1), 2.0)])),
    "planes-radical": lambda rng: (_random_cylinder_system(rng), rng.uniform(0.1, 0.3, 50),
                                   dict(walls=[vt.PlaneWall((0, 0, 0), (0, 0, -1)), vt.PlaneWall((0, 0, 4.5), (0, 0.2, 1)),
                                               vt.PlaneWall((2.5, 0, 0), (1, 0.3, 0)),
                                               vt.PlaneWall((-2.5, 0, 0), (-1, 0.2, 0.1)),
                                               vt.PlaneWall((0, 2.5, 0), (0, 1, 0)),
                                               vt.PlaneWall((0, -2.5, 0), (0.1, -1, 0))])),
    "contact": lambda rng: (rng.uniform(0, 3, (60, 3)), rng.uniform(0.45, 0.6, 60),
                            dict(box=vt.Box(3.0), neighbors="contact")),
}


@pytest.mark.parametrize("name", sorted(_SYSTEMS))
def test_derivatives_match_finite_differences(name):
    rng = np.random.default_rng(sorted(_SYSTEMS).index(name) + 50)
    x, a, kwargs = _SYSTEMS[name](rng)
    cells = vt.ParticleCells(x, a, **kwargs)
    n = len(x)
    bounded = np.isfinite(cells.volumes)
    assert bounded.sum() > 10
    Gx = cells.derivatives.dense_dx(n)
    Ga = cells.derivatives.dense_da(n)
    picks = [(int(rng.integers(n)), int(rng.integers(3))) for _ in range(12)]
    fd = _fd_positions(x, a, kwargs, picks)
    scale = np.abs(Gx[bounded]).max()
    for (j, l), col in zip(picks, fd):
        assert np.abs(col[bounded] - Gx[bounded, j, l]).max() < 1e-6 * scale, (j, l)
    if kwargs.get("radical", True):
        rpicks = [int(rng.integers(n)) for _ in range(6)]
        fda = _fd_radii(x, a, kwargs, rpicks)
        scale_a = np.abs(Ga[bounded]).max()
        for j, col in zip(rpicks, fda):
            assert np.abs(col[bounded] - Ga[bounded, j]).max() < 1e-6 * scale_a, j
        assert np.array_equal(cells.dV_da_self, np.diagonal(Ga))
    else:
        assert np.all(Ga == 0)
    if "walls" not in kwargs:
        # Translation invariance (SPEC E43): sum_j dV_i/dx_j = 0.
        assert np.abs(Gx[bounded].sum(axis=1)).max() < 1e-12 * scale
    else:
        assert np.abs(Gx.sum(axis=1)).max() > 1e-3 * scale  # walls break it


def test_fcc_derivatives_are_half_the_rows():
    """SPEC E43 with G_k = (a/2) r_k for the rhombic dodecahedron (SPEC §4.7: G_k = r_k at
    a = 2): dV_i/dx_j = G_k / 2 = a (x_j - x_i) / 8."""
    n, a = 4, 1.0
    x = fcc(n, a) + 0.125
    cells = vt.ParticleCells(x, a / math.sqrt(8), box=vt.Box(n * a))
    d = cells.derivatives
    off = d.i != d.j
    assert np.all(np.diff(d.offsets) == 13)
    sep = x[d.j[off]] - x[d.i[off]]
    sep -= n * a * np.round(sep / (n * a))
    assert np.allclose(d.dV_dx[off], a * sep / 8, atol=1e-13)
    assert np.allclose(cells.volumes, a ** 3 / 4, rtol=1e-13)
    # Equal radii, radical planes: dV_i/da_j = -a_j G_k . d_k / |d_k|^2 = -a_j a / 4 (SPEC E47).
    assert np.allclose(d.dV_da[off], -(a / math.sqrt(8)) * a / 4, atol=1e-13)
    assert np.allclose(cells.dV_da_self, 12 * (a / math.sqrt(8)) * a / 4, atol=1e-13)


def test_plane_wall_derivative_is_minus_area_normal():
    """SPEC E44: a plane wall's row adds -(G . n) n = -A n to dV_i/dx_i."""
    x = np.array([[0.5, 0.5, 0.5]])
    box = vt.Box(1.0, periodic=(True, True, False))
    cells = vt.ParticleCells(x, 0.1, box=box, walls=[vt.PlaneWall((0, 0, 0.8), (0, 0, 1))])
    assert cells.volumes[0] == pytest.approx(0.8, rel=1e-14)
    assert cells.dV_dx_self[0] == pytest.approx([0, 0, 0], abs=1e-14)  # the two z faces cancel
    f = cells.faces
    top = f.neighbor == -7
    assert f.area[top] == pytest.approx([1.0]) and np.allclose(f.normal[top], [0, 0, 1])
    assert np.any(f.neighbor == BOX_LOWER_Z)


BOX_LOWER_Z = vt.BOX_FACE_IDS["z-"]


# -- the face table and the solid fraction -------------------------------------------------------
def test_face_table_is_consistent():
    rng = np.random.default_rng(61)
    L = 5.0
    x = rng.uniform(0, L, (200, 3))
    a = rng.uniform(0.2, 0.45, 200)
    cells = vt.ParticleCells(x, a, box=vt.Box(L, tilt=(0.5, 0.0, -0.3)), threads=2)
    f = cells.faces
    assert len(f) == cells.n_faces.sum()
    # Pyramids over the faces (SPEC E5), apex at the particle centre.
    h = np.einsum("ij,ij->i", f.normal, f.centroid - cells.positions[f.particle])
    assert np.allclose(np.bincount(f.particle, h * f.area / 3, minlength=len(x)), cells.volumes, rtol=1e-12)
    # Every face is seen from both sides with the same area and opposite normal.
    key = {(int(i), int(j), tuple(m)): k for k, (i, j, m) in enumerate(zip(f.particle, f.neighbor, f.image.tolist()))}
    for (i, j, m), k in key.items():
        back = key[(j, i, tuple(-v for v in m))]
        assert f.area[back] == pytest.approx(f.area[k], rel=1e-10)
        assert np.allclose(f.normal[back], -f.normal[k], atol=1e-12)
    assert np.allclose(np.linalg.norm(f.normal, axis=1), 1.0)
    assert np.allclose(cells.solid_fraction, 4 / 3 * math.pi * a ** 3 / cells.volumes, rtol=1e-14)


def test_results_do_not_depend_on_threads():
    rng = np.random.default_rng(62)
    x = rng.uniform(0, 6, (500, 3))
    a = rng.uniform(0.2, 0.5, 500)
    one = vt.ParticleCells(x, a, box=vt.Box(6.0), threads=1)
    two = vt.ParticleCells(x, a, box=vt.Box(6.0), threads=2)
    assert np.array_equal(one.volumes, two.volumes)
    assert np.array_equal(one.derivatives.dV_dx, two.derivatives.dV_dx)
    assert np.array_equal(one.faces.area, two.faces.area)


# -- contact cells ----------------------------------------------------------------------------
def test_contact_cells_of_lattices():
    g = np.array([[i, j, k] for i in range(4) for j in range(4) for k in range(4)], dtype=float)
    touching = vt.ParticleCells(g, 0.5, box=vt.Box(4.0), neighbors="contact")  # overlap exactly 0
    assert np.allclose(touching.volumes, 1.0, rtol=1e-14) and np.all(touching.n_faces == 6)
    apart = vt.ParticleCells(g, 0.49, box=vt.Box(4.0), neighbors="contact")
    assert np.all(apart.status == "unbounded") and np.all(apart.volumes == math.inf)
    assert np.all(apart.solid_fraction == 0)
    assert apart.partition is None
    x = fcc(3) + 0.25
    dod = vt.ParticleCells(x, 0.36, box=vt.Box(3.0), neighbors="contact")  # 12 contacts, overlap 0.013
    assert np.allclose(dod.volumes, 0.25, rtol=1e-13) and np.all(dod.n_faces == 12)
    # A wall caps the contact cell of an isolated particle.
    capped = vt.ParticleCells([[0.5, 0.5, 0.5]], 0.1, box=vt.Box(1.0, periodic=False), neighbors="contact")
    assert capped.volumes[0] == pytest.approx(1.0)


# -- incomplete cells --------------------------------------------------------------------------
def test_incomplete_cells_are_reported():
    rng = np.random.default_rng(71)
    x = rng.uniform(0, 6, (300, 3))
    box = vt.Box(6.0)
    with pytest.raises(vt.IncompleteCellsError) as err:
        vt.ParticleCells(x, 0.2, box=box, cutoff=0.8, on_incomplete="raise")
    assert len(err.value.particles) > 0
    with pytest.warns(RuntimeWarning, match="incomplete"):
        marked = vt.ParticleCells(x, 0.2, box=box, cutoff=0.8, on_incomplete="mark")
    bad = ~marked.complete
    assert bad.any() and np.all(marked.status[bad] == "incomplete") and marked.partition is None
    grown = vt.ParticleCells(x, 0.2, box=box, cutoff=0.8)
    assert np.all(grown.complete) and abs(grown.volumes.sum() / 216 - 1) < 1e-12
    # An incomplete cell's volume is an upper bound (fewer planes, a larger cell).
    assert np.all(marked.volumes[bad] >= grown.volumes[bad] * (1 - 1e-12))
    big = vt.ParticleCells(x, 0.2, box=box, cutoff=3.0, on_incomplete="raise")
    assert np.array_equal(big.volumes, grown.volumes) or rel(big.volumes, grown.volumes).max() < 1e-13


# -- degenerate input and bad input ---------------------------------------------------------------
def test_exact_lattices():
    g = np.array([[i, j, k] for i in range(8) for j in range(8) for k in range(8)], dtype=float)
    sc = vt.ParticleCells(g, 0.5, box=vt.Box(8.0), threads=2)  # every neighbour degenerate
    assert np.abs(sc.volumes - 1).max() < 1e-12 and np.all(sc.n_faces == 6)
    rot = vt.ParticleCells(g + 0.5, 0.5, box=vt.Box(8.0, periodic=False))
    assert np.abs(rot.volumes - 1).max() < 1e-12
    f = vt.ParticleCells(fcc(5), 0.3, box=vt.Box(5.0), threads=2)
    assert np.abs(f.volumes - 0.25).max() < 1e-12 and np.all(f.n_faces == 12)
    for c in (sc, rot, f):
        assert not np.any(np.isnan(c.volumes))
        assert not np.any(np.isnan(c.derivatives.dV_dx))


def test_coincident_particles_raise():
    rng = np.random.default_rng(81)
    x = rng.uniform(0, 4, (40, 3))
    with pytest.raises(ValueError, match=r"particle (7|40) .*coincides with particle (40|7)"):
        vt.ParticleCells(np.vstack([x, x[7]]), 0.3, box=vt.Box(4.0))
    with pytest.raises(ValueError, match="coincides"):  # one periodic image on top of another particle
        vt.ParticleCells(np.vstack([x, x[7] + [4.0, 0, 0]]), 0.3, box=vt.Box(4.0))
    with pytest.raises(ValueError, match="coincides"):
        vt.ParticleCells(np.vstack([x, x[7]]), 0.6, box=vt.Box(4.0), neighbors="contact")


def test_particles_on_walls_and_faces():
    rng = np.random.default_rng(82)
    x = rng.uniform(0, 4, (60, 3))
    # Touching a wall (gap = radius) and a centre exactly on the wall (gap = 0): documented
    # to work, the cell then has a face through its centre (SPEC §3.6).
    x = x[x[:, 2] < 3.0]
    x = np.vstack([x, [1.0, 1.0, 2.7], [2.0, 3.0, 3.0]])
    walls = [vt.PlaneWall((0, 0, 3.0), (0, 0, 1))]
    box = vt.Box(4.0, periodic=(True, True, False))
    cells = vt.ParticleCells(x, 0.3, box=box, walls=walls)
    assert np.all(cells.status == "bounded") and np.all(np.isfinite(cells.volumes))
    assert abs(cells.partition.relative_error) < 1e-12 and cells.partition.domain_volume == pytest.approx(48.0)
    d = cells.derivatives
    assert not np.any(np.isnan(d.dV_dx))
    # On the face of a non-periodic box.
    y = np.vstack([rng.uniform(0, 4, (30, 3)), [4.0, 1.0, 2.0], [0.0, 0.0, 0.0]])
    onface = vt.ParticleCells(y, 0.3, box=vt.Box(4.0, periodic=False))
    assert np.all(onface.volumes > 0) and abs(onface.partition.relative_error) < 1e-12
    # On a cylinder (rho = Rc) is inside; on its axis is an error.
    z = np.array([[2.0, 0.0, 1.0], [0.0, 1.0, 2.0], [-1.0, 0.5, 3.0], [0.3, -1.2, 0.5]])
    cyl = vt.CylinderWall((0, 0, 0), (0, 0, 1), 2.0)
    cz = vt.ParticleCells(z, 0.1, box=vt.Box.from_bounds((-3, -3, 0), (3, 3, 4), periodic=(False, False, True)),
                          walls=[cyl])
    assert np.all(np.isfinite(cz.volumes)) and np.all(cz.volumes > 0)
    with pytest.raises(ValueError, match=r"particle 4 .*axis of walls\[0\]"):
        vt.ParticleCells(np.vstack([z, [0, 0, 1.0]]), 0.1,
                         box=vt.Box.from_bounds((-3, -3, 0), (3, 3, 4), periodic=(False, False, True)), walls=[cyl])


@pytest.mark.parametrize("case, match", [
    ("nan", r"particle 3: non-finite position"),
    ("negative radius", r"particle 2: radius must be finite and >= 0"),
    ("outside box", r"particle 5 .* outside the box along the non-periodic axis z"),
    ("outside wall", r"particle \d+ .* outside walls\[1\] \(PlaneWall\)"),
    ("outside cylinder", r"particle 0 .* outside walls\[0\] \(CylinderWall\)"),
    ("empty box", r"empty box"),
    ("no particles", r"no particles"),
    ("bad cutoff", r"cutoff must be a finite distance > 0"),
    ("huge cutoff", r"cutoff .* far too large"),
    ("contact cutoff", r"cutoff applies to neighbors='cutoff' only"),
    ("bad shape", r"positions must have shape \(N, 3\)"),
])
def test_bad_input_raises_value_error(case, match):
    rng = np.random.default_rng(83)
    x = rng.uniform(0.1, 3.9, (10, 3))
    a = np.full(10, 0.2)
    box = vt.Box(4.0)
    kw = dict(box=box)
    if case == "nan":
        x[3, 1] = np.nan
    elif case == "negative radius":
        a[2] = -0.1
    elif case == "outside box":
        x[5, 2] = 4.5
        kw = dict(box=vt.Box(4.0, periodic=(True, True, False)))
    elif case == "outside wall":
        kw = dict(box=box, walls=[vt.PlaneWall((0, 0, 0), (0, 0, -1)), vt.PlaneWall((0, 0, 2.0), (0, 0, 1))])
    elif case == "outside cylinder":
        x[0] = [3.5, 3.5, 1.0]
        kw = dict(box=box, walls=[vt.CylinderWall((2, 2, 0), (0, 0, 1), 1.9)])
    elif case == "empty box":
        kw = dict(box=(4.0, 0.0, 4.0))
    elif case == "no particles":
        x = np.zeros((0, 3))
        a = 0.2
    elif case == "bad cutoff":
        kw = dict(box=box, cutoff=-1.0)
    elif case == "huge cutoff":
        kw = dict(box=box, cutoff=1e3)
    elif case == "contact cutoff":
        kw = dict(box=box, neighbors="contact", cutoff=1.0)
    elif case == "bad shape":
        x = x[:, :2]
    with pytest.raises(ValueError, match=match):
        vt.ParticleCells(x, a, **kw)


def test_cpp_check_under_sanitizers(tmp_path):
    """tests/cpp/particle_cells_check.cpp: the C++ API alone, under ASan + UBSan."""
    cxx = shutil.which("g++")
    if cxx is None:
        pytest.fail("no g++")
    exe = tmp_path / "pcc"
    include = HERE.parent / "include"
    flags = ["-std=c++17", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all",
             "-Wall", "-Wextra", "-Werror"]
    proc = subprocess.run([cxx, *flags, f"-I{include}", str(HERE / "cpp" / "particle_cells_check.cpp"), "-o",
                           str(exe), "-pthread"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=300,
                         env={"ASAN_OPTIONS": "detect_leaks=1", "PATH": "/usr/bin:/bin"})
    assert run.returncode == 0 and run.stdout.strip().endswith("OK"), run.stdout + run.stderr[-3000:]


def test_periodic_positions_are_wrapped():
    rng = np.random.default_rng(84)
    x = rng.uniform(0, 4, (50, 3))
    shift = rng.integers(-3, 4, (50, 3)) * 4.0
    a = vt.ParticleCells(x, 0.2, box=vt.Box(4.0))
    b = vt.ParticleCells(x + shift, 0.2, box=vt.Box(4.0))
    assert np.allclose(a.volumes, b.volumes, rtol=1e-12)
    assert np.allclose(a.positions, b.positions, atol=1e-12)
