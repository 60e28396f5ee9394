"""A smoke run of bench/lammps_scale.py with tiny beds (so that it cannot rot; no timing
is asserted, the numbers of a smoke run mean nothing): every mode is printed with finite
figures, and the fix's counters add up to every cell at every evaluation."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MODES = ("bare", "contact", "contact_tol", "cutoff", "exact", "voronoi")
STEPS = 100          # the least the voronoi mode takes (one invocation every 100 steps)
CHECK_STEPS = 50


def test_scale_bench_quick(lammps_plugin, tmp_path):
    out = tmp_path / "scale.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "lammps_scale.py"), "--quick", "--particles", "250",
         "--rattle-particles", "200", "--steps", str(STEPS), "--check-steps", str(CHECK_STEPS),
         "--ranks", "1", "--workdir", str(tmp_path / "work"), "--json", str(out)],
        capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    text = proc.stdout
    res = json.loads(out.read_text())
    for bed in ("jammed", "rattling"):
        table = text.split(f"## {bed} bed, ")[1].split("\n\n")[0].splitlines()
        printed = {line.split()[0]: line.split() for line in table[2:]}
        assert set(printed) == set(MODES), (bed, table)
        for mode, cells in printed.items():
            # us/step, ratio, Modify share; then the fix's share and ns per particle-step
            figures = cells[1:4] + ([] if mode == "bare" else [cells[4], cells[6]])
            assert all(math.isfinite(float(x)) for x in figures), (bed, mode, cells)
            if mode == "bare":
                assert float(cells[2]) == 1.0 and cells[4] == "-", cells
        n = res["beds"][bed]["n"]
        for s in res["results"][bed]["1"]:
            if s["mode"] in ("bare", "voronoi"):
                continue
            v = s["vector"]
            evaluations = s["steps"] + 1      # the run's steps and its setup
            assert v["exact_updates"] + v["approximate"] == n * evaluations, (bed, s["mode"], v)
            if s["mode"] == "exact":
                # cutoff mode exact: every cell from the cell search, at setup and every step,
                # never through the tracker
                assert v["mode_exact"] == n * evaluations and v["approximate"] == 0, v
                assert v["new_cell"] == 0, v
            else:
                assert v["new_cell"] == n, (bed, s["mode"], v)
            assert math.isfinite(s["floor_ns"]) and s["floor_ns"] > 0
        for mode in ("contact", "contact_tol", "cutoff"):
            c = res["checks"][bed][mode]
            assert c["check_cell_steps"] > 0 and 0 <= c["check_max"] < 1, (bed, mode, c)
            for tag in ("run", "setup"):
                assert c[f"{tag}_cells"] > 0 and 0 <= c[f"{tag}_max"] < 1, (bed, mode, tag, c)
    checks = re.findall(r"^(jammed|rattling)\s+(contact|contact_tol|cutoff)\s+(\S+)", text, re.M)
    assert len(checks) == 6 and all(math.isfinite(float(x[2])) for x in checks), checks
