"""The names of fix voronoi/track's outputs: the header table the fix writes through
(lammps/fix_voronoi_track_columns.h), README.md's tables and vorotrack_lammps' Python names
agree entry by entry; the fix has exactly that many outputs."""
from __future__ import annotations

import importlib.util
import re

import pytest

from _lmp import REPO, run_lmp

LAMMPS_DIR = REPO / "lammps"
HEADER = LAMMPS_DIR / "fix_voronoi_track_columns.h"
README = LAMMPS_DIR / "README.md"


def _python_names():
    """vorotrack_lammps/columns.py of the source tree, loaded by path (the installed package
    of the same name stays the one the other tests import)."""
    spec = importlib.util.spec_from_file_location("_vt_columns", LAMMPS_DIR / "vorotrack_lammps" / "columns.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def header_table(name: str) -> list[tuple[int, str, str]]:
    text = HEADER.read_text()
    m = re.search(rf"{name}\[\w+\]\s*=\s*\{{(.*?)\n\}};", text, re.S)
    assert m, f"table {name} not found in {HEADER.name}"
    entries = re.findall(r'\{(\d+),\s*"(\w+)",\s*"([^"]+)"\}', m.group(1))
    # every non-blank line of the table is one entry
    lines = [ln for ln in m.group(1).splitlines() if ln.strip()]
    assert len(lines) == len(entries), f"{name}: a line of the table is not an entry"
    return [(int(k), n, d) for k, n, d in entries]


def header_enum(name: str) -> list[str]:
    m = re.search(rf"enum {name} : int \{{(.*?)\}};", HEADER.read_text(), re.S)
    assert m, f"enum {name} not found"
    return [v.strip() for v in m.group(1).replace("\n", " ").split(",") if v.strip()]


def readme_table(heading: str) -> list[tuple[int, str]]:
    text = README.read_text()
    start = text.index(heading)
    rows = []
    for line in text[start:].splitlines()[1:]:
        if line.startswith("## "):
            break
        m = re.match(r"\|\s*(\d+)\s*\|\s*`(\w+)`\s*\|", line)
        if m:
            rows.append((int(m.group(1)), m.group(2)))
    return rows


@pytest.mark.parametrize("table,enum,heading,python", [
    ("PER_ATOM_COLUMNS", "PerAtom", "## Per-atom array", "PER_ATOM_COLUMNS"),
    ("GLOBAL_VECTOR", "Global", "## Global vector", "GLOBAL_VECTOR"),
])
def test_header_readme_and_python_agree(table, enum, heading, python):
    entries = header_table(table)
    assert [k for k, _, _ in entries] == list(range(1, len(entries) + 1))
    names = [n for _, n, _ in entries]
    assert len(set(names)) == len(names)
    # the enum the fix indexes with: one constant per entry, in the same order, then the count
    constants = header_enum(enum)
    assert len(constants) == len(entries) + 1 and constants[-1].startswith("NUM_")
    assert [c.lower() for c in constants[:-1]] == names
    assert readme_table(heading) == [(k, n) for k, n, _ in entries]
    assert _python_names().__dict__[python] == {n: k for k, n, _ in entries}


def test_names_are_unique_across_tables():
    c = _python_names()
    assert not set(c.PER_ATOM_COLUMNS) & set(c.GLOBAL_VECTOR)
    assert c.reference("vt", "volume") == "f_vt[1]"
    assert c.reference("vt", "coincident_cells") == "f_vt[23]"
    assert c.reference("vt", "no_pressure_cells") == "f_vt[28]"
    assert c.reference("vt", "candidate_faces") == f"f_vt[{len(c.GLOBAL_VECTOR)}]"  # the last entry
    assert c.wall_reaction_reference("vt", 1, 2) == f"f_vt[{len(c.GLOBAL_VECTOR) + 6}]"
    with pytest.raises(ValueError, match="component"):
        c.wall_reaction_reference("vt", 0, 3)
    with pytest.raises(ValueError, match="no output"):
        c.reference("vt", "volumes")
    with pytest.raises(TypeError, match="name"):
        c.reference("vt", 3)


DECK = """
units lj
atom_style sphere
boundary p p p
region box block 0 4 0 4 0 4
create_box 1 box
create_atoms 1 random 40 4242 NULL overlap 0.5 maxtry 1000
set type 1 diameter 1.0
pair_style zero 1.0
pair_coeff * *
comm_modify cutoff 3.0
fix vt all voronoi/track neighbors cutoff 2.2 mode exact
thermo_style custom step f_vt[{last}] f_vt[15]
run 0
"""


def test_the_fix_has_exactly_these_outputs(lammps_plugin, tmp_path):
    c = _python_names()
    n = len(c.GLOBAL_VECTOR)
    res = run_lmp(DECK.format(last=n), tmp_path / "ok")
    # the last entry exists (no_pressure_cells: 0 without the pressure keyword); cells = 40
    assert res.thermo()[-1][f"f_vt[{n}]"] == 0 and res.thermo()[-1]["f_vt[15]"] == 40
    bad = run_lmp(DECK.format(last=n + 1), tmp_path / "bad", check=False)
    assert bad.returncode != 0 and f"f_vt[{n + 1}]" in bad.output and "ERROR" in bad.output


def test_compaction_study_reads_the_fix_entries_it_names():
    """`vorotrack compact` takes its thermo and dump columns from the fix's table: each entry
    it names is an entry of the header's table, at the header's index."""
    from vorotrack.studies.compaction import columns

    index = {n: k for k, n, _ in header_table("GLOBAL_VECTOR")}
    for name in columns.GLOBAL:
        assert columns.global_key(name) == f"f_vt[{index[columns.FIX_NAME[name]]}]", name
    index = {n: k for k, n, _ in header_table("PER_ATOM_COLUMNS")}
    for name in columns.PER_ATOM:
        assert columns.per_atom_key(name) == f"f_vt[{index[name]}]", name
    with pytest.raises(KeyError):
        columns.per_atom_key("rows")  # the study does not dump it


TIMED = DECK.replace("thermo_style custom step f_vt[{last}] f_vt[15]\nrun 0\n", """
velocity all create 0.5 1717 dist gaussian mom yes
fix nve all nve
thermo_style custom step f_vt[{last}]
thermo_modify format float %.17g
thermo 10
run 0
run 20
run 20
""")


def test_the_fix_times_itself(lammps_plugin, tmp_path):
    """The global-vector entry fix_time: the fix's own wall time so far, in seconds; it
    grows with every evaluated run and stays below the wall time of the whole LAMMPS process."""
    import time

    n = _python_names().GLOBAL_VECTOR["fix_time"]
    t0 = time.perf_counter()
    res = run_lmp(TIMED.format(last=n), tmp_path)
    wall = time.perf_counter() - t0
    times = [row[f"f_vt[{n}]"] for row in res.thermo()]
    assert len(times) >= 5
    assert times[0] > 0.0
    assert all(b >= a for a, b in zip(times, times[1:])), times
    assert times[-1] > times[0], times
    assert times[-1] < wall, (times[-1], wall)
