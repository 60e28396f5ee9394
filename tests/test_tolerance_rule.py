"""The tolerance update rule: VolumeTracker(rule="tolerance", tol=...).

Checked against an independent numpy model of the rule (_tracker_model.Model), on the
paper's random polyhedra along straight lines (|eps_V| <= 3 tol at every step), for
adaptation (a flat cell gets longer intervals than a curved one), the cap, contact
changes, persistence and validation.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import vorotrack as vt
from _reference import cube
from _tracker_model import Model, check_counters, check_records, check_step, one, run_steps, same, stack, trajectory
from vorotrack.studies.random_polyhedra import R0, Generator


def _polyhedra(n, count, seed):
    return Generator(n=n, rng=np.random.default_rng(seed)).polyhedra(count)


# --------------------------------------------------------------------------- against the model

@pytest.mark.parametrize("tol", [1e-5, 1e-6])
def test_model_trajectory_tolerance_rule(tol):
    """A DEM-like trajectory (contact changes, reorders, open cells, new cells): volumes,
    evaluation codes, thresholds, records and counters equal the numpy model's."""
    tracker = vt.VolumeTracker(rule="tolerance", tol=tol, r0=1.0)
    model = Model(None, 1.0, rule="tolerance", tol=tol)
    seen = set()
    for cells, ids in trajectory(23, 120, 14):
        _, whys = check_step(tracker, model, cells, ids)
        np.testing.assert_allclose(tracker.last_update_threshold, model.thresholds, rtol=1e-12, atol=0)
        seen.update(whys)
    check_records(tracker, model)
    check_counters(tracker, model)
    assert seen >= {"new_cell", "contact_change", "threshold", "unbounded", "approximate"}
    assert tracker.counters["threshold"] > 20
    assert 0 < model.guard_updates < tracker.counters["threshold"]   # both tests of the rule fired


def test_per_cell_r0_sets_the_starting_threshold():
    rng = np.random.default_rng(3)
    cells = [(np.arange(10), vt_cell) for vt_cell in (_polyhedra(10, 3, 4) * 2)]
    keys = np.concatenate([k for k, _ in cells])
    R = np.vstack([r for _, r in cells])
    t = vt.VolumeTracker(rule="tolerance", tol=1e-6, r0=1.0)
    r0 = np.array([0.5, 1.0, 2.0])
    t.step(keys, R, [0, 10, 20, 30], r0=r0)
    np.testing.assert_allclose(t.last_update_threshold, r0 * 1e-3, rtol=1e-15)
    p = vt.VolumeTracker(epsilon=2e-3)
    p.step(keys, R + rng.uniform(-1e-4, 1e-4, R.shape), [0, 10, 20, 30], r0=r0)
    np.testing.assert_allclose(p.last_update_threshold, 2e-3 * r0, rtol=1e-15)


# --------------------------------------------------------------------------- the error it delivers

@pytest.mark.parametrize("n", [12, 14])
@pytest.mark.parametrize("tol", [1e-4, 1e-5, 1e-6])
def test_straight_line_keeps_error_within_three_tol(n, tol):
    """The rule's design test: paper random polyhedra moved along straight lines (random
    directions, 5 % of r0 in 500 steps): |eps_V| <= 3 tol at every step, with updates."""
    rng = np.random.default_rng(100 + n)
    polys = _polyhedra(n, 6, seed=n)
    steps, travel = 500, 0.05 * R0
    keys = np.arange(n)
    for R in polys:
        direction = rng.normal(size=R.shape)
        direction /= np.linalg.norm(direction)
        path = R + direction * travel * (np.arange(steps + 1) / steps)[:, None, None]
        exact = vt.cell_volumes(path.reshape(-1, 3), np.arange(steps + 2) * n)
        assert np.all(np.isfinite(exact))
        t = vt.VolumeTracker(rule="tolerance", tol=tol, r0=R0)
        got = np.array([one(t, keys, Rs)[0] for Rs in path])
        eps_v = np.abs(got - exact) / exact
        worst = int(np.argmax(eps_v))
        assert eps_v[worst] <= 3 * tol, f"step {worst}: |eps_V| = {eps_v[worst]:.3g} > 3 tol = {3 * tol:g}"
        assert t.counters["threshold"] >= 1
        assert t.counters["approximate"] > t.counters["threshold"]


def test_smaller_tol_means_more_updates_and_smaller_error():
    rng = np.random.default_rng(8)
    R = _polyhedra(12, 1, seed=77)[0]
    direction = rng.normal(size=R.shape)
    direction /= np.linalg.norm(direction)
    path = R + direction * 0.04 * R0 * (np.arange(401) / 400)[:, None, None]
    exact = vt.cell_volumes(path.reshape(-1, 3), np.arange(402) * 12)
    updates, errors = [], []
    for tol in (1e-4, 1e-5, 1e-6, 1e-7):
        t = vt.VolumeTracker(rule="tolerance", tol=tol, r0=R0)
        got = np.array([one(t, np.arange(12), Rs)[0] for Rs in path])
        updates.append(t.counters["threshold"])
        errors.append(np.max(np.abs(got - exact) / exact))
    assert updates == sorted(updates) and updates[-1] > 3 * updates[0]
    assert errors == sorted(errors, reverse=True)


def test_volume_guard_holds_the_first_interval_when_r0_is_too_large():
    """r0 ten times the cell's size makes the starting threshold r0 sqrt(tol) far too long
    for the cube [-1, 1]^3 under uniform compression (V = 8 lambda^3): the threshold on
    ||R - R0||_F alone would allow |eps_V| ~ 50 tol in the first interval.  The guard on the
    predicted relative change |G0:dR| / V0 <= 2 sqrt(tol) updates first, at
    |eps_V| ~ (2 sqrt(tol))^2 / 3 = 1.3 tol."""
    tol = 1e-6
    t = vt.VolumeTracker(rule="tolerance", tol=tol, r0=10.0)
    keys = np.arange(6)
    first = None
    worst = 0.0
    for s in range(1, 3001):
        lam = 1.0 - 2e-6 * s
        v, why = one(t, keys, CUBE * lam)
        worst = max(worst, abs(v - 8.0 * lam**3) / (8.0 * lam**3))
        if why == "threshold" and first is None:
            first = s
            moved = np.linalg.norm(CUBE * (1 - lam))
            assert moved < 0.5 * 10.0 * math.sqrt(tol)   # long before ||dR||_F reached Delta
            lam0 = 1.0 - 2e-6          # the reference: the new cell at step 1
            predicted = 3 * (lam0 - lam) / lam0   # |G0:dR| / V0 (G0_k = 4 lam0^2 n_k, V0 = 8 lam0^3)
            assert 2 * math.sqrt(tol) < predicted <= 2 * math.sqrt(tol) + 3 * 2e-6   # the first step past it
    assert first is not None
    assert worst <= 3 * tol


# --------------------------------------------------------------------------- adaptation

CUBE = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
CORNER = np.ones(3) / math.sqrt(3)


def _flat_and_curved(s, steps):
    """Two 7-row cells, the cube [-1, 1]^3 with its (1, 1, 1) corner cut off a little.
    Flat: only the corner plane moves inward (its face is small, so G hardly changes).
    Curved: the whole cell is compressed uniformly (G ~ lambda^2), at the same ||dR||_F
    per step."""
    h0 = math.sqrt(3) - 0.05
    flat = np.vstack([CUBE, (h0 - 0.02 * s / steps) * CORNER])
    start = np.vstack([CUBE, h0 * CORNER])
    curved = start * (1 - 0.02 * s / steps / np.linalg.norm(start))
    return flat, curved


THRESHOLD = next(code for code, name in vt.EVALUATIONS.items() if name == "threshold")


def test_flat_cell_gets_longer_intervals_than_curved_cell():
    steps, tol = 2000, 1e-6
    # the premise: the flat cell's gradient changes much less over the same path length
    (f0, c0), (f1, c1) = _flat_and_curved(0, steps), _flat_and_curved(steps, steps)
    assert np.linalg.norm(f1 - f0) == pytest.approx(np.linalg.norm(c1 - c0), rel=1e-3)
    dG_flat = np.linalg.norm(vt.cell_geometry(f1).gradient - vt.cell_geometry(f0).gradient)
    dG_curved = np.linalg.norm(vt.cell_geometry(c1).gradient - vt.cell_geometry(c0).gradient)
    assert dG_flat < 0.2 * dG_curved

    t = vt.VolumeTracker(rule="tolerance", tol=tol, r0=1.0)
    keys = np.tile(np.arange(7), 2)
    updates = np.zeros(2, int)
    worst = np.zeros(2)
    for s in range(steps + 1):
        flat, curved = _flat_and_curved(s, steps)
        v = t.step(keys, np.vstack([flat, curved]), [0, 7, 14])
        updates += t.last_evaluations == THRESHOLD
        exact = np.array([vt.cell_volume(flat), vt.cell_volume(curved)])
        worst = np.maximum(worst, np.abs(v - exact) / exact)
    assert updates[1] >= 5
    assert updates[0] * 2 <= updates[1], f"threshold updates flat {updates[0]} vs curved {updates[1]}"
    assert t.last_update_threshold[0] > 2 * t.last_update_threshold[1]
    assert np.all(worst <= 3 * tol)


def test_threshold_of_a_cell_that_does_not_change_grows_to_the_cap():
    """A row that never touches the cell (a plane beyond a face) moves: the volume and the
    gradient stay the same, so e = 0 and Delta doubles at each update, up to 0.1 r0."""
    far = np.array([[3.0, 0.0, 0.0]])
    t = vt.VolumeTracker(rule="tolerance", tol=1e-8, r0=2.0)
    keys = np.arange(7)
    thresholds = []
    for s in range(4000):
        R = np.vstack([CUBE, far + [0.0, 1e-4 * s, 0.0]])
        v, why = one(t, keys, R)
        assert v == 8.0
        thresholds.append(float(t.last_update_threshold[0]))
    assert thresholds[0] == pytest.approx(2.0 * 1e-4)
    assert max(thresholds) == pytest.approx(0.1 * 2.0, rel=1e-12)
    steps = np.diff(thresholds)
    assert np.all(steps >= 0)


def test_a_volume_linear_along_the_path_does_not_let_the_threshold_run_away():
    """The +x face of the cube moves outward: V = 4 (2 + x) is linear along the path, so the
    linearisation makes no error at all, but the side faces' gradients change.  The rule's
    estimate is the Cauchy-Schwarz bound, not the signed error: Delta settles where the
    bound says tol instead of doubling up to the cap 0.1 r0 (an estimate from the signed
    error V1 - V_approx = 0 would double it at every update)."""
    t = vt.VolumeTracker(rule="tolerance", tol=1e-8, r0=1.0)
    keys = np.arange(6)
    for s in range(3000):
        R = CUBE.copy()
        R[0, 0] = 1.0 + 1e-5 * s
        v, why = one(t, keys, R)
        assert v == pytest.approx(4.0 * (2.0 + 1e-5 * s), rel=1e-13)   # linear: no error at all
    assert t.counters["threshold"] >= 10
    assert t.last_update_threshold[0] < 0.01 * 0.1   # far below the cap


# --------------------------------------------------------------------------- contacts, persistence

def test_contact_change_resets_and_reorder_keeps_the_threshold():
    R = _polyhedra(12, 1, seed=5)[0]
    keys = np.arange(12)
    t = vt.VolumeTracker(rule="tolerance", tol=1e-6, r0=R0)
    start = R0 * 1e-3
    one(t, keys, R)
    rng = np.random.default_rng(2)
    d = rng.normal(size=R.shape)
    d /= np.linalg.norm(d)
    s = 0
    while t.counters["threshold"] < 3:   # adapt the threshold away from its start
        s += 1
        one(t, keys, R + d * 2e-5 * s)
    adapted = float(t.last_update_threshold[0])
    assert adapted != pytest.approx(start)
    Rs = R + d * 2e-5 * s
    p = rng.permutation(12)
    _, why = one(t, keys[p], Rs[p])
    assert why == "approximate" and t.last_update_threshold[0] == adapted
    _, why = one(t, np.append(keys, 99), np.vstack([Rs, [[0.0, 0.0, 5.0]]]))
    assert why == "contact_change" and t.last_update_threshold[0] == pytest.approx(start, rel=1e-15)


def test_save_restore_and_export_import_carry_the_thresholds():
    traj = trajectory(61, 40, 12)
    make = lambda: vt.VolumeTracker(rule="tolerance", tol=1e-5, r0=1.0)  # noqa: E731
    ref = make()
    run_steps(ref, traj)
    t = make()
    run_steps(t, traj[:6])
    saved = t.save()
    fresh = vt.VolumeTracker(epsilon=5e-2)          # other rule and parameters
    fresh.restore(saved)
    assert fresh.rule == "tolerance" and fresh.tol == 1e-5 and fresh.epsilon is None
    run_steps(fresh, traj[6:])
    assert same(fresh.save()[16:], ref.save()[16:])   # every cell's state (counters: below)
    assert fresh.counters == ref.counters
    # per cell: export / import
    a = make()
    run_steps(a, traj[:6])
    b = make()
    for cid in a.cell_ids:
        b.import_cell(int(cid), a.export_cell(int(cid)))
    for cells, ids in traj[6:]:
        keys, R, offs = stack(cells)
        va = a.step(keys, R, offs, cell_ids=ids)
        vb = b.step(keys, R, offs, cell_ids=ids)
        assert same(va, vb)
        assert same(a.last_update_threshold, b.last_update_threshold)


def test_format2_save_restores_as_paper_rule():
    """A save of the earlier format (no rule, tol or thresholds) restores and continues
    exactly like the tracker that made it."""
    traj = trajectory(71, 30, 10)
    t = vt.VolumeTracker(epsilon=2e-3)
    run_steps(t, traj[:5])
    v3 = t.save()
    assert v3[1] == 3
    # rewrite it into format 2: drop rule and tol from the header, the threshold from each state
    head = [v3[0], 2.0, *v3[2:6], *v3[8:17]]
    cells, pos, body = int(v3[16]), 17, []
    for _ in range(cells):
        n = int(v3[pos + 1])
        state = v3[pos + 1: pos + 1 + 5 + 7 * n]
        body += [v3[pos], *state[:4], *state[5:]]
        pos += 1 + 5 + 7 * n
    assert pos == len(v3)
    old = vt.VolumeTracker(rule="tolerance", tol=1e-3)
    old.restore(np.array(head + body))
    assert old.rule == "paper" and old.epsilon == 2e-3
    run_steps(old, traj[5:])
    run_steps(t, traj[5:])
    assert same(old.save(), t.save())


def test_import_rejects_a_bad_threshold():
    t = vt.VolumeTracker(rule="tolerance", tol=1e-5)
    one(t, np.arange(6), cube())
    state = t.export_cell(0)
    for bad in (0.0, -2.0, np.nan, np.inf * -1):
        s = state.copy()
        s[4] = bad
        with pytest.raises(ValueError, match="cell 3"):
            t.import_cell(3, s)
    assert 3 not in t


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("kwargs, match", [
    ({"rule": "tolerance"}, "needs tol"),
    ({"rule": "tolerance", "tol": 0.0}, "tol must be"),
    ({"rule": "tolerance", "tol": 1.0}, "tol must be"),
    ({"rule": "tolerance", "tol": -1e-5}, "tol must be"),
    ({"rule": "tolerance", "tol": float("nan")}, "tol must be"),
    ({"rule": "tolerance", "tol": 1e-5, "epsilon": 1e-3}, "epsilon is the paper rule"),
    ({"tol": 1e-5}, "pass rule='tolerance'"),
    ({"rule": "curvature", "tol": 1e-5}, "rule must be"),
])
def test_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        vt.VolumeTracker(**kwargs)


def test_defaults_unchanged():
    t = vt.VolumeTracker()
    assert t.rule == "paper" and t.epsilon == 1e-3 and t.tol is None
