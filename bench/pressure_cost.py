#!/usr/bin/env python3
"""What the cell-pressure term costs fix voronoi/track: ns per particle-step it adds.

A moving dense granular packing (jittered fcc, 4 x N^3 spheres, pair granular, fix
nve/sphere), run side by side on 1 rank with the fix without and with `pressure K phi_c`.
K is tiny and phi_c low so that every cell carries pressure (the term's full work: the
Jacobians of every row, the reverse communication) while the trajectory stays that of the
run without it (the same exact updates).  Each configuration is repeated (interleaved);
the script prints the median microseconds per step (LAMMPS "Loop time", wall clock) and
the median CPU time of the run (user + system of the LAMMPS process, from getrusage: on a
shared machine the wall clock counts the other jobs' time slices, the CPU time does not),
and (median CPU with - median CPU without) / (particles x steps) in ns.  The machine may be
shared and noisy: read the medians, not one run.

    python bench/pressure_cost.py [--cells 5] [--steps 1500] [--repeats 3]
"""
from __future__ import annotations

import argparse
import resource
import statistics
import tempfile
from pathlib import Path

from vorotrack import _lammps

DECK = """
units lj
atom_style sphere
atom_modify map array
boundary p p p
comm_modify vel yes
lattice fcc 1.56
region box block 0 {n} 0 {n} 0 {n}
create_box 1 box
create_atoms 1 box
displace_atoms all random 0.04 0.04 0.04 4711 units box
set type 1 diameter 1.0
set type 1 density 1.0
velocity all create 0.05 8123 dist gaussian mom yes rot yes
pair_style granular
pair_coeff * * hooke 200.0 0.5 tangential linear_nohistory 1.0 0.5 damping coeff_restitution
neighbor 0.3 bin
neigh_modify delay 0 every 1 check yes
comm_modify cutoff 2.6
timestep 0.002
fix integrate all nve/sphere
fix vt all voronoi/track {nbr} mode {mode} {pressure}
thermo_style custom step f_vt[1] f_vt[27]
thermo {steps}
run {steps}
"""
# name: (neighbours, mode, fraction of --steps: the exact modes cost several times more)
MODES = {
    "contact approx": ("neighbors contact", "approx", 1.0),
    "contact exact": ("neighbors contact", "exact", 0.2),
    "cutoff approx": ("neighbors cutoff 1.8", "approx", 1.0),
    "cutoff exact": ("neighbors cutoff 1.8", "exact", 0.2),
}
# every cell under pressure, forces too weak to change the trajectory
PRESSURE = "pressure 1e-12 0.05"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=5, help="fcc cells per side (4 n^3 particles)")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    natoms = 4 * args.cells ** 3
    work = Path(tempfile.mkdtemp(prefix="pressure_cost_"))
    times: dict = {(m, p): [] for m in MODES for p in (False, True)}
    cpu: dict = {(m, p): [] for m in MODES for p in (False, True)}
    counters: dict = {}
    nsteps = {name: max(1, round(args.steps * frac)) for name, (_, _, frac) in MODES.items()}
    for rep in range(args.repeats):
        for name, (nbr, mode, _) in MODES.items():
            for with_p in (False, True):
                text = DECK.format(n=args.cells, nbr=nbr, mode=mode, steps=nsteps[name],
                                   pressure=PRESSURE if with_p else "")
                before = resource.getrusage(resource.RUSAGE_CHILDREN)
                res = _lammps.run(text, work / f"{name.replace(' ', '_')}_{with_p}_{rep}", check=True)
                after = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu[(name, with_p)].append((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime))
                seconds, steps = res.loop_time()
                times[(name, with_p)].append(seconds / steps * 1e6)
                last = res.thermo()[-1]
                counters[(name, with_p)] = (last["f_vt[1]"], last["f_vt[27]"])
    print(f"{natoms} particles, 1 rank, {args.repeats} repeats, medians; steps: "
          + ", ".join(f"{name} {n}" for name, n in nsteps.items()))
    print(f"{'configuration':<16} {'us/step w/o':>12} {'with':>8} {'CPU s w/o':>10} {'with':>8} "
          f"{'added ns/particle-step':>23} {'exact upd. w/o, with':>21} {'cells with p':>12}")
    for name in MODES:
        t0 = statistics.median(times[(name, False)])
        t1 = statistics.median(times[(name, True)])
        c0 = statistics.median(cpu[(name, False)])
        c1 = statistics.median(cpu[(name, True)])
        added = (c1 - c0) * 1e9 / (natoms * nsteps[name])
        e0, e1 = counters[(name, False)][0], counters[(name, True)][0]
        print(f"{name:<16} {t0:>12.1f} {t1:>8.1f} {c0:>10.2f} {c1:>8.2f} {added:>23.0f} "
              f"{f'{e0:.0f}, {e1:.0f}':>21} {counters[(name, True)][1]:>12.0f}")


if __name__ == "__main__":
    main()
