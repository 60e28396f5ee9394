"""A small die compaction (examples/lammps: the shipped bed, the die and lower punch as fix
wall/gran with `contacts`, the upper punch a moving plane region): walls enter the cells,
and `mode approx` stays within 1e-4 relative of `mode exact` at epsilon = 1e-3.

In contact mode (the paper's cells) a particle with only 4 to 6 contacts can have a huge,
nearly open cell (tens to thousands of particle volumes); such cells are strongly non-linear
in their rows and the linearisation error there reaches 1e-3 and more.  The 1e-4 bound is
checked on the cells of at most 5 particle volumes (the median error is about 4e-7)."""
from __future__ import annotations

import shutil

import numpy as np

from _lmp import EXAMPLES, read_dump, run_lmp

DECK = """
units si
atom_style sphere
atom_modify map array
boundary f f f
newton on
read_data die_bed.data
comm_modify vel yes
include die_contacts.lmp
timestep 1.38e-7
fix grav all gravity 9.81 vector 0 0 -1
fix nve all nve/sphere
variable zstart equal bound(all,zmax)+5e-4
variable z0 equal ${zstart}
variable t0 equal time
variable tstart equal ${t0}
variable dzp equal -0.5*(time-${tstart})
region punch plane 0 0 ${z0} 0 0 -1 move NULL NULL v_dzp units box
fix punch all wall/gran/region ${wallmodel} region punch contacts
fix ap all voronoi/track epsilon 1e-3 mode approx wall fix die wall fix floor wall region punch records approx.records
fix ex all voronoi/track mode exact wall fix die wall fix floor wall region punch
thermo_style custom step f_ap[1] f_ap[2] f_ap[3] f_ap[4] f_ap[5] f_ap[7] f_ap[8] f_ex[8]
thermo_modify norm no
thermo 4000
dump d all custom 2000 die.dump id z f_ap[1] f_ap[2] f_ap[9] f_ex[1] f_ex[2] f_ex[9] f_ex[6]
dump_modify d format float %.17g sort id
run 20000
"""


def test_die_compaction_walls_and_accuracy(lammps_plugin, tmp_path):
    for name in ("die_bed.data", "die_contacts.lmp"):
        shutil.copy(EXAMPLES / name, tmp_path / name)
    res = run_lmp(DECK, tmp_path, np_=1)
    snaps = read_dump(tmp_path / "die.dump")
    assert len(snaps) == 11
    vp = 4.0 / 3.0 * np.pi * 0.5e-3 ** 3
    worst = 0.0
    compared = 0
    errors = []
    for step, cols, d in snaps:
        va, sa, wa, ve, se, we, fwe = (d[:, k] for k in range(2, 9))
        # the same rows in both modes, walls included
        assert np.array_equal(wa, we)
        ok = (sa == 0) & (se == 0) & (ve <= 5.0 * vp)
        rel = np.abs(va[ok] - ve[ok]) / ve[ok]
        if rel.size:
            worst = max(worst, rel.max())
            compared += rel.size
            errors.extend(rel)
    assert compared > 500
    assert np.median(errors) < 1e-5
    assert worst < 1e-4, f"approx vs exact: max relative difference {worst:.3e}"
    step, cols, d = snaps[-1]
    wall_rows, status, wall_faces = d[:, 7], d[:, 6], d[:, 8]
    # walls enter the cells: cells next to die, floor and punch are bounded by them
    bounded_by_walls = (wall_rows > 0) & (status == 0)
    assert bounded_by_walls.sum() >= 40, f"only {bounded_by_walls.sum()} wall-bounded cells"
    assert (wall_faces[bounded_by_walls] > 0).all()
    assert wall_rows.max() >= 2
    # the top layer touches the moving punch: the highest particle has a wall row
    top = np.argmax(d[:, 1])
    assert wall_rows[top] >= 1
    # the compact is dense: most cells are bounded at the end
    assert (status == 0).sum() >= 80
    # threshold updates are written to the records file, one line each
    th = res.thermo()[-1]
    lines = [s for s in (tmp_path / "approx.records").read_text().splitlines()
             if s and not s.startswith("#")]
    assert len(lines) == th["f_ap[4]"] > 0
    rec = np.array([[float(v) for v in s.split()] for s in lines])
    assert np.all(np.diff(rec[:, 0]) >= 0)
    fin = np.isfinite(rec[:, 3])  # a threshold update may find the cell open (V = inf)
    assert fin.mean() > 0.99
    assert np.median(np.abs(rec[fin, 4] - rec[fin, 3]) / rec[fin, 3]) < 1e-5
