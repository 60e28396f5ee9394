"""The cell-pressure energy E(V) = K [V_s ln(V_c / V) - phi_c (V_c - V)] of
vorotrack/cell_pressure.hpp (the LAMMPS fix and vorotrack.cell_pressure share it) against
40-digit arithmetic (mpmath): near the critical volume V_c, where both terms cancel and the
core switches to its series, around the switch (u = 1 - V / V_c = 1/4), and far below V_c."""
from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from vorotrack import _core

EPS = np.finfo(float).eps
ULPS = 8    # the formula's error bound, in units of eps relative to E
SWITCH_U = 0.25    # where the core's series gives way to std::log (cell_pressure.hpp)


def energies(V, Vs, K, phi_c):
    V = np.ascontiguousarray(V, dtype=float)
    p, E = np.empty(len(V)), np.empty(len(V))
    _core.cell_pressure(V, np.ascontiguousarray(Vs, dtype=float), K, phi_c, p, E)
    return p, E


def exact_energy(V, Vs, K, phi_c):
    """E at the given doubles, in 40 digits."""
    with mp.workdps(40):
        V, Vs, K, phi = (mp.mpf(float(v)) for v in (V, Vs, K, phi_c))
        Vc = Vs / phi
        return K * (Vs * mp.log(Vc / V) - phi * (Vc - V)) if V < Vc else mp.mpf(0)


def u_samples(rng):
    return np.concatenate([10.0 ** rng.uniform(-9, 0, 600),                  # near V_c ... far below
                           SWITCH_U + rng.uniform(-1e-3, 1e-3, 200),          # around the switch
                           [SWITCH_U, np.nextafter(SWITCH_U, 0), np.nextafter(SWITCH_U, 1)],
                           1.0 - 10.0 ** rng.uniform(-12, -1, 200)])         # nearly empty cells


def test_energy_to_a_few_ulp_where_the_volume_ratio_is_exact():
    """V_c a power of two: V / V_c is exact, so any error is the formula's own (the
    log1p form -log1p(-u) - u, which cancels to u^2/2, loses ~2 eps / u here)."""
    rng = np.random.default_rng(11)
    Vs, phi_c, K = 1.0, 0.5, 3.0     # V_c = 2
    u = u_samples(rng)
    V = 2.0 * (1.0 - u)
    p, E = energies(V, np.full(len(V), Vs), K, phi_c)
    ref = np.array([float(exact_energy(v, Vs, K, phi_c)) for v in V])
    assert np.all(ref > 0)
    rel = np.abs(E - ref) / ref
    assert rel.max() <= ULPS * EPS, (u[rel.argmax()], rel.max())
    assert np.allclose(p, K * (Vs / V - phi_c), rtol=4 * EPS, atol=0)


def test_energy_within_the_conditioning_of_the_volume_for_any_critical_volume():
    """General V_s, phi_c: V / V_c is rounded once, which moves E by up to
    eps |dE/dV| V = eps p V; beyond that the formula adds a few ulp."""
    rng = np.random.default_rng(12)
    for _ in range(20):
        Vs, phi_c, K = rng.uniform(0.1, 10.0), rng.uniform(0.05, 1.0), rng.uniform(0.5, 2.0)
        Vc = Vs / phi_c
        u = u_samples(rng)[::7]
        V = Vc * (1.0 - u)
        V = V[(V > 0) & (V < Vc)]
        p, E = energies(V, np.full(len(V), Vs), K, phi_c)
        ref = np.array([float(exact_energy(v, Vs, K, phi_c)) for v in V])
        bound = ULPS * EPS * (ref + np.abs(p) * V)
        assert np.all(np.abs(E - ref) <= bound), (Vs, phi_c, K)


@pytest.mark.parametrize("V", [2.0, 2.5, np.inf, 0.0, -1.0, np.nan])
def test_no_energy_at_or_beyond_the_critical_volume_and_for_no_volume(V):
    p, E = energies([V], [1.0], 1.0, 0.5)
    assert p[0] == 0.0 and E[0] == 0.0
