"""Per-cell cost of the exact engines against voro++ (reused cell), one run per family and n,
and what the Python batch path adds to the C++ time.

    python bench/engine_probe.py [--cells 5000] [--repeats 7] [--ns 6,10,14,20,30] [--keep DIR]

Cells as bench/run.py makes them (fib, iso, the paper's random polyhedra); the C++ side is
bench/engine_probe.cpp (its `only` mode runs one code once, for callgrind), built with the
Python extension's Release flags.  After it, in this process, on the same cells:
`cell_geometries(R, offsets, threads=1)` with the outputs of the C++ V + G code (face areas
and the gradient) and with every output (the default), thread-CPU medians of the same
number of passes, validation and conversion included; the overhead is against the C++
fast V + G median of the same run.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import run as bench_run  # noqa: E402  (the cell families of the main benchmark)


def read_cells(path: Path):
    """R and offsets of a cell file (bench/cell_file.hpp's layout)."""
    raw = np.fromfile(path, dtype=np.int64, count=1)
    m = int(raw[0])
    offsets = np.fromfile(path, dtype=np.int64, count=m + 2)[1:]
    R = np.fromfile(path, dtype=np.float64, offset=8 * (m + 2)).reshape(-1, 3)
    return R, offsets


def settle(path: Path, diffs) -> None:
    """An exact verdict (rational arithmetic, tests/_reference.py) on each listed cell."""
    if not diffs:
        return
    exact_volume = bench_run.exact_reference()
    R, offsets = read_cells(path)
    for c, a, b in diffs:
        c, a, b = int(c), float(a), float(b)
        e = exact_volume(R[offsets[c]:offsets[c + 1]])
        ea, eb = abs(a - e) / e, abs(b - e) / e
        who = "vorotrack" if ea < eb else "voro++" if eb < ea else "neither"
        print(f"cell {c}: exact {e:.17g}; vorotrack fast off by {ea:.1e}, voro++ by {eb:.1e}: {who} is closer")


def python_overhead(path: Path, cpp_us: dict, repeats: int) -> None:
    """cell_geometries(threads=1) on the file's cells against the C++ fast V + G median."""
    import vorotrack

    R, offsets = read_cells(path)
    m = len(offsets) - 1
    for label, outputs in (("python V+G", ("face_areas", "gradient")), ("python all", None)):
        t = []
        for _ in range(repeats):
            t0 = time.thread_time()
            vorotrack.cell_geometries(R, offsets, threads=1, outputs=outputs)
            t.append((time.thread_time() - t0) / m * 1e6)
        med = float(np.median(t))
        print(f"{label:<10} {med:8.3f} us  {med / cpp_us['voro++']:6.3f}x voro++   "
              f"({100 * (med / cpp_us['fast-VG'] - 1):+.1f} % over C++ fast-VG)")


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
    # The Python extension's Release flags, so that C++ and Python time the same code.
    cmd = [cxx, "-std=c++17", "-O3", "-DNDEBUG", "-g", f"-I{HERE.parent / 'include'}", str(HERE / "engine_probe.cpp"),
           "-o", str(exe), "-lvoro++"]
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
            times = {line.split()[0]: float(line.split()[1]) for line in out.stdout.splitlines() if " us " in line}
            settle(path, [line.split()[1:] for line in out.stdout.splitlines() if line.startswith("volume-diff")])
            python_overhead(path, times, args.repeats)
            sys.stdout.flush()
    if not args.keep:
        shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
