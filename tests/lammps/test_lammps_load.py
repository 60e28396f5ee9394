"""The plugin loads without a `plugin load` line: through the wheel's `lmp` launcher (the
lammps.plugins entry point) and through the Python module, twice in one process and after
`clear`."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from _lmp import lmp_command, run_lmp

SMALL = """
units lj
atom_style sphere
boundary p p p
region box block 0 5 0 5 0 5
create_box 1 box
create_atoms 1 random 100 5511 NULL overlap 0.7 maxtry 2000
set type 1 diameter 1.0
pair_style zero 1.0
pair_coeff * *
comm_modify cutoff 3.2
fix vt all voronoi/track neighbors cutoff 2.6 mode exact
compute vsum all reduce sum f_vt[1]
thermo_style custom step f_vt[15] c_vsum
thermo_modify norm no format float %.17g
run 0
"""


def test_lmp_launcher_autoloads(lammps_plugin, tmp_path):
    res = run_lmp(SMALL, tmp_path)
    assert "Loaded 1 plugins from" in res.output and "vorotrack_lammps" in res.output
    th = res.thermo()[-1]
    assert th["f_vt[15]"] == 100
    assert abs(th["c_vsum"] - 125.0) < 1e-9


def test_without_the_launcher_the_fix_is_unknown(lammps_plugin, tmp_path):
    """The same deck on the wheel's binary itself, without the plugin path the launcher
    sets: LAMMPS does not know the fix, so it is the launcher that loads the plugin."""
    import lammps
    import vorotrack_lammps

    binary = Path(lammps.__file__).parent / "lmp"
    env = vorotrack_lammps.environment()
    env.pop("LAMMPS_PLUGIN_PATH", None)
    (tmp_path / "in.small").write_text(SMALL)
    proc = subprocess.run([str(binary), "-in", "in.small", "-log", "none", "-nocite"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120, env=env, stdin=subprocess.DEVNULL)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0, out[-2000:]
    assert "Unrecognized fix style 'voronoi/track'" in out, out[-2000:]


def test_python_module_twice_and_after_clear(lammps_plugin, tmp_path):
    import vorotrack_lammps

    (tmp_path / "in.small").write_text(SMALL)
    code = textwrap.dedent("""
        import vorotrack_lammps
        vorotrack_lammps.setup_environment()
        from lammps import lammps
        out = []
        for k in range(2):
            lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
            lmp.file("in.small")
            out.append(lmp.extract_compute("vsum", 0, 0))
            lmp.command("clear")
            lmp.file("in.small")
            out.append(lmp.extract_compute("vsum", 0, 0))
            lmp.close()
        print("VOLUMES", *out)
    """)
    env = vorotrack_lammps.environment()
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env=env, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = [s for s in proc.stdout.splitlines() if s.startswith("VOLUMES")][0]
    vols = [float(v) for v in line.split()[1:]]
    assert len(vols) == 4
    assert all(abs(v - 125.0) < 1e-9 for v in vols)


def test_launcher_is_the_wheel(lammps_plugin, tmp_path):
    """The launcher the tests use is the console script of the pinned wheel, in this
    Python's environment, and runs that wheel's LAMMPS version."""
    from importlib import metadata
    assert metadata.version("lammps") == "2025.7.22.4.0"
    assert Path(lmp_command()).parent == Path(sys.executable).parent
    res = run_lmp("print 'hello'\n", tmp_path)
    assert "LAMMPS (22 Jul 2025" in res.output
