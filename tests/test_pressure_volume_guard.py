"""The paper rule's volume guard with forces from tracked volumes: a nearly open contact
cell (three contacts barely above the equator, one below: a tall pyramid many times its
particle) has a linear estimate that moves far faster than its rows.  Without the
cell-pressure term the paper rule keeps it approximate (the paper's rule); with it the
cell is updated once the predicted relative change passes 6 epsilon, so the pressure never
comes from an estimate far from the exact volume."""
from __future__ import annotations

import numpy as np

import vorotrack as vt

EPS = 1e-3
A = 0.5                  # radius of every particle
GAP = 0.99               # centre distance of a contact (overlap 0.01)
ELEVATION = 0.002        # rad: the three upper contacts' normals above the equator
STEPS = 12
LIFT = 3e-5              # rad per step: contact 1 moves 3e-5 per step, 3.3e-4 in all (< eps r0 = 5e-4)


def _bed(lift: float) -> np.ndarray:
    """Particle 0 at the origin; contacts 1-3 at ELEVATION (contact 1 at ELEVATION + lift),
    contact 4 straight below."""
    pos = [np.zeros(3)]
    for k in range(3):
        el = ELEVATION + (lift if k == 0 else 0.0)
        th = 2 * np.pi * k / 3
        pos.append(GAP * np.array([np.cos(th) * np.cos(el), np.sin(th) * np.cos(el), np.sin(el)]))
    pos.append(np.array([0.0, 0.0, -GAP]))
    return np.array(pos)


def _exact_volume(x: np.ndarray) -> float:
    # the contact cell of particle 0 from its four bisector rows, exact (every step)
    t = vt.TrackedParticles(mode="exact")
    return float(t.step(x, A).volume[0])


def _track(pressure):
    t = vt.TrackedParticles(epsilon=EPS, pressure=pressure)
    out = []
    for s in range(STEPS):
        x = _bed(lift=LIFT * s)
        r = t.step(x, A)
        out.append((float(r.volume[0]), int(r.evaluation[0]), _exact_volume(x)))
    return out, t.counters


def test_nearly_open_cell_is_large_and_moves_fast():
    v0 = _exact_volume(_bed(0.0))
    v1 = _exact_volume(_bed((STEPS - 1) * LIFT))
    assert v0 > 100 * (4 / 3) * np.pi * A**3         # many times its particle
    assert abs(v1 - v0) / v0 > 5 * 6 * EPS            # far past the guard within the run


def test_paper_rule_alone_keeps_the_estimate():
    steps, counters = _track(pressure=None)
    assert counters["threshold_updates"] == 0         # the rows stay within eps r0
    evals = [e for _, e, _ in steps[1:]]
    assert all(vt.EVALUATIONS[e] == "approximate" for e in evals)


def test_with_pressure_the_guard_updates_and_bounds_the_estimate():
    steps, counters = _track(pressure=(1.0, 0.85))
    assert counters["threshold_updates"] >= 2
    for V, _, V_exact in steps:
        # the estimate's relative change x is capped at 6 eps: its error is about x^2
        assert abs(V - V_exact) / V_exact < (6 * EPS) ** 2
    unguarded, _ = _track(pressure=None)
    worst_unguarded = max(abs(V - Ve) / Ve for V, _, Ve in unguarded)
    worst_guarded = max(abs(V - Ve) / Ve for V, _, Ve in steps)
    assert worst_guarded < worst_unguarded / 10
