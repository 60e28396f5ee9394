#!/usr/bin/env python3
"""Energy conservation of fix voronoi/track's cell-pressure term alone (docs/pressure.md).

A periodic jittered simple-cubic lattice of equal spheres at solid fraction ~0.61
(phi_c = 0.5: every cell under pressure), no other force, fix nve, cells from neighbors
cutoff in mode exact.  For each seed it runs the same simulated time (SIM_TAU time units
tau = sqrt(m / (K a))) at dt0 = 0.01 tau and at dt0 / 2 and prints

    max_t |E(t) - E(0)| / <KE>      (E = KE + the term's energy; target <= 1e-4 at dt0)
    drift ratio  max|dE|(dt0) / max|dE|(dt0 / 2)   (second order: about 4; target 3-5,
                                                     as the mean over the seeds)

and checks that no cell became incomplete or open (a cell losing its pressure makes the
energy jump; the run would then not measure the integrator).

    python bench/pressure_nve.py [--seeds 11 12 13] [--workdir DIR]
"""
from __future__ import annotations

import argparse
import math
import statistics
import tempfile
from pathlib import Path

import numpy as np

from vorotrack import _lammps

K, PHI_C = 10.0, 0.5
RADIUS, DENSITY = 0.525, 1.0
SIM_TAU = 10.0          # simulated time in units of tau
DT_TAU = 0.01           # dt0 / tau
TEMPERATURE = 0.002     # initial velocities (lj units); the jitter adds its potential energy
JITTER = 0.03
MASS = DENSITY * 4.0 / 3.0 * math.pi * RADIUS ** 3
TAU = math.sqrt(MASS / (K * RADIUS))

DECK = """
units lj
atom_style sphere
atom_modify map array
boundary p p p
region box block 0 4 0 4 0 4
create_box 1 box
lattice sc 1.0
create_atoms 1 box
displace_atoms all random {jitter} {jitter} {jitter} {seed} units box
set type 1 diameter {diameter}
set type 1 density {density}
pair_style zero 1.0
pair_coeff * *
neighbor 0.2 bin
neigh_modify every 1 delay 0 check yes
comm_modify cutoff 2.6
fix vt all voronoi/track neighbors cutoff 2.1 mode exact pressure {K} {phi_c}
fix_modify vt energy yes
fix nve all nve
velocity all create {T} {seed} mom yes
timestep {dt}
thermo_style custom step ke pe etotal f_vt[12] f_vt[28]
thermo_modify norm no format float %.17g
thermo {every}
run {nsteps}
"""


def run_nve(seed: int, dt: float, nsteps: int, workdir: Path) -> dict:
    """One NVE run: KE and total energy every 10 steps of dt0 (the same times at dt0/2)."""
    every = max(1, round(10 * TAU * DT_TAU / dt))
    text = DECK.format(jitter=JITTER, seed=seed, diameter=2 * RADIUS, density=DENSITY, K=K,
                       phi_c=PHI_C, T=TEMPERATURE, dt=repr(dt), every=every, nsteps=nsteps)
    workdir.mkdir(parents=True, exist_ok=True)
    res = _lammps.run(text, workdir, check=True)
    rows = res.thermo()
    ke = np.array([r["KinEng"] for r in rows])
    etot = np.array([r["TotEng"] for r in rows])
    lost = max(max(r["f_vt[12]"], r["f_vt[28]"]) for r in rows)
    return {"ke": ke, "E": etot, "lost_cells": lost}


def study(seeds, workdir: Path) -> list[dict]:
    dt0 = DT_TAU * TAU
    n0 = round(SIM_TAU / DT_TAU)
    out = []
    for seed in seeds:
        a = run_nve(seed, dt0, n0, workdir / f"s{seed}_dt0")
        b = run_nve(seed, dt0 / 2, 2 * n0, workdir / f"s{seed}_half")
        mean_ke = float(a["ke"].mean())
        err0 = float(np.abs(a["E"] - a["E"][0]).max())
        err1 = float(np.abs(b["E"] - b["E"][0]).max())
        out.append({"seed": seed, "mean_ke": mean_ke, "err_dt0": err0, "err_half": err1,
                    "rel_dt0": err0 / mean_ke, "ratio": err0 / err1 if err1 > 0 else math.inf,
                    "lost_cells": max(a["lost_cells"], b["lost_cells"])})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, nargs="+", default=[11, 12, 13])
    ap.add_argument("--workdir", type=Path, default=None)
    args = ap.parse_args()
    work = args.workdir or Path(tempfile.mkdtemp(prefix="pressure_nve_"))
    print(f"tau = sqrt(m / (K a)) = {TAU:.6g}, dt0 = {DT_TAU} tau, simulated time {SIM_TAU} tau")
    rows = study(args.seeds, work)
    print(f"{'seed':>5} {'<KE>':>10} {'max|dE| dt0':>12} {'/ <KE>':>10} {'max|dE| dt0/2':>14} {'ratio':>7} {'lost cells':>10}")
    for r in rows:
        print(f"{r['seed']:>5} {r['mean_ke']:>10.4g} {r['err_dt0']:>12.3e} {r['rel_dt0']:>10.2e} "
              f"{r['err_half']:>14.3e} {r['ratio']:>7.3f} {r['lost_cells']:>10.0f}")
    mean_ratio = statistics.mean(r["ratio"] for r in rows)
    worst = max(r["rel_dt0"] for r in rows)
    print(f"max over seeds of max|dE| / <KE> at dt0: {worst:.2e} (target <= 1e-4)")
    print(f"mean drift ratio dt0 / (dt0/2): {mean_ratio:.3f} (target 3-5)")


if __name__ == "__main__":
    main()
