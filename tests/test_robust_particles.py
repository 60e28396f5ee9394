"""Particle input at the Python API: positions, radii, boxes, walls and the cutoff must be
real numbers; anything else is a TypeError (also a ValueError) naming the argument, never a
silently converted value."""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack as vt

RNG = np.random.default_rng(3)
X = RNG.uniform(0.0, 4.0, (40, 3))


@pytest.mark.parametrize("positions, name", [
    (X + 0j, "positions"),            # complex: the imaginary part would be dropped
    (X.astype(str), "positions"),     # strings would be parsed
    (X > 2.0, "positions"),           # bools would become 0 and 1
])
def test_positions_must_be_real(positions, name):
    with pytest.raises(TypeError, match=name):
        vt.ParticleCells(positions, 0.1, box=vt.Box(4.0), cutoff=2.0)


@pytest.mark.parametrize("radii", ["0.1", True, np.full(40, 0.1) + 0j])
def test_radii_must_be_real(radii):
    with pytest.raises(TypeError, match="radii"):
        vt.ParticleCells(X, radii, box=vt.Box(4.0), cutoff=2.0)


@pytest.mark.parametrize("lengths", ["4", True, 4 + 0j, ["4", "4", "4"]])
def test_box_lengths_must_be_real(lengths):
    with pytest.raises(TypeError, match="box lengths"):
        vt.Box(lengths)


@pytest.mark.parametrize("cutoff", ["2", 2 + 0j, True])
def test_cutoff_must_be_real(cutoff):
    with pytest.raises(TypeError, match="cutoff"):
        vt.ParticleCells(X, 0.1, box=vt.Box(4.0), cutoff=cutoff)


@pytest.mark.parametrize("wall, name", [
    (vt.PlaneWall((0.0, 0.0, 0.0), (0.0, 0.0, -1.0 + 0j)), "PlaneWall normal"),
    (vt.PlaneWall(("0", "0", "0"), (0.0, 0.0, -1.0)), "PlaneWall point"),
    (vt.CylinderWall((2.0, 2.0, 0.0), (0.0, 0.0, 1.0), "3"), "CylinderWall radius"),
])
def test_walls_must_be_real(wall, name):
    with pytest.raises(TypeError, match=name):
        vt.ParticleCells(X, 0.1, box=vt.Box(4.0, periodic="ppf"), walls=[wall], cutoff=2.0)


def test_real_inputs_of_any_real_dtype_give_the_same_cells():
    """Integers, float32-exact values and big-endian arrays are real input: same cells."""
    pos = np.round(X * 2.0**20) / 2.0**20  # 22 significant bits: exact in float32
    ref = vt.ParticleCells(pos, 0.1, box=vt.Box(4.0), cutoff=2.0).volumes
    for p in (pos.astype(np.float32), pos.astype(">f8")):
        got = vt.ParticleCells(p, np.float32(0.1), box=vt.Box(np.int64(4)), cutoff=np.float64(2.0)).volumes
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=0)
