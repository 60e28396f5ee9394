"""Independent references for the tests: known lattice cells, random cells, qhull and an
exact rational-arithmetic volume.  Nothing here calls vorotrack; expected values come
from geometry, scipy/qhull or exact arithmetic (SPEC §8).
"""
from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection
from scipy.spatial.transform import Rotation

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

def _det3(a, b, c):
    return (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))


def exact_volume(R, f=None) -> float:
    """The exact volume of {R x <= f} for the given doubles, in rational arithmetic.

    Vertices are the feasible intersections of plane triples (exact); face k's vertices
    are those exactly on plane k; its vector area a_k (exact, from the vertices ordered
    around the face) gives V = 1/3 sum_k f_k (a_k . r_k) / |r_k|^2, which is rational
    (SPEC E5 with A_k / |r_k| = a_k . r_k / |r_k|^2).  Needs a bounded cell with f > 0.
    Floats only pre-filter the triples and order the vertices of each face (an
    ordering slip between nearly coincident vertices costs ~ their distance squared).
    """
    R = np.asarray(R, dtype=float)
    is_tied = f is None
    f = tied(R) if is_tied else np.asarray(f, dtype=float)
    keep = np.linalg.norm(R, axis=1) > 0
    R, f = R[keep], f[keep]
    n = len(R)
    Rq = [tuple(Fraction(float(x)) for x in r) for r in R]
    if is_tied:  # f_k = |r_k|^2 exactly, not its rounding
        fq = [sum(x * x for x in r) for r in Rq]
    else:
        fq = [Fraction(float(x)) for x in f]
    scale = float(np.max(f / np.linalg.norm(R, axis=1)))
    tri = np.array(list(itertools.combinations(range(n), 3)))
    A = R[tri]                    # (T, 3, 3)
    b = f[tri]                    # (T, 3)
    det = np.linalg.det(A)
    good = np.abs(det) > 1e-6 * np.prod(np.linalg.norm(A, axis=2), axis=1)
    x = np.full((len(tri), 3), np.nan)
    x[good] = np.linalg.solve(A[good], b[good][..., None])[..., 0]
    slack = (R @ x[good].T - f[:, None]) / np.linalg.norm(R, axis=1)[:, None]
    cand = np.zeros(len(tri), dtype=bool)
    cand[np.flatnonzero(good)[np.max(slack, axis=0) <= 1e-6 * scale]] = True
    cand |= ~good  # nearly singular triples: decide exactly
    verts = set()
    for t in np.flatnonzero(cand):
        i, j, k = tri[t]
        a, bb, c = Rq[i], Rq[j], Rq[k]
        d = _det3(a, bb, c)
        if d == 0:
            continue
        fi, fj, fk = fq[i], fq[j], fq[k]
        xs = (_det3((fi, a[1], a[2]), (fj, bb[1], bb[2]), (fk, c[1], c[2])) / d,
              _det3((a[0], fi, a[2]), (bb[0], fj, bb[2]), (c[0], fk, c[2])) / d,
              _det3((a[0], a[1], fi), (bb[0], bb[1], fj), (c[0], c[1], fk)) / d)
        if all(r[0] * xs[0] + r[1] * xs[1] + r[2] * xs[2] <= fm for r, fm in zip(Rq, fq)):
            verts.add(xs)
    verts = list(verts)
    V = Fraction(0)
    for k in range(n):
        r = Rq[k]
        on = [v for v in verts if r[0] * v[0] + r[1] * v[1] + r[2] * v[2] == fq[k]]
        if len(on) < 3:
            continue
        P = np.array([[float(c) for c in v] for v in on])
        nrm = R[k] / np.linalg.norm(R[k])
        e1 = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
        e2 = np.cross(nrm, e1)
        c0 = P.mean(axis=0)
        order = np.argsort(np.arctan2((P - c0) @ e2, (P - c0) @ e1))
        ring = [on[i] for i in order]
        ax = ay = az = Fraction(0)
        for p, q in zip(ring, ring[1:] + ring[:1]):
            ax += p[1] * q[2] - p[2] * q[1]
            ay += p[2] * q[0] - p[0] * q[2]
            az += p[0] * q[1] - p[1] * q[0]
        adotr = abs(ax * r[0] + ay * r[1] + az * r[2]) / 2
        V += fq[k] * adotr / (r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
    return float(V / 3)
