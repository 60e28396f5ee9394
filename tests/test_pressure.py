"""vorotrack.cell_pressure: the cell-pressure term on ParticleCells (docs/pressure.md).

References: the defining formula E = K [V_s ln(V_c / V) - phi_c (V_c - V)] evaluated
directly, p = -dE/dV by central differences, and forces against central differences of the
total energy over particle positions (new ParticleCells at every displaced configuration)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import vorotrack as vt

K, PHI_C = 10.0, 0.5
STEP = 1e-6          # finite-difference step (particles of diameter ~1)
FD_RTOL = 1e-6       # forces vs -dE/dx, relative to the largest force component


def lattice(n, jitter, seed, lo=0.0):
    rng = np.random.default_rng(seed)
    g = np.arange(n, dtype=float) + lo
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    x = x + rng.uniform(-jitter, jitter, x.shape)
    a = np.where(np.arange(len(x)) % 2 == 0, 0.55, 0.625)
    return x, a


def test_formula_matches_its_definition_and_p_is_minus_dE_dV():
    Vs = vt.ParticleCells(np.zeros((1, 3)), 0.6, box=5.0).particle_volumes
    V = np.array([0.5, 0.9, 1.3, 1.7]) * Vs[0]
    p = np.empty(4)
    E = np.empty(4)
    from vorotrack import _core
    _core.cell_pressure(V, np.full(4, Vs[0]), K, PHI_C, p, E)
    Vc = Vs[0] / PHI_C
    direct = K * (Vs[0] * np.log(Vc / V) - PHI_C * (Vc - V))
    assert np.allclose(E, direct, rtol=1e-12, atol=0)
    assert np.allclose(p, K * (Vs[0] / V - PHI_C), rtol=1e-14, atol=0)
    h = 1e-6 * Vs[0]
    Ep, Em = np.empty(4), np.empty(4)
    _core.cell_pressure(V + h, np.full(4, Vs[0]), K, PHI_C, np.empty(4), Ep)
    _core.cell_pressure(V - h, np.full(4, Vs[0]), K, PHI_C, np.empty(4), Em)
    assert np.allclose(-(Ep - Em) / (2 * h), p, rtol=1e-7, atol=1e-9)
    # continuous at V_c (both vanish), zero beyond
    for v, zero in ((Vc, True), (Vc * 1.5, True), (Vc * (1 - 1e-9), False)):
        pp, ee = np.empty(1), np.empty(1)
        _core.cell_pressure(np.array([v]), Vs, K, PHI_C, pp, ee)
        if zero:
            assert pp[0] == 0 and ee[0] == 0
        else:
            assert 0 < pp[0] < 1e-7 and 0 < ee[0] < 1e-15


def system(kind, nbr):
    if kind == "periodic":
        x, a = lattice(4, 0.12, 7, lo=0.5)
        return dict(positions=x, radii=a, box=vt.Box(4.0), walls=())
    if kind == "plane":    # layers z = 0.5, 1.5, 2.5 between walls at z = 0 and z = 3
        x, a = lattice(4, 0.12, 8, lo=0.5)
        keep = x[:, 2] < 3.0
        box = vt.Box((4.0, 4.0, 5.0), lo=(0.0, 0.0, -1.0), periodic=(True, True, False))
        walls = (vt.PlaneWall((0, 0, 0.0), (0, 0, -1)), vt.PlaneWall((0, 0, 3.0), (0, 0, 1)))
        return dict(positions=x[keep], radii=a[keep], box=box, walls=walls)
    x, a = lattice(4, 0.12, 9, lo=0.5)    # the four inner columns in a can of radius 1.2
    keep = np.hypot(x[:, 0] - 2, x[:, 1] - 2) < 1.0
    box = vt.Box(4.0, periodic=(False, False, True))
    return dict(positions=x[keep], radii=a[keep], box=box,
                walls=(vt.CylinderWall((2, 2, 0), (0, 0, 1), 1.2),))


def total_energy(kw, nbr, x):
    cells = vt.ParticleCells(x, kw["radii"], box=kw["box"], walls=kw["walls"], neighbors=nbr)
    return vt.cell_pressure(cells, K, PHI_C).total_energy


@pytest.mark.parametrize("kind,nbr", [("periodic", "cutoff"), ("plane", "cutoff"), ("cylinder", "cutoff"),
                                      ("plane", "contact"), ("cylinder", "contact")])
def test_forces_are_minus_energy_gradient(kind, nbr):
    kw = system(kind, nbr)
    cells = vt.ParticleCells(kw["positions"], kw["radii"], box=kw["box"], walls=kw["walls"], neighbors=nbr)
    res = vt.cell_pressure(cells, K, PHI_C)
    F = res.forces
    assert (res.pressure > 0).sum() >= 8
    scale = np.abs(F).max()
    x0 = cells.positions
    # particles with a wall face first (their forces go through wall rows), then others
    if kind == "periodic":
        picks = list(np.flatnonzero(res.pressure > 0)[:4])
    else:
        on_wall = np.unique(cells.faces.particle[cells.faces.neighbor < 0])
        loaded = [int(i) for i in on_wall if res.pressure[i] > 0]
        assert len(loaded) >= 2, "cells with wall faces under pressure"
        picks = loaded[:3] + [int(i) for i in np.flatnonzero(res.pressure > 0) if i not in on_wall][:1]
    for i in picks:
        for d in range(3):
            xp, xm = x0.copy(), x0.copy()
            xp[i, d] += STEP
            xm[i, d] -= STEP
            minus_grad = -(total_energy(kw, nbr, xp) - total_energy(kw, nbr, xm)) / (2 * STEP)
            assert abs(minus_grad - F[i, d]) <= FD_RTOL * scale, (i, d, minus_grad, F[i, d])
    if kind == "periodic":
        assert np.abs(F.sum(axis=0)).max() <= 1e-12 * scale * len(F)
        assert np.abs(res.wall_reaction).max() <= 1e-12 * scale * len(F)
    else:
        assert np.abs(res.wall_reaction).max() > 1e-3 * scale
    assert np.all(res.energy[~res.carries_pressure] == 0) and np.all(res.pressure >= 0)
    phi = cells.solid_fraction
    loaded = res.pressure > 0
    assert np.allclose(res.pressure[loaded], K * (phi[loaded] - PHI_C), rtol=1e-12)
    assert np.all(phi[res.carries_pressure & ~loaded] <= PHI_C)


def test_open_cells_carry_no_pressure():
    # two touching spheres alone in contact mode: both cells are open
    cells = vt.ParticleCells([[0, 0, 0], [0.9, 0, 0]], 0.5, neighbors="contact")
    res = vt.cell_pressure(cells, K, PHI_C)
    assert list(cells.status) == ["unbounded", "unbounded"]
    assert res.no_pressure_cells == 2 and np.all(res.pressure == 0) and np.all(res.forces == 0)


@pytest.mark.parametrize("args,match", [
    ((0.0, 0.5), "K must be finite and > 0"),
    ((-1.0, 0.5), "K must be finite and > 0"),
    ((math.inf, 0.5), "K must be finite and > 0"),
    ((1.0, 0.0), "phi_c must be > 0 and <= 1"),
    ((1.0, 1.5), "phi_c must be > 0 and <= 1"),
    ((1.0, math.nan), "phi_c must be > 0 and <= 1"),
    (("1", 0.5), "K must be a real number"),
])
def test_bad_arguments(args, match):
    cells = vt.ParticleCells(lattice(2, 0.05, 1)[0], 0.55, box=2.0)
    with pytest.raises(ValueError, match=match):
        vt.cell_pressure(cells, *args)


def test_needs_particle_cells_with_derivatives():
    x, a = lattice(2, 0.05, 1)
    with pytest.raises(ValueError, match="derivatives=True"):
        vt.cell_pressure(vt.ParticleCells(x, a, box=2.0, derivatives=False), K, PHI_C)
    with pytest.raises(ValueError, match="must be a ParticleCells"):
        vt.cell_pressure(np.ones(3), K, PHI_C)
