"""Unequal and changing radii: radical (power) cells, compared with compute voronoi/atom's
radical tessellation (`radius v_r`) while fix adapt changes every diameter at every step."""
from __future__ import annotations

import numpy as np
import pytest

from _lmp import read_dump, run_lmp

DECK = """
units lj
atom_style sphere 1
boundary p p p
newton ${newton}
region box block 0 7 0 7 0 7
create_box 1 box
create_atoms 1 random 300 9127 NULL overlap 0.85 maxtry 5000
set type 1 diameter 1.0
variable g1 atom id%3==0
variable g2 atom id%3==1
variable g3 atom id%3==2
group g1 variable g1
group g2 variable g2
group g3 variable g3
variable d1 equal 0.75*(1+0.08*sin(0.7*step))
variable d2 equal 0.95*(1+0.08*sin(0.7*step+1))
variable d3 equal 1.15*(1+0.08*sin(0.7*step+2))
pair_style zero 1.0
pair_coeff * *
neighbor 0.3 bin
comm_modify cutoff 3.2
fix ad1 g1 adapt 1 atom diameter v_d1 reset no
fix ad2 g2 adapt 1 atom diameter v_d2 reset no
fix ad3 g3 adapt 1 atom diameter v_d3 reset no
fix vt all voronoi/track neighbors cutoff 2.6 mode ${mode} faces no
variable r atom radius
compute va all voronoi/atom radius v_r
thermo_style custom step f_vt[1] f_vt[4] f_vt[12] f_vt[14]
thermo_modify norm no
thermo 1
dump d all custom 1 radii.dump id radius f_vt[1] c_va[1] f_vt[2] f_vt[7] f_vt[8] f_vt[3]
dump_modify d format float %.17g sort id
run 2
"""


@pytest.mark.parametrize("np_,newton", [(1, "on"), (2, "on"), (2, "off")])
def test_radical_cells_follow_changing_radii(lammps_plugin, tmp_path, np_, newton):
    run_lmp(DECK, tmp_path, np_=np_, variables={"newton": newton, "mode": "exact"})
    snaps = read_dump(tmp_path / "radii.dump")
    assert len(snaps) == 3
    radii = [s[2][:, 1] for s in snaps]
    assert np.ptp(radii[0]) > 0.1, "the radii differ"
    assert np.abs(radii[-1] - radii[-2]).max() > 1e-3, "the radii changed at every step"
    for step, cols, d in snaps:
        ours, theirs, status = d[:, 2], d[:, 3], d[:, 4]
        assert np.all(status == 0), f"step {step}: status {np.unique(status)}"
        rel = np.abs(ours - theirs) / theirs
        assert rel.max() < 1e-10, f"step {step}: max relative difference {rel.max():.2e}"
        assert abs(ours.sum() - 343.0) < 1e-9 * 343.0


def test_tracked_radical_cells(lammps_plugin, tmp_path):
    # mode approx: the radii move the radical planes, the tracker follows within epsilon
    res = run_lmp(DECK, tmp_path, variables={"newton": "on", "mode": "approx"})
    snaps = read_dump(tmp_path / "radii.dump")
    ours, theirs = snaps[-1][2][:, 2], snaps[-1][2][:, 3]
    assert np.max(np.abs(ours - theirs) / theirs) < 1e-3
    th = res.thermo()[-1]
    assert th["f_vt[4]"] > 0  # threshold updates happened


UNTIED = """
units lj
atom_style sphere
boundary p p p
region box block 0 6 0 6 0 6
create_box 1 box
create_atoms 1 random 160 3301 NULL overlap 0.75 maxtry 5000
set type 1 diameter 1.0
variable small atom id%4==0
group small variable small
set group small diameter 0.5
create_atoms 1 single 3.0 3.0 3.0
create_atoms 1 single 3.5 3.0 3.0
set atom 161 diameter 2.2
set atom 162 diameter 0.4
pair_style zero 1.0
pair_coeff * *
neighbor 0.3 bin
comm_modify cutoff 3.6
fix vt all voronoi/track neighbors cutoff 3.0 mode exact faces no
compute vsum all reduce sum f_vt[1]
thermo_style custom step c_vsum f_vt[14] f_vt[12] f_vt[13]
thermo_modify norm no format float %.15g
dump d all custom 1 untied.dump id radius f_vt[1] f_vt[2] f_vt[7]
dump_modify d format float %.17g sort id
run 0
"""


def test_untied_radical_rows_still_tile_the_box(lammps_plugin, tmp_path):
    # atom 162 (radius 0.2) sits 0.5 from atom 161 (radius 1.1): lambda < 0, its centre is
    # outside its own power cell; the cell is computed with the untied rows (E48), in mode
    # exact as every cell (evaluation 5), and counted as a cell with an untied row
    res = run_lmp(UNTIED, tmp_path)
    (_, cols, d), = read_dump(tmp_path / "untied.dump")
    row = d[d[:, 0] == 162][0]
    assert row[4] == 5, "mode exact: the untied cell evaluated exactly as every cell"
    th = res.thermo()[-1]
    assert th["f_vt[14]"] >= 1 and th["f_vt[13]"] == 0
    # power cells tile space, whatever their centres: the volumes sum to the box volume
    assert abs(th["c_vsum"] - 216.0) < 1e-9 * 216.0
    assert np.all(np.isfinite(d[:, 2])) and np.all(d[:, 2] >= 0.0)
