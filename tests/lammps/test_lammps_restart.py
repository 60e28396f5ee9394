"""write_restart / read_restart carries the tracker state and the counters (and in cutoff mode
each cell's certificates, so its selection of rows): the restarted run makes no exact update
because of the restart and ends where the continuous run ends."""
from __future__ import annotations

import numpy as np
import pytest

from _decks import RESTARTABLE_SETUP, read_restart_deck
from _lmp import read_dump, run_lmp

FIX = """
fix nve all nve/sphere
${comm}
fix vt all voronoi/track epsilon 1e-3 ${nbr}
thermo_style custom step f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[10] f_vt[11] f_vt[16]
thermo_modify norm no format float %.17g
thermo 100
"""
DUMP = """
dump v all custom 600 vol.dump id f_vt[1] f_vt[2] f_vt[5] f_vt[6] xu yu zu
dump_modify v format float %.17g sort id first yes
"""
# a cell's relative volume change per unit move of the atoms (cells of size ~1: a face
# moved by dx changes the volume by about its area dx; with a factor 3 of margin)
VOLUME_PER_MOVE = 10.0
# face areas are those of the last exact update: where the trajectories differ by rounding a
# threshold update can fall one step apart (cutoff mode: one cell, 1e-6 relative)
AREA_RTOL = {"contact": 1e-6, "cutoff": 1e-5}
NEIGHBORS = {"contact": ("", ""), "cutoff": ("neighbors cutoff 1.8", "comm_modify cutoff 2.5")}


def decks(neighbors):
    """The continuous run, its first half (ending in a restart file) and the second half."""
    nbr, comm = NEIGHBORS[neighbors]
    fix = FIX.replace("${nbr}", nbr).replace("${comm}", comm)
    return (RESTARTABLE_SETUP + fix + DUMP + "run 600\n",
            RESTARTABLE_SETUP + fix + "run 300\nwrite_restart half.restart\n",
            read_restart_deck("half.restart") + fix + DUMP.replace("600 vol.dump", "300 vol.dump") + "run 0\nrun 300\n")


COUNTERS = ["f_vt[1]", "f_vt[2]", "f_vt[3]", "f_vt[4]", "f_vt[5]", "f_vt[7]", "f_vt[16]"]


@pytest.mark.parametrize("neighbors", list(NEIGHBORS))
@pytest.mark.parametrize("np_", [1, 2])
def test_restart_carries_state_and_counters(lammps_plugin, tmp_path, np_, neighbors):
    CONTINUOUS, FIRST_HALF, SECOND_HALF = decks(neighbors)
    a = run_lmp(CONTINUOUS, tmp_path / "a", np_=np_, variables={"newton": "on"})
    b = run_lmp(FIRST_HALF, tmp_path / "b", np_=np_, variables={"newton": "on"})
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "half.restart").write_bytes((tmp_path / "b" / "half.restart").read_bytes())
    # restart on the other rank count: the per-atom state is redistributed
    c = run_lmp(SECOND_HALF, tmp_path / "c", np_=3 - np_)
    ta, tb, tc = a.thermo(), b.thermo(), c.thermo()
    at_restart = tb[-1]
    assert at_restart["Step"] == 300
    # `run 0` right after read_restart: the same counters as when the restart was written
    first = [r for r in tc if r["Step"] == 300]
    assert first, c.stdout[-2000:]
    for row in first:
        for k in COUNTERS:
            assert row[k] == at_restart[k], f"{k}: {row[k]} after restart, {at_restart[k]} before"
    # the cells were not re-created: no new-cell updates after the restart
    assert tc[-1]["f_vt[2]"] == 256 and ta[-1]["f_vt[2]"] == 256
    # and the continued run ends where the continuous one does
    end_a = [r for r in ta if r["Step"] == 600][-1]
    end_c = [r for r in tc if r["Step"] == 600][-1]
    for k in COUNTERS:
        assert end_a[k] == end_c[k], f"{k}: continuous {end_a[k]}, restarted {end_c[k]}"
    # (the trajectories differ by rounding after a restart, LAMMPS re-orders neighbours; the
    # mean |eps_Delta| is ill-conditioned where dV is tiny, so it agrees to 1e-3 only)
    assert abs(end_a["f_vt[11]"] - end_c["f_vt[11]"]) <= 1e-3 * end_a["f_vt[11]"]
    va = read_dump(tmp_path / "a" / "vol.dump")[-1][2]
    vc = read_dump(tmp_path / "c" / "vol.dump")[-1][2]
    assert np.array_equal(va[:, 0], vc[:, 0]) and np.array_equal(va[:, 2], vc[:, 2])
    ok = va[:, 1] > 0
    worst = np.max(np.abs(va[ok, 1] - vc[ok, 1]) / va[ok, 1])
    # the restarted trajectory differs by rounding grown over 300 steps; the volumes follow it
    # (in cutoff mode, 4e-9 relative at a drift of 8e-9: more rows than contacts)
    drift = np.abs(va[:, 5:8] - vc[:, 5:8]).max()
    assert drift < 1e-7, f"the trajectories differ by {drift:.3e}"
    bound = 1e-9 if neighbors == "contact" else VOLUME_PER_MOVE * drift
    assert worst < bound, f"volumes differ by {worst:.3e} relative at a drift of {drift:.3e}"
    # face areas (stored per atom, carried in the restart file) agree too
    assert np.allclose(va[:, 3], vc[:, 3], rtol=AREA_RTOL[neighbors], atol=0)
