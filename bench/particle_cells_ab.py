"""A/B benchmark of the per-particle cells: two versions of the C++ headers side by side on
the same points, against voro++'s container, volumes only, one thread.

    python bench/particle_cells_ab.py [--base main] [--n 20000] [--repeats 3] [--rounds 3]
                                      [--kind random dense dense-poly fcc]

bench/particle_cells_ab.cpp (compute_particle_cells as ParticleCells calls it by default:
cutoff mode, 2.5 spacings, grow) is compiled twice with the Python extension's Release
flags: against the `include/` tree of git revision --base (extracted with `git archive`)
and against this checkout's.  voro++ is bench/particles.py's container program (one reused
`voronoicell`).  The points are bench/particles.py's `points` (same seed: same sets).  Each
round runs base, new and voro++ one after the other, --repeats each; the medians are over
every repeat of every round, so that a change of the machine's load hits all three alike.
Printed: medians of wall and CPU time (thread CPU for vorotrack, process CPU for voro++,
both single-threaded), the ratios new / base and each / voro++ in CPU time, and the largest
relative volume difference of new to base and to voro++.  A measurement, not a test.
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import io
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import particles  # noqa: E402  (the point sets and the voro++ program)


def extract_include(rev: str, dest: Path) -> Path:
    """The include/ tree of git revision `rev` under dest; returns the include directory."""
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "include"],
                          check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(dest)
    return dest / "include"


def compile_driver(include: Path, exe: Path) -> None:
    cxx = os.environ.get("CXX", shutil.which("g++") or "c++")
    subprocess.run([cxx, "-std=c++17", "-O3", "-DNDEBUG", f"-I{include}", str(HERE / "particle_cells_ab.cpp"),
                    "-o", str(exe), "-lpthread"], check=True)


def run_driver(exe: Path, pts: Path, out: Path):
    res = subprocess.run([str(exe), str(pts), str(out)], capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"{exe.name} failed: {res.stderr.strip()}")
    lines = res.stdout.split("\n")
    times = [(float(s.split()[1]), float(s.split()[2])) for s in lines if s.startswith("time")]
    stats = [tuple(map(float, s.split()[1:])) for s in lines if s.startswith("rows")][0]
    return times, stats, np.fromfile(out, dtype=np.float64)


def bench_kind(kind, args, rng, work: Path, exes: dict) -> None:
    x, a, L, radical, note = particles.points(args.n, kind, rng)
    n = len(x)
    pts = work / f"{kind}.bin"
    with open(pts, "wb") as fh:
        fh.write(np.int64(n).tobytes() + np.float64(L).tobytes() + np.int32(args.repeats).tobytes()
                 + np.int32(1 if radical else 0).tobytes())
        fh.write(np.ascontiguousarray(np.column_stack([x, a]), dtype=np.float64).tobytes())
    times = {"base": [], "new": [], "voro++": []}
    vols, stats = {}, {}
    for _ in range(args.rounds):
        for who in ("base", "new"):
            t, s, v = run_driver(exes[who], pts, work / f"{who}.vol")
            times[who] += t
            vols[who], stats[who] = v, s
        t, v = particles.time_voro(x, a, L, radical, args.repeats, work)
        times["voro++"] += t
        vols["voro++"] = v
    load = os.getloadavg()[0]
    wall = {k: statistics.median(w for w, _ in v) for k, v in times.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in times.items()}
    print(f"\n{kind}: {n} particles, {note}; {'radical planes' if radical else 'bisectors'}; "
          f"load average {load:.1f} at the end")
    for k in times:
        extra = (f"   {stats[k][0]:.1f} candidates, {stats[k][1]:.2f} rows per cell" if k in stats else "")
        print(f"  {k:7s} {wall[k] / n * 1e6:7.2f} us wall  {cpu[k] / n * 1e6:7.2f} us cpu  "
              f"({len(times[k])} runs){extra}")
    print(f"  cpu ratios: new / base {cpu['new'] / cpu['base']:.3f};  base / voro++ {cpu['base'] / cpu['voro++']:.3f};"
          f"  new / voro++ {cpu['new'] / cpu['voro++']:.3f}")
    print(f"  max |V_new / V_base - 1| {np.abs(vols['new'] / vols['base'] - 1).max():.1e};  "
          f"max |V_new / V_voro++ - 1| {np.abs(vols['new'] / vols['voro++'] - 1).max():.1e}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--base", default="main", help="git revision of the baseline headers (default main)")
    ap.add_argument("--n", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--kind", nargs="+", choices=("random", "dense", "dense-poly", "fcc"),
                    default=["random", "dense", "dense-poly", "fcc"])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    if args.n < 1 or args.repeats < 1 or args.rounds < 1:
        ap.error("--n, --repeats and --rounds must be >= 1")
    if not Path("/usr/include/voro++/voro++.hh").exists():
        ap.error("voro++'s headers (/usr/include/voro++) are needed for the comparison")
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exes = {"base": work / "ab_base", "new": work / "ab_new"}
        compile_driver(extract_include(args.base, work / "base"), exes["base"])
        compile_driver(ROOT / "include", exes["new"])
        print(f"base = {args.base} ({subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '--short', args.base], capture_output=True, text=True).stdout.strip()}), "
              f"new = this checkout; medians of {args.rounds} rounds x {args.repeats} repeats")
        for kind in args.kind:
            bench_kind(kind, args, rng, work, exes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
