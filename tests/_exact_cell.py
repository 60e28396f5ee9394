"""An exact reference for small cells: the volume of {R x <= f} for the given doubles in
rational arithmetic, by brute force over all plane triples (no floating-point filter, so
it holds for cells far from the origin, tiny or huge, and thin).  Nothing here calls
vorotrack.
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


def exact_vertices(R, f=None):
    """The distinct vertices of {R x <= f} (tied: f_k = |r_k|^2 exactly), as rational
    triples, and the exact rows and offsets used."""
    Rq = [tuple(Fraction(float(x)) for x in r) for r in R]
    fq = ([_dot(r, r) for r in Rq] if f is None else [Fraction(float(x)) for x in f])
    keep = [k for k, r in enumerate(Rq) if any(r)]
    verts = set()
    for i, j, k in itertools.combinations(keep, 3):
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


def exact_volume(R, f=None) -> Fraction:
    """The exact volume (a Fraction) of the bounded cell {R x <= f}; 0 if it has fewer
    than four vertices.  SPEC (E5) about the vertices' mean p, with the vector area a_k of
    each face (exact from its vertices in angular order): V = 1/3 sum_k (f_k - r_k.p)
    |a_k . r_k| / |r_k|^2."""
    verts, Rq, fq = exact_vertices(R, f)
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
