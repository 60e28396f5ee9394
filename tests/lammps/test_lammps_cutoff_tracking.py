"""Tracked true Voronoi cells (neighbors cutoff, mode approx) on a moving granular packing.

* `check N` in cutoff mode measures |eps_V| against the complete cell the cell search
  rebuilds from every candidate: its maximum over the checked steps equals the largest
  |V_tracked - V| / V over the same steps with V from `vorotrack.ParticleCells` on the dumped
  positions (an independent search over every periodic image), up to rounding.
* The tracking rule (README.md, "Tracking true Voronoi cells") keeps the tracked volumes
  near the true ones: at epsilon = 1e-3 the largest |eps_V| stays below 1e-4 (a face the
  tracked rows missed would err by the volume it cuts off; the threshold's own error is
  second order in eps r0), and most cell-steps are approximate.
"""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack
from _decks import GRANULAR_SETUP
from _lmp import read_dump, run_lmp

CHECK_EVERY = 20
DECK = GRANULAR_SETUP + f"""
comm_modify cutoff 2.7
fix nve all nve/sphere
fix vt all voronoi/track epsilon 1e-3 neighbors cutoff 2.0 check {CHECK_EVERY}
dump d all custom {CHECK_EVERY} vt.dump id x y z f_vt[1] f_vt[2] f_vt[7]
dump_modify d format float %.17g sort id
thermo_style custom step f_vt[1] f_vt[7] f_vt[17] f_vt[19] f_vt[24]
thermo_modify norm no format float %.17g
thermo {CHECK_EVERY}
run 200
"""
L = 4 * (4 / 1.56) ** (1 / 3)  # the fcc lattice's box (4 x 4 x 4 cells at density 1.56)


@pytest.mark.parametrize("np_", [1, 2])
def test_check_measures_against_the_complete_cell(lammps_plugin, tmp_path, np_):
    res = run_lmp(DECK, tmp_path, np_=np_, variables={"newton": "on"})
    frames = read_dump(tmp_path / "vt.dump")
    assert len(frames) == 11
    worst, checked = 0.0, 0
    for step, _, d in frames:
        x, V, status, ev = d[:, 1:4], d[:, 4], d[:, 5], d[:, 6]
        assert np.all(status == 0), f"step {step}"
        ref = vorotrack.ParticleCells(x, 0.5, box=vorotrack.Box(L), radical=False, faces=False,
                                      derivatives=False).volumes
        approx = ev == 0  # none at step 0 (the setup's check: every cell new, exact)
        checked += int(np.count_nonzero(status == 0))
        if approx.any():
            worst = max(worst, (np.abs(V - ref)[approx] / ref[approx]).max())
    th = res.thermo()[-1]
    assert th["f_vt[19]"] == checked, "every bounded cell of every check step"
    assert worst > 0.0, "tracked volumes differ from the exact ones (the check can see it)"
    assert th["f_vt[17]"] == pytest.approx(worst, rel=1e-6, abs=1e-14)
    assert worst < 1e-4, f"max |eps_V| {worst:.3e}"
    assert th["f_vt[7]"] > 0.5 * 256 * 200, "most cell-steps approximate"
    assert th["f_vt[24]"] >= 256, "every cell selected by the search at least once"
