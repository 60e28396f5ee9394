"""`vorotrack compact`: the die-compaction study on LAMMPS, end to end.

Needs the LAMMPS plugin (`pip install ./lammps`); without it the tests fail with that hint."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from vorotrack import _lammps
from vorotrack.studies.compaction import (DEFAULT_CHECK_EVERY, DEFAULT_TOLS, QUICK_STEPS, equal_error,
                                          mode_list, read_records)
from vorotrack.studies.compaction.runner import QUICK_MODES, QUICK_START_INFO

TOL_MODES = ["tol_" + t for t in DEFAULT_TOLS.split(",")]
TRACKED = ["approx_1e-3", "approx_1e-2"] + TOL_MODES
MODES = TRACKED + ["exact", "bare"]      # --quick: every mode but voronoi


def _need_plugin():
    problem = _lammps.plugin_problem()
    if problem:
        pytest.fail(problem, pytrace=False)


def read_dump(path):
    return [(f.step, f.columns, f.data) for f in _lammps.read_dump_frames(path)]


#: Thermo rows print about ten significant digits.
THERMO_RTOL = 1e-8
#: The quick window: steps START .. START + QUICK_STEPS of the stroke (die_quick.json).
START = json.loads(QUICK_START_INFO.read_text())["step"]


def _compact(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, "-m", "vorotrack", "compact", *args],
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> tuple[Path, str]:
    _need_plugin()
    out = tmp_path_factory.mktemp("compact") / "quick"
    proc = _compact("--quick", "--out", str(out))
    return out, proc.stdout


def _table(out: Path) -> dict[str, dict]:
    with open(out / "table.csv") as fh:
        return {r["mode"]: r for r in csv.DictReader(fh)}


def test_quick_files_and_table(quick):
    out, stdout = quick
    for name in ("table.csv", "table.md", "fig5.png", "fig5_bins.csv", "report.md",
                 "arrangement_initial.png", "arrangement_final.png", "punch_force.png",
                 "solid_fraction.png", "solid_fraction_hist.png"):
        assert (out / name).stat().st_size > 0, name
    table = _table(out)
    assert sorted(table) == sorted(MODES) == sorted(name for name, *_ in mode_list(QUICK_MODES, "1e-3,1e-2"))
    md = (out / "table.md").read_text()
    for m in MODES:
        assert (out / m / "result.json").exists()
        assert f"| {m} |" in md
    assert "voronoi" not in md and not (out / "voronoi").exists()
    for r in table.values():
        assert int(r["steps"]) == QUICK_STEPS
        assert float(r["us_per_step"]) > 0
    assert float(table["bare"]["ratio_to_bare"]) == 1.0
    # the fix's own timer: a share of the loop in every tracked mode (in (0, 1)), none in bare
    assert table["bare"]["fix_share"] == ""
    for m in TRACKED:
        assert 0.0 < float(table[m]["fix_share"]) < 1.0, m
    assert math.isfinite(float(table["exact"]["ratio_to_bare"]))  # a time ratio: present, not compared
    assert table["approx_1e-3"]["paper_updates"] == "148238"
    assert table["approx_1e-2"]["paper_updates"] == "45271"
    assert float(table["exact"]["paper_time_s"]) == 8192
    assert int(table["exact"]["mode_exact"]) == 100 * QUICK_STEPS
    assert "report.md" in stdout
    report = (out / "report.md").read_text()
    assert "148,238" in report and "8,192" in report and "short window" in report
    assert "the fix's own timer at ε = 0.1 %" in report
    assert "starts part-way down the stroke: from `die_quick.restart`" in report
    assert f"steps {START:,} to {START + QUICK_STEPS:,} of the full stroke" in report
    # the rules table once in table.md, the report and on stdout
    head = "| mode | rule | new cell |"
    assert md.count(head) == 1 and report.count(head) == 1 and stdout.count(head) == 1


def test_quick_window_shows_compaction(quick):
    """The quick window is where the loose bed jams: most cells close, the mean local solid
    fraction climbs, the punch force rises from zero; the report states the final force and
    solid fraction."""
    out, _ = quick
    with open(out / "exact" / "thermo.csv") as fh:
        rows = list(csv.DictReader(fh))
    first, last = rows[0], rows[-1]
    assert int(float(first["Step"])) == START and int(float(last["Step"])) == START + QUICK_STEPS
    assert float(first["f_vt[8]"]) >= 50 and float(last["f_vt[8]"]) <= 25      # open cells
    assert float(last["c_phi"]) > float(first["c_phi"]) + 0.1
    assert float(first["v_fpunch"]) < 0.05 < 0.2 < float(last["v_fpunch"])
    assert float(last["v_zpunch"]) < float(first["v_zpunch"])
    report = (out / "report.md").read_text()
    assert f"{float(last['v_fpunch']):.3g} N (final)" in report
    assert f"{float(last['c_phi']):.3f} (final; open cells count 0)" in report


def test_quick_window_continues_the_stroke(quick):
    """The restart continues the stroke of the run that wrote it: the window's first row has
    the step, time and punch height recorded by that run (die_quick.json)."""
    out, _ = quick
    info = json.loads(QUICK_START_INFO.read_text())
    with open(out / "bare" / "thermo.csv") as fh:
        first = next(csv.DictReader(fh))
    assert int(float(first["Step"])) == info["step"]
    assert float(first["Time"]) == pytest.approx(info["time_s"], rel=1e-12)
    assert float(first["v_zpunch"]) == pytest.approx(info["zpunch"], rel=THERMO_RTOL)
    assert float(first["v_zpunch"]) == pytest.approx(info["zpunch0"] - 5e-3 * info["time_s"], rel=THERMO_RTOL)


def test_quick_figures_are_written(quick):
    out, _ = quick
    for name in ("fig5.png", "rules.png", "arrangement_initial.png", "arrangement_final.png",
                 "punch_force.png", "solid_fraction.png", "solid_fraction_hist.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_quick_counts_match_records(quick):
    out, _ = quick
    table = _table(out)
    total = 0
    for m in TRACKED:
        n = len(read_records(out / m / "vt.records"))
        assert int(table[m]["threshold"]) == n
        assert int(table[m]["records"]) == n
        # exact updates by cause (cells with an untied row are tracked: their updates are among these)
        parts = sum(int(table[m][k]) for k in ("new_cell", "contact_change", "threshold",
                                               "open_reference", "mode_exact"))
        assert int(table[m]["exact_updates"]) == parts
        total += n
    assert total > 0
    with open(out / "fig5_bins.csv") as fh:
        bins = list(csv.DictReader(fh))
    assert bins
    n_binned = sum(int(b["count"]) for b in bins if b["mode"] == "approx_1e-3")
    assert 0 < n_binned <= len(read_records(out / "approx_1e-3" / "vt.records"))


def test_quick_tracked_volumes_near_exact(quick):
    """Per-atom volumes at the last step: approx modes within 1 % of mode exact on the
    compact cells (at most COMPACT_VOLUMES particle volumes).  The nearly open contact cells
    of the jamming bed are far from linear in their rows, and the paper rule's threshold on
    the rows does not hold their error (docs/compaction.md: 0.83-0.97 whatever eps)."""
    from vorotrack.studies.compaction.runner import COMPACT_VOLUMES, D_PARTICLE

    out, _ = quick
    step_e, cols, ex = read_dump(out / "exact" / "vt.dump")[-1]
    assert step_e == START + QUICK_STEPS
    iv, ist = cols.index("f_vt[1]"), cols.index("f_vt[2]")
    vp = np.pi * D_PARTICLE ** 3 / 6
    for m in TRACKED:
        step, cols_a, ap = read_dump(out / m / "vt.dump")[-1]
        assert step == step_e and cols_a == cols
        np.testing.assert_array_equal(ap[:, :5], ex[:, :5])   # same trajectory
        compact = (ex[:, ist] == 0) & (ap[:, ist] == 0) & (ex[:, iv] <= COMPACT_VOLUMES * vp)
        assert compact.sum() >= 40   # of 100 cells: 82 bounded at the window's end, most of them compact
        rel = np.abs(ap[compact, iv] / ex[compact, iv] - 1)
        assert rel.max() < 0.01, (m, rel.max())
        # open cells are open in both modes
        np.testing.assert_array_equal(ex[:, ist] == 1, ap[:, ist] == 1)


def test_quick_update_rules_table(quick):
    """Every tracked mode (both rules) reports updates by cause and the check's |eps_V|."""
    out, stdout = quick
    table = _table(out)
    checks = QUICK_STEPS // DEFAULT_CHECK_EVERY + 1      # the window's multiples of K
    for m in TRACKED:
        r = table[m]
        assert r["rule"] == ("tolerance" if m.startswith("tol_") else "paper")
        assert int(r["check_every"]) == DEFAULT_CHECK_EVERY
        n_all, n_compact = int(r["checked_cell_steps"]), int(r["compact_checked_cell_steps"])
        assert 0 < n_compact <= n_all <= 100 * checks
        for k in ("max_eps_v", "mean_eps_v", "compact_max_eps_v", "compact_mean_eps_v"):
            assert np.isfinite(float(r[k])) and float(r[k]) >= 0, (m, k)
        assert float(r["compact_max_eps_v"]) <= float(r["max_eps_v"])
        assert float(r["mean_eps_v"]) <= float(r["max_eps_v"])
    for m in TOL_MODES:
        assert float(table[m]["tol"]) == float(m.split("_")[1])
        assert table[m]["epsilon"] == ""
    # mode exact is checked too: every cell is exact at every step, so its error is 0
    assert table["exact"]["rule"] == "" and float(table["exact"]["max_eps_v"]) == 0.0
    assert int(table["exact"]["checked_cell_steps"]) > 0
    assert table["bare"]["rule"] == "" and table["bare"]["max_eps_v"] == ""
    md = (out / "table.md").read_text()
    assert "| mode | rule | new cell | contact change | threshold |" in md
    assert r"max \|ε_V\| compact" in md
    for m in TRACKED:
        assert md.count(f"| {m} |") == 2                  # Table 1 and the rules table
    report = (out / "report.md").read_text()
    assert "## Update rules" in report
    for m in TRACKED:
        assert f"* {m}: contact changes are" in report


def test_mode_list_parsing():
    assert mode_list("approx,tol,bare", "1e-3,1e-2", "1e-4,1e-5") == [
        ("approx_1e-3", "approx", 1e-3, None), ("approx_1e-2", "approx", 1e-2, None),
        ("tol_1e-4", "approx", None, 1e-4), ("tol_1e-5", "approx", None, 1e-5),
        ("bare", "bare", None, None)]
    assert mode_list("tol_2.5e-6,approx_3e-4,exact", "1e-3") == [
        ("tol_2.5e-6", "approx", None, 2.5e-6), ("approx_3e-4", "approx", 3e-4, None),
        ("exact", "exact", None, None)]
    assert mode_list("tol", "1e-3", "1e-6")[0][0] == "tol_1e-6"
    for modes, tols, message in [("tol_0", "1e-5", "mode tol_0: '0' must be > 0 and < 1"),
                                 ("tol_1", "1e-5", "must be > 0 and < 1"),
                                 ("tol_x", "1e-5", "mode tol_x: 'x' is not a number"),
                                 ("tol", "1e-5,2", "--tol: '2' must be > 0 and < 1"),
                                 ("tol", "-1e-5", "--tol: '-1e-5' must be > 0"),
                                 ("fast", "1e-5", "unknown mode 'fast'")]:
        with pytest.raises(ValueError, match=message.replace("(", r"\(")):
            mode_list(modes, "1e-3", tols)
    with pytest.raises(ValueError, match="--epsilon: 'a' is not a number"):
        mode_list("approx", "a")


def test_equal_error_interpolation():
    """Log-log interpolation of the paper rule's updates at a tolerance mode's error."""
    rows = [{"mode": "approx_1e-3", "rule": "paper", "compact_max_eps_v": 1e-6, "threshold": 1000},
            {"mode": "approx_1e-2", "rule": "paper", "compact_max_eps_v": 1e-4, "threshold": 10},
            {"mode": "tol_1e-5", "rule": "tolerance", "compact_max_eps_v": 1e-5, "threshold": 50},
            {"mode": "tol_1e-7", "rule": "tolerance", "compact_max_eps_v": 1e-7, "threshold": 5},
            {"mode": "bare", "rule": None}]
    e = {r["mode"]: r for r in equal_error(rows)}
    assert sorted(e) == ["tol_1e-5", "tol_1e-7"]
    # halfway in log error between (1e-6, 1000) and (1e-4, 10): sqrt(1000 * 10) = 100
    assert e["tol_1e-5"]["paper_updates_same_error"] == pytest.approx(100.0)
    assert e["tol_1e-5"]["ratio"] == pytest.approx(2.0)
    # outside the paper modes' range: no extrapolation
    assert e["tol_1e-7"]["paper_updates_same_error"] is None and e["tol_1e-7"]["ratio"] is None


@pytest.mark.parametrize("args,message", [(["--check-every", "-1"], "argument --check-every: must be at least 0"),
                                          (["--tol", "1.5"], "argument --tol: tolerance must be in (0, 1), got 1.5")])
def test_bad_options_are_errors(tmp_path, args, message):
    proc = subprocess.run([sys.executable, "-m", "vorotrack", "compact", "--modes", "tol",
                           "--steps", "10", "--out", str(tmp_path / "x"), *args],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2
    assert message in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x").exists()


def test_modes_run_separately(tmp_path):
    _need_plugin()
    out = tmp_path / "pieces"
    _compact("--modes", "approx", "--epsilon", "1e-3", "--steps", "2000", "--np", "2",
             "--out", str(out))
    assert sorted(_table(out)) == ["approx_1e-3"]
    _compact("--modes", "bare,voronoi", "--steps", "2000", "--np", "2", "--out", str(out))
    table = _table(out)
    assert sorted(table) == ["approx_1e-3", "bare", "voronoi"]
    assert float(table["approx_1e-3"]["ratio_to_bare"]) > 0
    # a time extrapolated from every 100 steps on a shared machine: present, not compared
    assert int(table["voronoi"]["voronoi_every"]) == 100 and math.isfinite(float(table["voronoi"]["ratio_to_bare"]))
    assert "| voronoi (compute voronoi/atom every 100 steps, extrapolated) |" in (out / "table.md").read_text()
    assert int(table["approx_1e-3"]["np"]) == 2 and int(table["bare"]["np"]) == 2
    settings = json.loads((out / "bare" / "result.json").read_text())["settings"]
    assert settings["steps"] == 2000 and settings["np"] == 2 and settings["start"] == "die_bed.data"
    assert settings["seed"] == 4321 and settings["check_every"] == DEFAULT_CHECK_EVERY and settings["version"]
    made_by = json.loads((out / "approx_1e-3" / "result.json").read_text())["made_by"]
    assert made_by["modes"] == ["approx_1e-3"] and made_by["quick"] is False


def test_a_report_never_mixes_settings(tmp_path):
    """A run whose settings differ from the mode folders it would sit beside is refused
    before anything runs, naming the folders; rerunning the same modes replaces them."""
    _need_plugin()
    out = tmp_path / "mixed"
    _compact("--modes", "bare", "--steps", "1000", "--out", str(out))
    before = (out / "bare" / "result.json").read_text()
    proc = subprocess.run([sys.executable, "-m", "vorotrack", "compact", "--modes", "approx_1e-3",
                           "--steps", "2000", "--out", str(out)], capture_output=True, text=True,
                          timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    err = proc.stderr.strip()
    assert len(err.splitlines()) == 1
    assert str(out / "bare") in err and "1,000 steps" in err and "2,000 steps" in err
    assert not (out / "approx_1e-3").exists()
    assert (out / "bare" / "result.json").read_text() == before
    # the same mode with new settings replaces the old folder: one setting again
    _compact("--modes", "bare", "--steps", "2000", "--out", str(out))
    assert int(_table(out)["bare"]["steps"]) == 2000
    # folders of different settings put together by hand: assembling is an error
    from vorotrack.studies.compaction import assemble
    other = json.loads((out / "bare" / "result.json").read_text())
    other["mode"], other["settings"]["steps"] = "exact", 999
    (out / "exact").mkdir()
    (out / "exact" / "result.json").write_text(json.dumps(other))
    with pytest.raises(ValueError, match="one report holds runs of one setting") as exc:
        assemble(out)
    assert str(out / "exact") in str(exc.value) and str(out / "bare") in str(exc.value)


# ----------------------------------------------------------------------------- volume balance

_SQUARE_DIE = """
units        si
atom_style   sphere
atom_modify  map array
boundary     f f f
newton       on
comm_modify  vel yes cutoff 6.5e-3
region       box block -2.6e-3 2.6e-3 -2.6e-3 2.6e-3 -1e-4 8e-3 units box
create_box   1 box
{atoms}
set          type 1 diameter 1.0e-3
set          type 1 density 1450
pair_style   granular
pair_coeff   * * hooke 1.0e5 0.3723 tangential linear_history 1.0 1.0 0.5 damping coeff_restitution
neighbor     0.1e-3 bin
neigh_modify delay 0 every 1 check yes
variable     wm string "granular hooke 1.0e5 0.3723 tangential linear_history 1.0 1.0 0.1 damping coeff_restitution"
variable     h equal {half}
region       wxlo plane -${{h}} 0 0  1 0 0 units box
region       wxhi plane  ${{h}} 0 0 -1 0 0 units box
region       wylo plane 0 -${{h}} 0  0 1 0 units box
region       wyhi plane 0  ${{h}} 0  0 -1 0 units box
region       floor plane 0 0 0 0 0 1 units box
variable     z0 equal {ztop}
variable     dzp equal -{speed}*time
variable     zp equal v_z0+v_dzp
region       punch plane 0 0 ${{z0}} 0 0 -1 move NULL NULL v_dzp units box
fix          w1 all wall/gran/region ${{wm}} region wxlo
fix          w2 all wall/gran/region ${{wm}} region wxhi
fix          w3 all wall/gran/region ${{wm}} region wylo
fix          w4 all wall/gran/region ${{wm}} region wyhi
fix          w5 all wall/gran/region ${{wm}} region floor
fix          w6 all wall/gran/region ${{wm}} region punch
timestep     {dt}
fix          grav all gravity 9.81 vector 0 0 -1
fix          nve  all nve/sphere
fix          vt all voronoi/track {rule} mode {mode} {neighbors} wall region wxlo wall region wxhi &
             wall region wylo wall region wyhi wall region floor wall region punch
compute      vsum all reduce sum f_vt[1]
variable     venc equal (2*v_h)^2*v_zp
thermo_style custom step c_vsum v_venc f_vt[8] f_vt[12] f_vt[13] f_vt[1]
thermo_modify format float %.17g norm no
thermo       {every}
run          {steps}
"""

_RANDOM_ATOMS = """region       ins block -2.0e-3 2.0e-3 -2.0e-3 2.0e-3 0.6e-3 5.4e-3 units box
create_atoms 1 random 60 1234 ins overlap 1.02e-3 maxtry 10000
velocity     all create 1e-2 87 loop geom"""

# 5 x 5 x 4 spheres of d = 1 mm on a jittered lattice of spacing 0.98 mm: every sphere
# touches its face neighbours and the walls, so every contact cell is bounded
_LATTICE_ATOMS = """lattice      custom 0.98e-3 a1 1 0 0 a2 0 1 0 a3 0 0 1 basis 0 0 0 origin 0 0 0.5
region       fill block -2.45e-3 2.45e-3 -2.45e-3 2.45e-3 0 3.92e-3 units box
create_atoms 1 region fill
displace_atoms all random 5e-6 5e-6 5e-6 77 units box"""


def _balance_run(tmp_path: Path, rule: str = "epsilon 1e-3", **kw) -> list[dict]:
    _need_plugin()
    kw["rule"] = rule
    res = _lammps.run(_SQUARE_DIE.format(**kw), tmp_path, timeout=120, check=False)
    assert res.returncode == 0, res.output[-5000:]
    assert "WARNING: Fix voronoi/track" not in res.stdout, res.stdout[-3000:]
    rows = res.thermo()
    assert len(rows) >= 10
    return rows


@pytest.mark.parametrize("mode,rule", [("exact", "epsilon 1e-3"), ("approx", "epsilon 1e-3"),
                                       ("approx", "rule tolerance 1e-5")])
def test_volume_balance_cutoff_square_die(tmp_path, mode, rule):
    """neighbors cutoff in a die of four planes and two punches (the upper one moving): the
    cells tile the die, their volumes sum to the enclosed volume within 1e-10 at every
    output step (rule tolerance TOL: within TOL, the volume error it allows each cell; no cell
    incomplete, with the completeness margin 2 Delta)."""
    bound = 1e-10 if rule.startswith("epsilon") else float(rule.split()[-1])
    rows = _balance_run(tmp_path, rule=rule, atoms=_RANDOM_ATOMS, half=2.5e-3, ztop=6.0e-3, speed=0.05,
                        dt=1.38e-7, mode=mode, neighbors="neighbors cutoff 6.0e-3",
                        every=100, steps=3000)
    for r in rows:
        assert r["f_vt[8]"] == 0 and r["f_vt[12]"] == 0 and r["f_vt[13]"] == 0, r
        assert abs(r["c_vsum"] / r["v_venc"] - 1) < bound, r
    assert rows[-1]["v_venc"] < rows[0]["v_venc"]          # the punch moved
    if mode == "approx":
        assert rows[-1]["f_vt[1]"] < 60 * 3000 / 2              # mostly approximate


def test_volume_balance_contact_square_die(tmp_path):
    """The paper's contact cells contain the true cells: with every cell bounded, their
    volumes sum to at least the enclosed volume."""
    rows = _balance_run(tmp_path, atoms=_LATTICE_ATOMS, half=2.45e-3, ztop=3.92e-3, speed=0.0,
                        dt=1.38e-8, mode="approx", neighbors="neighbors contact",
                        every=10, steps=100)
    for r in rows:
        assert r["f_vt[8]"] == 0, r                              # no open cell
        assert r["c_vsum"] >= r["v_venc"] * (1 - 1e-12), r
    assert rows[0]["c_vsum"] > rows[0]["v_venc"] * (1 + 1e-7)  # strictly larger: jittered
