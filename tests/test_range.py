"""The core's numerics at the edges, against exact rational arithmetic and closed forms:
rows of any length (only exactly zero rows are dropped), the whole double range (exact
power-of-two covariance, underflow / overflow statuses), general-f cells far from the
origin, and thin slabs in rotated frames.  Both engines and "auto" on every case.

Accuracy targets: ~u where the answer is exactly representable or well conditioned;
for general f, relative error <= 100 u max_k(|f_k| / |r_k|) / L (the input's own
resolution: each plane is known to u |f_k| / |r_k|), L the cell's size (its largest
vertex distance from the vertices' mean).
"""
from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import vorotrack as vt
from _exact_cell import exact_vertices, exact_volume
from _reference import cube, random_cell

ENGINES = ("lasserre", "clip", "auto")
U = 2.0**-53
CUBE = cube()


def _rel(value: float, exact: Fraction) -> float:
    return float(abs(Fraction(value) - exact) / exact)


def _size(R, f=None) -> float:
    verts, _, _ = exact_vertices(R, f)
    P = np.array([[float(x) for x in v] for v in verts])
    return float(np.max(np.linalg.norm(P - P.mean(axis=0), axis=1)))


def _general_f_target(R, f) -> float:
    return 100 * U * float(np.max(np.abs(f) / np.linalg.norm(R, axis=1))) / _size(R, f)


# ------------------------------------------------------------------ rows of any length

@pytest.mark.parametrize("engine", ENGINES)
def test_short_row_is_a_plane(engine):
    """A tied row (t, 0, 0) is the plane x <= t however short: the cube cut there."""
    for t in (1e-10, 1e-100, 1e-300, 5e-324):
        V = vt.cell_volume(np.vstack([CUBE, [[t, 0, 0]]]), engine=engine)
        assert V == pytest.approx(float(Fraction(1, 2) + Fraction(t)), rel=4e-16), (t, V)


@pytest.mark.parametrize("engine", ENGINES)
def test_far_row_changes_nothing(engine):
    for D in (1e9, 1e30, 1e300):
        g = vt.cell_geometry(np.vstack([CUBE, [[D, 0, 0]]]), engine=engine)
        assert g.status == "bounded" and abs(g.volume - 1.0) <= 4e-16, (D, g.volume)
        assert g.face_areas[-1] == 0.0


def _random_family(seed, count):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        R = random_cell(rng, int(rng.integers(5, 9))) * 10.0 ** rng.uniform(-2, 2)
        yield rng, R, float(np.max(np.linalg.norm(R, axis=1)))


def _unit(rng):
    d = rng.normal(size=3)
    return d / np.linalg.norm(d)


def test_random_tiny_rows():
    """Random cells plus a tied row 1e-300 .. 1e-3 times the cell, in a random direction."""
    for rng, R, scale in _random_family(101, 12):
        Rx = np.vstack([R, _unit(rng) * scale * 10.0 ** rng.uniform(-300, -3)])
        exact = exact_volume(Rx)
        for engine in ENGINES:
            assert _rel(vt.cell_volume(Rx, engine=engine), exact) <= 1e-13, engine


def test_random_far_rows():
    """Random cells plus redundant tied rows 1e8 .. 1e300 times the cell."""
    for rng, R, scale in _random_family(102, 12):
        far = [_unit(rng) * scale * 10.0 ** rng.uniform(8, 300) for _ in range(2)]
        Rx = np.vstack([R, far])
        exact = exact_volume(R)
        for engine in ENGINES:
            g = vt.cell_geometry(Rx, engine=engine)
            assert g.status == "bounded" and _rel(g.volume, exact) <= 1e-13, engine
            assert np.all(g.face_areas[-2:] == 0.0)


# ------------------------------------------------------------------ the double range

@pytest.mark.parametrize("engine", ENGINES)
def test_cube_over_the_double_range(engine):
    """CUBE 2^k: V = 2^(3k) exactly while that is a normal double, G_k = 2^(2k) r_hat_k;
    beyond, the status says underflow / overflow (never "unbounded")."""
    for k in range(-1070, 1021, 13):
        g = vt.cell_geometry(np.ldexp(CUBE, k), engine=engine)
        if -1022 <= 3 * k <= 1023:
            assert g.status == "bounded" and g.volume == pytest.approx(2.0 ** (3 * k), rel=4e-16)
        else:
            assert g.status == ("underflow" if k < 0 else "overflow"), (k, g.status)
        if -1022 <= 2 * k <= 1023:
            np.testing.assert_allclose(g.gradient, np.ldexp(np.sign(CUBE), 2 * k), rtol=4e-16, atol=0)


@pytest.mark.parametrize("engine", ENGINES)
def test_reproducers_of_the_range(engine):
    assert vt.cell_geometry(CUBE * 1e-170, engine=engine).status == "underflow"   # V = 1e-510
    big = vt.cell_geometry(CUBE * 1e154, engine=engine)                          # V = 1e462
    assert big.status == "overflow" and big.volume == np.inf
    g = vt.cell_geometry(CUBE * 1e110, engine=engine)                            # G = A r_hat
    assert g.status == "overflow"
    np.testing.assert_allclose(g.gradient, 1e220 * np.sign(CUBE), rtol=1e-15, atol=0)
    assert vt.cell_volume(CUBE * 1e100, engine=engine) == pytest.approx(1e300, rel=1e-15)
    assert vt.cell_volume(CUBE * 1e-100, engine=engine) == pytest.approx(1e-300, rel=1e-15)


def test_status_names_include_the_range():
    assert vt.STATUS_NAMES[5:7] == ("underflow", "overflow")


# ------------------------------------------------------------------ general f, far away

@pytest.mark.parametrize("engine", ENGINES)
def test_far_representable_cube(engine):
    """x in [X - 1/2, X + 1/2], |y|, |z| <= 1/2 with exactly representable offsets: V = 1."""
    for X in (3e9, 1e10, 1e12, 1e15):
        f = np.array([X + 0.5, -(X - 0.5), 0.5, 0.5, 0.5, 0.5])
        g = vt.cell_geometry(CUBE / 0.5, f, engine=engine)
        assert g.status == "bounded" and abs(g.volume - 1.0) <= 1e-14, (X, g.volume)
        assert g.face_centroids[0, 0] == pytest.approx(X + 0.5, rel=1e-15)


def test_random_translations():
    """General-f cells translated by |c| = 1e3 .. 1e10 cell sizes (f = |r|^2 + R c in
    floats), against the exact volume of the given doubles."""
    for rng, R, scale in _random_family(104, 12):
        c = _unit(rng) * scale * 10.0 ** rng.choice([3.0, 6.0, 10.0])
        f = np.sum(R * R, axis=1) + R @ c
        exact, target = exact_volume(R, f), _general_f_target(R, f)
        for engine in ENGINES:
            g = vt.cell_geometry(R, f, engine=engine)
            assert g.status == "bounded" and _rel(g.volume, exact) <= target, engine


# ------------------------------------------------------------------ thin slabs

def _slab(rng, aspect, tilt):
    """Rows of a slab |n.x - s| <= w (w = 1/aspect, random s) bounded by four side planes
    tilted by up to `tilt`, rotated at random; the two slab rows exact negatives."""
    side = np.array([[0, 1, 0.2], [0, -1, 0.1], [0, 0.1, 1], [0, 0.2, -1]], dtype=float)
    side[:, 0] = rng.uniform(-tilt, tilt, size=4)
    side /= np.linalg.norm(side, axis=1)[:, None]
    Q = Rotation.random(random_state=rng).as_matrix()
    N = np.vstack([[1.0, 0, 0], [-1.0, 0, 0], side]) @ Q.T
    N[1] = -N[0]
    w = 1.0 / aspect
    s = rng.choice([0.0, rng.uniform(-1, 1)])
    f = np.array([s + w * rng.uniform(0.5, 1.5), w * rng.uniform(0.5, 1.5) - s, *rng.uniform(0.5, 2, 4)])
    return N, f


def test_rotated_thin_slabs_general_f():
    rng = np.random.default_rng(105)
    for aspect in (1e3, 1e6, 1e9, 1e10, 1e12):
        for tilt in (0.0, 0.3):
            N, f = _slab(rng, aspect, tilt)
            exact, target = exact_volume(N, f), _general_f_target(N, f)
            for engine in ENGINES:
                g = vt.cell_geometry(N, f, engine=engine)
                assert g.status == "bounded" and _rel(g.volume, exact) <= target, (aspect, tilt, engine)


def test_rotated_thin_slabs_tied():
    """Tied rows +-w Q e_1, +-Q e_2, +-Q e_3: bounded, V = 8 w to ~u at any aspect."""
    rng = np.random.default_rng(106)
    E = np.array([[1.0, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    for aspect in 10.0 ** np.arange(3, 13):
        R = E @ Rotation.random(random_state=rng).as_matrix().T
        R[:2] /= aspect
        exact = exact_volume(R)
        for engine in ENGINES:
            g = vt.cell_geometry(R, engine=engine)
            assert g.status == "bounded" and _rel(g.volume, exact) <= 1e-14, (aspect, engine)
