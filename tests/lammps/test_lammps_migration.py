"""Atoms that cross sub-domain boundaries on 2 ranks take their tracker state with them:
no "new cell" updates from migration."""
from __future__ import annotations

import pytest

from _lmp import run_lmp

DRIFT = """
units lj
atom_style sphere
atom_modify map array
boundary p p p
newton ${newton}
processors 2 1 1
lattice fcc 1.56
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 box
displace_atoms all random 0.04 0.04 0.04 4711 units box
set type 1 diameter 1.0
pair_style zero 1.2
pair_coeff * *
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
comm_modify cutoff 2.5
velocity all set 0.7 0.3 0.2
fix nve all nve/sphere
timestep 0.005
fix vt all voronoi/track epsilon 1e-3 ${nbr}
variable xs equal xcm(all,x)
thermo_style custom step v_xs f_vt[1] f_vt[2] f_vt[3] f_vt[4] f_vt[5] f_vt[7] f_vt[8] f_vt[15]
thermo_modify norm no
thermo 500
run 2000
"""


@pytest.mark.parametrize("newton,nbr", [("on", "neighbors contact"), ("off", "neighbors contact"),
                                        ("on", "neighbors cutoff 1.8")])
def test_migration_makes_no_new_cells(lammps_plugin, tmp_path, newton, nbr):
    res = run_lmp(DRIFT, tmp_path, np_=2, variables={"newton": newton, "nbr": nbr})
    th = res.thermo()
    first, last = th[0], th[-1]
    # every atom moved 7 lattice units along x, more than the box length 5.48: each one left
    # its sub-domain at least once
    assert last["Step"] == 2000
    assert first["f_vt[2]"] == 256
    assert last["f_vt[2]"] == 256, "migration must not create new cells"
    assert last["f_vt[3]"] == 0 and last["f_vt[4]"] == 0
    # a rigid drift moves no row: open (unbounded) cells stay open without recomputation,
    # so the only exact updates are the 256 first ones
    assert last["f_vt[5]"] == 0
    assert last["f_vt[1]"] == 256
    assert last["f_vt[7]"] == 256 * 2000
    assert last["f_vt[15]"] == 256
