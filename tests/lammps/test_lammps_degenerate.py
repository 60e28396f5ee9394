"""Degenerate particle input in fix voronoi/track, against independent references.

* Coincident atoms (two atoms at one position): neither gets a normal cell — status 4
  (invalid), volume NaN, evaluation -1, counted (global vector 13 and 23), one warning —
  and every other cell is the Voronoi cell of the configuration with the pair merged into
  one atom (`vorotrack.ParticleCells`), the sum of all of them the box.  Once the atoms
  separate, their cells are normal again.
* Centres on a wall: a particle whose centre lies on a region wall (a plane face of a block,
  a cylinder) keeps the wall's row in the untied form (SPEC section 3.6): its cell equals
  `ParticleCells` with the same wall (a non-periodic box face, a CylinderWall).
"""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack
from _decks import NO_FORCES, SC_LAYERS_ON_WALLS, sphere_box
from _lmp import read_dump, run_lmp

COINCIDENT = sphere_box("0 5 0 5 0 5") + """
create_atoms 1 single 2.5 2.5 2.5
create_atoms 1 single 2.5 2.5 2.5
create_atoms 1 random 100 5151 NULL overlap 0.7 maxtry 5000
set type 1 diameter 1.0
""" + NO_FORCES + """
comm_modify cutoff 3.7
fix vt all voronoi/track ${nbr} ${mode}
thermo_style custom step f_vt[13] f_vt[15] f_vt[23]
thermo_modify norm no
dump d all custom 1 vt.dump id x y z f_vt[1] f_vt[2] f_vt[7]
dump_modify d format float %.17g sort id
run 0
group moved id 2
displace_atoms moved move 0.3 0.1 -0.2 units box
run 1
"""


def _box_cells(x, **kw):
    return vorotrack.ParticleCells(x, 0.5, box=vorotrack.Box(5.0), radical=False, faces=False,
                                   derivatives=False, **kw).volumes


@pytest.mark.parametrize("np_", [1, 2])
@pytest.mark.parametrize("mode", ["mode exact", "mode approx"])
def test_coincident_atoms_are_invalid_and_counted(lammps_plugin, tmp_path, np_, mode):
    res = run_lmp(COINCIDENT, tmp_path, np_=np_,
                  variables={"nbr": "neighbors cutoff 3.0", "mode": mode})
    assert res.output.count("neighbour at the same position") == 1, "one warning"
    (s0, cols, d0), (_, _, d1) = read_dump(tmp_path / "vt.dump")
    ids, x, V, status, ev = d0[:, 0], d0[:, 1:4], d0[:, 4], d0[:, 5], d0[:, 6]
    pair = np.isin(ids, [1, 2])
    assert np.all(status[pair] == 4) and np.all(np.isnan(V[pair])) and np.all(ev[pair] == -1)
    assert np.all(status[~pair] == 0)
    # reference: the pair merged into one atom
    keep = ids != 2
    ref = _box_cells(x[keep])
    others = ~pair[keep]
    rel = np.abs(V[~pair] - ref[others]) / ref[others]
    assert rel.max() <= 1e-12, f"max relative difference {rel.max():.3e}"
    assert abs(V[~pair].sum() + ref[~others].sum() - 125.0) <= 1e-10
    th = res.thermo()
    assert th[0]["f_vt[23]"] == 2 and th[0]["f_vt[13]"] == 2 and th[0]["f_vt[15]"] == 100  # the pair is not evaluated
    # separated: every cell normal again, the true cells of the new configuration
    assert th[-1]["f_vt[23]"] == 0 and th[-1]["f_vt[13]"] == 2
    x1, V1, status1 = d1[:, 1:4], d1[:, 4], d1[:, 5]
    assert np.all(status1 == 0)
    ref1 = _box_cells(x1)
    assert (np.abs(V1 - ref1) / ref1).max() <= 1e-12


def test_coincident_atoms_in_contact_mode(lammps_plugin, tmp_path):
    res = run_lmp(COINCIDENT, tmp_path, variables={"nbr": "neighbors contact", "mode": "mode approx"})
    (_, _, d0), _ = read_dump(tmp_path / "vt.dump")
    pair = np.isin(d0[:, 0], [1, 2])
    assert np.all(d0[pair, 5] == 4) and np.all(np.isnan(d0[pair, 4]))
    assert np.all(d0[~pair, 5] != 4)
    assert res.thermo()[0]["f_vt[23]"] == 2


# a jittered simple-cubic lattice between two plane walls, with the bottom and top layers'
# centres exactly on the walls (jittered along the walls only)
ON_PLANE = SC_LAYERS_ON_WALLS + NO_FORCES + """
comm_modify cutoff 3.1
region slab block INF INF INF INF 0 5 side in units box
fix vt all voronoi/track neighbors cutoff 2.4 mode ${mode} wall region slab
dump d all custom 1 vt.dump id x y z f_vt[1] f_vt[2] f_vt[7] f_vt[9]
dump_modify d format float %.17g sort id
run 0
"""

# a jittered lattice inside a cylinder, and four particles with their centres on it
ON_CYLINDER = sphere_box("0 5 0 5 0 4", "f f p") + """
create_atoms 1 single 4.5 2.5 0.4
create_atoms 1 single 2.5 0.5 1.2
create_atoms 1 single 0.5 2.5 2.0
create_atoms 1 single 2.5 4.5 2.8
lattice sc 8.0
region inner cylinder z 2.5 2.5 1.9 INF INF units box
create_atoms 1 region inner
displace_atoms all random 0.05 0.05 0.05 8181 units box
set atom 1 x 4.5 y 2.5 z 0.4
set atom 2 x 2.5 y 0.5 z 1.2
set atom 3 x 0.5 y 2.5 z 2.0
set atom 4 x 2.5 y 4.5 z 2.8
set type 1 diameter 0.5
""" + NO_FORCES + """
comm_modify cutoff 2.0
region can cylinder z 2.5 2.5 2.0 INF INF side in units box
fix vt all voronoi/track neighbors cutoff 1.3 mode ${mode} wall region can
dump d all custom 1 vt.dump id x y z f_vt[1] f_vt[2] f_vt[7] f_vt[9]
dump_modify d format float %.17g sort id
run 0
"""


def _compare_on_wall(d, ref, on_wall, mode):
    ids, V, status, ev, nwall = d[:, 0], d[:, 4], d[:, 5], d[:, 6], d[:, 7]
    # compared: the cells certified complete within the security radius (every cell on a
    # wall, and most others; status 5 cells are bounds, not Voronoi cells)
    complete = status == 0
    assert np.all(complete[on_wall]) and complete.mean() > 0.6, f"{complete.mean():.2f} complete"
    # a wall through the centre (an untied row): evaluated as every cell, mode exact (5) or
    # tracked (1: a new cell at the first step)
    assert np.all(ev[on_wall] == (5 if mode == "exact" else 1)), ev[on_wall]
    assert np.all(nwall[on_wall] >= 1)
    rel = np.abs(V - ref)[complete] / ref[complete]
    assert rel.max() <= 1e-12, f"max relative difference {rel.max():.3e}"


@pytest.mark.parametrize("mode", ["exact", "approx"])
def test_centre_on_a_plane_wall(lammps_plugin, tmp_path, mode):
    run_lmp(ON_PLANE, tmp_path, variables={"mode": mode})
    (_, _, d), = read_dump(tmp_path / "vt.dump")
    box = vorotrack.Box.from_bounds((0, 0, 0), (5, 5, 5), periodic=(True, True, False))
    ref = vorotrack.ParticleCells(d[:, 1:4], 0.5, box=box, radical=False, faces=False,
                                  derivatives=False).volumes
    on_wall = (d[:, 3] == 0.0) | (d[:, 3] == 5.0)
    assert on_wall.sum() == 50
    _compare_on_wall(d, ref, on_wall, mode)
    # a cell cut by a wall through its centre is about half a lattice cell
    assert np.all((d[on_wall, 4] > 0.3) & (d[on_wall, 4] < 0.7))


@pytest.mark.parametrize("mode", ["exact", "approx"])
def test_centre_on_a_cylinder_wall(lammps_plugin, tmp_path, mode):
    run_lmp(ON_CYLINDER, tmp_path, variables={"mode": mode})
    (_, _, d), = read_dump(tmp_path / "vt.dump")
    box = vorotrack.Box.from_bounds((0, 0, 0), (5, 5, 4), periodic=(False, False, True))
    wall = vorotrack.CylinderWall(point=(2.5, 2.5, 0.0), direction=(0, 0, 1), radius=2.0)
    ref = vorotrack.ParticleCells(d[:, 1:4], 0.25, box=box, walls=[wall], radical=False,
                                  faces=False, derivatives=False).volumes
    _compare_on_wall(d, ref, d[:, 0] <= 4, mode)


# a cube obstacle (a 'side out' region) and a particle centre on one of its faces
ON_OBSTACLE = sphere_box("0 5 0 5 0 5") + """
region cube block 2 3 2 3 2 3 side out units box
create_atoms 1 single 2.0 2.5 2.5 units box
region away block 1.6 3.4 1.6 3.4 1.6 3.4 side out units box
create_atoms 1 random 110 6161 away overlap 0.6 maxtry 5000
set type 1 diameter 0.6
""" + NO_FORCES + """
comm_modify cutoff 3.4
fix vt all voronoi/track neighbors cutoff 2.8 mode exact wall region cube
dump d all custom 1 vt.dump id x y z f_vt[1] f_vt[2] f_vt[7] f_vt[9]
dump_modify d format float %.17g sort id
run 0
"""


def test_centre_on_the_surface_of_a_side_out_region(lammps_plugin, tmp_path):
    run_lmp(ON_OBSTACLE, tmp_path)
    (_, _, d), = read_dump(tmp_path / "vt.dump")
    assert d[0, 0] == 1 and d[0, 5] == 0 and d[0, 6] == 5 and d[0, 7] == 1
    # reference: the bisectors of every neighbour (minimum image) and the cube's face
    # x <= 2 through the centre, untied (SPEC section 3.6), by the core's exact volume
    x = d[:, 1:4]
    dd = x[1:] - x[0]
    dd -= 5.0 * np.round(dd / 5.0)
    R = np.vstack([0.5 * dd, [[1.0, 0.0, 0.0]]])
    f = np.concatenate([np.einsum("ij,ij->i", R[:-1], R[:-1]), [0.0]])
    ref = vorotrack.cell_volume(R, f)
    assert abs(d[0, 4] - ref) <= 1e-12 * ref, (d[0, 4], ref)
