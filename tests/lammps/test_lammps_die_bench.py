"""A smoke run of bench/lammps_die.py (tiny sizes, so that it cannot rot; no timing is
asserted): both windows, the bare run and the fix, the fix's counters read back."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_die_bench_quick(lammps_plugin, tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "bench" / "lammps_die.py"), "--quick",
                           "--configs", "bare,approx_1e-3", "--workdir", str(tmp_path / "work"),
                           "--json", str(out)], capture_output=True, text=True, timeout=900,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    res = json.loads(out.read_text())
    assert res["steps"] == 500 and res["mid_steps"] == 5000
    for window in ("loose", "dense"):
        r = res["results"][window]
        assert r["bare"]["ratio_to_bare"] == 1.0
        assert r["approx_1e-3"]["median_us_per_step"] > 0
        fix = r["approx_1e-3"]["fix_vector_at_end"]
        # exact updates of all causes after 500 steps of 100 cells: at least the 100 new cells
        assert 100 <= fix["f_vt[1]"] <= 100 * 501
        assert fix["f_vt[1]"] + fix["f_vt[7]"] == 100 * 501     # every cell, every step
        assert "f_vt[1]" not in r["bare"]["fix_vector_at_end"]
        # the fix's own timer, a share of the loop time; none for bare
        assert 0.0 < r["approx_1e-3"]["median_fix_share"] < 1.0
        assert r["bare"]["median_fix_share"] is None
