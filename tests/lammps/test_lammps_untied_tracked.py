"""A wall through a particle centre (an untied row, SPEC section 3.6) is tracked, not
evaluated exactly every step: fix voronoi/track keeps such a cell in the tracker in its
untied form, V ~ V0 + G^R0 : dR + G^f0 . df (SPEC E21).

A jittered simple-cubic lattice between two plane walls, its bottom and top layers' centres
exactly on the walls, moves along the walls (no forces; velocities in x and y only, so the
centres stay on the walls).  Side by side: a tracked fix (rule tolerance TOL) and the same
fix in mode exact.  The cells on the walls get approximate evaluations (code 0) on most
steps, the untied counter counts them, and their tracked volumes match mode exact within
the rule's target TOL (with a margin: TOL is the rule's estimate of |eps_V|, not a hard
bound), as the tied cells do."""
from __future__ import annotations

import numpy as np
import pytest

from _decks import SC_LAYERS_ON_WALLS
from _lmp import read_dump, run_lmp

TOL = 1e-5        # the tolerance rule's target |eps_V|
MARGIN = 10.0     # the rule estimates |eps_V| to second order; allow this factor
STEPS = 40

DECK = SC_LAYERS_ON_WALLS + f"""
set type 1 density 1.0
velocity all create 0.005 5151 dist gaussian mom yes
velocity all set NULL NULL 0.0 units box
pair_style zero 1.0
pair_coeff * *
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
timestep 0.001
fix nve all nve/sphere
comm_modify cutoff 3.1
region slab block INF INF INF INF 0 5 side in units box
fix ta all voronoi/track neighbors cutoff 2.4 rule tolerance {TOL} wall region slab
fix te all voronoi/track neighbors cutoff 2.4 mode exact wall region slab
thermo_style custom step f_ta[1] f_ta[7] f_ta[14] f_te[14]
thermo_modify norm no format float %.17g
thermo 1
dump d all custom 1 vt.dump id z f_ta[1] f_ta[2] f_ta[7] f_ta[9] f_te[1] f_te[2] f_te[7]
dump_modify d format float %.17g sort id
run {STEPS}
"""


@pytest.mark.parametrize("np_", [1, 2])
def test_a_wall_through_a_centre_is_tracked(lammps_plugin, tmp_path, np_):
    res = run_lmp(DECK, tmp_path, np_=np_)
    frames = read_dump(tmp_path / "vt.dump")
    assert len(frames) == STEPS + 1
    approx_on_wall = exact_on_wall = 0
    worst_on_wall = worst_inside = 0.0
    for step, cols, d in frames:
        z, V, status, ev, nwall = d[:, 1], d[:, 2], d[:, 3], d[:, 4], d[:, 5]
        Ve, status_e, ev_e = d[:, 6], d[:, 7], d[:, 8]
        on_wall = (z == 0.0) | (z == 5.0)
        assert on_wall.sum() == 50, step  # the centres stay on the walls
        assert np.all(nwall[on_wall] >= 1)
        assert np.all(ev_e == 5)  # mode exact evaluates every cell
        ok = (status == 0) & (status_e == 0)
        assert np.all(ok[on_wall]), step
        rel = np.abs(V - Ve) / Ve
        worst_on_wall = max(worst_on_wall, rel[on_wall & ok].max())
        worst_inside = max(worst_inside, rel[~on_wall & ok].max())
        if step > 0:
            approx_on_wall += int(np.sum(ev[on_wall] == 0))
            exact_on_wall += int(np.sum(ev[on_wall] > 0))
    # tracked: most evaluations of the cells on the walls are approximate ...
    assert approx_on_wall > 2 * exact_on_wall, (approx_on_wall, exact_on_wall)
    # ... and within the rule's target (the first-order volume is not exact: nonzero error)
    assert 0.0 < worst_on_wall <= MARGIN * TOL, worst_on_wall
    assert worst_inside <= MARGIN * TOL, worst_inside
    th = res.thermo()[-1]
    # every step counts the 50 cells with an untied row, in both fixes
    assert th["f_ta[14]"] == 50 * (STEPS + 1) and th["f_te[14]"] == 50 * (STEPS + 1)
