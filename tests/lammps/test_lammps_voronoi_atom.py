"""fix voronoi/track (neighbors cutoff, mode exact) against LAMMPS's own compute voronoi/atom
in a periodic box: every volume within 1e-10 relative, the sum equal to the box volume."""
from __future__ import annotations

import numpy as np
import pytest

from _decks import DENSE_PACKING, PERIODIC_RANDOM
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


# neighbors cutoff D on a dense packing: D only sets how far LAMMPS provides neighbours
# (at D = 3 about 130 candidates per cell, more than the core's 128 rows); the core's cell
# search keeps the planes that cut.  Radical cells (polydisperse) against voronoi/atom with
# the radii (voro++'s container_poly).
@pytest.mark.parametrize("np_", [1, 2])
@pytest.mark.parametrize("radii", ["equal", "polydisperse"])
@pytest.mark.parametrize("cutoff", [3.0, 2.2])
def test_dense_packing_with_a_long_cutoff_matches_voronoi_atom(lammps_plugin, tmp_path, np_,
                                                                radii, cutoff):
    poly = radii == "polydisperse"
    variables = {"diameters": "set group all diameter v_d" if poly else "",
                 "ghost": f"{cutoff + 0.6}", "va": "radius v_r" if poly else "",
                 "vt": f"fix vt all voronoi/track neighbors cutoff {cutoff} mode exact"}
    res = run_lmp(DENSE_PACKING, tmp_path, np_=np_, variables=variables)
    (_, cols, d), = read_dump(tmp_path / "vt.dump")
    assert cols == ["id", "f_vt[1]", "c_va[1]", "f_vt[2]", "f_vt[3]", "f_vt[8]"]
    assert len(d) == 256
    ours, theirs, status, rows = d[:, 1], d[:, 2], d[:, 3], d[:, 4]
    assert np.all(status == 0), "every cell bounded and complete within the security radius"
    rel = np.abs(ours - theirs) / theirs
    assert rel.max() <= 1e-10, f"max relative difference {rel.max():.3e}"
    box = 256 / 1.1459
    assert abs(ours.sum() - box) / box < 1e-10
    # the cells are not all alike (the comparison can fail), and only cutting planes are
    # rows: far fewer than the ~4/3 pi D^3 n candidates
    assert theirs.std() / theirs.mean() > 0.02
    assert rows.max() < 0.5 * 4.0 / 3.0 * np.pi * cutoff ** 3 * 1.1459
    th = res.thermo()[-1]
    assert th["f_vt[1]"] == 256 and th["f_vt[6]"] == 256 and th["f_vt[12]"] == 0
