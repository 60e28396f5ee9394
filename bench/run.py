"""vorotrack benchmarks, side by side with voro++ and qhull (scipy) in one run.

    python bench/run.py [--quick] [--out DIR]

Per-cell times (thread CPU time, medians of repeats) of our engines (volume; volume +
gradient), voro++ (Debian's voro++-dev: `voronoicell` volume only, `voronoicell_neighbor`
with face areas and centroids) and scipy's HalfspaceIntersection + ConvexHull, on the same
cells: jittered spherical-Fibonacci directions ("fib": every plane a face), isotropic
directions ("iso", bounded), |r_k| ~ U[0.45, 0.5], n = 6, 10, 14, 20, 30, and the paper's
random polyhedra (n <= 14).  Then the batch throughput on 1 and 2 threads (1e5 and 1e6
cells) and the tracker's approximate step on 1e6 cells against a plain read of every byte
it touches (the streaming floor).  Prints medians and ratios, writes bench.csv.
"""
from __future__ import annotations

import argparse
import csv
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def fib_cells(n: int, m: int, rng) -> np.ndarray:
    """m cells of n jittered spherical-Fibonacci directions, randomly rotated."""
    from scipy.spatial.transform import Rotation

    i = np.arange(n) + 0.5
    phi, th = np.arccos(1 - 2 * i / n), np.pi * (1 + 5**0.5) * i
    base = np.stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)], 1)
    rot = Rotation.random(m, random_state=rng).as_matrix()
    d = np.einsum("mij,nj->mni", rot, base) + rng.normal(scale=0.15 / np.sqrt(n), size=(m, n, 3))
    d /= np.linalg.norm(d, axis=2)[..., None]
    return d * rng.uniform(0.45, 0.5, size=(m, n, 1))


def iso_cells(n: int, m: int, rng) -> np.ndarray:
    """m bounded cells of n isotropic directions (unbounded draws are redrawn)."""
    import vorotrack

    out = []
    while len(out) < m:
        d = rng.normal(size=(2 * m, n, 3))
        d /= np.linalg.norm(d, axis=2)[..., None]
        R = d * rng.uniform(0.45, 0.5, size=(2 * m, n, 1))
        v = vorotrack.cell_volumes(R.reshape(-1, 3), np.arange(2 * m + 1) * n)
        out.extend(R[np.isfinite(v)])
    return np.stack(out[:m])


def paper_cells(n: int, m: int, rng) -> np.ndarray:
    from vorotrack.studies.random_polyhedra import Generator

    return Generator(n, rng).polyhedra(m)


def write_cells(path: Path, R: np.ndarray) -> None:
    m, n, _ = R.shape
    with open(path, "wb") as fh:
        np.array([m], np.int64).tofile(fh)
        (np.arange(m + 1, dtype=np.int64) * n).tofile(fh)
        np.ascontiguousarray(R, dtype=np.float64).tofile(fh)


def build(exe: Path) -> None:
    cxx = os.environ.get("CXX", shutil.which("g++") or "c++")
    cmd = [cxx, "-std=c++17", "-O2", f"-I{ROOT / 'include'}", str(HERE / "cells_bench.cpp"), "-o", str(exe),
           "-lvoro++", "-pthread"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode:
        sys.exit("building the C++ bench failed (is Debian's voro++-dev installed?  apt-get install -y voro++-dev)\n"
                 + " ".join(cmd) + "\n" + res.stderr)


def run_cpp(exe: Path, mode: str, cells: Path, repeats: int) -> list[dict]:
    res = subprocess.run([str(exe), mode, str(cells), str(repeats)], capture_output=True, text=True)
    if res.returncode:
        sys.exit(f"cells_bench {mode} failed:\n{res.stderr}")
    if res.stderr.strip():
        print("   ", res.stderr.strip())
    rows = []
    for line in res.stdout.strip().splitlines():
        code, what, n, cells_, t = line.split(",")
        rows.append({"code": code, "what": what, "n": int(n), "cells": int(cells_), "seconds": float(t)})
    return rows


def time_scipy(R: np.ndarray, repeats: int) -> float:
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    def once():
        for cell in R:
            hs = np.hstack([cell, -(cell * cell).sum(1)[:, None]])
            ConvexHull(HalfspaceIntersection(hs, np.zeros(3)).intersections).volume

    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        once()
        times.append(time.thread_time() - t0)
    return float(np.median(times)) / len(R)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run (numbers meaningless)")
    ap.add_argument("--out", default="bench-out", help="folder for bench.csv (default ./bench-out)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--stream-only", action="store_true",
                    help="only the tracker step (both update rules) against the streaming floor")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = args.quick
    per_cell_m, scipy_m, repeats = (200, 20, 1) if quick else (20000, 400, 5)
    batch_sizes = (2000,) if quick else (100_000, 1_000_000)
    stream_m = 5000 if quick else 1_000_000
    ns = (6, 14) if quick else (6, 10, 14, 20, 30)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        exe = tmp / "cells_bench"
        build(exe)
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}")
        families = [("fib", fib_cells, ns), ("iso", iso_cells, ns), ("paper", paper_cells, tuple(n for n in ns if n <= 14))]
        if args.stream_only:
            families, batch_sizes = [], ()
        for family, make, fam_ns in families:
            for n in fam_ns:
                R = make(n, per_cell_m, rng)
                path = tmp / f"{family}{n}.bin"
                write_cells(path, R)
                got = run_cpp(exe, "per-cell", path, repeats)
                got.append({"code": "scipy", "what": "volume", "n": n, "cells": min(scipy_m, len(R)),
                            "seconds": time_scipy(R[:scipy_m], max(1, repeats // 2))})
                for r in got:
                    r["family"] = family
                rows += got
                print_per_cell(family, n, got)
        R = fib_cells(14, max(batch_sizes), rng) if batch_sizes else None
        for m in batch_sizes:
            path = tmp / f"batch{m}.bin"
            write_cells(path, R[:m])
            got = run_cpp(exe, "batch", path, max(1, repeats // 2))
            for r in got:
                r["family"] = "fib"
            rows += got
            t1, t2 = got[0]["seconds"], got[1]["seconds"]
            print(f"batch, fib n=14, {m} cells, volume+gradient: 1 thread {t1 * 1e6:.3f} µs/cell, "
                  f"2 threads {t2 * 1e6:.3f} µs/cell, speed-up {t1 / t2:.2f}x")
        path = tmp / "stream.bin"
        write_cells(path, fib_cells(14, stream_m, rng))
        got = run_cpp(exe, "stream", path, repeats)
        for r in got:
            r["family"] = "fib"
        rows += got
        t_of = {r["code"]: r["seconds"] for r in got}
        ts, tt, tf = t_of["tracker-step"], t_of["tracker-step-tolerance"], t_of["stream-floor"]
        print(f"tracker step, n=14, {stream_m} cells, all approximate: paper rule {ts * 1e9:.1f} ns/cell, "
              f"tolerance rule {tt * 1e9:.1f} ns/cell; streaming floor {tf * 1e9:.1f} ns/cell; "
              f"ratios {ts / tf:.2f} and {tt / tf:.2f}")
    with open(out / "bench.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["family", "code", "what", "n", "cells", "seconds"])
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out / 'bench.csv'}")
    return 0


def print_per_cell(family: str, n: int, got: list[dict]) -> None:
    t = {(r["code"], r["what"]): r["seconds"] for r in got}
    ref = t[("voro++", "volume")]
    print(f"{family} n={n}:  (µs per cell; ratio to voro++ volume-only)")
    for (code, what), s in t.items():
        print(f"    {code:8s} {what:24s} {s * 1e6:9.3f}  {s / ref:7.2f}")


if __name__ == "__main__":
    sys.exit(main())
