"""vorotrack.TrackedParticles against fix voronoi/track on one LAMMPS trajectory.

A few hundred polydisperse granular spheres fall in a cylinder (a `wall region`) onto a
floor (a plane region moving up); LAMMPS runs several fixes side by side (contact mode
tracked with the paper rule and with the tolerance rule, contact mode exact, cutoff mode
tracked and exact, contact mode tracked with the cell-pressure term) and dumps every step (positions, radii, every fix's per-atom outputs,
%.17g), with the floor's position and every fix's global vector in the thermo rows.  The
class, fed the dumped positions, radii, ids (shuffled every step) and walls frame by frame,
gives the fixes' volumes within 1e-12 relative, the same status, evaluation codes, rows,
wall rows and thresholds, and the same counters at every step."""
from __future__ import annotations

import contextlib
import warnings

import numpy as np
import pytest

import vorotrack as vt
from _lmp import read_dump, run_lmp
from vorotrack_lammps import GLOBAL_VECTOR, PER_ATOM_COLUMNS

R_CAN = 3.0      # radius of the cylinder
CUTOFF = 2.2     # neighbors cutoff D
FLOOR_SPEED = 0.2
PRESSURE = (1.0, 0.5)  # K, phi_c of the cell-pressure term (fix kp)

DECK = f"""
units lj
atom_style sphere
atom_modify map array
boundary f f f
comm_modify vel yes cutoff 2.9
region box block -5 5 -5 5 -2 16 units box
create_box 1 box
lattice fcc 1.35 origin 0 0 0.3
region fill cylinder z 0 0 2.6 0.4 7.4 units box
create_atoms 1 region fill
displace_atoms all random 0.03 0.03 0.03 4711 units box
variable d atom 0.92+0.16*random(0,1,4477)
set group all diameter v_d
set type 1 density 1.0
velocity all create 0.02 8123 dist gaussian mom yes rot yes
create_atoms 1 single 2.85 0 1e-4 units box
region corner sphere 2.85 0 0 0.01 units box
group onfloor region corner
velocity onfloor set 0 0 {FLOOR_SPEED} units box
pair_style granular
pair_coeff * * hooke 200.0 0.5 tangential linear_nohistory 1.0 0.5 damping coeff_restitution
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
timestep 0.001
variable zf equal {FLOOR_SPEED}*time
region can cylinder z 0 0 {R_CAN} INF INF side in units box
region floor plane 0 0 0 0 0 1 side in move NULL NULL v_zf units box
fix wc all wall/gran/region granular hooke 200.0 0.5 tangential linear_nohistory 1.0 0.5 damping coeff_restitution region can
fix wf all wall/gran/region granular hooke 200.0 0.5 tangential linear_nohistory 1.0 0.5 damping coeff_restitution region floor
fix grav all gravity 1.0 vector 0 0 -1
fix nve all nve/sphere
fix ca all voronoi/track wall region can wall region floor check 5
fix ct all voronoi/track rule tolerance 1e-5 wall region can wall region floor
fix ce all voronoi/track mode exact wall region can wall region floor
fix ka all voronoi/track neighbors cutoff {CUTOFF} wall region can wall region floor
fix ke all voronoi/track neighbors cutoff {CUTOFF} mode exact wall region can wall region floor
fix kp all voronoi/track pressure {PRESSURE[0]} {PRESSURE[1]} wall region can wall region floor
thermo_style custom step v_zf f_ca[*] f_ct[*] f_ce[*] f_ka[*] f_ke[*] f_kp[1*{len(GLOBAL_VECTOR)}]
thermo_modify format float %.17g norm no
thermo 1
dump d all custom 1 traj.dump id x y z radius f_ca[*] f_ct[*] f_ce[*] f_ka[*] f_ke[*] f_kp[*]
dump_modify d format float %.17g sort id
run 60
"""

FIXES = {
    "ca": dict(check=5),
    "ct": dict(rule="tolerance", tol=1e-5),
    "ce": dict(mode="exact"),
    "ka": dict(neighbors="cutoff", cutoff=CUTOFF),
    "ke": dict(neighbors="cutoff", cutoff=CUTOFF, mode="exact"),
    "kp": dict(pressure=PRESSURE),
}
COLUMNS = list(PER_ATOM_COLUMNS)  # the fix's per-atom columns: TrackedStep has each of them
# the global vector's entries that are means or maxima of relative errors (|eps_Delta|,
# |eps_V|): quotients of tiny volume differences, compared to 1e-6 relative
ERROR_MEASURES = {"eps_delta_max", "eps_delta_mean", "check_max_eps_v", "check_mean_eps_v",
                  "check_compact_max_eps_v", "check_compact_mean_eps_v"}
# wall times (the fix's and the class's own): not comparable
WALL_TIMES = {"fix_time"}


def test_the_class_names_the_fix_outputs():
    """One vocabulary: the class's counters are the fix's global vector, in its order, and a
    step's fields include every per-atom column of the fix."""
    assert vt.TRACKED_COUNTERS == tuple(GLOBAL_VECTOR)
    assert set(PER_ATOM_COLUMNS) <= set(vt.TrackedStep.__dataclass_fields__)


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory, lammps_plugin):
    cwd = tmp_path_factory.mktemp("tracked")
    res = run_lmp(DECK, cwd)
    frames = read_dump(cwd / "traj.dump")
    thermo = {int(row["Step"]): row for row in res.thermo()}
    assert len(frames) == 61 and sorted(thermo) == list(range(61))
    return frames, thermo


def _walls(z_floor):
    return [vt.CylinderWall(point=(0.0, 0.0, 0.0), direction=(0.0, 0.0, 1.0), radius=R_CAN),
            vt.PlaneWall(point=(0.0, 0.0, z_floor), normal=(0.0, 0.0, -1.0))]


def _same(ours, theirs, rel, what):
    """Equal where not finite (or zero), within `rel` relative elsewhere."""
    ours, theirs = np.asarray(ours, dtype=float), np.asarray(theirs, dtype=float)
    finite = np.isfinite(theirs) & (theirs != 0)
    assert np.array_equal(np.isnan(ours), np.isnan(theirs)), what
    assert np.array_equal(ours[~finite & ~np.isnan(theirs)], theirs[~finite & ~np.isnan(theirs)]), what
    if finite.any():
        worst = np.max(np.abs(ours[finite] - theirs[finite]) / np.abs(theirs[finite]))
        assert worst <= rel, f"{what}: largest relative difference {worst:.3e}"


@pytest.mark.parametrize("fix", list(FIXES))
def test_class_gives_the_fix_outputs_and_counters(trajectory, fix):
    frames, thermo = trajectory
    tracked = vt.TrackedParticles(walls=_walls(0.0), **FIXES[fix])
    seen = {name: 0 for name in ("approximate", "threshold", "contact_change", "open", "untied", "pressure")}
    cutoff = FIXES[fix].get("neighbors") == "cutoff"
    # the class warns once about incomplete cells, as the fix does
    expect = pytest.warns(RuntimeWarning, match="not complete") if cutoff else contextlib.nullcontext()
    with expect:
        _compare_steps(fix, frames, thermo, tracked, seen)
    # the trajectory exercises what is compared: walls in the rows, a centre on the floor
    # (an untied wall row), and in the tracked fixes approximate steps, threshold updates and
    # contact changes
    assert seen["untied"] > 0, seen
    if FIXES[fix].get("mode") != "exact":
        assert seen["approximate"] > 0 and seen["threshold"] > 0 and seen["contact_change"] > 0, seen
    if not cutoff:
        assert seen["open"] > 0  # contact cells of the top layer are open
    if "pressure" in FIXES[fix]:
        assert seen["pressure"] > 0, seen  # compact cells (phi > phi_c) carry a pressure


def _compare_steps(fix, frames, thermo, tracked, seen):
    rng = np.random.default_rng(7)
    for step, cols, data in frames:
        col = {name: data[:, cols.index(name)] for name in ("id", "x", "y", "z", "radius")}
        theirs = {name: data[:, cols.index(f"f_{fix}[{PER_ATOM_COLUMNS[name]}]")] for name in COLUMNS}
        z_floor = thermo[step]["v_zf"]
        box = vt.Box.from_bounds((-5.0, -5.0, -2.0), (5.0, 5.0, 16.0), periodic=False)
        order = rng.permutation(len(data))  # the class takes the particles in any order
        x = np.column_stack([col["x"], col["y"], col["z"]])[order]
        out = tracked.step(x, col["radius"][order], col["id"][order].astype(np.int64), box=box,
                           walls=_walls(z_floor), step=step)
        back = np.argsort(order)
        area = theirs["face_area_particles"] + theirs["face_area_walls"]
        for name in COLUMNS:
            ours = getattr(out, name)[back]
            where = f"fix {fix}, step {step}, {name}"
            if name in ("status", "rows", "evaluation", "wall_rows"):
                assert np.array_equal(ours, theirs[name]), where
            elif name.startswith("face_area"):
                # a face of rounding size (a plane through a vertex) is compared to the cell's area
                assert np.all(np.abs(ours - theirs[name]) <= 1e-12 * area), where
            elif name in ("pressure", "pressure_energy"):
                # p and E of volumes equal within 1e-12: to first order |dE| = |p| |dV| and
                # |dp| = K phi |dV| / V (E and p are small differences near V_c)
                V, p = theirs["volume"], theirs["pressure"]
                phi = np.where(theirs["status"] == 0, theirs["solid_fraction"], 0.0)
                scale = np.abs(p) * V if name == "pressure_energy" else FIXES[fix].get("pressure", (0.0,))[0] * phi
                assert np.all(np.abs(ours - theirs[name]) <= 1e-12 * (np.abs(theirs[name]) + scale)), where
            elif name == "threshold" and FIXES[fix].get("rule") == "tolerance":
                # Delta scales ||R1 - R0||_F, a difference of close rows: rows that differ in the
                # last bit (LAMMPS and the class form the tangent planes of the walls with their own
                # arithmetic) move it by ~1e-16 / |dR|
                _same(ours, theirs[name], 1e-9, where)
            else:
                _same(ours, theirs[name], 1e-12, where)
        counters = tracked.counters
        for name in vt.TRACKED_COUNTERS:
            if name in WALL_TIMES:
                assert counters[name] >= 0.0, f"fix {fix}, step {step}, {name}"
                continue
            want = thermo[step][f"f_{fix}[{GLOBAL_VECTOR[name]}]"]
            if name == "pressure_energy_sum":  # a sum of the energies compared above
                bound = 1e-12 * np.sum(theirs["pressure_energy"] + np.abs(theirs["pressure"]) * theirs["volume"])
                assert abs(counters[name] - want) <= bound, f"fix {fix}, step {step}, {name}"
            elif name in ERROR_MEASURES:
                assert counters[name] == pytest.approx(want, rel=1e-6, abs=1e-300), f"fix {fix}, step {step}, {name}"
            else:
                assert counters[name] == want, f"fix {fix}, step {step}, {name}"
        seen["approximate"] += int(np.sum(out.evaluation == 0))
        seen["threshold"] += int(np.sum(out.evaluation == 3))
        seen["contact_change"] += int(np.sum(out.evaluation == 2))
        seen["open"] += int(np.sum(out.status == 1))
        seen["untied"] = counters["untied"]  # cell-steps of cells with an untied row
        seen["pressure"] += int(np.sum(out.pressure > 0))
        assert np.any(out.wall_rows > 0)


def test_cutoff_mode_exact_is_the_true_cell(trajectory):
    """mode exact in cutoff mode: the true Voronoi / power cell of ParticleCells where the
    cell is certified (its walls the same cylinder and floor)."""
    frames, thermo = trajectory
    step, cols, data = frames[-1]
    col = {name: data[:, cols.index(name)] for name in ("id", "x", "y", "z", "radius")}
    x = np.column_stack([col["x"], col["y"], col["z"]])
    walls = _walls(thermo[step]["v_zf"])
    tracked = vt.TrackedParticles(neighbors="cutoff", cutoff=CUTOFF, mode="exact", walls=walls)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the open top layer is not certified
        out = tracked.step(x, col["radius"], col["id"].astype(np.int64), walls=walls, step=step)
        ref = vt.ParticleCells(x, col["radius"], walls=walls, neighbors="cutoff", cutoff=4.0, faces=False,
                               derivatives=False)
    ok = (out.status == 0) & (ref.status == "bounded")
    assert ok.sum() > 0.3 * len(x)  # the cells not certified are in the open top layers
    worst = np.max(np.abs(out.volume[ok] - ref.volumes[ok]) / ref.volumes[ok])
    assert worst <= 1e-12, worst
