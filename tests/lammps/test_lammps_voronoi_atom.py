"""fix voronoi/track (neighbors cutoff, mode exact) against LAMMPS's own compute voronoi/atom
in a periodic box: every volume within 1e-10 relative, the sum equal to the box volume."""
from __future__ import annotations

import numpy as np
import pytest

from _decks import PERIODIC_RANDOM
from _lmp import read_dump, run_lmp


@pytest.mark.parametrize("np_,newton", [(1, "on"), (2, "off"), (2, "on")])
def test_matches_voronoi_atom(lammps_plugin, tmp_path, np_, newton):
    res = run_lmp(PERIODIC_RANDOM, tmp_path, np_=np_, variables={"newton": newton})
    (_, cols, d), = read_dump(tmp_path / "vt.dump")
    assert cols == ["id", "f_vt[1]", "c_va[1]", "f_vt[2]", "f_vt[3]", "f_vt[8]"]
    assert len(d) == 300
    ours, theirs, status = d[:, 1], d[:, 2], d[:, 3]
    assert np.all(status == 0), "every cell bounded and complete within the security radius"
    rel = np.abs(ours - theirs) / theirs
    assert rel.max() < 1e-10, f"max relative difference {rel.max():.3e}"
    box = 7.0 ** 3
    assert abs(ours.sum() - box) / box < 1e-10
    # the cell really is the Voronoi cell: its vertices lie within D/2 = 1.4
    assert d[:, 5].max() < 1.4
    th = res.thermo()[-1]
    assert th["f_vt[1]"] == 300 and th["f_vt[12]"] == 0 and th["f_vt[15]"] == 300
