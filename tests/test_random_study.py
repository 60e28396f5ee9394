"""The random-polyhedra study (SPEC §6): the generator's guarantees, the second-order
error statistics (SPEC E37), the fit (E42) and the `vorotrack random-study` command.

Expected values come from geometry (the law of cosines, qhull volumes, the convex hull
of the normals), from numpy evaluations of the linear approximation, or from synthetic
data with a known answer."""
from __future__ import annotations

import csv
import json
import math
import struct
import subprocess
import sys
import warnings

import numpy as np
import pytest

import vorotrack as vt
from _reference import is_bounded_directions, qhull_volume
from vorotrack.studies.random_polyhedra import Generator, StudyConfig, fit_results, phi_min, run_study

R0 = 0.5                      # d0 = 1
VP = 4.0 / 3.0 * math.pi * R0**3
DELTA_RATIO = 0.2
DELTA_MAX = DELTA_RATIO * 2 * R0
# SPEC (E38) from the law of cosines: neighbours at d0 from i and d0 - delta_max apart.
COS_MIN = 1 - 0.5 * (1 - DELTA_RATIO) ** 2
PHI_MIN = math.acos(COS_MIN)


def small_config(**kw):
    base = dict(n_values=(8,), polyhedra=100, perturbations=100, rho_ratios=(0.01, 0.02), seed=7,
                threads=1, timing_cells=200, timing_repeats=1)
    base.update(kw)
    return StudyConfig(**base)


@pytest.fixture(scope="module")
def small_study():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a one-n fit is poorly conditioned (see below)
        return run_study(small_config())


# --------------------------------------------------------------------------- minimal angle

def test_phi_min_formula():
    assert COS_MIN == pytest.approx(0.68, abs=1e-15)
    assert math.degrees(PHI_MIN) == pytest.approx(47.16, abs=0.005)
    assert 2 * math.asin(0.4) == pytest.approx(PHI_MIN, rel=1e-14)       # the other form of E38
    assert phi_min(DELTA_RATIO) == pytest.approx(PHI_MIN, rel=1e-14)
    # general delta: the angle at i in the triangle with sides d0, d0, d0 - delta
    for d in (0.0, 0.1, 0.3):
        side = 1 - d
        assert phi_min(d) == pytest.approx(math.acos((1 + 1 - side**2) / 2), rel=1e-12)
    assert math.degrees(phi_min(0.0)) == pytest.approx(60.0, rel=1e-12)


# --------------------------------------------------------------------------- the generator

def _pair_angles(R):
    u = R / np.linalg.norm(R, axis=1)[:, None]
    c = np.clip(u @ u.T, -1, 1)
    i, j = np.triu_indices(len(R), 1)
    return np.arccos(c[i, j])


@pytest.mark.parametrize("uniform", [False, True])
@pytest.mark.parametrize("n", [6, 7, 9, 12])
def test_generated_polyhedra_satisfy_the_protocol(n, uniform):
    gen = Generator(n, np.random.default_rng(100 + n), uniform_directions=uniform)
    P = gen.polyhedra(40)
    assert P.shape == (40, n, 3)
    mags = np.linalg.norm(P, axis=2)
    assert mags.min() >= R0 - DELTA_MAX / 2 - 1e-15 and mags.max() <= R0 + 1e-15   # (E39)
    assert np.ptp(mags) > 0.5 * DELTA_MAX / 2   # the magnitudes really spread over the range
    for R in P:
        assert np.min(_pair_angles(R)) >= PHI_MIN - 1e-9                            # (E38)
        assert is_bounded_directions(R)                                               # (E40)
        V = qhull_volume(R)
        assert V <= 1.5 * VP * (1 + 1e-9)
        # every cell contains the ball of radius min |r_k|
        assert V >= 4 / 3 * math.pi * mags.min() ** 3
    assert 0 < gen.accepted <= gen.candidates


def test_generator_filter_rejects_at_small_n():
    """SPEC §6: at n = 6 only nearly cubic cells pass V <= 1.5 Vp (about 1.5 %); at n = 10
    almost all do."""
    g6 = Generator(6, np.random.default_rng(1))
    g6.polyhedra(30)
    g10 = Generator(10, np.random.default_rng(2))
    g10.polyhedra(30)
    assert 0.003 < g6.accepted / g6.candidates < 0.06
    assert g10.accepted / g10.candidates > 0.97


def test_generator_reproducible():
    a = Generator(9, np.random.default_rng(3)).polyhedra(20)
    b = Generator(9, np.random.default_rng(3)).polyhedra(20)
    c = Generator(9, np.random.default_rng(4)).polyhedra(20)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def _cap_density(axes, half_angle, weight, rng, samples=200_000):
    """Mean of `weight(u)` over the spherical caps around `axes` (uniform quadrature)."""
    v = rng.normal(size=(samples, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    inside = np.max(v @ axes.T, axis=1) >= math.cos(half_angle)
    return float(np.mean(weight(v[inside])))


def test_direction_sampling_as_worded_and_uniform():
    """As worded (normalised U[-1,1]^3) the density of a direction u is (pi/6)/|u|_inf^3
    times the uniform one: 5.2 times more at the cube diagonals than at the axes (SPEC §6);
    --uniform-directions is uniform.  The first direction of a set is a raw draw."""
    draws = 12000
    half = math.radians(10)
    cap = (1 - math.cos(half)) / 2           # fraction of the sphere in one cap
    axes = np.vstack([np.eye(3), -np.eye(3)])
    diags = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) / math.sqrt(3)
    rng = np.random.default_rng(0)
    worded = lambda u: (math.pi / 6) / np.max(np.abs(u), axis=1) ** 3  # noqa: E731
    uniform = lambda u: np.ones(len(u))                                   # noqa: E731
    for flag, weight in ((False, worded), (True, uniform)):
        gen = Generator(1, np.random.default_rng(11), uniform_directions=flag)
        u = np.array([gen.directions()[0] for _ in range(draws)])
        assert np.allclose(np.linalg.norm(u, axis=1), 1.0)
        for centres in (axes, diags):
            hits = int(np.sum(np.max(u @ centres.T, axis=1) >= math.cos(half)))
            expected = draws * len(centres) * cap * _cap_density(centres, half, weight, rng)
            assert abs(hits - expected) < 5 * math.sqrt(expected) + 5, (flag, len(centres), hits, expected)


# --------------------------------------------------------------------------- statistics

def test_second_order_ratio(small_study):
    """SPEC (E37): eps = O((rho/r0)^2), so mean |eps| at 2 % is 4x that at 1 %."""
    rows = {r["rho_ratio"]: r for r in small_study.rows}
    a, b = rows[0.01], rows[0.02]
    ratio = b["mean_abs_eps"] / a["mean_abs_eps"]
    sigma = ratio * math.hypot(a["sem_abs_eps"] / a["mean_abs_eps"], b["sem_abs_eps"] / b["mean_abs_eps"])
    assert 0 < sigma < 0.2
    assert abs(ratio - 4.0) < 4 * sigma, f"ratio {ratio:.4f} +- {sigma:.4f}"


def test_study_rows_and_acceptance(small_study):
    cfg = small_study.config
    assert [(r["n"], r["rho_ratio"]) for r in small_study.rows] == [(8, 0.01), (8, 0.02)]
    for r in small_study.rows:
        assert r["samples"] == cfg.polyhedra * cfg.perturbations
        assert 0 < r["mean_abs_eps"] < r["max_abs_eps"]
        assert 0 < r["sem_abs_eps"] < r["mean_abs_eps"]
        # SPEC §6 / the paper: max |eps| about 0.2 % at 1 % and 1 % at 2 %
        assert r["max_abs_eps"] < (0.004 if r["rho_ratio"] == 0.01 else 0.02)
    acc = small_study.acceptance[8]
    assert acc["polyhedra"] == cfg.polyhedra
    assert acc["acceptance_rate"] == pytest.approx(acc["accepted"] / acc["candidates"])
    assert 0.5 < acc["acceptance_rate"] < 0.95   # SPEC §6 measured about 74 % at n = 8
    assert [t["engine"] for t in small_study.timing] == list(cfg.engines) == ["lasserre", "clip"]
    for timing in small_study.timing:
        assert timing["n"] == 8 and timing["cells"] == 200
        for key in ("exact_s", "full_s", "approx_s"):
            assert timing[key] > 0 and math.isfinite(timing[key])


def test_study_mean_error_matches_independent_estimate(small_study):
    """mean |eps| from our own evaluation: generator polyhedra, numpy U[-rho, rho]
    perturbations, V0 + G0:dR in numpy against the exact volume (E35)."""
    rng = np.random.default_rng(99)
    P = Generator(8, np.random.default_rng(98)).polyhedra(100)
    for rr in (0.01, 0.02):
        rho = rr * R0
        errs = []
        for R in P:
            g = vt.cell_geometry(R)
            dR = rng.uniform(-rho, rho, size=(100, 8, 3))
            V = vt.cell_volumes((R + dR).reshape(-1, 3), np.arange(101) * 8)
            Va = g.volume + np.einsum("kl,pkl->p", g.gradient, dR)
            errs.append(np.abs(Va - V) / V)
        mine = float(np.mean(errs))
        per_polyhedron = np.mean(errs, axis=1)
        se = float(np.std(per_polyhedron, ddof=1) / math.sqrt(len(P)))  # clustered by polyhedron
        study = next(r for r in small_study.rows if r["rho_ratio"] == rr)
        assert abs(study["mean_abs_eps"] - mine) < 4 * math.sqrt(2) * se, (rr, study["mean_abs_eps"], mine, se)


def test_study_reproducible_and_thread_independent():
    cfg = small_config(polyhedra=30, perturbations=30, n_values=(7, 9))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = run_study(cfg)
        b = run_study(small_config(polyhedra=30, perturbations=30, n_values=(7, 9), threads=2))
        c = run_study(small_config(polyhedra=30, perturbations=30, n_values=(7, 9), seed=8))
    assert a.rows == b.rows and a.acceptance == b.acceptance
    assert a.rows != c.rows


def test_study_uniform_directions_runs():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = run_study(small_config(polyhedra=30, perturbations=30, uniform_directions=True))
    rows = {x["rho_ratio"]: x for x in r.rows}
    assert 2.5 < rows[0.02]["mean_abs_eps"] / rows[0.01]["mean_abs_eps"] < 5.5


def test_fit_recovers_known_law():
    """Synthetic data mean|eps| = c (rho/r0)^q / n^p: the fit returns C, c, p and q."""
    ns, rhos = (6, 8, 10, 12, 14), (0.01, 0.02, 0.03, 0.05)
    for c, p, q in ((40.0, 1.5, 2.0), (7.0, 1.2, 2.5)):
        rows = [{"n": n, "rho_ratio": r, "mean_abs_eps": c * r**q / n**p} for n in ns for r in rhos]
        fits = fit_results(rows, rhos)
        for r in rhos:
            f = fits["per_rho"][str(r)]
            assert f["free_exponent"] == pytest.approx(p, rel=1e-9)
            assert f["free_C"] == pytest.approx(c * r**q, rel=1e-9)
            # C of the fixed exponent 1.5 (E42): geometric mean of mean * n^1.5
            assert f["C"] == pytest.approx(c * r**q * math.exp(np.mean([(1.5 - p) * math.log(n) for n in ns])),
                                           rel=1e-9)
        assert fits["C_exponent_in_rho"] == pytest.approx(q, rel=1e-9)
        assert fits["n_exponent"] == pytest.approx(p, rel=1e-9)
        if p == 1.5 and q == 2.0:
            assert fits["c"] == pytest.approx(c, rel=1e-9)


def test_fit_single_n_has_no_free_exponent():
    rows = [{"n": 8, "rho_ratio": r, "mean_abs_eps": 40 * r**2 / 8**1.5} for r in (0.01, 0.02)]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fits = fit_results(rows, (0.01, 0.02))
    for r in ("0.01", "0.02"):
        assert math.isnan(fits["per_rho"][r]["free_exponent"]), fits["per_rho"][r]
    assert not [w for w in caught if issubclass(w.category, getattr(np, "exceptions", np).RankWarning)]
    assert fits["per_rho"]["0.01"]["C"] == pytest.approx(40 * 0.01**2, rel=1e-9)


# --------------------------------------------------------------------------- the CLI

def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "vorotrack", "random-study", *args],
                          capture_output=True, text=True, timeout=timeout)


def _png_size(path):
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR" and data[-8:-4] == b"IEND"
    width, height = struct.unpack(">II", data[16:24])
    return len(data), width, height


def test_cli_quick_study_end_to_end(tmp_path):
    out = tmp_path / "study"
    res = _cli("--n", "6,8", "--polyhedra", "20", "--perturbations", "20", "--rho", "1,2",
               "--timing-cells", "200", "--timing-repeats", "1", "--threads", "1", "--seed", "5",
               "--out", str(out))
    assert res.returncode == 0, res.stderr
    with open(out / "error_stats.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert set(rows[0]) == {"n", "rho_ratio", "samples", "mean_abs_eps", "sem_abs_eps", "max_abs_eps"}
    assert len(rows) == 4
    assert sorted((int(r["n"]), float(r["rho_ratio"])) for r in rows) == [(6, 0.01), (6, 0.02), (8, 0.01), (8, 0.02)]
    for r in rows:
        assert int(r["samples"]) == 400
        assert 0 < float(r["mean_abs_eps"]) <= float(r["max_abs_eps"]) < 0.05
    with open(out / "acceptance.csv", newline="") as fh:
        acc = {int(r["n"]): r for r in csv.DictReader(fh)}
    assert sorted(acc) == [6, 8] and all(int(a["polyhedra"]) == 20 for a in acc.values())
    with open(out / "timing.csv", newline="") as fh:
        timed = sorted((r["engine"], int(r["n"])) for r in csv.DictReader(fh))
    assert timed == [("clip", 6), ("clip", 8), ("lasserre", 6), ("lasserre", 8)]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["n_values"] == [6, 8] and summary["config"]["polyhedra"] == 20
    assert summary["config"]["seed"] == 5 and summary["config"]["rho_ratios"] == [0.01, 0.02]
    assert summary["vorotrack"] == vt.__version__
    assert {"per_rho", "c", "C_exponent_in_rho", "n_exponent"} <= set(summary["fits"])
    assert summary["comparison"]
    report = (out / "report.md").read_text()
    assert "paper" in report.lower() and len(report) > 200
    assert report.strip() in res.stdout
    for name in ("fig3a_mean_error.png", "fig3b_max_error.png", "fig4_times.png"):
        size, width, height = _png_size(out / name)
        assert size > 5000 and width >= 300 and height >= 200, name


def test_cli_uniform_directions_and_quick(tmp_path):
    out = tmp_path / "u"
    res = _cli("--n", "8", "--quick", "--polyhedra", "15", "--perturbations", "10", "--rho", "1",
               "--uniform-directions", "--timing-cells", "100", "--timing-repeats", "1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["uniform_directions"] is True
    assert summary["config"]["polyhedra"] == 15 and summary["config"]["perturbations"] == 10
    with open(out / "error_stats.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert int(row["samples"]) == 150


@pytest.mark.parametrize("args", [
    ["--polyhedra", "0"],
    ["--perturbations", "0"],
    ["--timing-cells", "0"],
    ["--timing-repeats", "0"],
    ["--n", "2"],
    ["--n", "6,3"],
    ["--n", "21"],
    ["--rho", "0"],
    ["--rho", "60"],
    ["--n", "six"],
    ["--threads", "0"],
])
def test_cli_bad_arguments(tmp_path, args):
    """Refused before anything runs (a hang guard, not a timing: the study itself would run
    for minutes): one line naming the option, exit status 2, nothing written."""
    out = tmp_path / "never"
    res = _cli("--polyhedra", "2", "--perturbations", "2", "--timing-cells", "10", "--timing-repeats", "1",
               "--n", "8", "--rho", "1", *args, "--out", str(out), timeout=120)
    assert res.returncode == 2
    assert res.stderr.startswith(f"vorotrack random-study: error: argument {args[0]}: "), res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not out.exists()
