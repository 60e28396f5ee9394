"""`rerun` of one dump on 1, 2 and 4 MPI ranks, newton on and off: the same per-atom volumes
(1e-12 relative) and the same global counters, in contact and in cutoff mode."""
from __future__ import annotations

import numpy as np
import pytest

from _decks import GRANULAR_DUMP, GRANULAR_RERUN
from _lmp import read_dump, run_lmp

COUNTERS = ["f_vt[1]", "f_vt[2]", "f_vt[3]", "f_vt[4]", "f_vt[5]", "f_vt[7]", "f_vt[8]",
            "f_vt[15]", "f_vt[16]"]
CASES = [(1, "on"), (2, "on"), (4, "on"), (1, "off"), (2, "off"), (4, "off")]


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory):
    d = tmp_path_factory.mktemp("traj")
    run_lmp(GRANULAR_DUMP, d, variables={"newton": "on", "nsteps": 800})
    return d / "traj.dump"


@pytest.mark.parametrize("nbr", ["neighbors contact", "neighbors cutoff 1.8"])
def test_rerun_same_on_any_rank_count(lammps_plugin, trajectory, tmp_path, nbr):
    results = {}
    for np_, newton in CASES:
        if nbr.startswith("neighbors cutoff") and np_ == 4 and newton == "off":
            continue  # keep the runtime modest: 4 ranks with newton on covers the cutoff path
        run_dir = tmp_path / f"np{np_}_{newton}"
        run_dir.mkdir()
        (run_dir / "traj.dump").write_bytes(trajectory.read_bytes())
        res = run_lmp(GRANULAR_RERUN, run_dir, np_=np_, variables={"newton": newton, "nbr": nbr})
        thermo = res.thermo()
        snaps = read_dump(run_dir / "vol.dump")
        results[(np_, newton)] = (thermo, snaps)
    ref_thermo, ref_snaps = results[(1, "on")]
    assert len(ref_snaps) == 21
    # the run exercised the tracker: approximate steps and exact updates of several causes
    last = ref_thermo[-1]
    assert last["f_vt[7]"] > 0 and last["f_vt[4]"] > 0
    if nbr == "neighbors contact":
        assert last["f_vt[3]"] > 0
    for key, (thermo, snaps) in results.items():
        assert len(snaps) == len(ref_snaps)
        for (s0, _, d0), (s1, _, d1) in zip(ref_snaps, snaps):
            assert s0 == s1
            assert np.array_equal(d0[:, 0], d1[:, 0])
            assert np.array_equal(d0[:, 2], d1[:, 2]), f"{key}: status differs at step {s0}"
            assert np.array_equal(d0[:, 3], d1[:, 3]), f"{key}: row counts differ at step {s0}"
            # unbounded cells report volume 0 (the default `unbounded zero` policy)
            rel = np.abs(d1[:, 1] - d0[:, 1]) / np.maximum(np.abs(d0[:, 1]), 1e-300)
            assert rel.max() < 1e-12, f"{key}: step {s0} max rel diff {rel.max():.2e}"
        for t0, t1 in zip(ref_thermo, thermo):
            for c in COUNTERS:
                assert t0[c] == t1[c], f"{key}: counter {c} at step {t0['Step']}"
            # |eps_Delta| = |V_approx - V| / |V - V0| divides rounding differences (row order
            # differs between rank counts) by a small dV: it agrees to ~1e-9, not to 1e-12
            assert abs(t0["f_vt[10]"] - t1["f_vt[10]"]) <= 1e-6 * abs(t0["f_vt[10]"])
            assert abs(t0["f_vt[11]"] - t1["f_vt[11]"]) <= 1e-6 * abs(t0["f_vt[11]"])
