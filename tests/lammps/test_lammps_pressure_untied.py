"""fix voronoi/track ... pressure: a cell in untied form that the tracker updated exactly at
this step takes its gradients (at fixed f and at fixed R) from that update, the tracker's
reference, instead of evaluating the cell a second time.  Reference: the same configuration
in `neighbors cutoff ... mode exact`, whose cells are published outside the tracker and get
their gradients from a second, separate evaluation of the same polyhedra."""
from __future__ import annotations

import numpy as np

from test_lammps_pressure import deck, forces
from vorotrack_lammps import GLOBAL_VECTOR

GV = dict(GLOBAL_VECTOR)
SAME_RTOL = 1e-12    # two evaluations of the same cells: rounding only
EVALUATION = 12      # the dump's column of f_vt[7] (evaluation: 1 new cell, 5 mode exact)


def test_untied_cell_forces_from_the_tracker_equal_a_second_evaluation(lammps_plugin, tmp_path):
    def run(mode):
        text = deck("plane-untied", "cutoff", mode=mode).replace(
            "thermo_style custom step pe", f"thermo_style custom step f_vt[{GV['untied']}] pe")
        res, data = forces(tmp_path / mode, text)
        return res.thermo()[-1], data

    tracked_thermo, tracked = run("approx")    # run 0: every cell new, updated exactly, tracked
    direct_thermo, direct = run("exact")
    assert tracked_thermo[f"f_vt[{GV['untied']}]"] >= 1 and direct_thermo[f"f_vt[{GV['untied']}]"] >= 1
    assert tracked[0, 0] == 1 and tracked[0, EVALUATION] == 1 and direct[0, EVALUATION] == 5
    assert tracked[0, 9] > 0, "atom 1's untied cell carries pressure"
    assert np.array_equal(tracked[:, 0], direct[:, 0])
    F_tracked, F_direct = tracked[:, 4:7], direct[:, 4:7]
    scale = np.abs(F_direct).max()
    assert scale > 0.1
    assert np.abs(F_tracked - F_direct).max() <= SAME_RTOL * scale
    assert np.abs(F_tracked[0] - F_direct[0]).max() <= SAME_RTOL * scale
