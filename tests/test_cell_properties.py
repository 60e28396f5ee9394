"""Property tests of the core (hypothesis, the suite's derandomised profile): exact scale
covariance by powers of two over the whole double range, rotation and row-order
invariance of general-f cells with the origin outside, translation far from the origin,
monotonicity under an added half-space, V >= 0, and periodic boxes tiled by
ParticleCells.  Expected values are the invariants themselves (or the box volume); the
exact references of the edge cases are in test_range.py.
"""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import vorotrack as vt
from _reference import random_cell, tied

ENGINES = ("lasserre", "clip")
U = 2.0**-53
seeds = st.integers(0, 2**32 - 1)
sizes = st.integers(4, 24)
engines = st.sampled_from(ENGINES)
# 2^k with 2^(3k) a normal double: scales 1e-100 .. 1e100 for V, and 1e-300 .. 1e300 for R
# itself in the second strategy (where only G and the areas, 2^(2k), must stay normal).
volume_exponents = st.integers(-330, 330)
gradient_exponents = st.integers(-500, 500)


def _cell(seed, n):
    rng = np.random.default_rng(seed)
    return random_cell(rng, n) * 10.0 ** rng.uniform(-1, 1)


def _general_f(seed, R):
    """Offsets of a cell moved away from the origin by up to 3 cell sizes (often outside)."""
    rng = np.random.default_rng(seed + 1)
    t = rng.normal(size=3) * np.max(np.linalg.norm(R, axis=1))
    return tied(R) + R @ t


@given(seeds, sizes, volume_exponents, engines, st.booleans())
def test_volume_scales_exactly_by_powers_of_two(seed, n, k, engine, general):
    """V(2^k R, 4^k f) = 2^(3k) V(R, f) bit for bit (tied f: f scales with R)."""
    R = _cell(seed, n)
    f = _general_f(seed, R) if general else None
    fs = None if f is None else np.ldexp(f, 2 * k)
    g, gs = vt.cell_geometry(R, f, engine=engine), vt.cell_geometry(np.ldexp(R, k), fs, engine=engine)
    assert gs.status == g.status == "bounded"
    assert gs.volume == np.ldexp(g.volume, 3 * k)
    assert np.array_equal(gs.gradient, np.ldexp(g.gradient, 2 * k))
    assert np.array_equal(gs.face_areas, np.ldexp(g.face_areas, 2 * k))


@given(seeds, sizes, gradient_exponents, engines)
def test_gradient_scales_exactly_over_the_range(seed, n, k, engine):
    """Rows 2^k R for k up to +-500 (|r| ~ 1e+-150): faces and G scale by 2^(2k) exactly;
    the volume is exact or flagged (underflow / overflow), never "unbounded"."""
    R = _cell(seed, n)
    g, gs = vt.cell_geometry(R, engine=engine), vt.cell_geometry(np.ldexp(R, k), engine=engine)
    assert np.array_equal(gs.gradient, np.ldexp(g.gradient, 2 * k))
    assert np.array_equal(gs.face_areas, np.ldexp(g.face_areas, 2 * k))
    with np.errstate(over="ignore", under="ignore"):
        V = np.ldexp(g.volume, 3 * k)
    if np.isinf(V):
        assert gs.status == "overflow"
    elif V < np.finfo(float).tiny:
        assert gs.status == "underflow"
    else:
        assert gs.status == "bounded" and gs.volume == V


quaternions = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: sum(x * x for x in q) > 1e-3)


@settings(max_examples=40)
@given(seeds, sizes, quaternions, st.data(), engines)
def test_general_f_rotation_and_row_order(seed, n, q, data, engine):
    """A general-f cell (origin often outside) rotated and with its rows permuted."""
    R = _cell(seed, n)
    f = _general_f(seed, R)
    Q = Rotation.from_quat(q).as_matrix()
    perm = np.array(data.draw(st.permutations(range(n))))
    g = vt.cell_geometry(R, f, engine=engine)
    gr = vt.cell_geometry((R @ Q.T)[perm], f[perm], engine=engine)
    assert gr.status == g.status == "bounded"
    assert abs(gr.volume - g.volume) <= 1e-12 * g.volume
    np.testing.assert_allclose(gr.face_areas, g.face_areas[perm], rtol=0, atol=1e-11 * np.max(g.face_areas))


@settings(max_examples=40)
@given(seeds, sizes, st.floats(1.0, 10.0), st.sampled_from([1e2, 1e5, 1e8, 1e10]), engines)
def test_translation_far_from_the_origin(seed, n, mantissa, distance, engine):
    """{R x <= f + R c} with |c| up to 1e11 cell sizes: the volume of the cell, to the
    input's resolution u max|f_k|/|r_k| over the cell's size (the offsets themselves carry
    that much)."""
    R = _cell(seed, n)
    rng = np.random.default_rng(seed + 2)
    size = np.max(np.linalg.norm(R, axis=1))
    c = rng.normal(size=3)
    c *= mantissa * distance * size / np.linalg.norm(c)
    f = tied(R)
    ft = f + R @ c
    g, gt = vt.cell_geometry(R, f, engine=engine), vt.cell_geometry(R, ft, engine=engine)
    assert gt.status == "bounded"
    resolution = U * np.max(np.abs(ft) / np.linalg.norm(R, axis=1)) / (0.5 * size)
    assert abs(gt.volume - g.volume) <= 100 * resolution * g.volume + 1e-13 * g.volume


@settings(max_examples=40)
@given(seeds, sizes, st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(
    lambda v: sum(x * x for x in v) > 1e-2), st.floats(-2.0, 2.0), st.booleans(), engines)
def test_a_half_space_never_increases_the_volume(seed, n, direction, where, general, engine):
    """Adding any row (any direction, any offset: cutting, redundant or emptying) can only
    shrink the cell; V >= 0 always."""
    R = _cell(seed, n)
    f = _general_f(seed, R) if general else tied(R)
    V = vt.cell_volume(R, f, engine=engine)
    u = np.array(direction) / np.linalg.norm(direction)
    size = np.max(np.linalg.norm(R, axis=1))
    # the new plane u.x <= offset, placed across the cell's range along u
    offset = float(np.max(f / np.linalg.norm(R, axis=1))) * where
    R2 = np.vstack([R, u * size])
    f2 = np.append(f, offset * size)
    V2 = vt.cell_volume(R2, f2, engine=engine)
    assert 0.0 <= V2 <= V * (1 + 1e-12)


@settings(max_examples=12)
@given(seeds, st.integers(8, 40), st.floats(0.5, 4.0), st.booleans())
def test_periodic_box_is_tiled(seed, n, L, radical):
    """The cells of random particles in a periodic box sum to the box volume."""
    rng = np.random.default_rng(seed)
    box = vt.Box(L)
    x = rng.uniform(0.0, L, size=(n, 3))
    radii = rng.uniform(0.02, 0.08, size=n) * L if radical else 0.0
    cells = vt.ParticleCells(x, radii, box=box, derivatives=False, faces=False)
    assert np.all(cells.volumes > 0)
    assert abs(np.sum(cells.volumes) - box.volume) <= 1e-12 * box.volume
