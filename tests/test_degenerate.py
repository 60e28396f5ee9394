"""Every degenerate input of SPEC §3 and every failing case of SPEC §8: redundant,
touching and duplicated planes, unbounded and empty cells, zero rows, the origin outside
the cell, exactly degenerate lattice cells in rotated frames, and jitter near the
tolerance (against exact rational arithmetic)."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt
from _reference import LATTICES, cube, exact_volume, rotation, sc26, tied

PER_ROW = ("face_areas", "face_centroids", "gradient", "gradient_R", "gradient_f")


def _rot(R, seed):
    return R if seed is None else R @ rotation(seed).T


def _assert_unbounded(R, f=None):
    g = vt.cell_geometry(R, f)
    assert g.status == "unbounded"
    assert g.volume == np.inf
    assert vt.cell_volume(R, f) == np.inf
    for name in PER_ROW:
        assert np.all(np.isnan(getattr(g, name))), name
    assert g.n_faces == 0


def _assert_empty(R, f):
    g = vt.cell_geometry(R, f)
    assert g.status == "empty"
    assert g.volume == 0.0
    assert vt.cell_volume(R, f) == 0.0
    for name in PER_ROW:
        assert np.all(getattr(g, name) == 0.0), name
    assert g.n_faces == 0


def _assert_cube_plus_inert(R, inert, rtol=1e-13, count_faces=True):
    """R is a unit cube (rows 0..5, possibly rotated) plus rows `inert` that carry no face."""
    g = vt.cell_geometry(R)
    faces = np.setdiff1d(np.arange(len(R)), inert)
    assert g.status == "bounded"
    if count_faces:
        assert g.n_faces == 6
    assert g.volume == pytest.approx(1.0, rel=rtol)
    assert vt.cell_volume(R) == pytest.approx(1.0, rel=rtol)
    np.testing.assert_allclose(g.face_areas[faces], 1.0, rtol=rtol)
    np.testing.assert_allclose(g.gradient[faces], 2 * R[faces], rtol=0, atol=rtol)
    for name in PER_ROW:
        arr = getattr(g, name)
        assert np.all(np.isfinite(arr)), name
        if name != "face_centroids" or count_faces:
            np.testing.assert_allclose(arr[inert], 0.0, atol=rtol)
    return g


# ----------------------------------------------------------------- SPEC §8 failing cases

@pytest.mark.parametrize("seed", [None, 1, 2, 3])
def test_cube_plus_antiparallel_infeasible_pair(seed):
    """SPEC §3.3: on the plane x + z <= 3 the rows +x and +z become z >= 2.5, z <= 0.5;
    the paper's rules as worded give V = 0."""
    R = _rot(np.vstack([cube(), [[1.5, 0.0, 1.5]]]), seed)
    _assert_cube_plus_inert(R, [6])


EDGE_PLANES = [[0.5, 0.5, 0.0], [0.5, -0.5, 0.0], [-0.5, 0.0, 0.5], [0.0, -0.5, -0.5]]


@pytest.mark.parametrize("seed", [None, 4, 5])
@pytest.mark.parametrize("r", EDGE_PLANES)
def test_cube_plus_edge_touching_plane(r, seed):
    """A plane touching the cube along an edge (coincident edge lines, SPEC §3.3): V = 1,
    not 1.0833."""
    R = _rot(np.vstack([cube(), [r]]), seed)
    _assert_cube_plus_inert(R, [6])


@pytest.mark.parametrize("seed", [None, 6])
def test_cube_plus_vertex_touching_plane(seed):
    """Volume, areas and gradient; the face count and the centroid of the touching row
    are checked in test_vertex_touching_plane_is_not_a_face below."""
    R = _rot(np.vstack([cube(), [[0.5, 0.5, 0.5]]]), seed)  # x + y + z <= 3/2
    _assert_cube_plus_inert(R, [6], count_faces=seed is None)


def test_vertex_touching_plane_is_not_a_face():
    """SPEC §3.4, §4.8: a plane touching P at a vertex meets it in one point, of area 0
    (geometry, independent of the code), so it is not a face, and rows that are not faces
    report zero area, centroid and gradient (the documented contract, docs/api.md)."""
    vertex = np.array([0.5, 0.5, 0.5])
    for seed in range(50):
        Q = rotation(seed)
        R = np.vstack([cube(), [vertex]]) @ Q.T
        g = vt.cell_geometry(R)
        assert g.n_faces == 6, seed
        assert g.face_areas[6] == 0.0, (seed, g.face_areas[6])
        assert np.all(g.face_centroids[6] == 0.0), (seed, g.face_centroids[6])
        assert np.all(g.gradient[6] == 0.0), (seed, g.gradient[6])


@pytest.mark.parametrize("seed", [None, 7])
def test_cube_plus_redundant_parallel_plane(seed):
    R = _rot(np.vstack([cube(), [[1.0, 0.0, 0.0]], [[0.0, -0.75, 0.0]]]), seed)
    _assert_cube_plus_inert(R, [6, 7])


@pytest.mark.parametrize("seed", [None, 8])
def test_inner_parallel_plane_makes_cube_face_redundant(seed):
    """x <= 1/4 makes the face x <= 1/2 redundant (SPEC §3.2, g_j < 0): V = 3/4."""
    R = _rot(np.vstack([cube(), [[0.25, 0.0, 0.0]]]), seed)
    g = vt.cell_geometry(R)
    assert g.volume == pytest.approx(0.75, rel=1e-13)
    np.testing.assert_allclose(g.face_areas, [0, 1, 0.75, 0.75, 0.75, 0.75, 1], atol=1e-13)
    np.testing.assert_allclose(g.gradient[0], 0.0, atol=1e-13)
    np.testing.assert_allclose(g.gradient[6], 4 * R[6], atol=1e-13)  # A / |r| (2r - c) = r_hat


def test_cube_corner_cut():
    """A non-degenerate cut x + y <= 0.9 removes a prism of 0.1^2/2: V = 0.995."""
    R = np.vstack([cube(), [[0.45, 0.45, 0.0]]])
    g = vt.cell_geometry(R)
    assert g.volume == pytest.approx(0.995, rel=1e-14)
    assert g.face_areas[6] == pytest.approx(0.1 * np.sqrt(2), rel=1e-13)
    np.testing.assert_allclose(g.face_areas[[0, 2]], 0.9, rtol=1e-13)
    np.testing.assert_allclose(g.face_areas[[4, 5]], 1 - 0.005, rtol=1e-13)


@pytest.mark.parametrize("seed", [None, 9, 10])
@pytest.mark.parametrize("where", [0, 3, 6])
def test_duplicated_face(where, seed):
    """A duplicated plane (SPEC §3.2, g_j = 0): V = 1, a finite gradient, the whole face
    and gradient row on the lower index, the duplicate's row zero.  The paper's rules
    give 4/3 or NaN."""
    base = cube()
    dup_of = 2                     # the +y face
    R = np.insert(base, where, base[dup_of], axis=0)
    R = _rot(R, seed)
    rows = [i for i in range(len(R)) if np.array_equal(R[i], R[dup_of + (where <= dup_of)])]
    assert len(rows) == 2
    lo, hi = rows
    g = _assert_cube_plus_inert(R, [hi])
    assert g.face_areas[lo] == pytest.approx(1.0, rel=1e-13)
    np.testing.assert_allclose(g.gradient[lo], 2 * R[lo], atol=1e-13)
    assert np.all(g.gradient[hi] == 0.0)


def test_all_faces_duplicated_and_triplicated():
    R = np.vstack([cube(), cube(), cube()])
    _assert_cube_plus_inert(R, list(range(6, 18)))
    R = np.vstack([cube(), cube()[::-1]])
    _assert_cube_plus_inert(R, list(range(6, 12)))


def test_near_duplicate_face():
    """A second +x plane 1e-13 further out is a near-coincidence: no double counting."""
    R = np.vstack([cube(), [[0.5 * (1 + 1e-13), 0.0, 0.0]]])
    g = vt.cell_geometry(R)
    assert g.volume == pytest.approx(1.0, rel=1e-8)
    assert g.face_areas[0] + g.face_areas[6] == pytest.approx(1.0, rel=1e-8)


# ----------------------------------------------------------------- unbounded

def test_slab_is_unbounded():
    _assert_unbounded(np.array([[0.5, 0, 0], [-0.5, 0, 0]]))
    _assert_unbounded(_rot(np.array([[0.5, 0, 0], [-0.5, 0, 0]]), 11))


def test_half_space_is_unbounded():
    _assert_unbounded(np.array([[0.0, 0.0, 0.7]]))


@pytest.mark.parametrize("R", [
    np.zeros((0, 3)),                                   # n = 0: P = R^3
    np.array([[0.3, -0.2, 0.1]]),                        # n = 1
    np.array([[1.0, 0, 0], [0, 1.0, 0]]),               # wedge
    np.array([[1.0, 0, 0], [-2.0, 0, 0]]),              # slab
    np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]),  # octant-like cone, n = 3
    np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1.0, 0]]),   # n = 3, half slab
    cube()[:4],                                          # infinite square prism
    cube()[:5],                                          # open box
    np.vstack([cube()[:5], [[0.5, 0.5, 0.0]], [[0.0, -0.5, 0.5]]]),
    np.zeros((3, 3)),                                    # only zero rows (tied f)
    np.vstack([np.zeros((2, 3)), cube()[:2]]),           # zero rows + slab
], ids=["n0", "n1", "wedge", "slab", "cone3", "halfslab3", "prism", "openbox",
        "openbox+touching", "zero_rows", "zero+slab"])
def test_unbounded_cells(R):
    _assert_unbounded(R)


def test_unbounded_random_hemisphere():
    """Normals in an open hemisphere: a cone-like unbounded cell, many rows."""
    rng = np.random.default_rng(3)
    for n in (4, 10, 30):
        v = rng.normal(size=(n, 3))
        v[:, 2] = np.abs(v[:, 2]) + 0.05
        _assert_unbounded(v * rng.uniform(0.5, 1.5, size=(n, 1)))


def test_unbounded_general_f():
    _assert_unbounded(np.array([[1.0, 0, 0], [-1.0, 0, 0]]), np.array([0.0, 1.0]))
    _assert_unbounded(cube()[:5], np.array([0.5, 0.5, -0.25, 1.0, 1.0]))


# ----------------------------------------------------------------- empty P, general f

def test_empty_general_f():
    R = cube()
    f = tied(R)
    f[0] = -1.0                                  # x <= -2 and x >= -1/2
    _assert_empty(R, f)
    f = tied(R)
    f[1] = -0.5                                  # -x/2 <= -1/2: x >= 1 and x <= 1/2
    _assert_empty(_rot(R, 12), f)


def test_empty_zero_row_negative_f():
    """SPEC §3.1: a zero row with f_k < 0 reads 0 <= f_k < 0."""
    R = np.vstack([cube(), [[0.0, 0.0, 0.0]]])
    f = np.append(tied(cube()), -1.0)
    _assert_empty(R, f)


def test_flat_cell_is_empty():
    """x <= 0 and -x <= 0: P lies inside a plane (SPEC §3.2, g_j = 0, p_j < 0): V = 0."""
    R = np.vstack([cube(), [[1.0, 0, 0], [-1.0, 0, 0]]])
    f = np.append(tied(cube()), [0.0, 0.0])
    g = vt.cell_geometry(R, f)
    assert g.status == "empty" and g.volume == 0.0


def test_empty_all_faces_redundant_cone():
    """A cone x, y, z <= 0 cut by x + y + z >= 1 (f < 0 row): empty."""
    R = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, -1.0, -1.0]])
    f = np.array([0.0, 0.0, 0.0, -1.0])
    _assert_empty(R, f)


# ----------------------------------------------------------------- origin outside (§3.6)

@pytest.mark.parametrize("x0", [0.0, 1.0, -5.0])
def test_box_with_origin_on_face_or_outside(x0):
    """The box x0 <= x <= x0 + 2, |y|, |z| <= 1/2: V = 2, x faces of area 1, the others 2."""
    R = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, -1.0, 0], [0, 0, 1.0], [0, 0, -1.0]])
    f = np.array([x0 + 2.0, -x0, 0.5, 0.5, 0.5, 0.5])
    g = vt.cell_geometry(R, f)
    assert g.status == "bounded" and g.n_faces == 6
    assert g.volume == pytest.approx(2.0, rel=1e-14)
    assert vt.cell_volume(R, f) == pytest.approx(2.0, rel=1e-14)
    np.testing.assert_allclose(g.face_areas, [1, 1, 2, 2, 2, 2], rtol=1e-14)
    xm = x0 + 1.0
    cents = [[x0 + 2, 0, 0], [x0, 0, 0], [xm, 0.5, 0], [xm, -0.5, 0], [xm, 0, 0.5], [xm, 0, -0.5]]
    np.testing.assert_allclose(g.face_centroids, cents, rtol=0, atol=1e-13 * (1 + abs(x0)))
    np.testing.assert_allclose(g.gradient_f, [1, 1, 2, 2, 2, 2], rtol=1e-14)   # A / |r|
    np.testing.assert_allclose(g.gradient_R, -np.array([1, 1, 2, 2, 2, 2])[:, None] * cents,
                               rtol=0, atol=1e-13 * (1 + abs(x0)))


# ----------------------------------------------------------------- zero rows (§3.1)

@pytest.mark.parametrize("where", [0, 3, 6])
def test_zero_rows_ignored_tied(where):
    R = np.insert(cube(), where, [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], axis=0)
    _assert_cube_plus_inert(R, [where, where + 1])


def test_zero_row_general_f_nonnegative_ignored():
    R = np.vstack([cube(), [[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]]])
    f = np.append(tied(cube()), [0.0, 3.0])
    g = vt.cell_geometry(R, f)
    assert g.status == "bounded" and g.volume == pytest.approx(1.0, rel=1e-14)
    for name in PER_ROW:
        assert np.all(getattr(g, name)[6:] == 0.0), name


# ----------------------------------------------------------------- lattices, rotated frames

@pytest.mark.parametrize("name", sorted(LATTICES))
def test_degenerate_lattices_in_rotated_frames(name):
    """Exactly degenerate cells expressed in random frames: rounding must not decide the
    degenerate cases at random (exact zero tests give errors up to 0.24, SPEC §8)."""
    make, V = LATTICES[name]
    worst = 0.0
    for seed in range(40):
        R = make() @ rotation(1000 + seed).T
        worst = max(worst, abs(vt.cell_volume(R) - V) / V,
                    abs(vt.cell_geometry(R).volume - V) / V)
    assert worst <= 1e-8


@pytest.mark.parametrize("name", ["sc26", "fcc+2nd"])
def test_exact_reference_on_rotated_lattice(name):
    """The rational reference on the rotated (rounded) input stays at the lattice volume,
    so the jitter test below compares against the right thing."""
    make, V = LATTICES[name]
    assert exact_volume(make() @ rotation(5).T) == pytest.approx(V, rel=1e-14)


@pytest.mark.parametrize("eps", [1e-12, 1e-10, 1e-9, 1e-8])
@pytest.mark.parametrize("name", sorted(LATTICES))
def test_jitter_near_tolerance(name, eps):
    """Rows jittered by eps |r_k| around the degenerate configurations, in a rotated
    frame: within 1e-8 of the exact volume of the jittered input (SPEC §3.8: the worst
    case is ~ sqrt(u) relative)."""
    make, _ = LATTICES[name]
    rng = np.random.default_rng(int(eps * 1e15) % 9973 + len(name))
    for seed in range(2):
        R0 = make() @ rotation(2000 + seed).T
        R = R0 + eps * np.linalg.norm(R0, axis=1)[:, None] * rng.uniform(-1, 1, R0.shape)
        ref = exact_volume(R)
        v = vt.cell_volume(R)
        assert abs(v - ref) <= 1e-8 * ref, (v, ref)
        g = vt.cell_geometry(R)
        assert g.status == "bounded" and abs(g.volume - ref) <= 1e-8 * ref
        assert np.all(np.isfinite(g.gradient))


def test_jitter_sc26_face_areas_sum():
    """Jittered SC cell: the touching planes may carry slivers, but the total volume
    from E5 and the areas stays consistent with the exact volume."""
    rng = np.random.default_rng(17)
    R0 = sc26() @ rotation(77).T
    for eps in (1e-10, 1e-8):
        R = R0 + eps * 0.5 * rng.uniform(-1, 1, R0.shape)
        g = vt.cell_geometry(R)
        V_e5 = np.sum(np.linalg.norm(R, axis=1) * g.face_areas) / 3
        assert V_e5 == pytest.approx(g.volume, rel=1e-8)
        assert g.volume == pytest.approx(exact_volume(R), rel=1e-8)
