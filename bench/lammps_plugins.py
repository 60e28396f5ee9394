#!/usr/bin/env python3
"""fix voronoi/track builds side by side: the fix's own timer (global entry fix_time) per
particle-step, for two or more plugin builds on the cached jammed bed of
bench/lammps_scale.py (10,100 spheres; made there once, `python bench/lammps_scale.py`),
interleaved (the order reversed every other repeat), medians and ratios to the first build.

    python bench/lammps_plugins.py --plugins old=DIR1,new=DIR2 [--modes contact,cutoff]
                                   [--steps 200] [--repeats 3] [--static]

Each DIR holds a voronoitrackplugin.so (LAMMPS_PLUGIN_PATH is set to DIR alone), e.g. built
from a checkout with the wheel's headers (Release flags, as pip install ./lammps builds it):

    L=$(python -c "import lammps, os; print(os.path.dirname(lammps.__file__))")
    for f in voronoitrackplugin fix_voronoi_track fix_voronoi_track_pressure; do
      g++ -std=c++17 -O3 -DNDEBUG -fPIC -DLAMMPS_SMALLBIG -Ilammps -Iinclude -I$L/include/lammps \\
          -I$VIRTUAL_ENV/include -c lammps/$f.cpp -o DIR/$f.o; done
    g++ -shared -o DIR/voronoitrackplugin.so DIR/*.o $L/liblammps.so.0

Modes are lammps_scale.py's (contact: epsilon 1e-3; cutoff: neighbors cutoff 2.0); the
jammed bed is compressed by fix deform as there (--static: without fix deform).  A build
whose stderr has lines "PROF ..." (a profiling build) has its last one printed.  Printed per
run: fix_time, ns per particle-step, the counters approximate and exact_updates (equal for
builds that track alike).  The machine may be shared: the spread of the repeats is printed
with the medians.  fix_time is wall time; on a loaded machine each run also gets "cpu": the
same per particle-step times LAMMPS's "% CPU use" of the loop (the process's CPU time over
the loop's wall time), an estimate of the fix's CPU time that assumes the fix got the loop's
share of a core, with its own medians and ratios."""
from __future__ import annotations

import argparse
import re
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import lammps_die  # noqa: E402  (lmp_cmd: the wheel's binary with one plugin directory)
import lammps_scale as ls  # noqa: E402

from vorotrack import _lammps  # noqa: E402

JAMMED = ls.Bed("jammed", 10100, 0.675, 10000, 3000)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plugins", required=True, help="label=DIR,label=DIR,... (the first is the baseline)")
    ap.add_argument("--modes", default="contact,cutoff")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--static", action="store_true", help="the bed without fix deform")
    ap.add_argument("--workdir", type=Path, default=Path.home() / ".cache" / "vorotrack" / "lammps_scale")
    args = ap.parse_args(argv)
    plugins = dict(p.split("=", 1) for p in args.plugins.split(","))
    for label, d in plugins.items():
        if not (Path(d) / "voronoitrackplugin.so").is_file():
            raise SystemExit(f"--plugins {label}={d}: no voronoitrackplugin.so in that directory")
    data = args.workdir / JAMMED.file
    if not data.is_file():
        raise SystemExit(f"no cached bed {data}: make it once with python bench/lammps_scale.py")
    modes = args.modes.split(",")
    for m in modes:
        if m not in ls.MODES or "fix" not in ls.MODES[m]:
            raise SystemExit(f"--modes: {m} is not a fix mode of lammps_scale.py")
    res: dict = {}
    for r in range(args.repeats):
        order = list(plugins.items())[:: -1 if r % 2 else 1]
        for mode in modes:
            for label, d in order:
                deck = ls.run_deck(JAMMED, data, mode, args.steps)
                if args.static:
                    deck = "\n".join(line for line in deck.splitlines() if not line.startswith("fix def "))
                cmd, env = lammps_die.lmp_cmd(d)
                out = _lammps.run(deck, args.workdir / "plugins" / label, timeout=7200, env=env, launcher=cmd)
                row = _lammps.thermo_rows(out.stdout)[-1]
                v = ls.fix_vector(row)
                n = row.get("Atoms", row.get("atoms"))
                per = 1e9 * v["fix_time"] / (n * v["steps"])
                use = re.findall(r"^([0-9.]+)% CPU use", out.stdout, re.M)
                cpu = per * float(use[-1]) / 100.0 if use else float("nan")
                res.setdefault((mode, label), []).append(per)
                res.setdefault((mode, label, "cpu"), []).append(cpu)
                prof = re.findall(r"^PROF .*$", out.stderr, re.M)
                print(f"repeat {r} {mode:8s} {label:8s} fix_time {v['fix_time']:8.3f} s {per:8.1f} ns/particle-step"
                      f"  cpu {cpu:8.1f}  approximate {v['approximate']:.0f} exact_updates {v['exact_updates']:.0f}"
                      f"  {prof[-1] if prof else ''}", flush=True)
    first = next(iter(plugins))
    for kind, what in (((), "fix_time"), (("cpu",), "fix_time x CPU use")):
        print(f"medians of {what} per particle-step ({args.repeats} repeats, min-max):")
        for mode in modes:
            base = statistics.median(res[(mode, first) + kind])
            for label in plugins:
                xs = res[(mode, label) + kind]
                m = statistics.median(xs)
                print(f"  {mode:8s} {label:8s} {m:8.1f} ns  ({min(xs):.1f}-{max(xs):.1f})  ratio to {first} {m / base:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
