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
  that comes to cut the cell is taken into the tracked rows (a contact change) once it
  clears the cell by less than the keep bound (certificate_keep_margin b), at the latest at
  the first step its plane cuts the cell (its certificate fails there), so the cell's
  volume stays exact (ParticleCells on the dumped positions) at every step.
"""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack
from _decks import GRANULAR_SETUP, NO_FORCES, sphere_box
from _geometry import cell_vertices, keep_bound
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
# then its plane comes close and cuts the cell (after about 390 steps).  Its plane moves
# about 1.5e-3 per step, less than the keep bound (2 sqrt(3) eps r0 = 1.7e-3).
TRACER_STEPS = 420
TRACER_EPSILON = 1e-3
TRACER = sphere_box("0 6 0 6 0 6", lattice="sc 1.0") + """
create_atoms 1 box
displace_atoms all random 0.02 0.02 0.02 6464 units box
create_atoms 1 single 5.25 3.3 3.2 units box
set type 1 diameter 1.0
""" + NO_FORCES + f"""
neighbor 0.3 bin
comm_modify cutoff 2.9
timestep 0.01
group tracer id 217
fix mv tracer move linear -0.25 0.0 0.0 units box
fix vt all voronoi/track epsilon {TRACER_EPSILON} neighbors cutoff 2.2
dump d all custom 1 vt.dump id x y z f_vt[1] f_vt[7] f_vt[8]
dump_modify d format float %.17g sort id
run {TRACER_STEPS}
"""


def _clearance(x, a, t, box):
    """How far the plane of particle t (equal radii: the bisector) lies beyond the cell of a
    among the other particles: h_t - max over the cell's vertices v of n_t . v (< 0: it
    cuts), from ParticleCells' rows of that cell and vertices enumerated here."""
    others = np.delete(x, t, axis=0)
    c = a if a < t else a - 1
    cells = vorotrack.ParticleCells(others, 0.5, box=vorotrack.Box(box), radical=False, faces=False,
                                    derivatives=False, rows=True, cutoff=2.2)
    R = cells.rows.cell(c)[0]
    length = np.linalg.norm(R, axis=1)
    v = cell_vertices(R / length[:, None], length, cells.max_vertex_distance[c])
    d = x[t] - x[a]
    d -= box * np.round(d / box)
    return np.linalg.norm(d) / 2 - (v @ (d / np.linalg.norm(d))).max()


def test_a_candidate_is_taken_in_when_it_comes_to_cut(lammps_plugin, tmp_path):
    run_lmp(TRACER, tmp_path)
    frames = read_dump(tmp_path / "vt.dump")
    assert len(frames) == TRACER_STEPS + 1
    x0 = frames[0][2][:, 1:4]
    a = int(np.argmin(np.linalg.norm(x0 - 3.0, axis=1)))
    first_exact = first_cut = None
    for step, _, d in frames:
        x, V, ev, rho = d[:, 1:4], d[:, 4], d[:, 5], d[:, 6]
        assert d[216, 0] == 217
        dist = np.linalg.norm(x[216] - x[a])
        ref = vorotrack.ParticleCells(x, 0.5, box=vorotrack.Box(6.0), radical=False, faces=False,
                                      derivatives=False).volumes
        # A's rows are at rest until the tracer is one of them: its volume is exact throughout
        assert abs(V[a] - ref[a]) <= 1e-10 * ref[a], f"step {step}: {V[a]} != {ref[a]}"
        if first_exact is not None and first_cut is not None:
            continue
        clearance = _clearance(x, a, 216, 6.0)
        if first_cut is None and clearance < 0.0:
            first_cut = step
        if step > 0 and first_exact is None and ev[a] != 0:
            first_exact = (step, ev[a], dist, clearance, rho[a])
        if step > 0 and first_exact is None:
            # crossing the cutoff sphere (|d| = 2.2) far from the cell is no contact change
            assert ev[a] == 0, f"step {step}: evaluation {ev[a]} at |d| = {dist:.3f}"
    assert first_cut is not None, "the tracer's plane cuts A's cell by the end"
    assert first_exact is not None, "A is updated exactly when the tracer comes to cut"
    step, code, dist, clearance, rho = first_exact
    assert code == 2, "a contact change: the tracer joins the tracked rows"
    assert dist < 2.2 - 0.1, "not at the cutoff sphere"
    assert step <= first_cut, f"taken in at step {step}, after its plane cut the cell at step {first_cut}"
    assert clearance < keep_bound(TRACER_EPSILON, 0.5, rho), "taken in only once within the keep bound"
