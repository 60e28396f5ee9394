"""Independent references for the tests: known lattice cells, random cells, qhull and an
exact rational-arithmetic volume.  Nothing here calls vorotrack; expected values come
from geometry, scipy/qhull or exact arithmetic (SPEC §8).
"""
from __future__ import annotations

import itertools
import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation

import _exact_cell

# --------------------------------------------------------------------------- known cells

SQRT2, SQRT3 = np.sqrt(2.0), np.sqrt(3.0)


def cube() -> np.ndarray:
    """Unit cube: rows +-e_i / 2.  V = 1, A_k = 1, c_k = r_k, G_k = r_hat_k."""
    return np.array([[0.5, 0, 0], [-0.5, 0, 0], [0, 0.5, 0], [0, -0.5, 0], [0, 0, 0.5], [0, 0, -0.5]])


def fcc() -> np.ndarray:
    """Rhombic dodecahedron: the 12 vectors (+-1, +-1, 0)/2 and permutations.

    V = 2, every A_k = sqrt(2)/2, c_k = r_k (each face is a rhombus centred at r_k), so
    G_k = A_k / |r_k| (2 r_k - c_k) = r_k (SPEC E20).
    """
    rows = []
    for a, b in ((0, 1), (0, 2), (1, 2)):
        for sa, sb in itertools.product((-1, 1), repeat=2):
            r = [0.0, 0.0, 0.0]
            r[a], r[b] = 0.5 * sa, 0.5 * sb
            rows.append(r)
    return np.array(rows)


def sc_second_shell() -> np.ndarray:
    """+-e_i: the FCC lattice's second neighbours (touching the dodecahedron's 4-fold
    vertices), or the BCC's square faces."""
    return np.vstack([np.eye(3), -np.eye(3)])


def bcc() -> np.ndarray:
    """Truncated octahedron: 8 x (+-1, +-1, +-1)/2 and 6 x +-e_i.

    Edge a = 1/sqrt(2): squares a^2 = 1/2 at distance 1, hexagons 3 sqrt(3)/2 a^2 =
    3 sqrt(3)/4 at distance sqrt(3)/2, V = 8 sqrt(2) a^3 = 4.  All faces centred at r_k.
    """
    corners = 0.5 * np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    return np.vstack([corners, sc_second_shell()])


BCC_HEX_AREA = 3.0 * SQRT3 / 4.0
BCC_SQUARE_AREA = 0.5


def sc26() -> np.ndarray:
    """Simple cubic lattice with all 26 neighbours: rows (i, j, k)/2, not all zero.

    The cube faces are the only faces (V = 1); the 12 edge planes touch the cube along an
    edge and the 8 corner planes at a vertex (area 0, gradient 0, SPEC §4.8).
    """
    return 0.5 * np.array([v for v in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(v)])


def hcp() -> np.ndarray:
    """Hexagonal close packing, unit neighbour distance: 6 in-plane + 3 above + 3 below
    (eclipsed).  The cell is the trapezo-rhombic dodecahedron with the volume per atom of
    a close packing, d^3 / sqrt(2) = 1/sqrt(2)."""
    nb = [[np.cos(t), np.sin(t), 0.0] for t in np.arange(6) * np.pi / 3]
    h = np.sqrt(2.0 / 3.0)
    for t in np.arange(3) * 2 * np.pi / 3 + np.pi / 6:
        x, y = np.cos(t) / SQRT3, np.sin(t) / SQRT3
        nb.append([x, y, h])
        nb.append([x, y, -h])
    return 0.5 * np.array(nb)


HCP_VOLUME = 1.0 / SQRT2

#: name -> (rows, exact volume); every one is exactly degenerate (vertices of degree > 3,
#: planes touching along edges or at vertices, or redundant parallel planes).
LATTICES = {
    "cube": (cube, 1.0),
    "fcc": (fcc, 2.0),
    "fcc+2nd": (lambda: np.vstack([fcc(), sc_second_shell()]), 2.0),
    "bcc": (bcc, 4.0),
    "sc26": (sc26, 1.0),
    "sc26+2nd": (lambda: np.vstack([sc26(), sc_second_shell()]), 1.0),
    "hcp": (hcp, HCP_VOLUME),
}


def rotation(seed: int) -> np.ndarray:
    """A random rotation matrix Q (rows transform as R @ Q.T)."""
    return Rotation.random(random_state=seed).as_matrix()


# --------------------------------------------------------------------------- random cells

def is_bounded_directions(R: np.ndarray, margin: float = 0.0) -> bool:
    """True if {R x <= f} (f > 0) is bounded: the origin lies strictly inside the convex
    hull of the unit normals, by at least `margin`."""
    u = R / np.linalg.norm(R, axis=1)[:, None]
    try:
        hull = ConvexHull(u)
    except Exception:  # flat set of normals: unbounded
        return False
    return bool(np.max(hull.equations[:, 3]) < -margin)


def random_cell(rng: np.random.Generator, n: int, margin: float = 0.03,
                rmin: float = 0.5, rmax: float = 1.5) -> np.ndarray:
    """n uniformly random directions (rejected until the cell is bounded), magnitudes
    U[rmin, rmax].  Some planes end up redundant, which the tests want."""
    while True:
        v = rng.normal(size=(n, 3))
        v /= np.linalg.norm(v, axis=1)[:, None]
        if is_bounded_directions(v, margin):
            return v * rng.uniform(rmin, rmax, size=(n, 1))


def tied(R: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", R, R)


# --------------------------------------------------------------------------- qhull

def qhull_vertices(R, f=None, interior=None) -> np.ndarray:
    """Vertices of {R x <= f} by qhull (HalfspaceIntersection); `interior` must be a point
    strictly inside (default: the origin, inside when every f_k > 0)."""
    R = np.asarray(R, dtype=float)
    f = tied(R) if f is None else np.asarray(f, dtype=float)
    keep = np.linalg.norm(R, axis=1) > 0
    hs = np.hstack([R[keep], -f[keep, None]])
    pt = np.zeros(3) if interior is None else np.asarray(interior, dtype=float)
    return HalfspaceIntersection(hs, pt).intersections


def qhull_volume(R, f=None, interior=None) -> float:
    return float(ConvexHull(qhull_vertices(R, f, interior)).volume)


def qhull_faces(R, f=None, interior=None, rel_tol: float = 1e-9):
    """Face areas (n,) and centroids (n, 3) from qhull's vertices grouped by plane:
    the vertices on plane k, projected into the plane, form face k (convex)."""
    R = np.asarray(R, dtype=float)
    f = tied(R) if f is None else np.asarray(f, dtype=float)
    pts = qhull_vertices(R, f, interior)
    scale = np.max(np.abs(pts))
    areas = np.zeros(len(R))
    cents = np.zeros((len(R), 3))
    for k, (r, fk) in enumerate(zip(R, f)):
        nr = np.linalg.norm(r)
        if nr == 0:
            continue
        n = r / nr
        on = pts[np.abs(pts @ n - fk / nr) <= rel_tol * scale]
        if len(on) < 3:
            continue
        e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        y = np.column_stack([on @ e1, on @ e2])
        try:
            hull = ConvexHull(y)
        except Exception:  # collinear: a segment, zero area
            continue
        poly = y[hull.vertices]  # counter-clockwise
        x0, y0 = poly[:, 0], poly[:, 1]
        x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
        cr = x0 * y1 - x1 * y0
        a = 0.5 * cr.sum()
        if a <= 0:
            continue
        cx = ((x0 + x1) * cr).sum() / (6 * a)
        cy = ((y0 + y1) * cr).sum() / (6 * a)
        areas[k] = a
        cents[k] = (fk / nr) * n + cx * e1 + cy * e2
    return areas, cents


def geometric_gradient(R, areas, cents, f=None):
    """SPEC (E20)/(E21) from reference face areas and centroids: G^R_k = -A_k c_k / |r_k|,
    G^f_k = A_k / |r_k|, G = G^R + 2 diag(G^f) R."""
    R = np.asarray(R, dtype=float)
    nr = np.linalg.norm(R, axis=1)
    nr = np.where(nr > 0, nr, 1.0)
    gR = -(areas / nr)[:, None] * cents
    gf = areas / nr
    return gR + 2 * gf[:, None] * R, gR, gf


# --------------------------------------------------------------------------- exact volume

def exact_volume(R, f=None) -> float:
    """The exact volume of {R x <= f} for the given doubles (rational arithmetic, rounded
    once at the end): `_exact_cell.exact_volume` with the float pre-filter of triples."""
    return float(_exact_cell.exact_volume(R, f, prefilter=True))
