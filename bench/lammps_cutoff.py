#!/usr/bin/env python3
"""Benchmark: fix voronoi/track `neighbors cutoff D mode exact` against ParticleCells, per
particle, on the same dense periodic packings.

    python bench/lammps_cutoff.py [--n 4000] [--steps 20] [--repeats 3] [--cutoffs 3.0 2.2]
                                  [--kinds dense dense-poly] [--plugin-dir DIR]

Point sets: bench/particles.py's dense packings (phi = 0.60 of unit spheres, relaxed random
overlaps), monodisperse (bisectors) and polydisperse (radii 0.35 .. 0.65, radical planes),
written as a LAMMPS data file.  LAMMPS runs (1 rank, no forces, atoms at rest, so neither
neighbour lists nor ghosts change; --repeats each, interleaved):

  bare    the same deck without the fix
  exact   fix voronoi/track neighbors cutoff D mode exact faces no (volumes only)

The fix's cost per particle-step is LAMMPS's Modify time of `exact` minus that of `bare`
(medians), divided by particles x steps; ParticleCells' is one call (volumes only, faces
and derivatives off, 1 thread) on the same positions and radii (5 calls per repeat, median), divided by particles.  It
prints both side by side with their ratio, the fix's fix_time entry per particle-step, and
the largest relative volume difference between the two.  The machine may be shared:
medians of --repeats, one run.  A measurement, not a test.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from lammps_die import lmp_cmd, section_times  # noqa: E402
from particles import points  # noqa: E402

from vorotrack import _lammps  # noqa: E402

SKIN = 0.3
PC_CALLS = 5  # ParticleCells calls per repeat (each far shorter than a LAMMPS run)
DECK = """
units lj
atom_style sphere
atom_modify map array
boundary p p p
read_data packing.data
pair_style zero 1.0
pair_coeff * *
neighbor {skin} bin
comm_modify cutoff {ghost}
{fix}
thermo_style custom step {thermo}
thermo_modify norm no format float %.17g
thermo {steps}
run {steps}
{dump}
"""
FIX = "fix vt all voronoi/track neighbors cutoff {D} mode exact faces no radical {radical}"
DUMP = "write_dump all custom vt.dump id f_vt[1] f_vt[2] modify format float %.17g sort id"


def write_data(path: Path, x: np.ndarray, radii: np.ndarray, L: float) -> None:
    with path.open("w") as fh:
        fh.write(f"dense packing\n\n{len(x)} atoms\n1 atom types\n\n")
        for a in "xyz":
            fh.write(f"0 {L:.17g} {a}lo {a}hi\n")
        fh.write("\nAtoms # sphere\n\n")
        for i, (p, r) in enumerate(zip(x, radii)):
            fh.write(f"{i + 1} 1 {2 * r:.17g} 1.0 {p[0]:.17g} {p[1]:.17g} {p[2]:.17g}\n")


def run_lammps(cmd, env, work: Path, fix: str, steps: int, ghost: float, dump: bool) -> str:
    deck = DECK.format(skin=SKIN, ghost=ghost, fix=fix, steps=steps,
                       thermo="f_vt[25] f_vt[12]" if fix else "pe", dump=DUMP if dump else "")
    return _lammps.run(deck, work, None, timeout=3600, env=env, launcher=cmd).stdout


def particle_cells_time(x, a, L, radical):
    """(seconds, volumes) of one ParticleCells call, volumes only, 1 thread."""
    import vorotrack as vt

    t0 = time.perf_counter()
    cells = vt.ParticleCells(x, a, box=vt.Box(L), radical=radical, faces=False,
                             derivatives=False, threads=1)
    dt = time.perf_counter() - t0
    assert cells.complete.all()
    return dt, cells.volumes


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cutoffs", type=float, nargs="+", default=[3.0, 2.2])
    ap.add_argument("--kinds", nargs="+", default=["dense", "dense-poly"], choices=["dense", "dense-poly"])
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--plugin-dir", default=None)
    ap.add_argument("--seed", type=int, default=2024)
    args = ap.parse_args(argv)
    work = args.workdir or Path(tempfile.mkdtemp(prefix="lammps_cutoff_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    cmd, env = lmp_cmd(args.plugin_dir)
    print(f"# work directory {work}; {args.n} particles, {args.steps} steps, medians of {args.repeats}")
    rows = []
    for kind in args.kinds:
        x, a, L, radical, note = points(args.n, kind, np.random.default_rng(args.seed))
        print(f"# {kind}: {note}, box {L:.4f}", flush=True)
        write_data(work / "packing.data", x, a, L)
        for D in args.cutoffs:
            ghost = D + 2 * SKIN
            fix = FIX.format(D=D, radical="yes" if radical else "no")
            modify = {"bare": [], "exact": []}
            fix_time, pc_times = [], []
            for rep in range(args.repeats):
                # interleaved: ParticleCells, bare, exact (reversed every other repeat)
                for config in (("cells", "bare", "exact") if rep % 2 == 0 else ("exact", "bare", "cells")):
                    if config == "cells":  # a short call: several per slot
                        for _ in range(PC_CALLS):
                            dt, pc_volumes = particle_cells_time(x, a, L, radical)
                            pc_times.append(dt)
                        continue
                    out = run_lammps(cmd, env, work, fix if config == "exact" else "", args.steps,
                                     ghost, dump=config == "exact" and rep == 0)
                    modify[config].append(section_times(out).get("Modify", float("nan")))
                    if config == "exact":
                        th = _lammps.thermo_rows(out)[-1]
                        incomplete = int(th["f_vt[12]"])
                        fix_time.append(th["f_vt[25]"])
            pc_us = 1e6 * statistics.median(pc_times) / len(x)
            per = len(x) * args.steps
            fix_us = 1e6 * (statistics.median(modify["exact"]) - statistics.median(modify["bare"])) / per
            timer_us = 1e6 * statistics.median(fix_time) / (len(x) * (args.steps + 1))  # + the setup's
            frame, = _lammps.read_dump_frames(work / "vt.dump")
            V, status = frame.data[:, 1], frame.data[:, 2]
            ok = status == 0  # incomplete cells (status 5) are bounds, not Voronoi cells
            diff = float(np.max(np.abs(V - pc_volumes)[ok] / pc_volumes[ok]))
            rows.append((kind, D, fix_us, timer_us, pc_us, fix_us / pc_us, diff, incomplete))
            print(f"  {kind:10s} D = {D:3.1f}: fix {fix_us:7.2f} us (fix_time {timer_us:7.2f} us) "
                  f"ParticleCells {pc_us:7.2f} us per particle", flush=True)
    print()
    print(f"{'packing':10s} {'D':>4s} {'fix us/particle-step':>21s} {'fix_time us':>12s} "
          f"{'ParticleCells us':>17s} {'ratio':>6s} {'max |dV|/V':>11s} {'incomplete':>10s}")
    for kind, D, fix_us, timer_us, pc_us, ratio, diff, incomplete in rows:
        print(f"{kind:10s} {D:4.1f} {fix_us:21.2f} {timer_us:12.2f} {pc_us:17.2f} {ratio:6.2f} {diff:11.1e}"
              f" {incomplete:10d}")
    print("# fix: (Modify time of mode exact - Modify time of bare) / (particles x steps); "
          "fix_time: the fix's own timer (setup included); ratio = fix / ParticleCells; "
          "max |dV|/V over the fix's complete cells; incomplete: cells of status 5 (the "
          "cutoff is too short for them; ParticleCells grows its radius)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
