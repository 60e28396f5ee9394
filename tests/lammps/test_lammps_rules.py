"""fix voronoi/track `rule tolerance TOL`, the per-atom threshold (column 10) and
`check N` (global vector 17-22).

* The fix's volumes, evaluation codes and thresholds equal those of the Python
  `vorotrack.VolumeTracker(rule="tolerance")` fed rows built here, independently, from the
  dumped positions (bisectors d/2 of the pairs in contact, keys = neighbour IDs).
* The same on 1, 2 and 4 ranks while atoms migrate (rerun of a drifting packing).
* `check N` against a second fix in `mode exact`: the measured max/mean |eps_V| are those
  computed here from the two fixes' dumps; in a smooth compression the tolerance rule keeps
  |eps_V| within 3 tol while it makes threshold updates.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import vorotrack
from _decks import GRANULAR_SETUP, RESTARTABLE_SETUP, read_restart_deck
from _lmp import read_dump, run_lmp

TOL = 1e-3          # large enough for a mix of approximate steps and threshold updates
R0 = 0.5            # r0 = radius (the fix's default)

# the granular packing of _decks with a drift on top of the thermal motion: atoms cross the
# sub-domain boundaries of a 2 x 1 x 1 (or 4 x 1 x 1) grid several times
DRIFT_DUMP = GRANULAR_SETUP + """
velocity all set 0.7 0.3 0.2 sum yes
fix nve all nve/sphere
dump d all custom 10 traj.dump id x y z radius
dump_modify d format float %.17g sort id
run 1500
"""
RERUN = GRANULAR_SETUP.replace("newton ${newton}", "newton ${newton}\nprocessors ${procs}") + """
fix vt all voronoi/track rule tolerance ${tol} check ${check}
thermo_style custom step f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[8] f_vt[15] f_vt[16] f_vt[17] f_vt[18] f_vt[19]
thermo_modify norm no format float %.17g
thermo 10
dump v all custom 10 vol.dump id f_vt[1] f_vt[2] f_vt[3] f_vt[7] f_vt[10]
dump_modify v format float %.17g sort id
rerun traj.dump dump x y z
"""
COUNTERS = ["f_vt[1]", "f_vt[2]", "f_vt[3]", "f_vt[4]", "f_vt[5]", "f_vt[7]", "f_vt[8]",
            "f_vt[15]", "f_vt[16]", "f_vt[19]"]


@pytest.fixture(scope="module")
def drift(tmp_path_factory):
    d = tmp_path_factory.mktemp("drift")
    run_lmp(DRIFT_DUMP, d, variables={"newton": "on"})
    return d / "traj.dump"


def _read_positions(path):
    """Snapshots of traj.dump: (step, box lengths, ids, positions) sorted by id."""
    lines = path.read_text().splitlines()
    out, k = [], 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step, n = int(lines[k + 1]), int(lines[k + 3])
            box = np.array([[float(v) for v in lines[k + 5 + a].split()[:2]] for a in range(3)])
            data = np.array([[float(v) for v in lines[k + 9 + r].split()] for r in range(n)])
            data = data[np.argsort(data[:, 0])]
            out.append((step, box[:, 1] - box[:, 0], data[:, 0].astype(np.int64), data[:, 1:4],
                        data[:, 4]))
            k += 9 + n
        else:
            k += 1
    return out


def _contact_rows(L, ids, x, radius):
    """Rows of every contact cell: r = d/2 for every j with |d| <= a_i + a_j (minimum image)."""
    keys, R, offsets = [], [], [0]
    for i in range(len(ids)):
        d = x - x[i]
        d -= L * np.round(d / L)
        dist2 = np.einsum("ij,ij->i", d, d)
        sel = (dist2 <= (radius + radius[i]) ** 2) & (np.arange(len(ids)) != i)
        keys.append(ids[sel])
        R.append(0.5 * d[sel])
        offsets.append(offsets[-1] + int(sel.sum()))
    return np.concatenate(keys), np.vstack(R), np.array(offsets)


def _rerun(tmp_path, traj, name, procs="1 1 1", np_=1, newton="on", tol=TOL, check=0):
    run_dir = tmp_path / name
    run_dir.mkdir()
    (run_dir / "traj.dump").write_bytes(traj.read_bytes())
    res = run_lmp(RERUN, run_dir, np_=np_, variables={"newton": newton, "procs": procs,
                                                      "tol": tol, "check": check})
    return res.thermo(), read_dump(run_dir / "vol.dump")


def test_tolerance_rule_matches_python_tracker(lammps_plugin, drift, tmp_path):
    thermo, snaps = _rerun(tmp_path, drift, "np1")
    frames = _read_positions(drift)
    assert len(frames) == len(snaps) == 151
    tracker = vorotrack.VolumeTracker(rule="tolerance", tol=TOL, r0=R0)
    seen = {0: 0, 1: 0, 2: 0, 3: 0}
    adapted = 0
    for (step, L, ids, x, radius), (s, cols, d) in zip(frames, snaps):
        assert step == s
        np.testing.assert_array_equal(d[:, 0], ids)
        keys, R, offsets = _contact_rows(L, ids, x, radius)
        V = tracker.step(keys, R, offsets, cell_ids=ids, step_number=step)
        ev = tracker.last_evaluations
        thr = tracker.last_update_threshold
        vol, status, nrows, ev_l, thr_l = d[:, 1], d[:, 2], d[:, 3], d[:, 4], d[:, 5]
        np.testing.assert_array_equal(nrows, np.diff(offsets), err_msg=f"step {step}: rows")
        np.testing.assert_array_equal(ev_l, ev, err_msg=f"step {step}: evaluation codes")
        bounded = np.isfinite(V)
        np.testing.assert_array_equal(status == 0, bounded, err_msg=f"step {step}: status")
        assert np.all(vol[~bounded] == 0.0)          # the fix's `unbounded zero` policy
        np.testing.assert_allclose(vol[bounded], V[bounded], rtol=1e-10, atol=0,
                                   err_msg=f"step {step}: volumes")
        # column 10: the cell's threshold Delta, > 0 for every tracked cell
        assert np.all(thr_l > 0), f"step {step}"
        np.testing.assert_allclose(thr_l, thr, rtol=1e-10, atol=0, err_msg=f"step {step}: Delta")
        start = R0 * math.sqrt(TOL)
        fresh = (ev == 1) | (ev == 2)
        np.testing.assert_allclose(thr_l[fresh], start, rtol=1e-14)   # reset at contact changes
        adapted += int(np.sum((ev == 3) & (np.abs(thr_l / start - 1) > 1e-6)))
        for code in seen:
            seen[code] += int(np.sum(ev == code))
    # the run exercised every path: approximate steps, threshold updates (with adapted
    # thresholds), contact changes
    assert all(v > 0 for v in seen.values()), seen
    assert adapted > 0
    last = thermo[-1]
    counters = tracker.counters
    assert last["f_vt[4]"] == counters["threshold"] == seen[3]
    assert last["f_vt[3]"] == counters["contact_change"] == seen[2]
    assert last["f_vt[7]"] == counters["approximate"] == seen[0]


def test_tolerance_rule_same_on_any_rank_count(lammps_plugin, drift, tmp_path):
    """Atoms migrate between sub-domains: the thresholds Delta travel with the cell state."""
    runs = {
        "np1": _rerun(tmp_path, drift, "np1"),
        "np2": _rerun(tmp_path, drift, "np2", procs="2 1 1", np_=2),
        "np2_off": _rerun(tmp_path, drift, "np2_off", procs="2 1 1", np_=2, newton="off"),
        "np4": _rerun(tmp_path, drift, "np4", procs="4 1 1", np_=4),
    }
    ref_thermo, ref_snaps = runs["np1"]
    assert ref_thermo[-1]["f_vt[2]"] == 256, "migration must not create new cells"
    assert ref_thermo[-1]["f_vt[4]"] > 0
    for name, (thermo, snaps) in runs.items():
        assert thermo[-1]["f_vt[2]"] == 256, name
        for t0, t1 in zip(ref_thermo, thermo):
            for c in COUNTERS:
                assert t0[c] == t1[c], f"{name}: counter {c} at step {t0['Step']}"
        for (s0, _, d0), (s1, _, d1) in zip(ref_snaps, snaps):
            assert s0 == s1
            np.testing.assert_array_equal(d0[:, [0, 2, 3, 4]], d1[:, [0, 2, 3, 4]],
                                          err_msg=f"{name} step {s0}")
            for col in (1, 5):   # volume, Delta
                rel = np.abs(d1[:, col] - d0[:, col]) / np.maximum(np.abs(d0[:, col]), 1e-300)
                assert rel.max() < 1e-12, f"{name}: step {s0} column {col} differs by {rel.max():.2e}"


def test_paper_rule_threshold_column(lammps_plugin, drift, tmp_path):
    run_dir = tmp_path / "paper"
    run_dir.mkdir()
    (run_dir / "traj.dump").write_bytes(drift.read_bytes())
    deck = RERUN.replace("rule tolerance ${tol}", "epsilon 2e-3")
    run_lmp(deck, run_dir, variables={"newton": "on", "procs": "1 1 1", "check": 0})
    for step, cols, d in read_dump(run_dir / "vol.dump"):
        assert np.all(d[:, 5] == 2e-3 * R0), step     # epsilon * r0, r0 = radius


# ----------------------------------------------------------------------------- check N

# 5 x 5 x 4 spheres (d = 1 mm) on a jittered lattice of spacing 0.98 mm in a square die of
# six plane regions, the upper one moving down: every contact cell is bounded, the cells
# are compressed smoothly (the rows move ~1e-5 r0 per step) and few contacts change
SQUARE_DIE = """
units        si
atom_style   sphere
atom_modify  map array
boundary     f f f
newton       on
comm_modify  vel yes
region       box block -2.6e-3 2.6e-3 -2.6e-3 2.6e-3 -1e-4 8e-3 units box
create_box   1 box
lattice      custom 0.98e-3 a1 1 0 0 a2 0 1 0 a3 0 0 1 basis 0 0 0 origin 0 0 0.5
region       fill block -2.45e-3 2.45e-3 -2.45e-3 2.45e-3 0 3.92e-3 units box
create_atoms 1 region fill
displace_atoms all random 5e-6 5e-6 5e-6 77 units box
set          type 1 diameter 1.0e-3
set          type 1 density 1450
pair_style   granular
pair_coeff   * * hooke 1.0e5 0.3723 tangential linear_history 1.0 1.0 0.5 damping coeff_restitution
neighbor     0.1e-3 bin
neigh_modify delay 0 every 1 check yes
variable     wm string "granular hooke 1.0e5 0.3723 tangential linear_history 1.0 1.0 0.1 damping coeff_restitution"
variable     h equal 2.45e-3
region       wxlo plane -${h} 0 0  1 0 0 units box
region       wxhi plane  ${h} 0 0 -1 0 0 units box
region       wylo plane 0 -${h} 0  0 1 0 units box
region       wyhi plane 0  ${h} 0  0 -1 0 units box
region       floor plane 0 0 0 0 0 1 units box
variable     dzp equal -${speed}*time
region       punch plane 0 0 3.92e-3 0 0 -1 move NULL NULL v_dzp units box
fix          w1 all wall/gran/region ${wm} region wxlo
fix          w2 all wall/gran/region ${wm} region wxhi
fix          w3 all wall/gran/region ${wm} region wylo
fix          w4 all wall/gran/region ${wm} region wyhi
fix          w5 all wall/gran/region ${wm} region floor
fix          w6 all wall/gran/region ${wm} region punch
timestep     1.38e-8
fix          nve  all nve/sphere
fix          vt all voronoi/track ${rule} check ${check} wall region wxlo wall region wxhi &
             wall region wylo wall region wyhi wall region floor wall region punch
fix          ex all voronoi/track mode exact wall region wxlo wall region wxhi &
             wall region wylo wall region wyhi wall region floor wall region punch
thermo_style custom step f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[8] f_vt[17] f_vt[18] f_vt[19] f_vt[20] f_vt[21] f_vt[22] f_ex[8]
thermo_modify format float %.17g norm no
thermo       ${steps}
dump         d all custom ${dumpevery} cmp.dump id f_vt[1] f_vt[2] f_vt[7] f_vt[10] f_ex[1] f_ex[2] radius
dump_modify  d format float %.17g sort id
run          ${steps}
"""


def _square_die(tmp_path, rule, check, steps=2000, speed=0.5):
    res = run_lmp(SQUARE_DIE, tmp_path, variables={"rule": rule, "check": check, "steps": steps,
                                                   "speed": speed, "dumpevery": check or steps})
    return res.thermo()[-1], read_dump(tmp_path / "cmp.dump")


@pytest.mark.parametrize("tol", [1e-5, 1e-6])
def test_check_measures_error_against_mode_exact(lammps_plugin, tmp_path, tol):
    last, snaps = _square_die(tmp_path, f"rule tolerance {tol}", check=20)
    assert last["f_ex[8]"] == 0                   # every cell is bounded throughout
    # the errors the check must have seen, from the two fixes' dumps at the check steps
    errors, compact, checked = [], [], 0
    for step, cols, d in snaps:
        va, sa, ev, thr, ve, se, a = (d[:, k] for k in range(1, 8))
        ok = (sa == 0) & (se == 0) & (ve > 0)
        rel = np.where(ev == 0, np.abs(va - ve) / ve, 0.0)[ok]
        small = (ve <= 5 * 4 / 3 * np.pi * a ** 3)[ok]
        errors.extend(rel)
        compact.extend(rel[small])
        checked += int(ok.sum())
        assert np.all(thr > 0), step
    errors, compact = np.array(errors), np.array(compact)
    assert last["f_vt[19]"] == checked == len(errors) and checked > 1000
    assert last["f_vt[22]"] == len(compact) > 0
    assert last["f_vt[17]"] == pytest.approx(errors.max(), rel=1e-9)
    assert last["f_vt[18]"] == pytest.approx(errors.mean(), rel=1e-9)
    assert last["f_vt[20]"] == pytest.approx(compact.max(), rel=1e-9)
    assert last["f_vt[21]"] == pytest.approx(compact.mean(), rel=1e-9)
    # the rule works: threshold updates happen, the error stays near tol
    assert last["f_vt[4]"] > 0
    assert errors.max() > 0
    assert last["f_vt[17]"] <= 3 * tol, f"max |eps_V| = {last['f_vt[17]']:.3g} for tol {tol:g}"


def test_check_does_not_change_the_tracker(lammps_plugin, tmp_path):
    """check is a measurement: counters and volumes are those of a run without it."""
    a_last, a = _square_die(tmp_path / "with", "rule tolerance 1e-5", check=10, steps=500)
    b_last, b = _square_die(tmp_path / "without", "rule tolerance 1e-5", check=0, steps=500)
    for k in ("f_vt[1]", "f_vt[2]", "f_vt[3]", "f_vt[4]", "f_vt[5]", "f_vt[7]"):
        assert a_last[k] == b_last[k], k
    assert a_last["f_vt[19]"] > 0 and b_last["f_vt[19]"] == 0 and b_last["f_vt[17]"] == 0
    assert a[-1][0] == b[-1][0] == 500
    np.testing.assert_array_equal(a[-1][2], b[-1][2])


# ----------------------------------------------------------------------------- restart

RESTART_FIX = """
fix nve all nve/sphere
fix vt all voronoi/track rule tolerance 1e-4 check 25
thermo_style custom step f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[16] f_vt[17] f_vt[18] f_vt[19] f_vt[20] f_vt[21] f_vt[22]
thermo_modify norm no format float %.17g
thermo 100
"""
RESTART_DUMP = """
dump v all custom ${every} vol.dump id f_vt[1] f_vt[2] f_vt[7] f_vt[10]
dump_modify v format float %.17g sort id first yes
"""
RESTART_COUNTERS = ["f_vt[1]", "f_vt[2]", "f_vt[3]", "f_vt[4]", "f_vt[5]", "f_vt[7]", "f_vt[16]",
                    "f_vt[19]", "f_vt[22]"]


@pytest.mark.parametrize("np_", [1, 2])
def test_tolerance_rule_restart_continues(lammps_plugin, tmp_path, np_):
    continuous = RESTARTABLE_SETUP + RESTART_FIX + RESTART_DUMP + "run 600\n"
    first = RESTARTABLE_SETUP + RESTART_FIX + "run 300\nwrite_restart half.restart\n"
    second = read_restart_deck("half.restart") + RESTART_FIX + RESTART_DUMP + "run 0\nrun 300\n"
    a = run_lmp(continuous, tmp_path / "a", np_=np_, variables={"newton": "on", "every": 600})
    b = run_lmp(first, tmp_path / "b", np_=np_, variables={"newton": "on"})
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "half.restart").write_bytes((tmp_path / "b" / "half.restart").read_bytes())
    c = run_lmp(second, tmp_path / "c", np_=3 - np_, variables={"every": 300})
    ta, tb, tc = a.thermo(), b.thermo(), c.thermo()
    at_restart = tb[-1]
    assert at_restart["Step"] == 300 and at_restart["f_vt[4]"] > 0 and at_restart["f_vt[19]"] > 0
    for row in (r for r in tc if r["Step"] == 300):
        for k in RESTART_COUNTERS + ["f_vt[17]", "f_vt[20]"]:
            assert row[k] == at_restart[k], f"{k}: {row[k]} after restart, {at_restart[k]} before"
    end_a = [r for r in ta if r["Step"] == 600][-1]
    end_c = [r for r in tc if r["Step"] == 600][-1]
    assert end_c["f_vt[2]"] == 256, "the restart must not re-create cells"
    for k in RESTART_COUNTERS:
        assert end_a[k] == end_c[k], f"{k}: continuous {end_a[k]}, restarted {end_c[k]}"
    # (after a restart LAMMPS re-orders neighbours: the trajectories and the measured errors
    # agree to rounding only)
    for k in ("f_vt[17]", "f_vt[18]", "f_vt[20]", "f_vt[21]"):
        assert end_c[k] == pytest.approx(end_a[k], rel=1e-6), k
    va = read_dump(tmp_path / "a" / "vol.dump")[-1][2]
    vc = read_dump(tmp_path / "c" / "vol.dump")[-1][2]
    np.testing.assert_array_equal(va[:, [0, 2, 3]], vc[:, [0, 2, 3]])
    ok = va[:, 2] == 0
    assert np.max(np.abs(va[ok, 1] - vc[ok, 1]) / va[ok, 1]) < 1e-9
    # the thresholds Delta came through the restart file
    assert np.all(va[:, 4] > 0)
    assert np.max(np.abs(va[:, 4] - vc[:, 4]) / va[:, 4]) < 1e-9
    assert len(np.unique(np.round(va[:, 4] / (0.5 * 1e-2), 12))) > 1   # adapted, not all r0 sqrt(tol)


# ----------------------------------------------------------------------------- restart format 1

FORMAT1_SETUP = RESTARTABLE_SETUP.replace("${newton}", "on").replace("block 0 4 0 4 0 4",
                                                                 "block 0 3 0 3 0 3")
FORMAT1_FIX = """
fix nve all nve/sphere
fix vt all voronoi/track epsilon 1e-3
thermo_style custom step f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[16]
thermo_modify norm no format float %.17g
thermo 100
"""
# what data/make_format1_restart.py ran with the plugin of commit f23a5e9
FORMAT1_FIRST_HALF = FORMAT1_SETUP + FORMAT1_FIX + "run 100\nwrite_restart format1_half.restart\n"
FORMAT1_COUNTERS = ["f_vt[1]", "f_vt[2]", "f_vt[3]", "f_vt[4]", "f_vt[5]", "f_vt[7]", "f_vt[16]"]


def _format1_restart() -> bytes:
    """The fixture data/format1_half.restart.gz (made by data/make_format1_restart.py)."""
    import gzip
    from pathlib import Path
    return gzip.decompress((Path(__file__).parent / "data" / "format1_half.restart.gz").read_bytes())


@pytest.mark.parametrize("np_", [1, 2])
def test_reads_format1_restart(lammps_plugin, tmp_path, np_):
    """A restart file of the plugin before the tolerance rule (fix restart format 1, cell
    states without threshold) continues like the uninterrupted run of today's plugin."""
    raw = _format1_restart()
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "format1_half.restart").write_bytes(raw)
    dump = RESTART_DUMP.replace("${every}", "100")
    second = read_restart_deck("format1_half.restart") + FORMAT1_FIX + dump + "run 0\nrun 200\n"
    a = run_lmp(FORMAT1_SETUP + FORMAT1_FIX + dump + "run 300\n", tmp_path / "a")
    c = run_lmp(second, tmp_path / "c", np_=np_)
    # the same first half with today's plugin (restart format 2): the same atoms at step 100,
    # so the two restarted runs must agree bit for bit
    run_lmp(FORMAT1_FIRST_HALF, tmp_path / "d")
    d = run_lmp(second, tmp_path / "d", np_=np_)
    td = d.thermo()
    ta, tc = a.thermo(), c.thermo()
    assert len(tc) == len(td) and all(r1 == r2 for r1, r2 in zip(tc, td))
    np.testing.assert_array_equal(read_dump(tmp_path / "c" / "vol.dump")[-1][2][:, :4],
                                  read_dump(tmp_path / "d" / "vol.dump")[-1][2][:, :4])
    at100 = [r for r in ta if r["Step"] == 100][-1]
    for row in (r for r in tc if r["Step"] == 100):
        for k in FORMAT1_COUNTERS:
            assert row[k] == at100[k], f"{k}: {row[k]} after the format-1 restart, {at100[k]} at 100"
    end_a = [r for r in ta if r["Step"] == 300][-1]
    end_c = [r for r in tc if r["Step"] == 300][-1]
    assert end_a["f_vt[4]"] > at100["f_vt[4]"]           # threshold updates after the restart
    for k in FORMAT1_COUNTERS:
        assert end_a[k] == end_c[k], f"{k}: continuous {end_a[k]}, from format 1 {end_c[k]}"
    va = read_dump(tmp_path / "a" / "vol.dump")[-1][2]
    vc = read_dump(tmp_path / "c" / "vol.dump")[-1][2]
    np.testing.assert_array_equal(va[:, [0, 2, 3]], vc[:, [0, 2, 3]])
    ok = va[:, 2] == 0
    assert ok.sum() > 10
    # (the continuous run differs by rounding from the restarted ones: LAMMPS re-orders the
    # neighbours at a restart and the packing is still moving fast)
    assert np.max(np.abs(va[ok, 1] - vc[ok, 1]) / va[ok, 1]) < 1e-6


def test_format1_restart_with_rule_tolerance(lammps_plugin, tmp_path):
    """Cells restored without a threshold start the tolerance rule from r0 sqrt(tol)."""
    raw = _format1_restart()
    (tmp_path / "format1_half.restart").write_bytes(raw)
    deck = read_restart_deck("format1_half.restart") + """
fix nve all nve/sphere
fix vt all voronoi/track rule tolerance 1e-4
thermo_style custom step f_vt[2] f_vt[7] f_vt[16]
thermo_modify norm no
dump v all custom 1 vol.dump id f_vt[7] f_vt[10]
dump_modify v sort id
run 0
"""
    res = run_lmp(deck, tmp_path)
    th = res.thermo()[-1]
    n = int(th["f_vt[2]"])
    assert n > 50 and th["f_vt[16]"] == 101      # restored cells and counters, step not recounted
    step, cols, d = read_dump(tmp_path / "vol.dump")[-1]
    assert step == 100 and np.all(d[:, 1] == 0)   # approximate: no update because of the restart
    np.testing.assert_allclose(d[:, 2], 0.5 * math.sqrt(1e-4), rtol=1e-14)
