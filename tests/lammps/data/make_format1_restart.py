"""Writes format1_half.restart.gz, the fixture of test_lammps_rules.py::test_reads_format1_restart:
a restart file of fix voronoi/track restart format 1 (cell states of 4 + 7n values, no
thresholds, no check statistics), written by the plugin as of commit f23a5e9, before the
tolerance rule.

    git archive f23a5e9 lammps include | tar -x -C /tmp/vt_old
    cmake -S /tmp/vt_old/lammps -B /tmp/vt_old/build && cmake --build /tmp/vt_old/build
    python tests/lammps/data/make_format1_restart.py /tmp/vt_old/build/voronoitrackplugin.so

(runs LAMMPS from the wheel in a subprocess with the mpich library path, without the
installed plugin, and loads the old one with `plugin load`)."""
from __future__ import annotations

import gzip
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def main(plugin: str) -> None:
    from test_lammps_rules import FORMAT1_FIRST_HALF
    if os.environ.get("VT_CHILD") == "1":
        from lammps import lammps
        lmp = lammps(cmdargs=["-log", "none", "-nocite", "-screen", "none"])
        lmp.command(f"plugin load {plugin}")
        lmp.commands_string(FORMAT1_FIRST_HALF)
        lmp.close()
        return
    import vorotrack_lammps
    env = vorotrack_lammps.environment()
    env.pop("LAMMPS_PLUGIN_PATH", None)      # only the old plugin
    env["VT_CHILD"] = "1"
    subprocess.run([sys.executable, __file__, plugin], env=env, cwd=HERE, check=True)
    raw = (HERE / "format1_half.restart").read_bytes()
    (HERE / "format1_half.restart.gz").write_bytes(gzip.compress(raw, mtime=0))
    (HERE / "format1_half.restart").unlink()


if __name__ == "__main__":
    main(sys.argv[1])
