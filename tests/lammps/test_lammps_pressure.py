"""fix voronoi/track ... pressure K phi_c: the cell-pressure term (docs/pressure.md).

References, all independent of the fix's forces: central finite differences of the
potential energy (`displace_atoms` + `run 0`; `change_box ... remap` for the virial, read
through LAMMPS' own `compute pressure NULL virial`), momentum balance, the same run on 1 and
2 ranks, and the Python term (vorotrack.cell_pressure on ParticleCells, its own neighbour
search and derivatives) on the same configuration."""
from __future__ import annotations

import re

import numpy as np
import pytest

from _lmp import read_dump, run_lmp
from vorotrack_lammps import GLOBAL_VECTOR

K, PHI_C = 10.0, 0.5
STEP = 1e-5            # finite-difference step (box units; particles of diameter ~1)
FD_RTOL = 1e-6         # forces vs -dE/dx, relative to the largest force component
SAME_RTOL = 1e-12      # 1 vs 2 ranks

# Jittered simple-cubic lattice of overlapping spheres (two sizes: radical planes), phi ~ 0.8.
HEAD = """
units lj
atom_style sphere
atom_modify map array
boundary {boundary}
newton {newton}
region box block 0 {L} 0 {L} 0 {L}
create_box 1 box
lattice sc 1.0
region fill block {fill} units box
create_atoms 1 region fill
displace_atoms all random 0.12 0.12 0.12 4242 units box
set type 1 diameter 1.1
group odd id 1:1000:2
set group odd diameter 1.25
pair_style zero 1.0
pair_coeff * *
neighbor 0.1 bin
comm_modify cutoff 2.6
{regions}
fix vt all voronoi/track {nbr} mode {mode} {walls} pressure {K} {phi_c}
fix_modify vt energy yes virial yes
thermo_style custom step pe f_vt[26] f_vt[27] f_vt[28] {reactions}
thermo_modify norm no format float %.17g
"""

GEOMETRIES = {
    "periodic": dict(boundary="p p p", L=4, fill="INF INF INF INF INF INF", regions="", walls=""),
    "plane": dict(boundary="p p f", L=4, fill="INF INF INF INF 0.6 3.4",
                  regions="region lo plane 0 0 0.5 0 0 1 units box\nregion hi plane 0 0 3.5 0 0 -1 units box",
                  walls="wall region lo wall region hi"),
    # atom 1's centre 5e-5 from the lower wall (within 1e-3 a of it): an untied wall row,
    # the cell computed outside the tracker with its gradients at fixed f and at fixed R
    "plane-untied": dict(boundary="p p f", L=4, fill="INF INF INF INF 0.6 3.4",
                         regions="region lo plane 0 0 0.5 0 0 1 units box\nregion hi plane 0 0 3.5 0 0 -1 units box"
                                 "\nset atom 1 z 0.50005",
                         walls="wall region lo wall region hi"),
    "cylinder": dict(boundary="f f p", L=4, fill="INF INF INF INF INF INF",
                     regions="region can cylinder z 2 2 1.7 INF INF units box",
                     walls="wall region can"),
}
NBR = {"cutoff": "neighbors cutoff 2.2", "contact": "neighbors contact"}


def deck(geometry, nbr="cutoff", newton="on", mode="exact"):
    g = dict(GEOMETRIES[geometry])
    nwalls = g["walls"].count("wall region")
    reactions = " ".join(f"f_vt[{len(GLOBAL_VECTOR) + k}]" for k in range(1, 3 * nwalls + 1))
    if geometry == "cylinder":    # the lattice's atoms outside the can go
        g["regions"] += "\ngroup inside region can\ngroup outside subtract all inside\ndelete_atoms group outside"
    text = HEAD.format(newton=newton, mode=mode, nbr=NBR[nbr], K=K, phi_c=PHI_C, reactions=reactions, **g)
    return text


DUMP = """dump d all custom 1 f.dump id x y z fx fy fz f_vt[2] f_vt[9] f_vt[11] f_vt[12] radius f_vt[7]
dump_modify d format float %.17g sort id
run 0
undump d
"""


def forces(tmp_path, text, np_=1):
    res = run_lmp(text + DUMP, tmp_path, np_=np_)
    (_, cols, data), = read_dump(tmp_path / "f.dump")
    return res, data


def energy_lines(output):
    return {m.group(1): float(m.group(2)) for m in re.finditer(r"^FD (\S+) (\S+)$", output, re.M)}


def fd_block(picks):
    """displace each picked (atom, direction) by +-STEP and print E(+) and E(-)."""
    out = []
    for atom, d in picks:
        mv = ["0", "0", "0"]
        out.append(f"group g{atom} id {atom}")
        for sign, tag in ((1, "p"), (-2, "m"), (1, None)):
            mv[d] = repr(sign * STEP)
            out.append(f"displace_atoms g{atom} move {' '.join(mv)} units box")
            if tag:
                out.append("run 0")
                out.append(f'print "FD {atom}_{d}_{tag} $(pe:%.17g)"')
    return "\n".join(out) + "\n"


def pick_atoms(data, count=4):
    """atoms whose cells carry pressure, those with wall rows first"""
    p, nwall = data[:, 9], data[:, 8]
    ids = data[:, 0].astype(int)
    walled = list(ids[(p > 0) & (nwall > 0)])
    inner = list(ids[(p > 0) & (nwall == 0)])
    chosen = (walled[:count - 1] + inner)[:count]
    return [(int(a), d) for a in chosen for d in range(3)]


# the lattice's two sizes (radical rows) or one (every row a bisector: the fix's path that
# needs neither the neighbour's radius nor its position)
RADII = {"two": lambda text: text, "equal": lambda text: text.replace("set group odd diameter 1.25\n", "")}


CASES = [("periodic", "cutoff", "two"), ("plane", "cutoff", "two"), ("cylinder", "cutoff", "two"),
         ("plane", "contact", "two"), ("cylinder", "contact", "two"), ("plane-untied", "cutoff", "two"),
         ("plane", "cutoff", "equal"), ("plane", "contact", "equal")]


@pytest.mark.parametrize("geometry,nbr,radii", CASES)
def test_forces_are_minus_energy_gradient(lammps_plugin, tmp_path, geometry, nbr, radii):
    text = RADII[radii](deck(geometry, nbr))
    assert (radii == "equal") == ("diameter 1.25" not in text)
    res, data = forces(tmp_path, text)
    F = data[:, 4:7]
    assert np.all(np.isfinite(F))
    p = data[:, 9]
    assert (p > 0).sum() >= 8, "the configuration must put cells under pressure"
    if geometry != "periodic":
        assert ((p > 0) & (data[:, 8] > 0)).sum() >= 2, "cells with wall rows under pressure"
    picks = pick_atoms(data)
    if geometry == "plane-untied":
        assert data[0, 0] == 1 and data[0, 12] == 5 and data[0, 9] > 0, "atom 1: untied, mode exact as every cell, under pressure"
        picks = [(1, d) for d in range(3)] + picks[:6]
    fd = run_lmp(text + fd_block(picks), tmp_path / "fd")
    E = energy_lines(fd.stdout)
    scale = np.abs(F).max()
    row = {int(a): k for k, a in enumerate(data[:, 0])}
    for atom, d in picks:
        minus_grad = -(E[f"{atom}_{d}_p"] - E[f"{atom}_{d}_m"]) / (2 * STEP)
        assert abs(minus_grad - F[row[atom], d]) <= FD_RTOL * scale, (atom, d, minus_grad, F[row[atom], d])
    # momentum: the forces on the particles and the reactions on the walls sum to zero
    thermo = res.thermo()[-1]
    reaction = np.zeros(3)
    for k in range(1, 100):
        if f"f_vt[{len(GLOBAL_VECTOR) + k}]" not in thermo:
            break
        reaction[(k - 1) % 3] += thermo[f"f_vt[{len(GLOBAL_VECTOR) + k}]"]
    assert np.abs(F.sum(axis=0) + reaction).max() <= 1e-10 * scale * len(F)
    if geometry == "periodic":
        assert np.abs(F.sum(axis=0)).max() <= 1e-12 * scale * len(F)
    else:
        assert np.abs(reaction).max() > 1e-3 * scale, "the walls take a reaction"
    # the energy is the sum of the per-atom column, and E, p follow phi (docs/pressure.md)
    assert thermo["f_vt[26]"] == pytest.approx(data[:, 10].sum(), rel=1e-12)
    assert thermo["PotEng"] == pytest.approx(thermo["f_vt[26]"], rel=1e-12)


@pytest.mark.parametrize("nbr", ["cutoff", "contact"])
@pytest.mark.parametrize("newton", ["on", "off"])
def test_two_ranks_give_the_same_forces(lammps_plugin, tmp_path, nbr, newton):
    text = deck("plane", nbr, newton)
    _, one = forces(tmp_path / "np1", text)
    _, two = forces(tmp_path / "np2", text, np_=2)
    assert np.array_equal(one[:, 0], two[:, 0])
    scale = np.abs(one[:, 4:7]).max()
    assert scale > 0
    assert np.abs(one[:, 4:7] - two[:, 4:7]).max() <= SAME_RTOL * scale
    assert np.abs(one[:, 9:11] - two[:, 9:11]).max() <= SAME_RTOL * np.abs(one[:, 9:11]).max()


# Periodic triclinic box, no walls, zero velocities: the virial of the term against
# central differences of E under change_box ... remap, through compute pressure NULL virial.
TRICLINIC = """
units lj
atom_style sphere
atom_modify map array
boundary p p p
region box prism 0 5 0 5 0 5 0.4 0.3 -0.2 units box
create_box 1 box
lattice sc 1.0
create_atoms 1 box
displace_atoms all random 0.12 0.12 0.12 5151 units box
set type 1 diameter 1.1
group odd id 1:1000:2
set group odd diameter 1.25
pair_style zero 1.0
pair_coeff * *
neighbor 0.1 bin
comm_modify cutoff 2.6
fix vt all voronoi/track neighbors cutoff 2.2 mode exact pressure {K} {phi_c}
fix_modify vt energy yes virial yes
compute pv all pressure NULL virial
thermo_style custom step pe vol lx ly lz xy xz yz c_pv[1] c_pv[2] c_pv[3] c_pv[4] c_pv[5] c_pv[6] f_vt[27] f_vt[28]
thermo_modify norm no format float %.17g
run 0
"""
STRAIN = 1e-6
# change_box arguments of each deformation and its inverse, for a strain h
DEFORMATIONS = {
    "xx": ("x scale {s}", "x scale {inv}"),
    "yy": ("y scale {s}", "y scale {inv}"),
    "zz": ("z scale {s}", "z scale {inv}"),
    "xy": ("xy delta {d}", "xy delta {md}"),
    "xz": ("xz delta {d}", "xz delta {md}"),
    "yz": ("yz delta {d}", "yz delta {md}"),
}


def box_matrix(t):
    return np.array([[t["Lx"], t["Xy"], t["Xz"]], [0, t["Ly"], t["Yz"]], [0, 0, t["Lz"]]])


def test_virial_matches_strain_derivative_of_energy(lammps_plugin, tmp_path):
    text = TRICLINIC.format(K=K, phi_c=PHI_C)
    lines = []
    for name, (fwd, back) in DEFORMATIONS.items():
        for sign, tag in ((1, "p"), (-1, "m")):
            h = sign * STRAIN
            s = repr(1 + h)
            arg = dict(s=s, inv=f"$(1.0/{s}:%.17g)", d=f"$({h}*5:%.17g)", md=f"$({-h}*5:%.17g)")
            lines += [f"change_box all {fwd.format(**arg)} remap units box", "run 0",
                      f'print "FD {name}_{tag} $(pe:%.17g)"', f"change_box all {back.format(**arg)} remap units box"]
    res = run_lmp(text + "\n".join(lines) + "\n", tmp_path)
    t0 = res.thermo()[0]
    assert t0["f_vt[27]"] >= 100 and t0["f_vt[28]"] == 0, "cells under pressure, none open"
    assert t0["Xy"] != 0 and t0["Xz"] != 0 and t0["Yz"] != 0
    V = t0["Volume"]
    W = V * np.array([[t0["c_pv[1]"], t0["c_pv[4]"], t0["c_pv[5]"]],
                      [t0["c_pv[4]"], t0["c_pv[2]"], t0["c_pv[6]"]],
                      [t0["c_pv[5]"], t0["c_pv[6]"], t0["c_pv[3]"]]])
    assert np.abs(W).max() > 1.0
    E = energy_lines(res.stdout)
    H = box_matrix(t0)
    for name in DEFORMATIONS:
        # the box matrix change of a unit strain: dH, and the deformation D = dH H^-1 it
        # makes of every (remapped) position; dE = -W : D
        dH = np.zeros((3, 3))
        a, b = "xyz".index(name[0]), "xyz".index(name[1])
        if a == b:
            dH[a, a] = H[a, a]
        else:
            dH[a, b] = 5.0
        D = dH @ np.linalg.inv(H)
        predicted = -np.sum(W * D)
        fd = (E[f"{name}_p"] - E[f"{name}_m"]) / (2 * STRAIN)
        assert abs(fd - predicted) <= 1e-6 * np.abs(W).max(), (name, fd, predicted)


@pytest.mark.parametrize("geometry", ["periodic", "plane"])
def test_fix_and_python_agree_on_the_same_configuration(lammps_plugin, tmp_path, geometry):
    """vorotrack.cell_pressure on ParticleCells (its own neighbour search, rows and
    derivatives) of the positions and radii the fix saw."""
    import vorotrack as vt

    _, data = forces(tmp_path, deck(geometry, "cutoff"))
    x, a = data[:, 1:4], data[:, 11]
    if geometry == "periodic":
        box, walls = vt.Box(4.0), ()
    else:
        box = vt.Box(4.0, periodic=(True, True, False))
        walls = (vt.PlaneWall((0, 0, 0.5), (0, 0, -1)), vt.PlaneWall((0, 0, 3.5), (0, 0, 1)))
    cells = vt.ParticleCells(x, a, box=box, walls=walls, neighbors="cutoff")
    res = vt.cell_pressure(cells, K, PHI_C)
    assert np.all(cells.status == "bounded") and np.all(data[:, 7] == 0)
    assert np.allclose(res.pressure, data[:, 9], rtol=1e-10, atol=0)
    assert np.allclose(res.energy, data[:, 10], rtol=1e-10, atol=0)
    scale = np.abs(res.forces).max()
    assert scale > 0.1
    assert np.abs(res.forces - data[:, 4:7]).max() <= 1e-9 * scale


@pytest.mark.parametrize("nbr,radii", [("cutoff", "two"), ("cutoff", "equal"), ("contact", "equal")])
def test_tracked_forces_are_minus_gradient_of_tracked_energy(lammps_plugin, tmp_path, nbr, radii):
    """mode approx: between exact updates V = V0 + G0 : (R - R0), and the forces are the
    exact derivative of the energy of that tracked volume (dV/dR = G0, not the exact
    gradient at the current rows).  The atoms first move off their references (below the
    update threshold and the paper rule's volume guard, which the term switches on), so G0
    and the current exact gradient differ."""
    def tracked_deck(mode):
        return RADII[radii](deck("plane", nbr, mode=mode)) + "run 0\n" + \
            "displace_atoms all random 5e-5 5e-5 5e-5 99 units box\n"
    text = tracked_deck("approx")
    assert (radii == "equal") == ("diameter 1.25" not in text)
    _, data = forces(tmp_path, text)
    assert np.all(data[:, 12] == 0), "every cell approximate (tracked) at the measured step"
    F = data[:, 4:7]
    picks = pick_atoms(data)
    fd = run_lmp(text + DUMP + fd_block(picks), tmp_path / "fd")
    E = energy_lines(fd.stdout)
    scale = np.abs(F).max()
    row = {int(a): k for k, a in enumerate(data[:, 0])}
    for atom, d in picks:
        minus_grad = -(E[f"{atom}_{d}_p"] - E[f"{atom}_{d}_m"]) / (2 * STEP)
        assert abs(minus_grad - F[row[atom], d]) <= FD_RTOL * scale, (atom, d, minus_grad, F[row[atom], d])
    # the same configuration in mode exact differs measurably (the test can tell G0 from G)
    _, exact = forces(tmp_path / "exact", tracked_deck("exact"))
    assert np.abs(exact[:, 4:7] - F).max() > 100 * FD_RTOL * scale


@pytest.mark.slow
def test_nve_energy_is_conserved_to_second_order(lammps_plugin, tmp_path):
    """The term alone under fix nve (bench/pressure_nve.py, ~1 min): max_t |E(t) - E(0)|
    <= 1e-4 <KE> at dt0 = 0.01 tau, and halving dt divides it by 3-5 (mean of 3 seeds)."""
    import importlib.util

    from _lmp import REPO

    spec = importlib.util.spec_from_file_location("pressure_nve", REPO / "bench" / "pressure_nve.py")
    nve = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(nve)
    rows = nve.study([11, 12, 13], tmp_path)
    assert all(r["lost_cells"] == 0 for r in rows), "no cell lost its pressure during the runs"
    assert max(r["rel_dt0"] for r in rows) <= 1e-4
    mean_ratio = sum(r["ratio"] for r in rows) / len(rows)
    assert 3.0 <= mean_ratio <= 5.0, mean_ratio


def test_rerun_gives_each_snapshot_its_forces(lammps_plugin, tmp_path):
    """rerun: the term's forces and energy at a snapshot are those of run 0 on it."""
    text = deck("plane", "cutoff", mode="approx")
    _, ref = forces(tmp_path, text)
    rerun = text + ("displace_atoms all random 0.05 0.05 0.05 17 units box\n"
                    "dump r all custom 1 r.dump id fx fy fz f_vt[11] f_vt[12]\n"
                    "dump_modify r format float %.17g sort id\n"
                    "rerun f.dump dump x y z box no\n")
    res = run_lmp(rerun, tmp_path)
    (_, _, got), = read_dump(tmp_path / "r.dump")
    assert np.array_equal(got[:, 0], ref[:, 0])
    scale = np.abs(ref[:, 4:7]).max()
    assert np.abs(got[:, 1:4] - ref[:, 4:7]).max() <= 1e-12 * scale
    assert np.allclose(got[:, 4:6], ref[:, 9:11], rtol=1e-12, atol=0)
    assert res.thermo()[-1]["f_vt[26]"] == pytest.approx(ref[:, 10].sum(), rel=1e-12)


RESTART_FIX = """
fix nve all nve/sphere
fix vt all voronoi/track epsilon 1e-3 pressure 50.0 0.5
fix_modify vt energy yes
thermo_style custom step f_vt[1] f_vt[2] f_vt[26] f_vt[27]
thermo_modify norm no format float %.17g
thermo 100
dump p all custom 300 p.dump id f_vt[11] f_vt[12] f_vt[7]
dump_modify p format float %.17g sort id
"""


def test_restart_restores_the_tracked_pressures(lammps_plugin, tmp_path):
    """mode approx, contact cells: after read_restart the first evaluation (the restart
    step) gives the same tracked pressures and energies as when the restart was written,
    and no cell is re-created (the tracker state came along)."""
    from _decks import RESTARTABLE_SETUP, read_restart_deck

    first = RESTARTABLE_SETUP + RESTART_FIX + "run 300\nwrite_restart half.restart\n"
    b = run_lmp(first, tmp_path / "b", variables={"newton": "on"})
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "half.restart").write_bytes((tmp_path / "b" / "half.restart").read_bytes())
    c = run_lmp(read_restart_deck("half.restart") + RESTART_FIX + "run 0\n", tmp_path / "c")
    before = [r for r in b.thermo() if r["Step"] == 300][-1]
    after = [r for r in c.thermo() if r["Step"] == 300][-1]
    assert before["f_vt[27]"] > 50, "cells under pressure"
    assert after["f_vt[2]"] == before["f_vt[2]"], "no new cells after the restart"
    assert after["f_vt[26]"] == pytest.approx(before["f_vt[26]"], rel=1e-12)
    pb = [d for s, _, d in read_dump(tmp_path / "b" / "p.dump") if s == 300][-1]
    pc = [d for s, _, d in read_dump(tmp_path / "c" / "p.dump") if s == 300][-1]
    assert np.array_equal(pb[:, 0], pc[:, 0])
    assert np.any(pb[:, 3] == 0), "tracked (approximate) cells at the restart step"
    assert np.allclose(pc[:, 1:3], pb[:, 1:3], rtol=1e-12, atol=1e-14 * np.abs(pb[:, 1]).max())


def test_minimize_with_the_term(lammps_plugin, tmp_path):
    """minimize (min_post_force, fix_modify energy yes): the line searches accept the
    term's energy and forces, and the minimizer converges on the force tolerance."""
    text = deck("plane", "cutoff") + "minimize 0.0 1e-8 300 3000\n"
    res = run_lmp(text, tmp_path)
    assert "Stopping criterion = force tolerance" in res.stdout, res.stdout[-3000:]
    e = re.search(r"Energy initial, next-to-last, final =\s*\n\s*(\S+)\s+(\S+)\s+(\S+)", res.stdout)
    f = re.search(r"Force two-norm initial, final = (\S+) (\S+)", res.stdout)
    assert float(e.group(3)) < float(e.group(1))
    assert float(f.group(2)) <= 1e-8 < 1e-3 * float(f.group(1))
