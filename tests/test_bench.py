"""Smoke runs of the benchmark with tiny sizes, so that it cannot rot (no timing is
asserted: the numbers of a smoke run mean nothing)."""
import csv
import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN = ROOT / "bench" / "run.py"


def load_run():
    spec = importlib.util.spec_from_file_location("bench_run", RUN)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    res = subprocess.run([sys.executable, str(RUN), "--quick", "--out", str(out)],
                         capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, res.stdout + res.stderr
    with open(out / "bench.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return res.stdout, rows, out


def test_bench_quick_times_every_code_on_every_family(quick):
    stdout, rows, _ = quick
    codes = {(r["family"], r["code"], r["what"]) for r in rows}
    expected = [("vorotrack", "volume"), ("vorotrack", "volume+faces"), ("vorotrack", "volume+gradient"),
                ("voro++ reused", "volume"), ("voro++ reused", "volume+faces"),
                ("voro++ new per cell", "volume"), ("voro++ new per cell", "volume+faces"),
                ("vorotrack compute_cells", "volume+gradient"), ("vorotrack compute_cells", "all outputs"),
                ("python cell_volumes", "volume"), ("python cell_geometries", "volume+gradient"),
                ("python cell_geometries", "all outputs"), ("scipy", "volume")]
    if load_run().geogram_flags() is not None:
        expected += [("geogram", "volume"), ("geogram", "volume+faces"),
                     ("geogram plain doubles", "volume"), ("geogram plain doubles", "volume+faces")]
    else:
        assert "geogram: not measured" in stdout
    for family in ("fib", "iso", "paper"):
        for code, what in expected:
            assert (family, code, what) in codes, (family, code, what)
    for code in ("batch-1-thread", "batch-2-threads", "tracker-step", "tracker-step-tolerance", "stream-floor"):
        assert any(r["code"] == code for r in rows), code
    assert all(float(r["seconds"]) > 0 for r in rows)


def test_bench_quick_prints_the_headline_columns(quick):
    stdout, _, _ = quick
    # one headline per family and n, and the summary table with its verdict
    assert len(re.findall(r"headline: vorotrack V\+G ÷ voro\+\+ V \(reused\) = [\d.]+ \(C\+\+ compute_cell\), [\d.]+ "
                          r"\(Python cell_geometries\(outputs=\('gradient',\), threads=1\)\)", stdout)) == 6
    assert len(re.findall(r"Python cell_geometries over C\+\+ compute_cells on one thread, same outputs: "
                          r"V\+G [+-]\d+ %, all outputs [+-]\d+ %", stdout)) == 6
    assert "voro++ new cell object per cell ÷ reused" in stdout
    assert "family   n   C++ time  Python time  C++ instructions  Python over C++: V+G  all outputs" in stdout
    for name in ("C++", "Python"):
        assert re.search(rf"worst {re.escape(name)} time ratio [\d.]+: ", stdout), name
    assert "tolerance rule" in stdout
    # the tracker step's ratios to the floor, per round (floor and steps back to back)
    assert re.search(r"ratios [\d.]+ and [\d.]+ \(medians of per-round ratios; of the medians [\d.]+ and [\d.]+\); "
                     r"the same bytes read cell by cell [\d.]+x the floor", stdout)


def test_bench_volumes_agree_with_voro(quick):
    stdout, _, _ = quick
    worst = [float(x) for x in re.findall(r"max \|V_vorotrack - V_voro\+\+\| / V_voro\+\+ = (\S+)", stdout)]
    assert len(worst) == 6 and max(worst) < 1e-12, worst


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
def test_bench_quick_counts_instructions(quick):
    stdout, _, out = quick
    with open(out / "callgrind.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    counted = {(r["code"], r["what"]) for r in rows}
    assert ("vorotrack", "volume+gradient") in counted and ("voro++ reused", "volume") in counted
    assert all(float(r["instructions_per_cell"]) > 0 for r in rows)
    assert "instructions per cell (callgrind)" in stdout


def test_exact_verdict_names_the_code_closer_to_the_rational_volume():
    run = load_run()
    cube = np.array([[0.5, 0, 0], [-0.5, 0, 0], [0, 0.5, 0], [0, -0.5, 0], [0, 0, 0.5], [0, 0, -0.5]])
    records = [["volume-diff", "0", "1.0", repr(1.0 + 1e-9)], ["volume-check", "6", "1", "1e-9"]]
    lines = run.settle_volume_differences(cube[None], records)
    assert "1 listed above 1e-12" in lines[0]
    assert "exact 1;" in lines[1] and "vorotrack is closer" in lines[1]
    records = [["volume-diff", "0", repr(1.0 - 3e-9), "1.0"], ["volume-check", "6", "1", "3e-9"]]
    assert "voro++ is closer" in run.settle_volume_differences(cube[None], records)[1]


def test_python_profile_quick_prints_its_parts():
    res = subprocess.run([sys.executable, str(RUN), "--quick", "--python-profile"],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    for part in ("C++ call, V+G only, outputs resident", "C++ call, all outputs, fresh", "allocation alone",
                 "C++ call, all outputs into one fresh block",
                 "validation of R", "validation of offsets", "status names and result assembly",
                 "cell_geometries, threads=1, outputs=('gradient',) (whole call)",
                 "cell_geometries, threads=1, all outputs (whole call)"):
        assert res.stdout.count(part) == 6, part  # fib, iso and paper at n = 6 and 14
    assert len(re.findall(r"(fib|iso|paper) +n= +(6|14) +V\+G +[+-][\d.]+ % +all outputs +[+-][\d.]+ %", res.stdout)) == 6
