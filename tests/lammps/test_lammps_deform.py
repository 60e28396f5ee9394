"""Which configuration a step's volumes belong to: the fix evaluates after the forces
(post_force), where owned atoms, ghost atoms and the box agree.

* A periodic box deformed every step by `fix deform ... remap x` (which moves the box and
  the owned atoms at the end of the step, before ghosts are communicated again): the
  `mode exact` volumes of step n equal `vorotrack.ParticleCells` on the configuration
  dumped at step n - 1 (without an integrator that is the configuration the step's forces
  see) to 1e-12, on 1 and 2 ranks, and sum to that box's volume.
* Without deformation, with an integrator: the volumes of step n are those of the positions
  dumped at step n.
"""
from __future__ import annotations

import numpy as np
import pytest

import vorotrack
from _decks import NO_FORCES, sphere_box
from _lmp import run_lmp

SETUP = sphere_box("0 6 0 6 0 6") + """
create_atoms 1 random 150 9151 NULL overlap 0.6 maxtry 2000
set type 1 diameter 1.0
""" + NO_FORCES + """
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
comm_modify cutoff 3.4
timestep 0.01
"""
TRACK = """
fix vt all voronoi/track neighbors cutoff 2.8 mode exact
dump d all custom 1 traj.dump id x y z f_vt[1] f_vt[2]
dump_modify d format float %.17g sort id
run 12
"""
# fix deform before fix voronoi/track: at the end of a step, the box and the owned atoms
# are already remapped when a later fix runs, the ghost atoms are not
DEFORM = SETUP + """
fix def all deform 1 x erate 0.05 y erate -0.03 z erate 0.02 remap x
""" + TRACK
MOVING = SETUP + """
velocity all create 0.2 4321 dist gaussian mom yes
fix nve all nve
""" + TRACK


def read_frames(path):
    """Every snapshot: (step, lo, hi, ids, positions, volume, status) sorted by id."""
    lines = path.read_text().splitlines()
    frames, k = [], 0
    while k < len(lines):
        if not lines[k].startswith("ITEM: TIMESTEP"):
            k += 1
            continue
        step, n = int(lines[k + 1]), int(lines[k + 3])
        bounds = np.array([[float(v) for v in lines[k + 5 + a].split()[:2]] for a in range(3)])
        data = np.array([[float(v) for v in lines[k + 9 + r].split()] for r in range(n)])
        data = data[np.argsort(data[:, 0])]
        frames.append((step, bounds[:, 0], bounds[:, 1], data[:, 0].astype(np.int64), data[:, 1:4],
                       data[:, 4], data[:, 5]))
        k += 9 + n
    return frames


def true_volumes(lo, hi, x):
    """The Voronoi cells of the configuration, computed independently of LAMMPS."""
    box = vorotrack.Box.from_bounds(lo, hi)
    return vorotrack.ParticleCells(x, 0.5, box=box, radical=False, faces=False,
                                   derivatives=False).volumes


@pytest.mark.parametrize("np_", [1, 2])
def test_deforming_box_volumes_belong_to_the_force_configuration(lammps_plugin, tmp_path, np_):
    run_lmp(DEFORM, tmp_path, np_=np_)
    frames = read_frames(tmp_path / "traj.dump")
    assert len(frames) == 13
    worst = 0.0
    for prev, now in zip(frames, frames[1:]):
        step, lo, hi, _, _, V, status = now
        assert np.all(status == 0), f"step {step}: every cell bounded and complete"
        ref = true_volumes(prev[1], prev[2], prev[4])
        rel = np.abs(V - ref) / ref
        worst = max(worst, rel.max())
        assert rel.max() <= 1e-12, f"step {step}: max relative difference {rel.max():.3e}"
        box_volume = np.prod(prev[2] - prev[1])
        assert abs(V.sum() - box_volume) <= 1e-12 * box_volume
        # the comparison can tell the configurations apart: one step of the deformation
        # changes the cells by far more than the tolerance
        other = true_volumes(lo, hi, now[4])
        assert np.abs(V - other).max() / ref.min() > 1e-5
    assert worst <= 1e-12


@pytest.mark.parametrize("np_", [1, 2])
def test_moving_atoms_volumes_belong_to_the_dumped_positions(lammps_plugin, tmp_path, np_):
    run_lmp(MOVING, tmp_path, np_=np_)
    frames = read_frames(tmp_path / "traj.dump")
    assert len(frames) == 13
    for step, lo, hi, _, x, V, status in frames:
        assert np.all(status == 0)
        ref = true_volumes(lo, hi, x)
        rel = np.abs(V - ref) / ref
        assert rel.max() <= 1e-12, f"step {step}: max relative difference {rel.max():.3e}"


MINIMIZE = sphere_box("0 6 0 6 0 6") + """
create_atoms 1 random 200 9151 NULL overlap 0.5 maxtry 2000
set type 1 diameter 1.0
pair_style soft 1.0
pair_coeff * * 10.0
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
comm_modify cutoff 3.1
fix vt all voronoi/track neighbors cutoff 2.4 mode exact
write_dump all custom start.dump id x y z f_vt[1] f_vt[2] modify format float %.17g sort id
thermo_style custom step pe f_vt[16]
minimize 0 0 8 80
write_dump all custom final.dump id x y z f_vt[1] f_vt[2] modify format float %.17g sort id
"""


def test_minimize_volumes_belong_to_the_final_positions(lammps_plugin, tmp_path):
    res = run_lmp(MINIMIZE, tmp_path)
    (step0, lo0, hi0, _, x0, _, _), = read_frames(tmp_path / "start.dump")
    (step, lo, hi, _, x, V, status), = read_frames(tmp_path / "final.dump")
    assert step > 0 and np.abs(x - x0).max() > 1e-3, "the minimizer moved the atoms"
    assert np.all(status == 0)
    ref = true_volumes(lo, hi, x)
    rel = np.abs(V - ref) / ref
    assert rel.max() <= 1e-12, f"max relative difference {rel.max():.3e}"
    # each minimizer iteration is one evaluated step (and the setup)
    assert res.thermo()[-1]["f_vt[16]"] == step + 1
