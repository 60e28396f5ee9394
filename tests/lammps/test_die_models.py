"""`vorotrack die-models`: the die driven to a high density with several contact models,
end to end on LAMMPS (the quick, fast-punch version, stopped at a lower density to keep the
test short), and its checks of bad input."""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from vorotrack import _lammps
from vorotrack.studies.die_models import model_list
from vorotrack.studies.die_models.results import local_solid_fractions
from vorotrack.studies.die_models.runner import (D_PARTICLE, K_CONTACT, MDR_OVERLAP, RHO_SOLID,
                                                 mdr_modulus, mdr_time_step, punch_start)

TARGET = 0.8     # the quick punch speed to a bulk solid fraction of 0.8: ~2/3 of the stroke
MODELS = "linear,pressure,mdr"


def _die_models(*args: str, check: bool = True, timeout: float = 900):
    proc = subprocess.run([sys.executable, "-m", "vorotrack", "die-models", *args], capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    if check:
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    problem = _lammps.plugin_problem()
    if problem:
        pytest.fail(problem, pytrace=False)
    out = tmp_path_factory.mktemp("die_models") / "quick"
    proc = _die_models("--quick", "--models", MODELS, "--target", str(TARGET), "--out", str(out))
    return out, proc.stdout


def test_quick_reports_every_quantity_finite(quick):
    out, stdout = quick
    summary = json.loads((out / "summary.json").read_text())
    rows = {r["model"]: r for r in summary["models"]}
    assert sorted(rows) == sorted(MODELS.split(","))
    for m, r in rows.items():
        for key in ("density_reached", "final_punch_force_N", "share_phi_above_1", "us_per_step",
                    "cost_per_step_vs_linear", "max_local_phi"):
            assert math.isfinite(r[key]), (m, key, r[key])
        # the run stops at the target, within the density one halt interval adds
        assert TARGET <= r["density_reached"] < TARGET + 0.01, (m, r["density_reached"])
        assert r["final_punch_force_N"] > 0.0
        assert r["steps"] > 1000 and r["us_per_step"] > 1.0, (m, r["steps"], r["us_per_step"])
        assert 0.0 <= r["share_phi_above_1"] <= 1.0
        # the last frame is the step the run stopped at (the final thermo row's)
        final = _lammps.read_dump_frames(out / m / "models_final.dump")
        thermo = json.loads((out / m / "thermo.json").read_text())
        assert len(final) == 1 and final[0].step == int(thermo[-1]["Step"]) == r["steps"], m
    assert rows["linear"]["cost_per_step_vs_linear"] == 1.0
    # MDR enlarges the stored radius as plastic strain builds; linear contacts keep it
    assert rows["linear"]["max_radius_growth"] == 0.0
    assert rows["mdr"]["max_radius_growth"] > 0.0
    report = (out / "report.md").read_text()
    for m in rows:
        assert f"| {m} |" in report
    # the cell-pressure term pushes back where cells are overfull: fewer cells beyond 1
    assert rows["pressure"]["share_phi_above_1"] <= rows["linear"]["share_phi_above_1"]
    for png in ("punch_force.png", "local_solid_fraction.png", "compact_linear.png", "compact_pressure.png",
                "compact_mdr.png"):
        assert (out / png).stat().st_size > 10_000, png
    assert "report:" in stdout


def test_local_solid_fraction_is_true_solid_volume_over_cell(quick):
    """phi_i from the dump by hand: the mass over the solid density (not the MDR radius)
    over the cell's volume, for bounded cells only."""
    from vorotrack_lammps import reference

    out, _ = quick
    f = _lammps.read_dump_frames(out / "mdr" / "models.dump", frames=(-1,))[0]
    vkey, skey = reference("vt", "volume"), reference("vt", "status")
    ok = f.column(skey) == 0
    by_hand = np.pi * D_PARTICLE ** 3 / 6 / f.column(vkey)[ok]   # every particle has d = 1 mm initially
    np.testing.assert_allclose(local_solid_fractions(f, vkey, skey), by_hand, rtol=1e-12)
    # the radius the fix's own solid_fraction column would use has grown: it would overstate phi
    assert f.column("radius").max() > D_PARTICLE / 2


def test_a_report_never_mixes_settings(quick, tmp_path):
    out, _ = quick
    proc = _die_models("--quick", "--models", "linear", "--target", "0.7", "--out", str(out), check=False)
    assert proc.returncode != 0
    assert "one report holds runs of one setting" in proc.stderr and str(out / "mdr") in proc.stderr
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, words", [
    (["--models", "linear,hertz"], "hertz"),
    (["--models", ""], "--models"),
    (["--target", "1.2"], "--target"),
    (["--K", "-1"], "--K"),
    (["--mdr-nu", "0.5"], "--mdr-nu"),
    (["--speed", "nan"], "--speed"),
])
def test_bad_arguments_name_the_option(args, words, tmp_path):
    proc = _die_models(*args, "--out", str(tmp_path / "o"), check=False)
    assert proc.returncode == 2
    assert words in proc.stderr and "Traceback" not in proc.stderr


def test_model_parameters_from_their_definitions():
    # the matched MDR modulus: 2 E* a = k_n with E* = E / (2 (1 - nu^2)), a = sqrt(d/4 * 0.01 d)
    nu = 0.3
    E = mdr_modulus(nu)
    a = math.sqrt(D_PARTICLE / 4 * MDR_OVERLAP * D_PARTICLE)
    assert 2 * E / (2 * (1 - nu * nu)) * a == pytest.approx(K_CONTACT, rel=1e-12)
    # LAMMPS's MDR step: 0.08 sqrt(m / (kappa R))
    m = RHO_SOLID * math.pi * D_PARTICLE ** 3 / 6
    kappa = E / (3 * (1 - 2 * nu))
    assert mdr_time_step(E, nu) == pytest.approx(0.08 * math.sqrt(m / (kappa * D_PARTICLE / 2)), rel=1e-12)
    # the top of the shipped bed's highest sphere (die_bed.data; in.compact's punch start)
    assert punch_start() == pytest.approx(5.4281341e-3, abs=1e-10)
    assert model_list("mdr, linear,mdr") == ["mdr", "linear"]
    with pytest.raises(ValueError, match="hertz"):
        model_list("hertz")
