#!/usr/bin/env python3
"""Benchmark of fix voronoi/track on the paper's die case.

The deck is the compaction study's (vorotrack/data/compact/in.compact, with its variables
from vorotrack.studies.compaction.runner.deck_variables and the fix's columns from the
study's columns module), so the benchmark runs exactly what `vorotrack compact` runs.
On 1 rank, two windows of N steps (default 20,000):
  loose  the shipped bed (die_bed.data), at the start of compaction;
  dense  a restart written at mid-compaction (0.26 s of punch travel at 5 mm/s,
         1,884,058 steps from the bed, made once by the study's quick_start and cached in
         the work directory);
and in each window these configurations, each repeated (default 3 times, interleaved):
  bare         LAMMPS alone
  approx_1e-3  fix voronoi/track mode approx epsilon 1e-3 (faces yes)
  approx_1e-2  fix voronoi/track mode approx epsilon 1e-2 (faces yes)
  exact        fix voronoi/track mode exact (faces no: volumes only, as the paper's "exact")
  voronoi      compute voronoi/atom invoked every step (fix ave/atom 1 1 1)
It prints the median microseconds per step (LAMMPS "Loop time"), the ratio to bare, the
fix's own timer (global entry fix_time) as a share of the loop time, and
the fix's own counters (exact updates by cause), and writes everything as JSON.

    python bench/lammps_die.py [--steps 20000] [--repeats 3] [--workdir DIR] [--json FILE]
                               [--plugin-dir DIR] [--quick]

--plugin-dir runs the wheel's lmp binary with LAMMPS_PLUGIN_PATH=DIR only (e.g. a build of
lammps/ against a modified core); by default the installed plugin is used through the
wheel's `lmp` launcher (pip install ./lammps).
"""
from __future__ import annotations

import argparse
import json
import re
import statistics
import tempfile
import time
from pathlib import Path

from vorotrack import _lammps
from vorotrack.studies.compaction import columns
from vorotrack.studies.compaction.quick_start import make_quick_start
from vorotrack.studies.compaction.runner import DATA, deck_variables, restart_start

MID_STEPS = 1_884_058  # 0.26 s / 1.38e-7 s: half of the paper's punch travel

# Each configuration: the study's mode (deck_variables' vt and eps) and the fix's faces option.
CONFIGS = {
    "bare": {"vt": "bare"},
    "approx_1e-3": {"vt": "approx", "eps": 1e-3, "faces": "yes"},
    "approx_1e-2": {"vt": "approx", "eps": 1e-2, "faces": "yes"},
    "exact": {"vt": "exact", "faces": "no"},
    "voronoi": {"vt": "voronoi"},
}


def deck(config: str, nsteps: int, start: dict) -> dict:
    """The study deck's variables for one configuration: thermo only at the end, compute
    voronoi/atom every step (voronoi), no threshold-update records."""
    c = CONFIGS[config]
    v = deck_variables(c["vt"], c.get("eps"), None, nsteps, start, thermo_every=nsteps, voronoi_every=1,
                       check_every=0)
    v.update(faces=c.get("faces", "no"), records=0)
    return v


def lmp_cmd(plugin_dir: str | None) -> tuple[list[str] | None, dict]:
    """(launcher, environment): None (the wheel's lmp launcher with the installed plugin),
    or the wheel's binary with LAMMPS_PLUGIN_PATH = plugin_dir only."""
    env = _lammps.environment()
    if plugin_dir is None:
        return None, env
    import importlib.util
    import vorotrack_lammps

    spec = importlib.util.find_spec("lammps")
    binary = Path(spec.origin).parent / "lmp"
    env["LAMMPS_PLUGIN_PATH"] = str(Path(plugin_dir).resolve())
    mpi = vorotrack_lammps.mpi_library_dir()
    env["LD_LIBRARY_PATH"] = ":".join(p for p in (mpi, env.get("LD_LIBRARY_PATH")) if p)
    return [str(binary)], env


def run(cmd: list[str] | None, env: dict, cwd: Path, variables: dict, timeout: float = 7200) -> str:
    """The study's deck in ``cwd``; its output (LammpsError with the ERROR line on failure)."""
    return _lammps.run(DATA / "in.compact", cwd, variables, timeout=timeout, env=env, launcher=cmd).stdout


def last_thermo(out: str) -> dict:
    rows = _lammps.thermo_rows(out)
    return rows[-1] if rows else {}


def section_times(out: str) -> dict:
    sec = {}
    for name in ("Pair", "Neigh", "Comm", "Output", "Modify", "Other"):
        m = re.search(rf"^{name}\s+\|\s+([0-9.eE+-]+)?\s*\|\s+([0-9.eE+-]+)", out, re.M)
        if m:
            sec[name] = float(m.group(2))
    return sec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mid-steps", type=int, default=MID_STEPS)
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--plugin-dir", default=None)
    ap.add_argument("--configs", default=",".join(CONFIGS))
    ap.add_argument("--quick", action="store_true", help="smoke run: 500 steps, 1 repeat, short mid run")
    args = ap.parse_args(argv)
    if args.quick:
        args.steps, args.repeats, args.mid_steps = 500, 1, 5000
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        ap.error(f"--configs: unknown {', '.join(unknown)}; choose from {', '.join(CONFIGS)}")
    work = args.workdir or Path(tempfile.mkdtemp(prefix="lammps_die_bench_"))
    work.mkdir(parents=True, exist_ok=True)
    cmd, env = lmp_cmd(args.plugin_dir)
    print(f"# work directory {work}; lmp: {' '.join(cmd or _lammps.command())}"
          + (f" with LAMMPS_PLUGIN_PATH={env['LAMMPS_PLUGIN_PATH']}" if args.plugin_dir else ""))

    mid_name = f"die_mid_{args.mid_steps}"
    mid, mid_info = work / f"{mid_name}.restart", work / f"{mid_name}.json"
    if mid.exists() and mid_info.exists():
        info = json.loads(mid_info.read_text())
    else:
        print(f"# making the mid-compaction restart ({args.mid_steps} steps, bare) ...", flush=True)
        t0 = time.time()
        info = make_quick_start(args.mid_steps, work, name=mid_name, env=env, launcher=cmd)
        print(f"#   done in {time.time() - t0:.0f} s", flush=True)

    windows = {
        "loose": {"kind": "data", "file": str(DATA / "die_bed.data"), "step": 0},
        "dense": restart_start(mid, info),
    }
    exact_key, approx_key = columns.global_key("exact_updates"), columns.global_key("approx_evals")
    time_key = columns.global_key("fix_time")
    results = {w: {c: {"us_per_step": [], "fix_share": [], "thermo": None, "sections": []} for c in configs}
               for w in windows}
    for rep in range(args.repeats):
        for w, start in windows.items():
            order = configs if rep % 2 == 0 else list(reversed(configs))
            for c in order:
                out = run(cmd, env, work, deck(c, args.steps, start))
                t, n = _lammps.loop_time(out)
                r = results[w][c]
                r["us_per_step"].append(1e6 * t / n)
                r["thermo"] = last_thermo(out)
                r["sections"].append(section_times(out))
                if time_key in r["thermo"]:    # the fix's own timer over the loop time
                    r["fix_share"].append(r["thermo"][time_key] / t)
                print(f"  repeat {rep + 1} {w:5s} {c:12s} {1e6 * t / n:9.2f} us/step", flush=True)

    print()
    print("# ratio = median / median of bare; ratio_min = min / min of bare (less sensitive to a"
          " busy machine)")
    print(f"{'window':6s} {'config':12s} {'median us/step':>15s} {'ratio':>8s} {'min':>9s} {'max':>9s}"
          f" {'ratio_min':>9s} {'fix share':>9s} {'exact upd/step':>15s} {'approx/step':>12s}")
    summary = {}
    for w in windows:
        bare = statistics.median(results[w]["bare"]["us_per_step"]) if "bare" in configs else None
        bare_min = min(results[w]["bare"]["us_per_step"]) if "bare" in configs else None
        for c in configs:
            r = results[w][c]
            med = statistics.median(r["us_per_step"])
            ratio = med / bare if bare else float("nan")
            ratio_min = min(r["us_per_step"]) / bare_min if bare_min else float("nan")
            th = r["thermo"] or {}
            exact = th.get(exact_key, float("nan"))
            approx = th.get(approx_key, float("nan"))
            per = lambda x: x / args.steps if x == x else float("nan")  # noqa: E731
            share = statistics.median(r["fix_share"]) if r["fix_share"] else float("nan")
            print(f"{w:6s} {c:12s} {med:15.2f} {ratio:8.3f} {min(r['us_per_step']):9.2f} "
                  f"{max(r['us_per_step']):9.2f} {ratio_min:9.3f} {share:9.3f} {per(exact):15.2f} "
                  f"{per(approx):12.2f}")
            summary.setdefault(w, {})[c] = {
                "median_us_per_step": med, "ratio_to_bare": ratio, "ratio_of_minima": ratio_min,
                "median_fix_share": share if r["fix_share"] else None,
                "runs_us_per_step": r["us_per_step"],
                "fix_vector_at_end": th, "lammps_sections_s": r["sections"]}
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"steps": args.steps, "repeats": args.repeats,
                                         "mid_steps": args.mid_steps, "results": summary}, indent=1))
        print(f"# wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
