"""An exact reference for small cells: the volume of {R x <= f} for the given doubles in
rational arithmetic, by brute force over all plane triples (no floating-point filter, so
it holds for cells far from the origin, tiny or huge, and thin).  Nothing here calls
vorotrack.

`prefilter=True` lets floats discard, before the exact test, the plane triples that are
well conditioned and clearly infeasible (the speed the lattice tests with 26 rows need);
every kept triple, and every nearly singular one, is still decided exactly.
"""
from __future__ import annotations

import itertools
import math
from fractions import Fraction


def _det3(a, b, c):
    return (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


# prefilter: a triple is well conditioned if |det| exceeds this fraction of the product
# of its row norms, and clearly infeasible if its float vertex violates a plane by more
# than this fraction of the largest plane distance (float errors are ~1e-16 of both).
PREFILTER_TOLERANCE = 1e-6


def _candidate_triples(R, f, keep, prefilter):
    triples = list(itertools.combinations(keep, 3))
    if not prefilter or len(triples) == 0:
        return triples
    import numpy as np
    Rf = np.array([[float(x) for x in R[k]] for k in range(len(R))])
    ff = np.array([float(x) for x in f])
    Rk, fk = Rf[keep], ff[keep]
    norms = np.linalg.norm(Rk, axis=1)
    scale = float(np.max(np.abs(fk) / norms))
    tri = np.array(triples)
    A, b = Rf[tri], ff[tri]
    det = np.linalg.det(A)
    good = np.abs(det) > PREFILTER_TOLERANCE * np.prod(np.linalg.norm(A, axis=2), axis=1)
    x = np.linalg.solve(A[good], b[good][..., None])[..., 0]
    slack = (Rk @ x.T - fk[:, None]) / norms[:, None]
    feasible = np.max(slack, axis=0) <= PREFILTER_TOLERANCE * scale
    cand = ~good
    cand[np.flatnonzero(good)[feasible]] = True
    return [triples[t] for t in np.flatnonzero(cand)]


def exact_vertices(R, f=None, prefilter=False):
    """The distinct vertices of {R x <= f} (tied: f_k = |r_k|^2 exactly), as rational
    triples, and the exact rows and offsets used."""
    Rq = [tuple(Fraction(float(x)) for x in r) for r in R]
    fq = ([_dot(r, r) for r in Rq] if f is None else [Fraction(float(x)) for x in f])
    keep = [k for k, r in enumerate(Rq) if any(r)]
    verts = set()
    for i, j, k in _candidate_triples(Rq, fq, keep, prefilter):
        a, b, c = Rq[i], Rq[j], Rq[k]
        d = _det3(a, b, c)
        if d == 0:
            continue
        fi, fj, fk = fq[i], fq[j], fq[k]
        x = (_det3((fi, a[1], a[2]), (fj, b[1], b[2]), (fk, c[1], c[2])) / d,
             _det3((a[0], fi, a[2]), (b[0], fj, b[2]), (c[0], fk, c[2])) / d,
             _det3((a[0], a[1], fi), (b[0], b[1], fj), (c[0], c[1], fk)) / d)
        if all(_dot(r, x) <= fm for r, fm in zip(Rq, fq)):
            verts.add(x)
    return list(verts), Rq, fq


def exact_volume(R, f=None, prefilter=False) -> Fraction:
    """The exact volume (a Fraction) of the bounded cell {R x <= f}; 0 if it has fewer
    than four vertices.  SPEC (E5) about the vertices' mean p, with the vector area a_k of
    each face (exact from its vertices in angular order): V = 1/3 sum_k (f_k - r_k.p)
    |a_k . r_k| / |r_k|^2."""
    verts, Rq, fq = exact_vertices(R, f, prefilter)
    if len(verts) < 4:
        return Fraction(0)
    p = tuple(sum(v[i] for v in verts) / len(verts) for i in range(3))
    V = Fraction(0)
    for r, fk in zip(Rq, fq):
        if not any(r):
            continue
        on = [v for v in verts if _dot(r, v) == fk]
        if len(on) < 3:
            continue
        c = tuple(sum(v[i] for v in on) / len(on) for i in range(3))
        rel = [tuple(float(v[i] - c[i]) for i in range(3)) for v in on]
        top = max(abs(x) for x in r)
        nr = [float(x / top) for x in r]  # rows of any length: scale before squaring
        nr = [x / math.sqrt(_dot(nr, nr)) for x in nr]
        e1 = _cross(nr, [1.0, 0.0, 0.0] if abs(nr[0]) < 0.9 else [0.0, 1.0, 0.0])
        e2 = _cross(nr, e1)
        order = sorted(range(len(on)), key=lambda i: math.atan2(_dot(rel[i], e2), _dot(rel[i], e1)))
        ring = [on[i] for i in order]
        ax = ay = az = Fraction(0)
        for u, w in zip(ring, ring[1:] + ring[:1]):
            ax += u[1] * w[2] - u[2] * w[1]
            ay += u[2] * w[0] - u[0] * w[2]
            az += u[0] * w[1] - u[1] * w[0]
        V += (fk - _dot(r, p)) * abs(ax * r[0] + ay * r[1] + az * r[2]) / 2 / _dot(r, r)
    return V / 3


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
