"""vorotrack._lammps without running LAMMPS: thermo rows (nan/inf rows and unfinished runs
kept), the loop time, dump frames of any columns sorted by id, the plugin check."""
from __future__ import annotations

import math

import numpy as np
import pytest

from vorotrack import _lammps

OUTPUT = """LAMMPS (22 Jul 2025 - Update 4)
   Step          Time         f_vt[1]        f_vt[10]
         0   0              100            0
WARNING: Fix voronoi/track: something (src/fix.cpp:1)
       500   6.9e-05        696            inf
      1000   0.000138       1095           nan
Loop time of 0.244737 on 1 procs for 1000 steps with 100 atoms

   Step          Time         f_vt[1]        f_vt[10]
      1000   0.000138       1095           nan
      1500   0.000207       1200           -nan
ERROR: Lost atoms: original 100 current 99 (src/thermo.cpp:494)
"""


def test_thermo_rows_keep_nan_inf_and_the_unfinished_run():
    rows = _lammps.thermo_rows(OUTPUT)
    assert [int(r["Step"]) for r in rows] == [0, 500, 1000, 1000, 1500]
    assert math.isinf(rows[1]["f_vt[10]"]) and math.isnan(rows[2]["f_vt[10]"]) and math.isnan(rows[4]["f_vt[10]"])
    assert rows[3]["f_vt[1]"] == 1095 and rows[1]["Time"] == 6.9e-05


def test_loop_time_and_error_line():
    assert _lammps.loop_time(OUTPUT) == (0.244737, 1000)
    assert _lammps.error_line(OUTPUT) == "ERROR: Lost atoms: original 100 current 99 (src/thermo.cpp:494)"
    with pytest.raises(_lammps.LammpsError, match="Loop time"):
        _lammps.loop_time("no run here")


DUMP = """ITEM: TIMESTEP
{step}
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS ff ff ff
0 1
0 1
0 1
ITEM: ATOMS id z f_ap[1] f_ap[2]
3 0.3 30 0
1 0.1 10 1
2 0.2 20 0
"""


def test_dump_frames_of_any_columns_sorted_by_id(tmp_path):
    path = tmp_path / "d.dump"
    path.write_text(DUMP.format(step=0) + DUMP.format(step=2000))
    frames = _lammps.read_dump_frames(path)
    assert [f.step for f in frames] == [0, 2000]
    f = frames[-1]
    assert f.columns == ["id", "z", "f_ap[1]", "f_ap[2]"]
    np.testing.assert_array_equal(f.column("id"), [1, 2, 3])
    np.testing.assert_array_equal(f.column("f_ap[1]"), [10, 20, 30])
    assert [g.step for g in _lammps.read_dump_frames(path, frames=(-1,))] == [2000]


def test_dump_frames_name_the_file_on_bad_values(tmp_path):
    path = tmp_path / "bad.dump"
    path.write_text(DUMP.format(step=7).replace("20 0", "twenty 0"))
    with pytest.raises(ValueError, match=r"bad\.dump, line \d+: field \d+ \('twenty'\) is not a number"):
        _lammps.read_dump_frames(path)


def test_dump_frames_read_nan_and_inf_as_values(tmp_path):
    """A fix's per-atom outputs may be NaN (an invalid cell) or inf (an open cell)."""
    path = tmp_path / "values.dump"
    path.write_text(DUMP.format(step=7).replace("20 0", "nan 0", 1).replace("0.3", "-inf", 1))
    (frame,) = _lammps.read_dump_frames(path)
    assert frame.step == 7
    np.testing.assert_array_equal(frame.column("z"), [0.1, 0.2, -np.inf])
    np.testing.assert_array_equal(frame.column("f_ap[1]"), [10, np.nan, 30])


def test_plugin_problem_names_the_install_command(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_plugin(name, *args, **kw):
        if name == "vorotrack_lammps":
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_plugin)
    assert "pip install ./lammps" in _lammps.plugin_problem()
    with pytest.raises(_lammps.LammpsError, match="pip install ./lammps"):
        _lammps.require_plugin()
