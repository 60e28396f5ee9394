"""The volume tracker (SPEC §5): exact updates, the linear approximation (E33), the update
triggers (contact change, threshold E34), the bookkeeping (counters, update records,
cell ids), persistence (save/restore, export/import), input validation and threads.

Expected values come from an independent model of the SPEC §5 rule written here in
numpy: the exact volume and the gradient G0 of vorotrack.cell_geometry at the last
update, and V0 + G0:(R - R0) evaluated with numpy.  At exact updates the tracker calls
the same engine as cell_geometry, so its volume must be bitwise equal; approximate
volumes differ only by the summation order (relative tolerance APPROX_RTOL).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import vorotrack as vt
from _reference import cube, qhull_vertices, random_cell

from _tracker_model import (APPROX_RTOL, CODE, COUNTER_OF, EXACT_CAUSES, Model, check_counters,  # noqa: F401
                            check_records, check_step, one, run_steps, same, stack, trajectory,
                            unbounded_cell)


# --------------------------------------------------------------------------- exact vs approximate

def test_model_trajectory_volumes_codes_records_counters():
    """Every step of a mixed trajectory: exact updates bitwise equal to cell_geometry, the
    rest equal to numpy V0 + G0:(R - R0) with G0 from cell_geometry at the last update."""
    tracker = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    model = Model(1e-3, 1.0)
    seen = set()
    for cells, ids in trajectory(11, 120, 14):
        _, whys = check_step(tracker, model, cells, ids)
        seen.update(whys)
    check_records(tracker, model)
    check_counters(tracker, model)
    # the trajectory exercised every path
    assert seen >= {"new_cell", "contact_change", "threshold", "unbounded", "approximate"}
    c = tracker.counters
    assert c["approximate"] > 200 and c["threshold"] > 50 and c["unbounded"] > 0


def test_exact_update_is_bitwise_cell_geometry_and_approx_matches_numpy():
    rng = np.random.default_rng(5)
    R0 = random_cell(rng, 12)
    keys = np.arange(100, 112)
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    v, why = one(t, keys, R0)
    geo = vt.cell_geometry(R0)
    assert why == "new_cell" and same(v, geo.volume)
    for _ in range(5):
        R = R0 + rng.uniform(-9e-4, 9e-4, R0.shape)
        v, why = one(t, keys, R)
        want = geo.volume + float(np.sum(geo.gradient * (R - R0)))
        assert why == "approximate"
        assert abs(v - want) <= APPROX_RTOL * want
        assert v != vt.cell_geometry(R).volume  # really the linearisation
    # no perturbation at all: exactly V0
    v, why = one(t, keys, R0)
    assert why == "approximate" and v == geo.volume


def test_mode_exact_every_step():
    tracker = vt.VolumeTracker(epsilon=1e-3, r0=1.0, mode="exact")
    model = Model(1e-3, 1.0, mode="exact")
    traj = trajectory(3, 40, 6)
    total = 0
    for s, (cells, ids) in enumerate(traj):
        _, whys = check_step(tracker, model, cells, ids)
        total += len(cells)
        assert "approximate" not in whys and "threshold" not in whys
    c = tracker.counters
    assert c["approximate"] == 0 and c["threshold"] == 0 and c["contact_change"] == 0
    assert c["every_step"] == total - c["new_cell"] > 0
    assert c["new_cell"] == len({int(i) for _, ids in traj for i in ids})
    assert len(tracker.update_errors) == 0
    check_counters(tracker, model)


# --------------------------------------------------------------------------- the triggers

@pytest.fixture
def cell():
    rng = np.random.default_rng(42)
    R0 = random_cell(rng, 10)
    keys = np.arange(50, 60, dtype=np.int64)
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    v, why = one(t, keys, R0)
    assert why == "new_cell"
    return t, keys, R0, vt.cell_geometry(R0), rng


def test_contact_added(cell):
    t, keys, R0, _, rng = cell
    R = np.vstack([R0, [0.0, 0.0, 0.6]])
    v, why = one(t, np.append(keys, 99), R)
    assert why == "contact_change" and same(v, vt.cell_geometry(R).volume)
    assert t.counters["contact_change"] == 1


def test_contact_removed(cell):
    t, keys, R0, _, _ = cell
    R = R0[1:]
    v, why = one(t, keys[1:], R)
    assert why == "contact_change" and same(v, vt.cell_geometry(R).volume)
    assert t.counters["contact_change"] == 1


def test_contact_replaced_same_rows(cell):
    """Same count and identical rows, one key replaced: still a contact change."""
    t, keys, R0, _, _ = cell
    k = keys.copy()
    k[3] = 1234
    v, why = one(t, k, R0)
    assert why == "contact_change" and same(v, vt.cell_geometry(R0).volume)
    # the new key set is now the reference: the same rows again are approximate
    v, why = one(t, k, R0 + 1e-5)
    assert why == "approximate"


def test_contact_added_and_removed_same_count(cell):
    t, keys, R0, _, _ = cell
    R = np.vstack([R0[1:], [0.0, 0.0, 0.55]])
    v, why = one(t, np.append(keys[1:], 77), R)
    assert why == "contact_change" and same(v, vt.cell_geometry(R).volume)


def test_reorder_does_not_fire(cell):
    t, keys, R0, geo, rng = cell
    twin = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    one(twin, keys, R0)
    for _ in range(4):
        R = R0 + rng.uniform(-8e-4, 8e-4, R0.shape)
        p = rng.permutation(len(keys))
        v, why = one(t, keys[p], R[p])
        v_plain, why_plain = one(twin, keys, R)
        want = geo.volume + float(np.sum(geo.gradient * (R - R0)))
        assert why == why_plain == "approximate"
        assert abs(v - want) <= APPROX_RTOL * want and abs(v - v_plain) <= APPROX_RTOL * want
    assert t.counters["contact_change"] == 0 and t.counters["approximate"] == 4


def test_reorder_with_large_motion_is_threshold_not_contact_change(cell):
    t, keys, R0, geo, rng = cell
    R = R0.copy()
    R[2, 1] += 5e-3
    p = rng.permutation(len(keys))
    v, why = one(t, keys[p], R[p])
    assert why == "threshold" and same(v, vt.cell_geometry(R[p]).volume)
    rec = t.update_errors
    assert len(rec) == 1 and same(rec.V0, [geo.volume])
    want = geo.volume + geo.gradient[2, 1] * 5e-3
    assert abs(rec.V_approx[0] - want) <= APPROX_RTOL * want


def test_swapped_keys_are_matched_by_key(cell):
    """Rows stay, two keys swap: rows are matched by key, so two rows moved far."""
    t, keys, R0, _, _ = cell
    k = keys.copy()
    k[[0, 1]] = k[[1, 0]]
    v, why = one(t, k, R0)
    assert why == "threshold" and same(v, vt.cell_geometry(R0).volume)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_threshold_just_below_and_just_above(cell, sign):
    t, keys, R0, geo, _ = cell
    bound = 1e-3 * 1.0
    below = R0.copy()
    below[4, 2] += sign * bound * (1 - 1e-9)
    v, why = one(t, keys, below)
    want = geo.volume + float(np.sum(geo.gradient * (below - R0)))
    assert why == "approximate" and abs(v - want) <= APPROX_RTOL * want
    assert len(t.update_errors) == 0

    above = R0.copy()
    above[4, 2] += sign * bound * (1 + 1e-9)
    above[7, 0] -= 0.5 * bound  # a second, smaller component
    v, why = one(t, keys, above, step_number=17)
    exact = vt.cell_geometry(above).volume
    assert why == "threshold" and same(v, exact)
    rec = t.update_errors
    assert len(rec) == 1
    V_approx = geo.volume + float(np.sum(geo.gradient * (above - R0)))
    assert rec.step[0] == 17 and rec.cell_id[0] == 0
    assert same(rec.V0, [geo.volume]) and same(rec.V_exact, [exact])
    assert abs(rec.V_approx[0] - V_approx) <= APPROX_RTOL * V_approx
    eps = (V_approx - exact) / exact
    eps_delta = ((V_approx - geo.volume) - (exact - geo.volume)) / (exact - geo.volume)
    assert rec.epsilon[0] == pytest.approx(eps, rel=1e-6, abs=1e-15)
    assert rec.epsilon_delta[0] == pytest.approx(eps_delta, rel=1e-6)
    assert t.counters["threshold"] == 1

    # the threshold update reset the reference to `above`
    again = above.copy()
    again[4, 2] += sign * 0.9 * bound
    v, why = one(t, keys, again)
    geo2 = vt.cell_geometry(above)
    want = geo2.volume + float(np.sum(geo2.gradient * (again - above)))
    assert why == "approximate" and abs(v - want) <= APPROX_RTOL * want


def test_threshold_is_strict():
    """max |dR| == eps r0 exactly (dyadic numbers, no rounding) is not an update (E34: >)."""
    eps = 2.0**-10
    R0 = cube()
    t = vt.VolumeTracker(epsilon=eps, r0=1.0)
    one(t, np.arange(6), R0)
    R = R0.copy()
    R[0, 0] += eps  # 0.5 + 2^-10, exact
    assert R[0, 0] - R0[0, 0] == eps * 1.0
    v, why = one(t, np.arange(6), R)
    assert why == "approximate"
    assert v == pytest.approx(1.0 + eps, rel=1e-15)  # cube: G_k = unit normal, V = 1
    R[0, 0] = np.nextafter(R[0, 0], 1.0)
    v, why = one(t, np.arange(6), R)
    assert why == "threshold"


def test_per_cell_r0():
    rng = np.random.default_rng(8)
    cells0 = [(np.arange(9), random_cell(rng, 9)) for _ in range(3)]
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    keys, R, offs = stack(cells0)
    t.step(keys, R, offs, r0=[1.0, 2.0, 1.6])
    R1 = R.copy()
    R1[offs[:-1] + 1, 0] += 1.5e-3  # the same motion in each cell
    t.step(keys, R1, offs, r0=[1.0, 2.0, 1.6])
    assert [vt.EVALUATIONS[int(e)] for e in t.last_evaluations] == ["threshold", "approximate", "approximate"]
    # a scalar r0 applies to every cell; the tracker's own r0 when none is given
    t2 = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    t2.step(keys, R, offs)
    t2.step(keys, R1, offs, r0=1.6)
    assert list(t2.last_evaluations) == [CODE["approximate"]] * 3
    t2.step(keys, R1 + np.array([0, 1.2e-3, 0]), offs)
    assert list(t2.last_evaluations) == [CODE["threshold"]] * 3
    t3 = vt.VolumeTracker(epsilon=1e-3, r0=2.0)
    t3.step(keys, R, offs)
    t3.step(keys, R1, offs)
    assert list(t3.last_evaluations) == [CODE["approximate"]] * 3


def test_new_cells_by_id_and_remove():
    rng = np.random.default_rng(9)
    A, B, C = (random_cell(rng, 8) for _ in range(3))
    k = np.arange(8)
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    t.step(*stack([(k, A), (k, B)]), cell_ids=[10, 20])
    assert len(t) == 2 and 10 in t and 20 in t and 30 not in t
    v = t.step(*stack([(k, B + 1e-5), (k, C)]), cell_ids=[20, 30])
    assert [vt.EVALUATIONS[int(e)] for e in t.last_evaluations] == ["approximate", "new_cell"]
    assert same(v[1], vt.cell_geometry(C).volume)
    assert sorted(t.cell_ids.tolist()) == [10, 20, 30]

    assert t.remove(20) == 1 and 20 not in t and len(t) == 2
    assert t.remove([20, 12345]) == 0
    # the same id again is a new cell, whose reference is the new rows (C), not B
    v, why = one(t, k, C, cell_id=20)
    assert why == "new_cell" and same(v, vt.cell_geometry(C).volume)
    gC = vt.cell_geometry(C)
    R = C + rng.uniform(-5e-4, 5e-4, C.shape)
    v, why = one(t, k, R, cell_id=20)
    want = gC.volume + float(np.sum(gC.gradient * (R - C)))
    assert why == "approximate" and abs(v - want) <= APPROX_RTOL * want
    assert t.counters["new_cell"] == 4


def test_remove_many_then_reuse_slots():
    """Removing and adding many cells (slot reuse, arena compaction) keeps every other cell's
    reference intact."""
    rng = np.random.default_rng(12)
    cells = {i: (np.arange(10) + i, random_cell(rng, 10)) for i in range(600)}
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    model = Model(1e-3, 1.0)
    ids = np.array(sorted(cells))
    check_step(t, model, [cells[i] for i in ids], ids)
    for rnd in range(3):
        gone = rng.choice(sorted(cells), size=250, replace=False)
        assert t.remove(gone) == 250
        for g in gone:
            model.remove(int(g))
            del cells[int(g)]
        for j in range(250):  # new ids, some with more rows (bigger blocks)
            i = 1000 * (rnd + 1) + j
            n = int(rng.integers(8, 20))
            cells[i] = (np.arange(n), random_cell(rng, n))
        ids = np.array(sorted(cells))
        moved = [(k, R + rng.uniform(-4e-4, 4e-4, R.shape)) for k, R in (cells[i] for i in ids)]
        check_step(t, model, moved, ids)
        assert len(t) == 600
    check_counters(t, model)


def test_growing_contacts_move_blocks_and_keep_every_reference():
    """A new cell's block holds its rows and no more, so a cell that gains a contact moves
    its block (to the end, with slack); cells gaining contacts round after round (moves,
    then growth within the slack, then arena compaction) and cells losing one keep the
    model's volumes, and the others' references stay intact."""
    rng = np.random.default_rng(31)
    cells = {i: (np.arange(10), random_cell(rng, 10)) for i in range(500)}  # 5000 rows: compaction may run
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    model = Model(1e-3, 1.0)
    ids = np.array(sorted(cells))
    check_step(t, model, [cells[i] for i in ids], ids)
    for rnd in range(6):
        grow = set(rng.choice(ids, size=250, replace=False).tolist())
        shrink = set(rng.choice(sorted(set(ids.tolist()) - grow), size=20, replace=False).tolist())
        for i in grow:  # one contact more: a new key and a row in a random direction
            k, R = cells[i]
            d = rng.normal(size=(1, 3))
            cells[i] = (np.append(k, 100 + rnd), np.vstack([R, rng.uniform(0.5, 1.5) * d / np.linalg.norm(d)]))
        for i in shrink:  # one contact less
            k, R = cells[i]
            cells[i] = (k[:-1], R[:-1])
        step = [(k, R + rng.uniform(-4e-4, 4e-4, R.shape)) for k, R in (cells[i] for i in ids)]
        check_step(t, model, step, ids)
        assert len(t) == 500
    check_counters(t, model)
    assert t.counters["contact_change"] == 6 * 270


def test_unbounded_cells_are_inf_and_counted():
    R = unbounded_cell()
    k = np.arange(5)
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    v, why = one(t, k, R)
    assert why == "new_cell" and v == math.inf
    v, why = one(t, k, R + 1e-6)  # same contacts, moved less than eps r0: still open
    assert why == "approximate" and v == math.inf
    assert t.counters["unbounded"] == 2 and t.counters["unbounded_reference"] == 0
    v, why = one(t, k, R + 2e-3)  # moved past eps r0: an open reference is recomputed
    assert why == "unbounded" and v == math.inf
    assert t.counters["unbounded"] == 3 and t.counters["unbounded_reference"] == 1
    # capping it (a contact more) makes it bounded: V = 1 for the unit cube
    v, why = one(t, np.arange(6), cube())
    assert why == "contact_change" and v == pytest.approx(1.0, rel=1e-14)
    assert t.counters["unbounded"] == 3
    v, why = one(t, np.arange(6), cube() + 1e-6)
    assert why == "approximate"


def test_counters_add_up_and_match_evaluations():
    tracker = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    tally = {name: 0 for name in vt.EVALUATIONS.values()}
    cell_steps = unbounded = 0
    for cells, ids in trajectory(21, 80, 10):
        v = tracker.step(*stack(cells), cell_ids=ids)
        for e in tracker.last_evaluations:
            tally[vt.EVALUATIONS[int(e)]] += 1
        cell_steps += len(cells)
        unbounded += int(np.sum(np.isinf(v)))
    c = tracker.counters
    assert c["exact"] + c["approximate"] == cell_steps
    assert c["exact"] == sum(c[k] for k in EXACT_CAUSES)
    for name, counter in COUNTER_OF.items():
        assert c[counter] == tally[name]
    assert c["unbounded"] == unbounded > 0
    assert c["steps"] == 10
    assert c["threshold"] == len(tracker.update_errors)


def test_update_records_step_labels_and_clear():
    rng = np.random.default_rng(4)
    R0 = random_cell(rng, 9)
    k = np.arange(9)
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    one(t, k, R0)                    # step 0
    one(t, k, R0 + 2e-3)             # step 1: threshold
    one(t, k, R0 + 2e-3)             # step 2: approximate
    one(t, k, R0, step_number=500)   # threshold, labelled 500
    rec = t.update_errors
    assert rec.step.tolist() == [1, 500] and rec.cell_id.tolist() == [0, 0]
    t.clear_update_errors()
    assert len(t.update_errors) == 0 and len(t) == 1
    v, why = one(t, k, R0 + 1e-5)
    assert why == "approximate"  # the state survived the clearing


def test_vertex_radius_at_last_update():
    rng = np.random.default_rng(6)
    R0 = random_cell(rng, 11)
    k = np.arange(11)
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    want = float(np.max(np.linalg.norm(qhull_vertices(R0), axis=1)))
    one(t, k, R0)
    assert t.last_vertex_radius[0] == pytest.approx(want, rel=1e-10)
    one(t, k, R0 + 5e-4)  # approximate: still the update's value
    assert t.last_vertex_radius[0] == pytest.approx(want, rel=1e-10)
    R1 = R0 * 1.01        # threshold: the new reference
    one(t, k, R1)
    assert t.last_vertex_radius[0] == pytest.approx(1.01 * want, rel=1e-10)
    one(t, np.arange(5), unbounded_cell())
    assert t.last_vertex_radius[0] == math.inf


def test_empty_step():
    t = vt.VolumeTracker()
    v = t.step(np.zeros(0, np.int64), np.zeros((0, 3)), [0])
    assert v.shape == (0,) and t.counters["steps"] == 1 and len(t) == 0


def test_keys_shared_between_cells_are_fine():
    """Keys are unique within a cell, not across cells (two cells share a neighbour)."""
    rng = np.random.default_rng(10)
    A, B = random_cell(rng, 7), random_cell(rng, 7)
    k = np.arange(7)
    t = vt.VolumeTracker()
    v = t.step(*stack([(k, A), (k, B)]))
    assert same(v, [vt.cell_geometry(A).volume, vt.cell_geometry(B).volume])


# --------------------------------------------------------------------------- persistence

def _records(tracker, since=None):
    r = tracker.update_errors
    sel = slice(None) if since is None else r.step >= since
    return [np.asarray(a)[sel] for a in (r.step, r.cell_id, r.V0, r.V_exact, r.V_approx)]


def ref_tracker_cells(steps):
    """Ids of every cell seen in `steps`."""
    return {int(i) for _, ids in steps for i in ids}


def test_save_restore_equals_never_saving():
    traj = trajectory(31, 150, 16)
    k = 8
    params = dict(epsilon=2e-3, r0=0.7)
    ref = vt.VolumeTracker(**params)
    ref_vols, ref_evals = run_steps(ref, traj)

    t = vt.VolumeTracker(**params)
    run_steps(t, traj[:k])
    saved = t.save()
    assert saved.dtype == np.float64 and saved.ndim == 1

    # 1) restore into a fresh tracker built with other parameters
    fresh = vt.VolumeTracker()
    fresh.restore(saved.copy())
    # 2) carry on in the saved tracker, then rewind it
    run_steps(t, traj[k:])
    t.restore(saved)
    for tr in (fresh, t):
        assert len(tr) == len(ref_tracker_cells(traj[:k]))
        vols, evals = run_steps(tr, traj[k:])
        for s in range(len(traj) - k):
            assert same(vols[s], ref_vols[k + s]), f"step {k + s}"
            np.testing.assert_array_equal(evals[s], ref_evals[k + s])
        assert tr.counters == ref.counters
        for a, b in zip(_records(tr, since=k), _records(ref, since=k)):
            assert same(a, b) if a.dtype.kind == "f" else np.array_equal(a, b)
    assert fresh.save().tobytes() == ref.save().tobytes()


def test_restore_updates_reported_parameters():
    t = vt.VolumeTracker(epsilon=2e-3, r0=0.7, mode="exact")
    fresh = vt.VolumeTracker()
    fresh.restore(t.save())
    assert (fresh.epsilon, fresh.r0, fresh.mode) == (2e-3, 0.7, "exact")


def test_restored_parameters_are_used():
    """A fresh default tracker (eps 1e-3, r0 1) restored from one with eps 1e-2 uses 1e-2."""
    rng = np.random.default_rng(2)
    R0 = random_cell(rng, 9)
    k = np.arange(9)
    t = vt.VolumeTracker(epsilon=1e-2, r0=1.0)
    one(t, k, R0)
    fresh = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    fresh.restore(t.save())
    v, why = one(fresh, k, R0 + 5e-3)
    assert why == "approximate"


def test_export_import_cell():
    traj = trajectory(41, 60, 6)
    a = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    run_steps(a, traj[:5])
    cells, ids = traj[5]
    pick = [c for c in range(len(ids)) if int(ids[c]) in a][:5]
    assert len(pick) == 5
    b = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    # b already has another state under one of the ids: import replaces it
    one(b, np.arange(5), unbounded_cell(), cell_id=int(ids[pick[1]]))
    for c in pick:
        state = a.export_cell(int(ids[c]))
        assert state.ndim == 1 and state.dtype == np.float64 and len(state) > 0
        b.import_cell(int(ids[c]), state)
        assert int(ids[c]) in b
    before = b.counters
    va = a.step(*stack(cells), cell_ids=ids)
    ea = a.last_evaluations.copy()
    vb = b.step(*stack([cells[c] for c in pick]), cell_ids=ids[pick])
    assert same(vb, va[pick])
    np.testing.assert_array_equal(b.last_evaluations, ea[pick])
    assert b.counters["new_cell"] == before["new_cell"]
    # a moved cell may also get another id
    state = a.export_cell(int(ids[pick[2]]))
    b.import_cell(-77, state)
    k2, R2 = cells[pick[2]]
    c = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    c.import_cell(-77, state)
    v1 = b.step(*stack([(k2, R2 + 1e-6)]), cell_ids=[-77])
    v2 = c.step(*stack([(k2, R2 + 1e-6)]), cell_ids=[-77])
    assert same(v1, v2) and c.counters["new_cell"] == 0


def test_export_unknown_id_is_empty():
    t = vt.VolumeTracker()
    assert len(t.export_cell(5)) == 0


def test_import_reordered_rows_after_export():
    """An imported state keeps its keys: a reordered next step is still approximate."""
    rng = np.random.default_rng(13)
    R0 = random_cell(rng, 10)
    k = np.arange(30, 40)
    a = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    one(a, k, R0)
    b = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    b.import_cell(0, a.export_cell(0))
    p = rng.permutation(10)
    R = R0 + rng.uniform(-5e-4, 5e-4, R0.shape)
    v, why = one(b, k[p], R[p])
    g = vt.cell_geometry(R0)
    want = g.volume + float(np.sum(g.gradient * (R - R0)))
    assert why == "approximate" and abs(v - want) <= APPROX_RTOL * want


def _bad_buffers(good):
    bad = {
        "empty": np.zeros(0),
        "truncated": good[:-1],
        "one longer": np.append(good, 0.0),
        "2-D": np.vstack([good, good]),
        "all NaN": np.full(len(good), np.nan),
        "half": good[: len(good) // 2],
    }
    return bad


def test_restore_malformed_raises_and_changes_nothing():
    traj = trajectory(51, 30, 3)
    t = vt.VolumeTracker()
    run_steps(t, traj)
    good = t.save()
    other = vt.VolumeTracker(epsilon=5e-3)
    run_steps(other, traj[:1])
    before = other.save()
    bad = _bad_buffers(good)
    wrong_magic = good.copy()
    wrong_magic[0] += 1
    bad["wrong magic"] = wrong_magic
    bad["zeros"] = np.zeros(len(good))
    for name, buf in bad.items():
        with pytest.raises(ValueError):
            other.restore(buf)
        assert other.save().tobytes() == before.tobytes(), name
    other.restore(good)  # the good one still works afterwards
    assert other.save().tobytes() == good.tobytes()


def test_import_malformed_raises_and_changes_nothing():
    rng = np.random.default_rng(14)
    t = vt.VolumeTracker()
    one(t, np.arange(9), random_cell(rng, 9))
    good = t.export_cell(0)
    b = vt.VolumeTracker()
    one(b, np.arange(7), random_cell(rng, 7), cell_id=3)
    before = b.save()
    for name, buf in _bad_buffers(good).items():
        for cid in (3, 8):
            with pytest.raises(ValueError):
                b.import_cell(cid, buf)
            assert b.save().tobytes() == before.tobytes(), name
    assert 8 not in b


# --------------------------------------------------------------------------- bad input

@pytest.fixture
def three():
    rng = np.random.default_rng(15)
    cells = [(np.arange(8) + 10 * c, random_cell(rng, 8)) for c in range(3)]
    return stack(cells)


def test_bad_offsets(three):
    keys, R, offs = three
    t = vt.VolumeTracker()
    with pytest.raises(ValueError, match="start at 0"):
        t.step(keys, R, np.r_[1, offs[1:]])
    with pytest.raises(ValueError, match=r"cell 1\b"):
        t.step(keys, R, [0, 8, 5, 24])
    with pytest.raises(ValueError, match="end at len"):
        t.step(keys, R, [0, 8, 16, 23])
    with pytest.raises(ValueError):
        t.step(keys, R, [0, 8.5, 16, 24])
    with pytest.raises(ValueError):
        t.step(keys, R, [])
    assert len(t) == 0 and t.counters["steps"] == 0


def test_bad_keys_length_and_type(three):
    keys, R, offs = three
    t = vt.VolumeTracker()
    with pytest.raises(ValueError, match="keys"):
        t.step(keys[:-1], R, offs)
    with pytest.raises(ValueError, match="keys"):
        t.step(np.append(keys, 1), R, offs)
    with pytest.raises(ValueError, match="keys"):
        t.step(keys.astype(float) + 0.5, R, offs)
    with pytest.raises(ValueError):
        t.step(keys, R[:, :2], offs)
    assert len(t) == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("existing", [False, True])
def test_non_finite_row_names_cell_and_row(three, bad, existing):
    keys, R, offs = three
    t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
    if existing:  # the cells have a reference: the non-finite row hits the approximate path
        t.step(keys, R, offs)
    R2 = R.copy()
    R2[offs[2] + 5, 1] = bad
    with pytest.raises(ValueError, match=r"cell 2, row 5"):
        t.step(keys, R2, offs)
    ev = [vt.EVALUATIONS[int(e)] for e in t.last_evaluations]
    assert ev[2] == "invalid" and ev[:2] == (["approximate"] * 2 if existing else ["new_cell"] * 2)
    # the invalid cell lost its reference: its next valid step is a new cell
    v = t.step(keys, R, offs)
    ev = [vt.EVALUATIONS[int(e)] for e in t.last_evaluations]
    assert ev == ["approximate", "approximate", "new_cell"]
    assert same(v[2], vt.cell_geometry(R[offs[2]:]).volume)


@pytest.mark.parametrize("existing", [False, True])
def test_repeated_key_names_cell_and_row(three, existing):
    keys, R, offs = three
    t = vt.VolumeTracker()
    if existing:
        t.step(keys, R, offs)
    k2 = keys.copy()
    k2[offs[1] + 6] = k2[offs[1] + 2]
    with pytest.raises(ValueError, match=r"cell 1, row 6"):
        t.step(k2, R, offs)
    assert vt.EVALUATIONS[int(t.last_evaluations[1])] == "invalid"


def test_repeated_key_mode_exact(three):
    keys, R, offs = three
    t = vt.VolumeTracker(mode="exact")
    t.step(keys, R, offs)
    k2 = keys.copy()
    k2[offs[2] + 7] = k2[offs[2]]
    with pytest.raises(ValueError, match=r"cell 2, row 7"):
        t.step(k2, R, offs)


@pytest.mark.parametrize("kw", [dict(epsilon=0), dict(epsilon=-1e-3), dict(epsilon=np.nan),
                                dict(epsilon=np.inf), dict(r0=0), dict(r0=-1), dict(r0=np.nan),
                                dict(r0=np.inf), dict(mode="fast"), dict(mode="Exact"),
                                dict(engine="nope")])
def test_bad_parameters(kw):
    with pytest.raises(ValueError):
        vt.VolumeTracker(**kw)


def test_bad_step_arguments(three):
    keys, R, offs = three
    t = vt.VolumeTracker()
    with pytest.raises(ValueError, match=r"cell 1"):
        t.step(keys, R, offs, r0=[1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"cell 2"):
        t.step(keys, R, offs, r0=[1.0, 1.0, np.nan])
    with pytest.raises(ValueError):
        t.step(keys, R, offs, r0=-1.0)
    with pytest.raises(ValueError):
        t.step(keys, R, offs, r0=[1.0, 1.0])
    with pytest.raises(ValueError):
        t.step(keys, R, offs, cell_ids=[1, 2])
    with pytest.raises(ValueError):
        t.step(keys, R, offs, cell_ids=[1, 2, 1])
    with pytest.raises(ValueError):
        t.step(keys, R, offs, threads=0)
    assert len(t) == 0 and t.counters["steps"] == 0


# --------------------------------------------------------------------------- threads

def test_threads_give_identical_results():
    traj = trajectory(61, 3000, 5, new_per_step=40)
    results = []
    for threads in (1, 2, None):
        t = vt.VolumeTracker(epsilon=1e-3, r0=1.0)
        vols, evals = run_steps(t, traj, threads=threads)
        results.append((vols, evals, t.counters, _records(t), t.save()))
    v1, e1, c1, r1, s1 = results[0]
    kinds = set(np.concatenate(e1).tolist())
    assert {CODE[k] for k in ("approximate", "new_cell", "contact_change", "threshold", "unbounded")} <= kinds
    for vols, evals, counters, records, saved in results[1:]:
        assert all(same(a, b) for a, b in zip(vols, v1))
        assert all(np.array_equal(a, b) for a, b in zip(evals, e1))
        assert counters == c1
        for a, b in zip(records, r1):
            assert same(a, b) if a.dtype.kind == "f" else np.array_equal(a, b)
        assert saved.tobytes() == s1.tobytes()
    assert c1["threshold"] > 100 and c1["approximate"] > 1000


# --------------------------------------------------------------------------- untied rows

def _untied_cell(rng, n, outside=False):
    """A bounded random cell in untied form (R = s r_hat, f = s h, s in [0.5, 2]) with a wall
    through the centre (R = a n, f = 0, SPEC §3.6) or, `outside`, just beyond it (f < 0: the
    centre outside, as a radical row with lambda <= 0, SPEC E48)."""
    R = random_cell(rng, n)
    h = np.linalg.norm(R, axis=1)
    s = rng.uniform(0.5, 2.0, n)
    R_u, f = R / h[:, None] * s[:, None], s * h
    w = rng.normal(size=3)
    a = rng.uniform(0.5, 1.0)
    R_u = np.vstack([R_u, a * w / np.linalg.norm(w)])
    return R_u, np.append(f, -0.05 * a if outside else 0.0)


def test_untied_gradient_f_is_the_derivative_of_the_volume():
    """dV/df = A_k / |r_k| (SPEC E21) against central differences of exact volumes."""
    rng = np.random.default_rng(5)
    for trial in range(6):
        R, f = _untied_cell(rng, 10, outside=trial % 2 == 1)
        g = vt.cell_geometry(R, f)
        assert g.status == "bounded"
        h = 1e-6
        for k in range(len(f)):
            up, down = f.copy(), f.copy()
            up[k] += h
            down[k] -= h
            fd = (vt.cell_volume(R, up) - vt.cell_volume(R, down)) / (2 * h)
            assert abs(fd - g.gradient_f[k]) <= 1e-6 * np.abs(g.gradient_f).max()
            area_over_norm = g.face_areas[k] / np.linalg.norm(R[k])
            assert abs(g.gradient_f[k] - area_over_norm) <= 1e-12 * g.face_areas.max()


def test_untied_cells_are_tracked_to_second_order():
    """Untied cells follow V0 + G^R0 : dR + G^f0 . df: against exact volumes the error is
    far below the offsets' own first-order change; a tied cell beside them is unchanged."""
    rng = np.random.default_rng(6)
    cells = [_untied_cell(rng, 9), _untied_cell(rng, 11, outside=True)]
    tied = random_cell(rng, 10)
    t = vt.VolumeTracker(epsilon=1e9)  # never a threshold update
    plain = vt.VolumeTracker(epsilon=1e9)

    def step(cells, tied):
        R = np.vstack([c[0] for c in cells] + [tied])
        f = np.concatenate([c[1] for c in cells] + [np.zeros(len(tied))])  # the tied cell's f unread
        offs = np.cumsum([0] + [len(c[1]) for c in cells] + [len(tied)])
        keys = np.concatenate([np.arange(len(c[1])) for c in cells] + [np.arange(len(tied))])
        v = t.step(keys, R, offs, f=f, untied=np.array([True, True, False]))
        w = plain.step(np.arange(len(tied)), tied, [0, len(tied)])
        return v, w, R, f, offs

    v0, _, _, _, _ = step(cells, tied)
    assert list(t.last_evaluations) == [1, 1, 1]
    moved = [(R + 1e-3 * rng.uniform(-1, 1, R.shape), f + 1e-3 * rng.uniform(-1, 1, f.shape)) for R, f in cells]
    tied_moved = tied + 1e-3 * rng.uniform(-1, 1, tied.shape)
    v, w, R, f, offs = step(moved, tied_moved)
    assert list(t.last_evaluations) == [0, 0, 0]
    for c, (Rc, fc) in enumerate(moved):
        exact = vt.cell_volume(Rc, fc)
        offsets_only = abs(vt.cell_volume(cells[c][0], fc) - v0[c])  # the offsets' part of the change
        assert offsets_only > 1e-5 * exact
        assert abs(v[c] - exact) <= 0.02 * offsets_only
    assert same(v[2:], w)  # the tied cell takes the tied path, bit for bit


def test_untied_save_restores_and_continues():
    rng = np.random.default_rng(7)
    (R1, f1), (R2, f2) = _untied_cell(rng, 8), _untied_cell(rng, 9, outside=True)
    t = vt.VolumeTracker(rule="tolerance", tol=1e-5)
    R, f = np.vstack([R1, R2]), np.concatenate([f1, f2])
    keys, offs = np.concatenate([np.arange(9), np.arange(10)]), [0, 9, 19]
    t.step(keys, R, offs, cell_ids=[3, -4], f=f)
    saved = t.save()
    assert saved[1] == 4  # untied states: format 4
    state = t.export_cell(3)
    assert len(state) == 5 + 9 * 9
    u, w = vt.VolumeTracker(), vt.VolumeTracker(rule="tolerance", tol=1e-5)
    u.restore(saved)
    w.import_cell(3, state)
    w.import_cell(-4, t.export_cell(-4))
    for s in range(5):
        R = R + 2e-4 * rng.uniform(-1, 1, R.shape)
        f = f + 2e-4 * rng.uniform(-1, 1, f.shape)
        a = t.step(keys, R, offs, cell_ids=[3, -4], f=f)
        assert same(a, u.step(keys, R, offs, cell_ids=[3, -4], f=f))
        assert same(a, w.step(keys, R, offs, cell_ids=[3, -4], f=f))
    bad = state.copy()
    bad[5 + 7 * 9] = np.nan  # an f0
    with pytest.raises(ValueError, match="cell 8: .*offsets f0"):
        w.import_cell(8, bad)


def test_untied_bad_input_names_the_argument_cell_and_row():
    rng = np.random.default_rng(8)
    R, f = _untied_cell(rng, 8)
    t = vt.VolumeTracker()
    keys, offs = np.arange(9), [0, 9]
    with pytest.raises(ValueError, match="f must have shape"):
        t.step(keys, R, offs, f=f[:-1])
    with pytest.raises(ValueError, match="untied must be 1 booleans"):
        t.step(keys, R, offs, f=f, untied=np.array([True, False]))
    with pytest.raises(ValueError, match="untied must be booleans"):
        t.step(keys, R, offs, f=f, untied=np.array([1]))
    with pytest.raises(ValueError, match="pass f"):
        t.step(keys, R, offs, untied=np.array([True]))
    bad = f.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="cell 0, row 4: non-finite offset f"):
        t.step(keys, R, offs, f=bad)
    t.step(keys, R, offs, f=f)  # a valid step after the invalid one: a new cell
    assert t.counters["new_cell"] == 1


# --------------------------------------------------------------------------- open cells

def test_open_cell_with_a_recession_direction_is_not_recomputed():
    """A cone's rows move far past the threshold without closing it: no exact update; a
    row that closes it: an exact update at that step."""
    rng = np.random.default_rng(9)
    d = rng.normal(size=(4, 3))
    d[:, 2] = -np.abs(d[:, 2]) - 0.3  # every normal below the horizontal: open along +z
    R = 0.5 * d / np.linalg.norm(d, axis=1)[:, None]
    t = vt.VolumeTracker(epsilon=1e-3)
    one(t, np.arange(4), R)
    for _ in range(20):
        R = R * (1 + 0.02 * rng.uniform(-1, 1, R.shape))  # 20x the paper threshold
        assert np.isinf(vt.cell_volume(R))
        v, why = one(t, np.arange(4), R)
        assert why == "approximate" and np.isinf(v)
    assert t.counters["unbounded_reference"] == 0
    closing = np.vstack([R, [0.0, 0.0, 0.3]])  # a lid: a new contact
    v, why = one(t, np.arange(5), closing)
    assert why == "contact_change" and np.isfinite(v)
