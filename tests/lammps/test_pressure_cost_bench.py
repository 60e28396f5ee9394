"""A smoke run of bench/pressure_cost.py on the small fcc packing and the die (so that it
cannot rot; no timing is asserted, the numbers of a smoke run mean nothing): every
configuration is printed, the term leaves the trajectory alone (in mode exact the same exact
updates with and without it; in mode approx at least as many with it: it switches on the
paper rule's volume guard, which only adds updates) and puts cells under pressure (the dense packing: nearly all; the die, part
way down the stroke: some, the top layer's cells are open)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ("die approx", "die exact", "contact approx", "contact exact", "cutoff approx", "cutoff exact")
CELLS = 3            # fcc cells per side: 108 spheres
DENSE_SHARE = 0.9    # of the dense packing's cells at least this share is bounded (under pressure)


def test_pressure_cost_bench_smoke(lammps_plugin):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "pressure_cost.py"), "--beds", "die,fcc", "--cells", str(CELLS),
         "--steps", "20", "--repeats", "1"],
        capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    table = proc.stdout.split("added = (with - without) / (particles x steps)\n")[1].splitlines()[1:]
    rows = {}
    for line in table:
        for name in CONFIGS:
            if line.startswith(name + " "):
                rows[name] = line[len(name):].split()
    assert set(rows) == set(CONFIGS), table
    for name, cells in rows.items():
        particles = int(cells[0])
        exact_without, exact_with = cells[7].rstrip(","), cells[8]
        if name.endswith("exact"):
            assert exact_without == exact_with, (name, cells)
        else:
            assert int(exact_without) <= int(exact_with), (name, cells)
        with_p = int(cells[9])
        if name.startswith("die"):
            assert particles == 100 and 0 < with_p < particles, (name, cells)    # open cells near the top
        else:
            assert particles == 4 * CELLS ** 3 and DENSE_SHARE * particles <= with_p <= particles, (name, cells)
