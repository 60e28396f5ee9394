"""fix voronoi/track ... pressure over many steps: the forces on ghost atoms are gathered in a
buffer that the reverse communication empties as it sends them, so nothing of one step may
reach the next.  Reference: a fresh LAMMPS process (a new fix, nothing carried over) on the
configuration the run reached, on 1 and 2 ranks (two ranks: ghosts passed on through
several swaps)."""
from __future__ import annotations

import numpy as np
import pytest

from _lmp import read_dump, run_lmp
from test_lammps_pressure import K, PHI_C, deck

SAME_RTOL = 1e-12    # the same configuration, cells and rows evaluated twice: rounding only
STEPS = 30

# deck()'s settings for the periodic box, from the data file the run wrote
FRESH = """units lj
atom_style sphere
atom_modify map array
boundary p p p
newton on
pair_style zero 1.0
read_data end.data
pair_coeff * *
neighbor 0.1 bin
comm_modify cutoff 2.6
fix vt all voronoi/track neighbors cutoff 2.2 mode exact pressure {K} {phi_c}
"""

DUMP = """dump d all custom 1 {name} id x y z fx fy fz
dump_modify d format float %.17g sort id
run 0
undump d
"""


@pytest.mark.parametrize("np_", [1, 2])
def test_forces_after_many_steps_equal_those_of_a_fresh_process(lammps_plugin, tmp_path, np_):
    text = deck("periodic", "cutoff", mode="exact")
    # the particles move under the term alone (pair style zero), ghosts change each step
    text += f"fix move all nve/sphere\ntimestep 0.002\nrun {STEPS}\nwrite_data end.data\n"
    text += DUMP.format(name="run.dump")
    run_lmp(text, tmp_path, np_=np_)
    (_, _, moved), = read_dump(tmp_path / "run.dump")

    fresh = FRESH.format(K=K, phi_c=PHI_C)
    run_lmp(fresh + DUMP.format(name="fresh.dump"), tmp_path, np_=np_)
    (_, _, again), = read_dump(tmp_path / "fresh.dump")

    assert np.array_equal(moved[:, 0], again[:, 0])
    assert np.abs(moved[:, 1:4] - again[:, 1:4]).max() == 0.0
    displaced = np.abs(moved[:, 1:4] - np.round(moved[:, 1:4])).max()
    assert displaced > 0.0
    scale = np.abs(again[:, 4:7]).max()
    assert scale > 0.1
    assert np.abs(moved[:, 4:7] - again[:, 4:7]).max() <= SAME_RTOL * scale
