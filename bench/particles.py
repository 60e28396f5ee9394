"""Benchmark: Voronoi volumes of N periodic particles (cutoff mode) with vorotrack's
ParticleCells against freud's Voronoi and voro++'s container, on the same points.

    python bench/particles.py [--n 100000] [--repeats 3] [--kind random|fcc]

Prints the median wall time of each (vorotrack on 1 and 2 threads, freud on 1 and 2
threads, voro++ on 1 thread), the ratios, and the largest relative difference between the
volumes.  Points are float32-exact (freud stores single precision).  voro++ is timed inside
a small C++ program (compiled here against Debian's voro++-dev) from the container's
construction to the last volume; vorotrack and freud are timed around the Python call.
This is a measurement, not a test.
"""
from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

VORO_BENCH = r"""
#include <chrono>
#include <cstdio>
#include <vector>
#include "voro++/voro++.hh"
using namespace voro;
int main(int argc, char** argv) {
    FILE* fh = std::fopen(argv[1], "rb");
    long n; double L; int repeats;
    if (std::fread(&n, sizeof n, 1, fh) != 1 || std::fread(&L, sizeof L, 1, fh) != 1 ||
        std::fread(&repeats, sizeof repeats, 1, fh) != 1) return 2;
    std::vector<double> x(3 * n);
    if (std::fread(x.data(), sizeof(double), x.size(), fh) != x.size()) return 2;
    std::fclose(fh);
    const int nb = std::max(1, (int)(L / 1.7));  // ~5 particles per block at density 1
    std::vector<double> vol(n);
    for (int r = 0; r < repeats; ++r) {
        auto t0 = std::chrono::steady_clock::now();
        container con(0, L, 0, L, 0, L, nb, nb, nb, true, true, true, 8);
        for (long i = 0; i < n; ++i) con.put((int)i, x[3 * i], x[3 * i + 1], x[3 * i + 2]);
        voronoicell c;
        c_loop_all loop(con);
        if (loop.start()) do {
            if (con.compute_cell(c, loop)) vol[loop.pid()] = c.volume();
        } while (loop.inc());
        double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("time %.6f\n", dt);
    }
    for (long i = 0; i < n; ++i) std::printf("%.17g\n", vol[i]);
}
"""


def points(n: int, kind: str, rng):
    if kind == "fcc":
        m = max(1, round((n / 4) ** (1 / 3)))
        base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
        g = np.array([[i, j, k] for i in range(m) for j in range(m) for k in range(m)], dtype=float)
        x = (g[:, None, :] + base[None]).reshape(-1, 3) + 0.25
        x += rng.uniform(-1, 1, x.shape) * 1e-3 / np.sqrt(2)
        L = float(m)
    else:
        L = float(round(n ** (1 / 3)))
        x = rng.uniform(0, L, (n, 3))
    # float32-exact once centred (freud's box is centred on the origin and single precision)
    c = np.asarray((x % L) - L / 2, dtype=np.float32).astype(np.float64)
    return c + L / 2, L


def time_vorotrack(x, L, threads, repeats):
    import vorotrack as vt

    box = vt.Box(L)
    times, vols = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        cells = vt.ParticleCells(x, 0.0, box=box, faces=False, derivatives=False, threads=threads)
        times.append(time.perf_counter() - t0)
        vols = cells.volumes
        assert cells.complete.all()
    return times, vols, cells


def time_freud(x, L, threads, repeats):
    try:
        import freud
    except ImportError:
        return None, None
    freud.parallel.set_num_threads(threads)
    box = freud.box.Box.cube(L)
    pts = (x - L / 2).astype(np.float32)
    times, vols = [], None
    for _ in range(repeats):
        v = freud.locality.Voronoi()
        t0 = time.perf_counter()
        v.compute((box, pts))
        times.append(time.perf_counter() - t0)
        vols = np.asarray(v.volumes, dtype=float)
    return times, vols


def time_voro(x, L, repeats):
    if not Path("/usr/include/voro++/voro++.hh").exists() or shutil.which("g++") is None:
        return None, None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "vb.cpp").write_text(VORO_BENCH)
        subprocess.run(["g++", "-O3", "-std=c++17", str(tmp / "vb.cpp"), "-lvoro++", "-o", str(tmp / "vb")],
                       check=True)
        with open(tmp / "pts.bin", "wb") as fh:
            fh.write(np.int64(len(x)).tobytes() + np.float64(L).tobytes() + np.int32(repeats).tobytes())
            fh.write(np.ascontiguousarray(x, dtype=np.float64).tobytes())
        out = subprocess.run([str(tmp / "vb"), str(tmp / "pts.bin")], check=True, capture_output=True,
                             text=True).stdout.split("\n")
    times = [float(line.split()[1]) for line in out if line.startswith("time")]
    vols = np.array([float(line) for line in out if line and not line.startswith("time")])
    return times, vols


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kind", choices=("random", "fcc"), default="random")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    x, L = points(args.n, args.kind, rng)
    print(f"{len(x)} {args.kind} points, periodic cube L = {L:g}, {args.repeats} repeats (medians)")
    rows = {}
    t1, v_ours, cells = time_vorotrack(x, L, 1, args.repeats)
    rows["vorotrack, 1 thread"] = t1
    print(f"  vorotrack rows per cell: mean {cells.n_rows.mean():.2f}, faces {cells.n_faces.mean():.2f}; "
          f"sum/box - 1 = {v_ours.sum() / L ** 3 - 1:.2e}")
    rows["vorotrack, 2 threads"], _, _ = time_vorotrack(x, L, 2, args.repeats)
    ft1, v_freud = time_freud(x, L, 1, args.repeats)
    if ft1 is not None:
        rows["freud, 1 thread"] = ft1
        rows["freud, 2 threads"], _ = time_freud(x, L, 2, args.repeats)
    vt1, v_voro = time_voro(x, L, args.repeats)
    if vt1 is not None:
        rows["voro++ container, 1 thread"] = vt1
    med = {k: statistics.median(v) for k, v in rows.items()}
    for k, v in med.items():
        print(f"  {k:28s} {v:9.3f} s   ({', '.join(f'{t:.3f}' for t in rows[k])})")
    base = med["vorotrack, 1 thread"]
    print(f"  speedup vorotrack 1 -> 2 threads: {base / med['vorotrack, 2 threads']:.2f}x")
    for k in ("freud, 1 thread", "voro++ container, 1 thread"):
        if k in med:
            print(f"  {k} / vorotrack 1 thread: {med[k] / base:.3f}  (> 1: vorotrack faster)")
    for name, v in (("freud", v_freud), ("voro++", v_voro)):
        if v is not None:
            print(f"  max |V_vorotrack / V_{name} - 1| = {np.abs(v_ours / v - 1).max():.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
