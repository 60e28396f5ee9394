"""A smoke run of the benchmark with tiny sizes, so that it cannot rot (no timing is
asserted: the numbers of a smoke run mean nothing)."""
import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_bench_quick_runs_and_writes_csv(tmp_path):
    res = subprocess.run([sys.executable, str(ROOT / "bench" / "run.py"), "--quick", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr
    with open(tmp_path / "bench.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    codes = {(r["family"], r["code"], r["what"]) for r in rows}
    for family in ("fib", "iso", "paper"):
        for code, what in (("lasserre", "volume"), ("lasserre", "volume+gradient"), ("clip", "volume"),
                           ("clip", "volume+gradient"), ("voro++", "volume"), ("voro++", "volume+areas+centroids"),
                           ("scipy", "volume")):
            assert (family, code, what) in codes, (family, code, what)
    for code in ("tracker-step", "tracker-step-tolerance", "stream-floor"):
        assert any(r["code"] == code for r in rows), code
    assert "tolerance rule" in res.stdout
    assert all(float(r["seconds"]) > 0 for r in rows)
    # the engines agree with voro++ on the benchmark cells (printed by the C++ bench)
    worst = [float(line.rsplit("=", 1)[1]) for line in res.stdout.splitlines() if "max |V_clip - V_voro++|" in line]
    assert worst and max(worst) < 1e-12, worst
