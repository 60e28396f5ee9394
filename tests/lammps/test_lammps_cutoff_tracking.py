"""Tracked true Voronoi cells (neighbors cutoff, mode approx) on a moving granular packing.

* `check N` in cutoff mode measures |eps_V| against the complete cell the cell search
  rebuilds from every candidate: its maximum over the checked steps equals the largest
  |V_tracked - V| / V over the same steps with V from `vorotrack.ParticleCells` on the dumped
  positions (an independent search over every periodic image), up to rounding.
* The tracking rule (README.md, "Tracking true Voronoi cells") keeps the tracked volumes
  near the true ones: at epsilon = 1e-3 the largest |eps_V| stays below 1e-4 (a face the
  tracked rows missed would err by the volume it cuts off; the threshold's own error is
  second order in eps r0), and most cell-steps are approximate.
* A candidate that crosses the cutoff sphere far from the cell causes no exact update; one
  that comes to cut the cell is taken into the tracked rows (a contact change) before its
  plane reaches the cell, so the cell's volume stays exact (ParticleCells on the dumped
  positions) at every step.
"""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack
from _decks import GRANULAR_SETUP, NO_FORCES, sphere_box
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


# A jittered simple-cubic lattice at rest and one tracer atom that moves straight towards
# atom A (at the site 3 3 3): it crosses A's cutoff sphere (|d| = 2.2) far from A's cell,
# then its plane comes close and cuts the cell.  Its plane moves 1.25e-3 per step, less than
# the rule's reach margin (2 sqrt(3) eps r0 = 1.7e-3), so the rule sees it coming.
TRACER = sphere_box("0 6 0 6 0 6", lattice="sc 1.0") + """
create_atoms 1 box
displace_atoms all random 0.02 0.02 0.02 6464 units box
create_atoms 1 single 5.25 3.3 3.2 units box
set type 1 diameter 1.0
""" + NO_FORCES + """
neighbor 0.3 bin
comm_modify cutoff 2.9
timestep 0.01
group tracer id 217
fix mv tracer move linear -0.25 0.0 0.0 units box
fix vt all voronoi/track epsilon 1e-3 neighbors cutoff 2.2
dump d all custom 1 vt.dump id x y z f_vt[1] f_vt[7] f_vt[8]
dump_modify d format float %.17g sort id
run 250
"""


def test_a_candidate_is_taken_in_before_it_cuts(lammps_plugin, tmp_path):
    run_lmp(TRACER, tmp_path)
    frames = read_dump(tmp_path / "vt.dump")
    assert len(frames) == 251
    x0 = frames[0][2][:, 1:4]
    a = int(np.argmin(np.linalg.norm(x0 - 3.0, axis=1)))
    first_exact = None
    for step, _, d in frames:
        x, V, ev, rho = d[:, 1:4], d[:, 4], d[:, 5], d[:, 6]
        assert d[216, 0] == 217
        dist = np.linalg.norm(x[216] - x[a])
        ref = vorotrack.ParticleCells(x, 0.5, box=vorotrack.Box(6.0), radical=False, faces=False,
                                      derivatives=False).volumes
        # A's rows are at rest until the tracer is one of them: its volume is exact throughout
        assert abs(V[a] - ref[a]) <= 1e-10 * ref[a], f"step {step}: {V[a]} != {ref[a]}"
        if step > 0 and first_exact is None and ev[a] != 0:
            first_exact = (step, ev[a], dist, rho[a])
        if step > 0 and first_exact is None:
            # crossing the cutoff sphere (|d| = 2.2) far from the cell is no contact change
            assert ev[a] == 0, f"step {step}: evaluation {ev[a]} at |d| = {dist:.3f}"
    assert first_exact is not None, "the tracer's plane cuts A's cell by the end"
    step, code, dist, rho = first_exact
    assert code == 2, "a contact change: the tracer joins the tracked rows"
    assert dist < 2.2 - 0.1, "not at the cutoff sphere"
    assert dist / 2 > rho, "taken in before its plane reaches the cell's farthest vertex"
