"""Saving and restoring the tracker under damage: a corrupted save or cell state is refused
with a ValueError and changes nothing (neither the C++ state nor the Python attributes);
a save that is accepted restores to exactly what it holds, and to a tracker that steps.
Save -> restore -> the same subsequent steps, bit for bit, as a property over random
trajectories, rules and modes.

The layout of a save (format 3) is the documented one of VolumeTracker::save:
[magic, 3, epsilon, r0, mode, engine, rule, tol, 8 counters, cells, (id bits, state) x
cells], a state being [n, V0, status, vertex radius, threshold, keys x n, (R0, G0) x n].
(A tracker with untied cells writes format 4, each state preceded by its size: test_tracker.)
Expected results: the uncorrupted tracker itself (the continuation of the saved run).
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vorotrack as vt
from _reference import random_cell
from _tracker_model import run_steps as _run, same, stack, trajectory, unbounded_cell

HEADER = 17  # values before the first cell of a format-3 save
P_EPS, P_R0, P_MODE, P_ENGINE, P_RULE, P_TOL, P_COUNTERS, P_CELLS = 2, 3, 4, 5, 6, 7, 8, 16
# Within a state: n, V0, status, vertex radius, threshold; then keys, then (R0, G0) per row.
S_N, S_V0, S_STATUS, S_RADIUS, S_THRESHOLD, S_KEYS = 0, 1, 2, 3, 4, 5

HOSTILE = [np.nan, np.inf, -np.inf, 0.0, -1.0, 0.5, 2.5, 99.0, 1e300, -1e300, 2.0**63, 2.0**64, 5e-324]


def _attributes(t):
    return (t.mode, t.engine, t.rule, t.epsilon, t.tol, t.r0)


def _made_tracker(rule="tolerance"):
    """A tracker with bounded cells, one unbounded cell (id 0) and thresholds set."""
    rng = np.random.default_rng(3)
    t = vt.VolumeTracker(rule=rule, tol=1e-5) if rule == "tolerance" else vt.VolumeTracker(epsilon=2e-3)
    cells = [(np.arange(5), unbounded_cell())] + [(np.arange(n) + 100 * n, random_cell(rng, n)) for n in (8, 11, 14)]
    for s in range(4):
        t.step(*stack([(k, R * (1 + 1e-4 * s)) for k, R in cells]), cell_ids=[0, 5, -7, 2**40])
    return t


def _cell_positions(saved):
    """Where each cell's state starts in a format-3 save, and its n."""
    pos, out = HEADER, []
    for _ in range(int(saved[P_CELLS])):
        n = int(saved[pos + 1])
        out.append((pos + 1, n))
        pos += 1 + 5 + 7 * n
    assert pos == len(saved)
    return out


def _refused_and_unchanged(t, buf, match=None):
    before, attrs = t.save(), _attributes(t)
    with pytest.raises(ValueError, match=match) as info:
        t.restore(buf)
    assert t.save().tobytes() == before.tobytes() and _attributes(t) == attrs
    return str(info.value)


# ------------------------------------------------------------------ named corruptions

@pytest.mark.parametrize("pos, value, match", [
    (P_EPS, 0.0, "epsilon"), (P_EPS, -1e-3, "epsilon"), (P_EPS, np.nan, "epsilon"), (P_EPS, np.inf, "epsilon"),
    (P_R0, 0.0, "r0"), (P_R0, np.nan, "r0"), (P_R0, np.inf, "r0"), (P_R0, -2.0, "r0"),
    (P_MODE, 7.0, "mode"), (P_MODE, np.nan, "mode"), (P_MODE, 0.5, "mode"), (P_MODE, 1e300, "mode"),
    (P_ENGINE, 9.0, "engine"), (P_ENGINE, np.nan, "engine"), (P_ENGINE, -1.0, "engine"),
    (P_RULE, 2.0, "rule"), (P_RULE, np.nan, "rule"),
    (P_TOL, 0.0, "tol"), (P_TOL, 1.0, "tol"), (P_TOL, np.nan, "tol"),
    (P_COUNTERS, np.nan, "counter"), (P_COUNTERS + 3, -1.0, "counter"), (P_COUNTERS + 5, 1.5, "counter"),
    (P_COUNTERS + 7, 1e300, "counter"), (P_COUNTERS + 7, 2.0**63, "counter"),
    (P_CELLS, np.nan, "cell count"), (P_CELLS, 1e300, "cell count"), (P_CELLS, -1.0, "cell count"),
    (0, 1.0, "marker"), (1, 5.0, "format"), (1, 1.0, "format"),
    (1, 4.0, "cell 0"),  # format 3 read as format 4: its first state's n is taken for a size
])
def test_corrupted_header_is_refused(pos, value, match):
    good = _made_tracker().save()
    target = _made_tracker(rule="paper")
    buf = good.copy()
    buf[pos] = value
    _refused_and_unchanged(target, buf, match)
    target.restore(good)  # the good save still restores
    assert _attributes(target) == ("approx", "auto", "tolerance", None, 1e-5, 1.0)


@pytest.mark.parametrize("field, value, match", [
    (S_V0, np.nan, "V0"), (S_V0, np.inf, "V0"), (S_V0, -1.0, "V0"),
    (S_STATUS, 99.0, "status"), (S_STATUS, -1.0, "status"), (S_STATUS, 3.0, "status"), (S_STATUS, 4.0, "status"),
    (S_STATUS, 0.5, "status"), (S_STATUS, np.nan, "status"), (S_STATUS, 1.0, "unbounded"), (S_STATUS, 2.0, "empty"),
    (S_RADIUS, np.nan, "vertex radius"), (S_RADIUS, -1.0, "vertex radius"),
    (S_THRESHOLD, 0.0, "threshold"), (S_THRESHOLD, np.inf, "threshold"), (S_THRESHOLD, np.nan, "threshold"),
    (S_N, 1e300, "row count"), (S_N, np.nan, "row count"), (S_N, 2.5, "row count"),
])
def test_corrupted_bounded_cell_state_is_refused(field, value, match):
    t = _made_tracker()
    good = t.save()
    (_, _), (start, n), *_ = _cell_positions(good)  # the second cell (id 5) is bounded
    assert good[start + S_STATUS] == 0
    buf = good.copy()
    buf[start + field] = value
    msg = _refused_and_unchanged(vt.VolumeTracker(), buf, match)
    assert "cell 1 (id 5)" in msg
    # the same state through import_cell
    state = t.export_cell(5)
    state[field] = value
    b = vt.VolumeTracker()
    with pytest.raises(ValueError, match=f"cell 12: not a valid exported cell state: .*{match}"):
        b.import_cell(12, state)
    assert 12 not in b and len(b) == 0


@pytest.mark.parametrize("what", ["R0 NaN", "G0 inf", "duplicate key"])
def test_corrupted_rows_and_keys_are_refused(what):
    t = _made_tracker()
    state = t.export_cell(-7)
    n = int(state[S_N])
    if what == "R0 NaN":
        state[S_KEYS + n + 6 * 2 + 1] = np.nan
    elif what == "G0 inf":
        state[S_KEYS + n + 6 * 3 + 4] = np.inf
    else:
        state[S_KEYS + 3] = state[S_KEYS + 1]
    b = _made_tracker()
    before = b.save()
    with pytest.raises(ValueError, match="R0|G0|gradient|key"):
        b.import_cell(-7, state)  # replacing an existing cell: it must stay as it was
    assert b.save().tobytes() == before.tobytes()


def test_unbounded_state_must_say_inf():
    t = _made_tracker()
    state = t.export_cell(0)
    assert state[S_STATUS] == 1 and state[S_V0] == np.inf
    for field, value in ((S_V0, 1.0), (S_RADIUS, 2.0), (S_STATUS, 0.0)):
        s = state.copy()
        s[field] = value
        with pytest.raises(ValueError, match="cell 3"):
            t.import_cell(3, s)
    assert 3 not in t


def test_duplicate_cell_ids_are_refused():
    t = _made_tracker()
    good = t.save()
    (s0, n0), (s1, n1), *_ = _cell_positions(good)
    buf = good.copy()
    buf[s1 - 1] = buf[s0 - 1]  # the second cell gets the first one's id bits
    _refused_and_unchanged(vt.VolumeTracker(), buf, "appears twice")


def test_no_half_restored_tracker_on_a_bad_code():
    """A bad mode or engine code used to raise KeyError after the C++ state was replaced."""
    src = vt.VolumeTracker(epsilon=5e-3, r0=0.3, mode="exact", engine="lasserre")
    src.step(np.arange(6), np.vstack([np.eye(3), -np.eye(3)]), [0, 6])
    for pos, value in ((P_MODE, 7.0), (P_ENGINE, 9.0), (P_RULE, 5.0)):
        target = _made_tracker()
        buf = src.save()
        buf[pos] = value
        _refused_and_unchanged(target, buf)
        assert _attributes(target) == ("approx", "auto", "tolerance", None, 1e-5, 1.0)


def test_truncated_and_extended_saves():
    good = _made_tracker().save()
    target = vt.VolumeTracker()
    for cut in range(0, len(good), 5):
        _refused_and_unchanged(target, good[:cut])
    _refused_and_unchanged(target, np.append(good, 0.0))
    _refused_and_unchanged(target, good.reshape(1, -1), "1-D")


# ------------------------------------------------------------------ properties

def _valid(t, buf):
    """`t` restored from `buf`: what it holds is exactly buf, it restores again, and each of
    its cells steps (on its own reference rows) without an invalid evaluation."""
    np.testing.assert_array_equal(t.save(), buf)  # NaN-aware: G0 of an unbounded cell is NaN
    again = vt.VolumeTracker()
    again.restore(t.save())
    assert again.save().tobytes() == t.save().tobytes()
    cells, ids = [], []
    for cid in t.cell_ids:
        s = t.export_cell(int(cid))
        n = int(s[S_N])
        keys = s[S_KEYS:S_KEYS + n].view(np.int64)
        R0 = s[S_KEYS + n:].reshape(n, 6)[:, :3]
        cells.append((keys, R0))
        ids.append(int(cid))
    if cells:
        v = again.step(*stack(cells), cell_ids=ids)
        assert not np.any(np.isnan(v)) and np.all(again.last_evaluations >= 0)


@settings(max_examples=12)
@given(seed=st.integers(0, 2**31), rule=st.sampled_from(["paper", "tolerance"]),
       mode=st.sampled_from(["approx", "exact"]), k=st.integers(1, 6), remove=st.booleans())
def test_save_restore_continues_identically(seed, rule, mode, k, remove):
    traj = trajectory(seed, 12, 10)
    params = dict(rule=rule, mode=mode, **({"tol": 1e-4} if rule == "tolerance" else {"epsilon": 2e-3}))
    ref, t = vt.VolumeTracker(**params), vt.VolumeTracker(**params)
    _run(ref, traj[:k])
    _run(t, traj[:k])
    if remove:
        gone = [int(i) for i in ref.cell_ids[::3]]
        assert ref.remove(gone) == t.remove(gone) == len(gone)
    fresh = vt.VolumeTracker(epsilon=0.5, r0=3.0, engine="clip")
    fresh.restore(t.save())
    assert _attributes(fresh) == _attributes(ref)
    va, ea = _run(ref, traj[k:])
    vb, eb = _run(fresh, traj[k:])
    for s in range(len(va)):
        assert same(va[s], vb[s]), f"step {k + s}"
        np.testing.assert_array_equal(ea[s], eb[s])
    assert ref.counters == fresh.counters
    assert same(ref.last_update_threshold, fresh.last_update_threshold)
    # The same saves, up to the order of the cells (removed cells free slots that new cells
    # fill in the original, while the restored tracker has no gaps).
    assert same(fresh.save()[:HEADER], ref.save()[:HEADER])
    assert _states(fresh) == _states(ref)


def _states(t):
    return {int(i): t.export_cell(int(i)).tobytes() for i in t.cell_ids}


_GOOD_SAVE = _made_tracker().save()
_GOOD_STATE = _made_tracker().export_cell(-7)


def _mutate(buf, changes, draw_bits):
    buf = buf.copy()
    for pos, kind, value in changes:
        pos %= len(buf)
        if kind == "hostile":
            buf[pos] = HOSTILE[value % len(HOSTILE)]
        elif kind == "bits":
            buf[pos:pos + 1] = np.array([draw_bits], dtype=np.uint64).view(np.float64)
        elif kind == "copy":
            buf[pos] = buf[value % len(buf)]
        else:
            buf[pos] += 1.0 if value % 2 else -1.0
    return buf


_changes = st.lists(st.tuples(st.integers(0, 10**6), st.sampled_from(["hostile", "bits", "copy", "nudge"]),
                              st.integers(0, 10**6)), min_size=1, max_size=3)


@settings(max_examples=150)
@given(changes=_changes, bits=st.integers(0, 2**64 - 1), cut=st.one_of(st.none(), st.integers(0, 400)))
def test_mutated_saves_are_refused_or_valid(changes, bits, cut):
    buf = _mutate(_GOOD_SAVE, changes, bits)
    if cut is not None:
        buf = buf[:cut]
    target = vt.VolumeTracker(epsilon=7e-3)
    before, attrs = target.save(), _attributes(target)
    try:
        target.restore(buf)
    except ValueError as exc:
        assert "not a valid saved tracker" in str(exc)
        assert target.save().tobytes() == before.tobytes() and _attributes(target) == attrs
        return
    _valid(target, buf)
    assert _attributes(target)[0] in ("approx", "exact")


@settings(max_examples=100)
@given(changes=_changes, bits=st.integers(0, 2**64 - 1))
def test_mutated_cell_states_are_refused_or_valid(changes, bits):
    state = _mutate(_GOOD_STATE, changes, bits)
    t = _made_tracker()
    before = t.save()
    try:
        t.import_cell(-7, state)
    except ValueError as exc:
        assert "cell -7: not a valid exported cell state" in str(exc)
        assert t.save().tobytes() == before.tobytes()
        return
    np.testing.assert_array_equal(t.export_cell(-7), state)
    _valid(t, t.save())
