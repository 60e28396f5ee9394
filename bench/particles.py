"""Benchmark: per-particle Voronoi / power-cell volumes of N periodic particles (cutoff mode)
with vorotrack's ParticleCells against voro++'s containers and freud, on the same points.

    python bench/particles.py [--n 100000] [--repeats 3] [--kind random dense dense-poly fcc]

Point sets: random points (density 1); a dense packing (phi = 0.60 of unit spheres, made
by relaxing random overlaps, residual overlaps printed), monodisperse and polydisperse
(radii 0.35 .. 0.65, radical planes); an FCC lattice with 1e-3 d jitter.  For each set,
one run on the same points, medians of --repeats:

  vorotrack  volumes only at 1 and 2 threads; + faces; + faces and derivatives (1 thread);
             with --reference also volumes only with engine="clip" (the cell search on the
             clip engine's session, the reference path; "auto" clips with the filtered
             engine's session)
  voro++     `container` (or `container_poly` for radii) with one reused `voronoicell`,
             as voro++'s own loops and LAMMPS's compute voronoi/atom use it, timed inside
             a small C++ program from the container's construction to the last volume
  freud      Voronoi at 1 and 2 threads (plain Voronoi only; float32 positions)

and the ratios the targets are stated in (vorotrack / voro++; 1 -> 2 threads), and the
largest relative volume difference of each to voro++.  Times are wall-clock medians; the
process CPU time (median) is printed beside them, which a machine shared with other jobs
disturbs less (the 2-thread rows' CPU time is the sum over threads).  Points are float32-exact (freud
stores single precision).  This is a measurement, not a test.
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
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <vector>
#include "voro++/voro++.hh"
using namespace voro;
// points file: n, L, repeats, poly flag, then n x (x, y, z, r)
template <class Container, class Put>
static void run(long n, double L, int repeats, std::vector<double>& vol, Put&& put) {
    const int nb = std::max(1, (int)std::round(std::cbrt(n / 5.0)));  // ~5 particles per block
    for (int r = 0; r < repeats; ++r) {
        auto t0 = std::chrono::steady_clock::now();
        const std::clock_t c0 = std::clock();
        Container con(0, L, 0, L, 0, L, nb, nb, nb, true, true, true, 8);
        for (long i = 0; i < n; ++i) put(con, i);
        voronoicell c;
        c_loop_all loop(con);
        if (loop.start()) do {
            if (con.compute_cell(c, loop)) vol[loop.pid()] = c.volume();
        } while (loop.inc());
        double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("time %.6f %.6f\n", dt, double(std::clock() - c0) / CLOCKS_PER_SEC);
    }
}
int main(int argc, char** argv) {
    FILE* fh = std::fopen(argv[1], "rb");
    long n; double L; int repeats, poly;
    if (std::fread(&n, sizeof n, 1, fh) != 1 || std::fread(&L, sizeof L, 1, fh) != 1 ||
        std::fread(&repeats, sizeof repeats, 1, fh) != 1 || std::fread(&poly, sizeof poly, 1, fh) != 1) return 2;
    std::vector<double> x(4 * n);
    if (std::fread(x.data(), sizeof(double), x.size(), fh) != x.size()) return 2;
    std::fclose(fh);
    std::vector<double> vol(n, 0.0);
    if (poly)
        run<container_poly>(n, L, repeats, vol, [&](container_poly& con, long i) {
            con.put((int)i, x[4 * i], x[4 * i + 1], x[4 * i + 2], x[4 * i + 3]);
        });
    else
        run<container>(n, L, repeats, vol, [&](container& con, long i) {
            con.put((int)i, x[4 * i], x[4 * i + 1], x[4 * i + 2]);
        });
    for (long i = 0; i < n; ++i) std::printf("%.17g\n", vol[i]);
}
"""


def _float32_exact(x, L):
    # float32-exact once centred (freud's box is centred on the origin and single precision)
    c = np.asarray((x % L) - L / 2, dtype=np.float32).astype(np.float64)
    return c + L / 2


def dense_packing(n, radii, rng, phi=0.60, sweeps=60):
    """Random points in a periodic cube at packing fraction phi of the given radii, relaxed by
    pushing overlapping pairs apart (Jacobi sweeps over scipy's KD-tree pairs): a dense,
    disordered configuration.  Returns (x, L, max overlap / (a_i + a_j))."""
    from scipy.spatial import cKDTree

    L = float((4 / 3 * np.pi * np.sum(radii ** 3) / phi) ** (1 / 3))
    x = rng.uniform(0, L, (n, 3))
    reach = 2 * radii.max()
    worst = 0.0
    for _ in range(sweeps):
        tree = cKDTree(x, boxsize=L)
        pairs = tree.query_pairs(reach, output_type="ndarray")
        d = x[pairs[:, 1]] - x[pairs[:, 0]]
        d -= L * np.round(d / L)
        dist = np.linalg.norm(d, axis=1)
        contact = radii[pairs[:, 0]] + radii[pairs[:, 1]]
        over = contact - dist
        hit = over > 0
        worst = float((over[hit] / contact[hit]).max()) if hit.any() else 0.0
        if worst < 0.02:
            break
        push = (0.5 * over[hit] / np.maximum(dist[hit], 1e-12))[:, None] * d[hit]
        move = np.zeros_like(x)
        np.add.at(move, pairs[hit, 0], -push)
        np.add.at(move, pairs[hit, 1], push)
        x = (x + move) % L
    return x, L, worst


def points(n: int, kind: str, rng):
    """(positions, radii, L, radical, note)."""
    if kind == "fcc":
        m = max(1, round((n / 4) ** (1 / 3)))
        base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
        g = np.array([[i, j, k] for i in range(m) for j in range(m) for k in range(m)], dtype=float)
        x = (g[:, None, :] + base[None]).reshape(-1, 3) + 0.25
        x += rng.uniform(-1, 1, x.shape) * 1e-3 / np.sqrt(2)  # 1e-3 of the neighbour distance
        L = float(m)
        return _float32_exact(x, L), np.zeros(len(x)), L, False, "FCC lattice, 1e-3 d jitter"
    if kind in ("dense", "dense-poly"):
        radii = np.full(n, 0.5) if kind == "dense" else rng.uniform(0.35, 0.65, n)
        x, L, worst = dense_packing(n, radii, rng)
        note = (f"dense packing, phi = 0.60, {'mono' if kind == 'dense' else 'poly'}disperse, "
                f"max residual overlap {worst:.1%} of a_i + a_j")
        return _float32_exact(x, L), radii, L, kind == "dense-poly", note
    L = float(round(n ** (1 / 3)))
    x = rng.uniform(0, L, (n, 3))
    return _float32_exact(x, L), np.zeros(n), L, False, "random points, density 1"


def time_vorotrack(x, a, L, radical, threads, repeats, faces=False, derivatives=False, engine="auto"):
    import vorotrack as vt

    box = vt.Box(L)
    times, cells = [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        cells = vt.ParticleCells(x, a, box=box, radical=radical, faces=faces, derivatives=derivatives,
                                 threads=threads, engine=engine)
        times.append((time.perf_counter() - t0, time.process_time() - c0))
        assert cells.complete.all()
    return times, cells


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
        t0, c0 = time.perf_counter(), time.process_time()
        v.compute((box, pts))
        times.append((time.perf_counter() - t0, time.process_time() - c0))
        vols = np.asarray(v.volumes, dtype=float)
    return times, vols


def time_voro(x, a, L, radical, repeats, workdir: Path):
    if not Path("/usr/include/voro++/voro++.hh").exists() or shutil.which("g++") is None:
        return None, None
    exe = workdir / "vb"
    if not exe.exists():
        (workdir / "vb.cpp").write_text(VORO_BENCH)
        subprocess.run(["g++", "-O3", "-std=c++17", str(workdir / "vb.cpp"), "-lvoro++", "-o", str(exe)], check=True)
    with open(workdir / "pts.bin", "wb") as fh:
        fh.write(np.int64(len(x)).tobytes() + np.float64(L).tobytes() + np.int32(repeats).tobytes()
                 + np.int32(1 if radical else 0).tobytes())
        fh.write(np.ascontiguousarray(np.column_stack([x, a]), dtype=np.float64).tobytes())
    out = subprocess.run([str(exe), str(workdir / "pts.bin")], check=True, capture_output=True,
                         text=True).stdout.split("\n")
    times = [(float(line.split()[1]), float(line.split()[2])) for line in out if line.startswith("time")]
    vols = np.array([float(line) for line in out if line and not line.startswith("time")])
    return times, vols


def bench_one(kind, args, rng, workdir):
    x, a, L, radical, note = points(args.n, kind, rng)
    n = len(x)
    print(f"\n{kind}: {n} particles, {note}; periodic cube L = {L:.6g}; {'radical planes' if radical else 'bisectors'}")
    rows, vols = {}, {}
    t, cells = time_vorotrack(x, a, L, radical, 1, args.repeats)
    rows["vorotrack volumes, 1 thread"], vols["vorotrack volumes, 1 thread"] = t, cells.volumes
    print(f"  vorotrack per cell: {cells.n_candidates.mean():.1f} candidates examined, {cells.n_rows.mean():.2f} "
          f"rows reached the engine, {cells.n_faces.mean():.2f} faces; sum / box - 1 = {cells.volumes.sum() / L ** 3 - 1:.1e}")
    t, c2 = time_vorotrack(x, a, L, radical, 2, args.repeats)
    rows["vorotrack volumes, 2 threads"], vols["vorotrack volumes, 2 threads"] = t, c2.volumes
    if args.reference:
        t, cr = time_vorotrack(x, a, L, radical, 1, args.repeats, engine="clip")
        rows["vorotrack volumes, clip session, 1 thr"], vols["vorotrack volumes, clip session, 1 thr"] = t, cr.volumes
    t, cf = time_vorotrack(x, a, L, radical, 1, args.repeats, faces=True)
    rows["vorotrack + faces, 1 thread"], vols["vorotrack + faces, 1 thread"] = t, cf.volumes
    t, cd = time_vorotrack(x, a, L, radical, 1, args.repeats, faces=True, derivatives=True)
    rows["vorotrack + faces + dV/dx, 1 thread"], vols["vorotrack + faces + dV/dx, 1 thread"] = t, cd.volumes
    if not radical:
        for th in (1, 2):
            t, v = time_freud(x, L, th, args.repeats)
            if t is not None:
                rows[f"freud, {th} thread{'s' if th > 1 else ''}"], vols[f"freud, {th} thread{'s' if th > 1 else ''}"] = t, v
    voro_name = f"voro++ {'container_poly' if radical else 'container'}, 1 thread"
    t, v_voro = time_voro(x, a, L, radical, args.repeats, workdir)
    if t is not None:
        rows[voro_name], vols[voro_name] = t, v_voro
    med = {k: statistics.median(w for w, _ in v) for k, v in rows.items()}
    cpu = {k: statistics.median(c for _, c in v) for k, v in rows.items()}
    for k, v in med.items():
        diff = f"{np.abs(vols[k] / v_voro - 1).max():.1e}" if v_voro is not None and k != voro_name else "-"
        print(f"  {k:38s} {v:8.3f} s  {v / n * 1e6:7.2f} us/particle  (cpu {cpu[k] / n * 1e6:7.2f})"
              f"   max |V/V_voro++ - 1| {diff}")
    base = med["vorotrack volumes, 1 thread"]
    print(f"  vorotrack 1 -> 2 threads: {base / med['vorotrack volumes, 2 threads']:.2f}x  (target >= 1.8)")
    if voro_name in med:
        vv = med[voro_name]
        print(f"  vorotrack volumes / {voro_name}: {base / vv:.2f}  (target <= 0.5); cpu time "
              f"{cpu['vorotrack volumes, 1 thread'] / cpu[voro_name]:.2f}")
        if "vorotrack volumes, clip session, 1 thr" in med:
            print(f"  vorotrack volumes, clip session / {voro_name}: "
                  f"{med['vorotrack volumes, clip session, 1 thr'] / vv:.2f}; cpu time "
                  f"{cpu['vorotrack volumes, clip session, 1 thr'] / cpu[voro_name]:.2f}")
        print(f"  vorotrack + faces + dV/dx / {voro_name}: {med['vorotrack + faces + dV/dx, 1 thread'] / vv:.2f}  "
              f"(target <= 1.0); cpu time {cpu['vorotrack + faces + dV/dx, 1 thread'] / cpu[voro_name]:.2f}")
    if "freud, 1 thread" in med:
        print(f"  vorotrack volumes / freud 1 thread: {base / med['freud, 1 thread']:.2f}; "
              f"2 threads / freud 2 threads: {med['vorotrack volumes, 2 threads'] / med['freud, 2 threads']:.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--kind", nargs="+", choices=("random", "dense", "dense-poly", "fcc"),
                    default=["random", "dense", "dense-poly", "fcc"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--reference", action="store_true",
                    help='also time volumes only with engine="clip" (the reference session)')
    args = ap.parse_args(argv)
    if args.n < 1 or args.repeats < 1:
        ap.error("--n and --repeats must be >= 1")
    rng = np.random.default_rng(args.seed)
    print(f"medians of {args.repeats} run(s), one run of every tool on the same points")
    with tempfile.TemporaryDirectory() as tmp:
        for kind in args.kind:
            bench_one(kind, args, rng, Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
