"""Smoke run of the per-particle A/B benchmark (bench/particle_cells_ab.py) with tiny sizes,
so that it cannot rot: it builds its driver against two header trees, runs both and voro++
on the same points, and the volumes of all three must agree (no timing is asserted: the
numbers of a smoke run mean nothing)."""
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
AB = ROOT / "bench" / "particle_cells_ab.py"

needs_tools = pytest.mark.skipif(
    shutil.which("git") is None or shutil.which("g++") is None or not Path("/usr/include/voro++/voro++.hh").exists()
    or not (ROOT / ".git").exists(),
    reason="needs git, g++ and voro++'s headers")


@needs_tools
def test_ab_bench_runs_both_trees_and_voro_on_the_same_points():
    res = subprocess.run([sys.executable, str(AB), "--base", "HEAD", "--n", "300", "--repeats", "1", "--rounds", "1",
                          "--kind", "random", "fcc"], capture_output=True, text=True, timeout=1800, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    out = res.stdout
    for kind in ("random", "fcc"):
        assert re.search(rf"^{kind}: \d+ particles", out, re.M), out
    assert len(re.findall(r"cpu ratios: new / base [\d.]+;  base / voro\+\+ [\d.]+;  new / voro\+\+ [\d.]+", out)) == 2
    diffs = re.findall(r"max \|V_new / V_base - 1\| (\S+);  max \|V_new / V_voro\+\+ - 1\| (\S+)", out)
    assert len(diffs) == 2, out
    for to_base, to_voro in diffs:
        assert float(to_base) < 1e-12 and float(to_voro) < 1e-9, out


def test_ab_bench_refuses_bad_sizes():
    res = subprocess.run([sys.executable, str(AB), "--n", "0"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "--n, --repeats and --rounds must be >= 1" in res.stderr
