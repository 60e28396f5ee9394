"""Per-cell cost of the exact engines against voro++ (reused cell), one run per family and n.

    python bench/engine_probe.py [--cells 5000] [--repeats 7] [--ns 6,10,14,20,30] [--keep DIR]

Cells as bench/run.py makes them (fib, iso, the paper's random polyhedra); the C++ side is
bench/engine_probe.cpp (its `only` mode runs one code once, for callgrind).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run as bench_run  # noqa: E402  (the cell families of the main benchmark)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cells", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--ns", default="6,10,14,20,30")
    ap.add_argument("--families", default="fib,iso,paper")
    ap.add_argument("--keep", help="write the cell files and the executable here")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    tmp = Path(args.keep) if args.keep else Path(tempfile.mkdtemp())
    tmp.mkdir(parents=True, exist_ok=True)
    exe = tmp / "engine_probe"
    cxx = os.environ.get("CXX", shutil.which("g++") or "c++")
    cmd = [cxx, "-std=c++17", "-O2", "-g", f"-I{HERE.parent / 'include'}", str(HERE / "engine_probe.cpp"), "-o", str(exe),
           "-lvoro++"]
    subprocess.run(cmd, check=True)
    makers = {"fib": bench_run.fib_cells, "iso": bench_run.iso_cells, "paper": bench_run.paper_cells}
    for fam in args.families.split(","):
        for n in (int(x) for x in args.ns.split(",")):
            path = tmp / f"{fam}{n}.bin"
            if not path.exists():
                bench_run.write_cells(path, makers[fam](n, args.cells, rng))
            out = subprocess.run([str(exe), "time", str(path), str(args.repeats)], capture_output=True, text=True, check=True)
            print(f"== {fam} n={n}, {args.cells} cells, medians of {args.repeats}")
            print(out.stdout, end="")
    if not args.keep:
        shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
