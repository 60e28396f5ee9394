"""vorotrack's engine benchmark, side by side with voro++ and qhull (scipy) in one run.

    python bench/run.py [--quick] [--out DIR] [--cells M] [--no-callgrind]

Per-cell times (thread CPU time, medians of repeats, one thread) on the same cells of
  * vorotrack (C++ `compute_cell`): volume only; volume + face areas + centroids ("faces");
    volume + gradient G = dV/dR;
  * vorotrack from Python: `cell_volumes(..., threads=1)` and `cell_geometries(...,
    threads=1)` (every per-row output: areas, centroids, G, dV/dR, dV/df), and the C++
    `compute_cells` on one thread with the same outputs — the Python path's overhead;
  * voro++ (Debian's voro++-dev) as its users run it — one reused `voronoicell` /
    `voronoicell_neighbor`, `init()` per cell — and, beside it, with a cell object
    constructed per cell (the constructor allocates);
  * geogram's VBW::ConvexCell (when the PyPI wheel `geogram` is installed: it ships
    libgeogram.a), reused, volume and volume + faces (a walk around each face), with its
    default exact predicates and with plain doubles;
  * scipy's HalfspaceIntersection + ConvexHull (a few hundred cells).
Cells r_k.x <= |r_k|^2: jittered spherical-Fibonacci directions ("fib": every plane a
face), isotropic directions ("iso", bounded draws), |r_k| ~ U[0.45, 0.5], n = 6, 10, 14, 20,
30, and the paper's random polyhedra (SPEC §6, "paper", n <= 14: its angle rule cannot
place 20 or 30 directions).  Volumes are checked against voro++'s; a cell differing by more
than 1e-12 relative is settled against an exact rational volume.  Instruction counts
(valgrind --tool=callgrind) back the headline ratio, vorotrack V + G / voro++ volume only.
Then the batch throughput on 1 and 2 threads and the tracker's approximate step against a
plain read of every byte it touches (the streaming floor); with `--baseline REV`, the same
step of the tracker of git revision REV beside it (built from that revision's headers),
the two run in alternation on the same cells.  Writes bench.csv (times) and callgrind.csv
(instructions per cell).
"""
from __future__ import annotations

import argparse
import csv
import importlib.util
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: The project's goal for vorotrack V + G against voro++'s volume alone (reused cell).
GOAL_RATIO = 0.5
#: Volumes of the two codes count as equal below this relative difference.
AGREE = 1e-12
#: The codes compared by instruction count: (code, what) as cells_bench names them.
COUNTED = (("vorotrack", "volume+gradient"), ("vorotrack", "volume"), ("voro++ reused", "volume"),
           ("voro++ new per cell", "volume"))
COUNTED_GEOGRAM = (("geogram", "volume+faces"), ("geogram plain doubles", "volume+faces"))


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


def geogram_flags() -> list[str] | None:
    """Compiler flags for geogram's VBW::ConvexCell from the PyPI wheel `geogram` (which ships
    libgeogram.a, its headers and its TBB), or None when it is not installed."""
    spec = importlib.util.find_spec("geogram")
    if spec is None or spec.origin is None:
        return None
    site = Path(spec.origin).resolve().parent.parent
    lib, inc, libs = site / "lib64" / "libgeogram.a", site / "include" / "geogram1", site / "geogram.libs"
    tbb = sorted(libs.glob("libtbb*.so*")) if libs.is_dir() else []
    if not (lib.is_file() and inc.is_dir() and tbb):
        return None
    return ["-DVOROTRACK_BENCH_GEOGRAM", f"-I{inc}", str(lib), str(tbb[0]), f"-Wl,-rpath,{libs}", "-fopenmp", "-ldl"]


def build(exe: Path, include: Path = ROOT / "include", geogram: bool = True) -> bool:
    """Build cells_bench against the headers in `include` (with geogram when its wheel is
    installed and `geogram`); True if geogram is in."""
    # The flags of the Python extension's Release build, so that C++ and Python time the same code.
    cxx = os.environ.get("CXX", shutil.which("g++") or "c++")
    cmd = [cxx, "-std=c++17", "-O3", "-DNDEBUG", f"-I{include}", str(HERE / "cells_bench.cpp"), "-o",
           str(exe), "-lvoro++", "-pthread"]
    if not geogram:
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode:
            sys.exit("building the C++ bench failed\n" + " ".join(cmd) + "\n" + res.stderr)
        return False
    geo = geogram_flags()
    if geo and subprocess.run(cmd + geo, capture_output=True, text=True).returncode == 0:
        return True
    print("geogram: not measured (" + ("its wheel is not installed: pip install geogram" if geo is None
                                      else "building against the installed geogram wheel failed") + ")")
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode:
        sys.exit("building the C++ bench failed (is Debian's voro++-dev installed?  apt-get install -y voro++-dev)\n"
                 + " ".join(cmd) + "\n" + res.stderr)
    return False


def run_cpp(exe: Path, mode: str, cells: Path, repeats: int) -> tuple[list[dict], list[list[str]]]:
    """Time rows of cells_bench, and its other records (volume checks) as split lines."""
    res = subprocess.run([str(exe), mode, str(cells), str(repeats)], capture_output=True, text=True)
    if res.returncode:
        sys.exit(f"cells_bench {mode} failed:\n{res.stderr}")
    if res.stderr.strip():
        print("   ", res.stderr.strip())
    rows, other = [], []
    for line in res.stdout.strip().splitlines():
        kind, *fields = line.split(",")
        if kind == "time":
            code, what, n, cells_, t = fields
            rows.append({"code": code, "what": what, "n": int(n), "cells": int(cells_), "seconds": float(t)})
        else:
            other.append([kind, *fields])
    return rows, other


def median_thread_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        fn()
        times.append(time.thread_time() - t0)
    return float(np.median(times))


def time_python(R: np.ndarray, repeats: int) -> list[dict]:
    """vorotrack's Python batch calls on one thread (validation, allocation, conversion included)."""
    import vorotrack

    m, n, _ = R.shape
    rows, offsets = R.reshape(-1, 3), np.arange(m + 1) * n
    calls = (("python cell_volumes", "volume", lambda: vorotrack.cell_volumes(rows, offsets, threads=1)),
             ("python cell_geometries", "volume+gradient",
              lambda: vorotrack.cell_geometries(rows, offsets, threads=1, outputs=("gradient",))),
             ("python cell_geometries", "all outputs", lambda: vorotrack.cell_geometries(rows, offsets, threads=1)))
    return [{"code": code, "what": what, "n": n, "cells": m, "seconds": median_thread_time(fn, repeats) / m}
            for code, what, fn in calls]


#: The families of --python-profile: (family, cell maker, largest n).
PROFILED = (("fib", fib_cells, 30), ("iso", iso_cells, 30), ("paper", paper_cells, 14))
PROFILE_WHOLE_VG = "cell_geometries, threads=1, outputs=('gradient',) (whole call)"
PROFILE_WHOLE_ALL = "cell_geometries, threads=1, all outputs (whole call)"


def profile_python(R: np.ndarray, repeats: int) -> list[tuple[str, float]]:
    """Where cell_geometries' time goes beyond the C++ call, µs per cell (thread-CPU medians).

    Uses the package's private layers (_validate, _core), so it follows their signatures.
    """
    from vorotrack import _cells, _core, _validate

    m, n, _ = R.shape
    rows, offsets = np.ascontiguousarray(R.reshape(-1, 3)), np.arange(m + 1) * n
    N = len(rows)
    offs = offsets.astype(np.int64)

    def per_cell():
        return np.empty(m), np.empty(m, np.int32), np.empty(m, np.int32), np.empty(m, np.int32)

    def per_row():
        return np.empty(N), np.empty((N, 3)), np.empty((N, 3)), np.empty((N, 3)), np.empty(N)

    def per_row_one_block():  # the same five arrays as views of one allocation
        b = np.empty(11 * N)
        return b[:N], b[N:4 * N].reshape(N, 3), b[4 * N:7 * N].reshape(N, 3), b[7 * N:10 * N].reshape(N, 3), b[10 * N:]

    kept_cell, kept_rows = per_cell(), per_row()
    for a in (*kept_cell, *kept_rows):
        a.fill(0.0)  # touched once, so the timed calls below write to resident pages

    def core(cell_out, row_out):
        _core.compute_cells(rows, None, offs, 0, 1, *cell_out, *row_out)

    gradient_only = (None, None, kept_rows[2], None, None)
    status = np.zeros(m, np.int32)
    parts = (
        ("C++ call, V+G only, outputs resident", lambda: core(kept_cell, gradient_only)),
        ("C++ call, V+G only, fresh outputs", lambda: core(per_cell(), (None, None, np.empty((N, 3)), None, None))),
        ("C++ call, all outputs, resident", lambda: core(kept_cell, kept_rows)),
        ("C++ call, all outputs, fresh", lambda: core(per_cell(), per_row())),
        ("C++ call, all outputs into one fresh block", lambda: core(per_cell(), per_row_one_block())),
        ("allocation alone (np.empty, untouched)", lambda: (per_cell(), per_row())),
        ("validation of R (dtype and shape; the core tests values)", lambda: _validate.as_rows(rows, finite=False)),
        ("validation of offsets (as_csr_offsets, as_offsets_f)", lambda: (
            _validate.as_offsets_f(None, N, _validate.as_csr_offsets(offsets, N), finite=False))),
        ("status names and result assembly", lambda: (_cells._STATUS_NAME_ARRAY.take(status), status.astype(np.int64))),
        (PROFILE_WHOLE_VG, lambda: _cells.cell_geometries(rows, offsets, threads=1, outputs=("gradient",))),
        (PROFILE_WHOLE_ALL, lambda: _cells.cell_geometries(rows, offsets, threads=1)),
    )
    return [(name, 1e6 * median_thread_time(fn, repeats) / m) for name, fn in parts]


def time_scipy(R: np.ndarray, repeats: int) -> dict:
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    def once():
        for cell in R:
            hs = np.hstack([cell, -(cell * cell).sum(1)[:, None]])
            ConvexHull(HalfspaceIntersection(hs, np.zeros(3)).intersections).volume

    return {"code": "scipy", "what": "volume", "n": R.shape[1], "cells": len(R),
            "seconds": median_thread_time(once, repeats) / len(R)}


def exact_reference():
    """tests/_reference.exact_volume: the volume in rational arithmetic (independent of vorotrack)."""
    tests = str(ROOT / "tests")
    if tests not in sys.path:  # _reference imports its sibling _exact_cell
        sys.path.insert(0, tests)
    spec = importlib.util.spec_from_file_location("vorotrack_test_reference", ROOT / "tests" / "_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.exact_volume


def settle_volume_differences(R: np.ndarray, records: list[list[str]]) -> list[str]:
    """Lines reporting the volume check; cells over AGREE get an exact verdict."""
    lines = []
    diffs = [r for r in records if r[0] == "volume-diff"]
    check = next(r for r in records if r[0] == "volume-check")
    worst = float(check[3])
    lines.append(f"max |V_vorotrack - V_voro++| / V_voro++ = {worst:.2e} over {check[2]} cells"
                 + ("" if worst <= AGREE else f" ({len(diffs)} listed above {AGREE:g}, settled exactly:)"))
    exact_volume = exact_reference() if diffs else None
    for _, c, a, b in diffs:
        c, a, b = int(c), float(a), float(b)
        e = exact_volume(R[c])
        ea, eb = abs(a - e) / e, abs(b - e) / e
        who = "vorotrack" if ea < eb else "voro++" if eb < ea else "neither"
        lines.append(f"cell {c}: exact {e:.17g}; vorotrack off by {ea:.1e}, voro++ by {eb:.1e}: {who} is closer")
    return lines


def count_instructions(exe: Path, cells: Path, codes) -> dict | None:
    """Instructions per cell of each COUNTED code (callgrind), less the setup-only pass; None without valgrind."""
    valgrind = shutil.which("valgrind")
    if not valgrind:
        return None
    m = int(np.fromfile(cells, dtype=np.int64, count=1)[0])

    def total(*code) -> int:
        with tempfile.TemporaryDirectory() as tmp:
            res = subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={tmp}/out", str(exe), "count",
                                  str(cells), *code], capture_output=True, text=True)
        if res.returncode:
            sys.exit(f"callgrind on cells_bench count {code} failed:\n{res.stderr}")
        return int(re.search(r"Collected\s*:\s*(\d+)", res.stderr).group(1))

    setup = total("none")
    return {code: (total(*code) - setup) / m for code in codes}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="tiny sizes: a smoke run (numbers meaningless)")
    ap.add_argument("--out", default="bench-out", help="folder for bench.csv and callgrind.csv (default ./bench-out)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--cells", type=int, default=None, help="cells per family and n (default 5000; quick 200)")
    ap.add_argument("--no-callgrind", action="store_true", help="skip the instruction counts")
    ap.add_argument("--python-profile", action="store_true",
                    help="only where the Python batch path's time goes (fib and iso n = 6 ... 30, paper n <= 14)")
    ap.add_argument("--stream-only", action="store_true",
                    help="only the tracker step (both update rules) against the streaming floor")
    ap.add_argument("--baseline", metavar="REV", default=None,
                    help="also time the tracker step of git revision REV (its include/ headers), in "
                         "alternation with this one on the same cells")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = args.quick
    per_cell_m, scipy_m, counted_m, repeats = (200, 20, 50, 1) if quick else (5000, 400, 1000, 5)
    if args.cells:
        per_cell_m = args.cells
    batch_sizes = (2000,) if quick else (100_000, 1_000_000)
    stream_m = 5000 if quick else 1_000_000
    ns = (6, 14) if quick else (6, 10, 14, 20, 30)

    if args.python_profile:
        summary = []
        for family, make, largest_n in PROFILED:
            for n in (x for x in ns if x <= largest_n):
                R = make(n, 1000 if quick else 5000, rng)
                parts = profile_python(R, repeats)
                base = parts[0][1]
                print(f"Python batch path, {family} n={n}, {len(R)} cells, thread-CPU medians of {repeats}: "
                      f"µs per cell, and % of the C++ V+G call; load average {os.getloadavg()[0]:.1f}")
                for name, us in parts:
                    print(f"    {name:64s} {us:8.3f}  {100 * us / base:6.1f} %")
                whole = dict(parts)
                summary.append((family, n, whole[PROFILE_WHOLE_VG] / base - 1,
                                whole[PROFILE_WHOLE_ALL] / whole["C++ call, all outputs, resident"] - 1))
        print("Python cell_geometries over the C++ call into resident arrays, same process, same outputs:")
        for family, n, vg, al in summary:
            print(f"    {family:6s} n={n:3d}   V+G {100 * vg:+5.1f} %   all outputs {100 * al:+5.1f} %")
        return 0

    rows, counts, summary = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        exe = tmp / "cells_bench"
        have_geogram = build(exe)
        counted = COUNTED + (COUNTED_GEOGRAM if have_geogram else ())
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores, {platform.platform()}; load average "
              + " ".join(f"{x:.1f}" for x in os.getloadavg()))
        print(f"per-cell times: {per_cell_m} cells per family and n, thread-CPU medians of {repeats}; "
              f"scipy on {scipy_m} cells; instruction counts on {counted_m} cells")
        families = [("fib", fib_cells, ns), ("iso", iso_cells, ns), ("paper", paper_cells, tuple(n for n in ns if n <= 14))]
        if args.stream_only:
            families, batch_sizes = [], ()
        for family, make, fam_ns in families:
            for n in fam_ns:
                R = make(n, per_cell_m, rng)
                path = tmp / f"{family}{n}.bin"
                write_cells(path, R)
                got, records = run_cpp(exe, "per-cell", path, repeats)
                got += time_python(R, repeats)
                got.append(time_scipy(R[:scipy_m], max(1, repeats // 2)))
                for r in got:
                    r["family"] = family
                rows += got
                ic = None
                if not args.no_callgrind and not (quick and counts):  # a smoke run counts one case
                    write_cells(tmp / "counted.bin", R[:counted_m])
                    ic = count_instructions(exe, tmp / "counted.bin", counted)
                    if ic:
                        counts += [{"family": family, "n": n, "code": c, "what": w, "cells": min(counted_m, len(R)),
                                    "instructions_per_cell": ic[(c, w)]} for c, w in counted]
                summary.append(print_per_cell(family, n, got, ic))
                for line in settle_volume_differences(R, records):
                    print("   ", line)
                for _, _, cells_, area, centroid in (r for r in records if r[0] == "faces-check"):
                    print(f"    geogram's face walk against vorotrack, {cells_} cells: max |dA| / max A = {float(area):.1e}, "
                          f"max |dc| / cell size = {float(centroid):.1e}")
        if summary:
            print_summary(summary)
        R = fib_cells(14, max(batch_sizes), rng) if batch_sizes else None
        for m in batch_sizes:
            path = tmp / f"batch{m}.bin"
            write_cells(path, R[:m])
            got, _ = run_cpp(exe, "batch", path, max(1, repeats // 2))
            for r in got:
                r["family"] = "fib"
            rows += got
            t1, t2 = got[0]["seconds"], got[1]["seconds"]
            print(f"batch, fib n=14, {m} cells, volume+gradient (wall time): 1 thread {t1 * 1e6:.3f} µs/cell, "
                  f"2 threads {t2 * 1e6:.3f} µs/cell, speed-up {t1 / t2:.2f}x; load average {os.getloadavg()[0]:.1f} "
                  f"on {os.cpu_count()} cores")
        path = tmp / "stream.bin"
        write_cells(path, fib_cells(14, stream_m, rng))
        base_exe = build_baseline(args.baseline, tmp) if args.baseline else None
        runs = {"this": [], "baseline": []}
        ratios = {"this": [], "baseline": []}  # per run: the medians of per-round step / floor ratios
        for _ in range(STREAM_ROUNDS if base_exe else 1):  # alternate: the machine's load hits both alike
            got, rec = run_cpp(exe, "stream", path, repeats)
            runs["this"].append({r["code"]: r["seconds"] for r in got})
            ratios["this"].append(stream_ratios(rec))
            if base_exe:
                got_b, rec_b = run_cpp(base_exe, "stream", path, repeats)
                runs["baseline"].append({r["code"]: r["seconds"] for r in got_b})
                ratios["baseline"].append(stream_ratios(rec_b))
        for r in got:
            r["family"] = "fib"
        rows += got
        codes = ("tracker-step", "tracker-step-tolerance", "stream-floor")
        med = {k: {c: float(np.median([x[c] for x in v])) for c in codes} for k, v in runs.items() if v}
        ts, tt, tf = (med["this"][c] for c in codes)
        rs, rt, ri = (float(np.median([x[k] for x in ratios["this"]])) for k in range(3))
        print(f"tracker step (thread-CPU time), n=14, {stream_m} cells, all approximate: paper rule {ts * 1e9:.1f} ns/cell, "
              f"tolerance rule {tt * 1e9:.1f} ns/cell; streaming floor {tf * 1e9:.1f} ns/cell; "
              f"ratios {rs:.2f} and {rt:.2f} (medians of per-round ratios; of the medians {ts / tf:.2f} and {tt / tf:.2f}); "
              f"the same bytes read cell by cell {ri:.2f}x the floor; load average {os.getloadavg()[0]:.1f}")
        if base_exe:
            print(f"tracker step, this tree beside revision {args.baseline}: medians of {STREAM_ROUNDS} alternating "
                  f"runs (each a median of {repeats}), ns per cell, and ÷ the streaming floor of the same run; "
                  f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (a shared machine: noisy)")
            print(f"    {'':22s} {'baseline':>10s} {'÷ floor':>8s} {'this':>10s} {'÷ floor':>8s} {'this ÷ baseline':>16s}"
                  "   (÷ floor: medians of per-round ratios)")
            for k, (c, name) in enumerate(zip(codes, ("paper rule", "tolerance rule", "streaming floor"))):
                b, t = med["baseline"][c], med["this"][c]
                rb = float(np.median([x[k] for x in ratios["baseline"]])) if k < 2 else 1.0
                rt_ = float(np.median([x[k] for x in ratios["this"]])) if k < 2 else 1.0
                print(f"    {name:22s} {b * 1e9:10.1f} {rb:8.2f} {t * 1e9:10.1f} {rt_:8.2f} {t / b:16.2f}")
    write_csv(out / "bench.csv", rows, ["family", "code", "what", "n", "cells", "seconds"])
    if counts:
        write_csv(out / "callgrind.csv", counts, ["family", "n", "code", "what", "cells", "instructions_per_cell"])
    print(f"wrote {out / 'bench.csv'}" + (f" and {out / 'callgrind.csv'}" if counts else ""))
    return 0


#: Alternating runs of this tree's and the baseline's stream mode (--baseline).
STREAM_ROUNDS = 5


def stream_ratios(records: list[list[str]]) -> tuple[float, float, float]:
    """cells_bench stream's per-round ratio medians: paper step, tolerance step and the same
    bytes read cell by cell, each ÷ the streaming floor of the same round."""
    rec = next(r for r in records if r[0] == "stream-ratio")
    return float(rec[3]), float(rec[4]), float(rec[5])


def build_baseline(rev: str, tmp: Path) -> Path:
    """cells_bench built from the include/ headers of git revision `rev` (same compiler and
    flags); exits naming the revision if it has no such tree."""
    tree = tmp / "baseline"
    tree.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "include"], capture_output=True)
    if archive.returncode:
        sys.exit(f"--baseline {rev}: git archive failed: {archive.stderr.decode().strip()}")
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
    exe = tmp / "cells_bench_baseline"
    build(exe, tree / "include", geogram=False)
    return exe


def write_csv(path: Path, rows: list[dict], fields: list[str]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)


def print_per_cell(family: str, n: int, got: list[dict], ic: dict | None) -> dict:
    """The times of one family and n, each as µs and ÷ voro++ volume-only (reused); returns the headline ratios."""
    t = {(r["code"], r["what"]): r["seconds"] for r in got}
    ref = t[("voro++ reused", "volume")]
    print(f"{family} n={n}:  µs per cell, and ÷ voro++ volume-only (reused cell)")
    for (code, what), s in t.items():
        print(f"    {code:24s} {what:16s} {s * 1e6:9.3f}  {s / ref:7.2f}")
    new_v, new_f = t[("voro++ new per cell", "volume")], t[("voro++ new per cell", "volume+faces")]
    print(f"    voro++ new cell object per cell ÷ reused: volume {new_v / ref:.2f}, "
          f"volume+faces {new_f / t[('voro++ reused', 'volume+faces')]:.2f}")
    cpp, py = t[("vorotrack", "volume+gradient")] / ref, t[("python cell_geometries", "volume+gradient")] / ref
    py_over = t[("python cell_geometries", "volume+gradient")] / t[("vorotrack compute_cells", "volume+gradient")] - 1
    py_over_all = t[("python cell_geometries", "all outputs")] / t[("vorotrack compute_cells", "all outputs")] - 1
    met = [name for name, x in (("C++", cpp), ("Python", py)) if x <= GOAL_RATIO]
    verdict = (f"goal {GOAL_RATIO} met ({' and '.join(met)})" if len(met) == 2 else
               f"goal {GOAL_RATIO}: " + ", ".join(f"{name} {x / GOAL_RATIO:.2f}x too slow"
                                                  for name, x in (("C++", cpp), ("Python", py)) if x > GOAL_RATIO))
    print(f"    headline: vorotrack V+G ÷ voro++ V (reused) = {cpp:.2f} (C++ compute_cell), {py:.2f} "
          f"(Python cell_geometries(outputs=('gradient',), threads=1)); {verdict}")
    print(f"    Python cell_geometries over C++ compute_cells on one thread, same outputs: V+G {100 * py_over:+.0f} %, "
          f"all outputs {100 * py_over_all:+.0f} %")
    icr = None
    if ic:
        v = ic[("voro++ reused", "volume")]
        icr = ic[("vorotrack", "volume+gradient")] / v
        print("    instructions per cell (callgrind): " + ", ".join(f"{c} {w} {x:.0f}" for (c, w), x in ic.items())
              + f"; vorotrack V+G ÷ voro++ V (reused) = {icr:.2f}")
    return {"family": family, "n": n, "cpp": cpp, "python": py, "instructions": icr, "python_over": py_over,
            "python_over_all": py_over_all}


def print_summary(summary: list[dict]) -> None:
    print(f"summary: vorotrack V+G ÷ voro++ volume-only (reused cell); the goal is <= {GOAL_RATIO}")
    print("    family   n   C++ time  Python time  C++ instructions  Python over C++: V+G  all outputs")
    for s in summary:
        ic = "" if s["instructions"] is None else f"{s['instructions']:.2f}"
        print(f"    {s['family']:6s} {s['n']:3d}   {s['cpp']:8.2f}  {s['python']:11.2f}  {ic:>16s}  "
              f"{100 * s['python_over']:+18.0f} %  {100 * s['python_over_all']:+9.0f} %")
    for name, key in (("C++", "cpp"), ("Python", "python")):
        worst = max(s[key] for s in summary)
        print(f"    worst {name} time ratio {worst:.2f}: " + (f"{worst / GOAL_RATIO:.2f}x too slow for the goal"
                                                              if worst > GOAL_RATIO else "the goal is met at every family and n"))


if __name__ == "__main__":
    sys.exit(main())
