"""The update-rules study (`vorotrack update-rules`): the trajectory generator's documented
ranges, the log-log interpolation and the equal-error comparison on synthetic curves with a
known answer, the error measurement against a numpy evaluation of SPEC (E33), the command
end to end, and one science check on the quick run.

Expected values come from the construction (compression factors, power laws), from qhull
volumes and from numpy evaluations of the linear approximation - not from our output."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

import vorotrack as vt
from _reference import is_bounded_directions, qhull_volume
from vorotrack.studies.update_rules import (EPSILONS, STEP_RANGE, TOLS, TRAVEL_RANGE, bounded_trajectories,
                                            compare_rules, loglog_interp, motion_stats, track_errors,
                                            trajectories)

R0 = 0.5


# --------------------------------------------------------------------------- trajectories

@pytest.fixture(scope="module")
def default_trajectories():
    """Default-parameter trajectories of 30 polyhedra with n = 12 (1000 steps)."""
    return bounded_trajectories(12, 30, 1000, np.random.default_rng(11))


def test_default_trajectories_move_within_the_documented_ranges(default_trajectories):
    X, V, _ = default_trajectories
    assert X.shape == (1001, 30, 12, 3) and V.shape == (1001, 30)
    step = np.linalg.norm(np.diff(X, axis=0), axis=-1) / R0
    assert STEP_RANGE[0] <= np.median(step) <= STEP_RANGE[1]
    assert np.percentile(step, 95) <= STEP_RANGE[1]
    assert step.max() < 3 * STEP_RANGE[1]                 # no jumps
    travel = step.sum(axis=0)
    assert TRAVEL_RANGE[0] <= travel.mean() <= TRAVEL_RANGE[1]
    assert travel.min() > 0.5 * TRAVEL_RANGE[0]
    m = motion_stats(X)
    assert m["step_median"] == pytest.approx(np.median(step), rel=1e-12)
    assert m["travel_mean"] == pytest.approx(travel.mean(), rel=1e-12)
    assert m["step_p5"] <= m["step_median"] <= m["step_p95"] <= m["step_max"]
    assert 0 < m["net_max"] <= m["travel_max"]
    # smooth: the per-step displacement changes little from one step to the next
    accel = np.linalg.norm(np.diff(X, 2, axis=0), axis=-1) / R0
    assert accel.max() < 0.05 * np.median(step)


def test_trajectories_are_bounded_with_correct_volumes(default_trajectories):
    X, V, _ = default_trajectories
    assert np.isfinite(V).all() and (V > 0).all()
    for s, c in ((0, 0), (500, 7), (1000, 29)):
        assert is_bounded_directions(X[s, c])
        assert V[s, c] == pytest.approx(qhull_volume(X[s, c]), rel=1e-9)
    # uniform compression by 1 % linear: volumes shrink by about 3 %, the drift adds noise
    ratio = V[-1] / V[0]
    assert 0.9 < np.median(ratio) < 1.0


def test_compression_and_drift_parts():
    rng = np.random.default_rng(3)
    base = rng.uniform(-0.5, 0.5, size=(4, 9, 3))
    X = trajectories(base, 200, np.random.default_rng(0), drift_step=0.0, compression=0.02)
    for t in (0, 50, 200):
        np.testing.assert_allclose(X[t], (1 - 0.02 * t / 200) * base, rtol=1e-15, atol=0)
    X = trajectories(base, 200, np.random.default_rng(0), drift_step=4e-5, compression=0.0)
    np.testing.assert_array_equal(X[0], base)
    speed = np.linalg.norm(np.diff(X, axis=0), axis=-1).mean(axis=0)  # per row
    np.testing.assert_allclose(speed, 4e-5 * R0, rtol=1e-10)


def test_fixed_seed_reproducible():
    a = bounded_trajectories(8, 5, 100, np.random.default_rng(42))
    b = bounded_trajectories(8, 5, 100, np.random.default_rng(42))
    c = bounded_trajectories(8, 5, 100, np.random.default_rng(43))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])


def test_unbounded_trajectories_are_redrawn():
    # a drift of 1.5 r0 of travel opens many n = 8 cells on the way
    X, V, redrawn = bounded_trajectories(8, 20, 300, np.random.default_rng(5), drift_step=5e-3)
    assert redrawn > 0
    assert X.shape[1] == 20
    Vre = vt.cell_volumes(X.reshape(-1, 3), np.arange(301 * 20 + 1) * 8).reshape(301, 20)
    assert np.isfinite(Vre).all() and (Vre > 0).all()
    np.testing.assert_array_equal(Vre, V)


@pytest.mark.parametrize("bad", [dict(drift_step=-1.0), dict(compression=1.0)])
def test_trajectory_bad_parameters(bad):
    with pytest.raises(ValueError):
        trajectories(np.ones((1, 6, 3)), 10, np.random.default_rng(0), **bad)
    with pytest.raises(ValueError, match="shape"):
        trajectories(np.ones((6, 3)), 10, np.random.default_rng(0))


# --------------------------------------------------------------------------- measurement

def test_track_errors_match_the_numpy_linear_approximation(default_trajectories):
    X, V, _ = default_trajectories
    X, V = X[:200, :10], V[:200, :10]
    got = track_errors(X, V, "paper", 1e9)          # never a threshold update
    assert got["threshold_per_cell"] == 0 and got["exact_per_cell"] == 1
    geo = vt.cell_geometries(X[0].reshape(-1, 3), np.arange(11) * 12)
    G0 = geo.gradient.reshape(10, 12, 3)
    Vapprox = geo.volumes[None] + np.einsum("ckl,sckl->sc", G0, X[1:] - X[:1])   # SPEC (E33)
    err = np.abs(Vapprox - V[1:]) / V[1:]
    assert got["max_abs_eps"] == pytest.approx(err.max(), rel=1e-8)
    assert got["mean_abs_eps"] == pytest.approx(err.mean(), rel=1e-8)


def test_track_errors_paper_rule_counts_threshold_crossings():
    # every row of a cube cell shifted along x by 1e-3 r0 per step: with eps = 0.0105 a component
    # of R - R0 passes eps r0 every 11th step, so 100 steps give 9 updates
    base = 0.5 * np.vstack([np.eye(3), -np.eye(3)])
    X = base[None, None] + (np.arange(101) * 1e-3 * R0)[:, None, None, None] * np.array([1.0, 0, 0])
    V = vt.cell_volumes(X.reshape(-1, 3), np.arange(102) * 6).reshape(101, 1)
    got = track_errors(X, V, "paper", 0.0105)
    assert got["threshold_per_cell"] == 9 and got["exact_per_cell"] == 10


# --------------------------------------------------------------------------- interpolation

def test_loglog_interp_power_law_is_exact():
    x = np.array([1e-6, 1e-3, 1e-5, 1e-4])          # unsorted on purpose
    y = 3.0 * x**-0.5
    q = np.array([2e-6, 3.3e-5, 1e-4, 9e-4])
    np.testing.assert_allclose(loglog_interp(x, y, q), 3.0 * q**-0.5, rtol=1e-12)
    out = loglog_interp(x, y, [5e-7, 2e-3, -1.0, np.nan])
    assert np.isnan(out).all()                       # no extrapolation
    # zero or negative points are dropped (a zero-update point has no logarithm)
    np.testing.assert_allclose(loglog_interp(np.r_[x, 1e-2], np.r_[y, 0.0], [2e-6]), 3.0 * 2e-6**-0.5, rtol=1e-12)
    assert np.isnan(loglog_interp([1e-3], [1.0], [1e-3])).all()


def test_compare_rules_recovers_a_known_ratio():
    # paper rule: updates = 2 E^-0.5 at max error E, 0.5 E^-0.4 at mean error E;
    # tolerance rule: 1.5x fewer updates at equal max error, 1.2x fewer at equal mean error
    rows = []
    for eps, E in zip([1e-4, 1e-3, 1e-2], [1e-8, 1e-6, 1e-4]):
        Em = E / 10
        rows.append({"n": 12, "rule": "paper", "value": eps, "threshold_per_cell": 2 * E**-0.5,
                     "max_abs_eps": E, "mean_abs_eps": Em})
    # keep updates consistent at both errors by choosing the mean error accordingly
    for tol in (1e-7, 1e-5, 1e-3):
        E = 0.8 * tol
        U = 2 * E**-0.5 / 1.5
        Em = (U * 1.2 / 2) ** -2 / 10      # paper updates at this mean error = 1.2 U
        rows.append({"n": 12, "rule": "tolerance", "value": tol, "threshold_per_cell": U,
                     "max_abs_eps": E, "mean_abs_eps": Em})
    ratios, summary = compare_rules(rows)
    assert [r["tol"] for r in ratios] == [1e-7, 1e-5, 1e-3]
    inside = ratios[:2]                               # 0.8e-3 lies outside the paper's 1e-8 .. 1e-4
    for r in inside:
        assert r["ratio_equal_max"] == pytest.approx(1.5, rel=1e-12)
        assert r["ratio_equal_mean"] == pytest.approx(1.2, rel=1e-12)
        assert r["delivered_max"] == pytest.approx(0.8, rel=1e-12)
    assert math.isnan(ratios[2]["ratio_equal_max"])
    assert summary[12]["ratio_equal_max"] == pytest.approx([1.5, 1.5], rel=1e-12)
    assert summary[12]["ratio_equal_max_median"] == pytest.approx(1.5, rel=1e-12)
    assert summary[12]["ratio_equal_mean_median"] == pytest.approx(1.2, rel=1e-12)
    assert summary[12]["compared_equal_max"] == 2
    assert summary[12]["delivered_max_at_1e-5"] == pytest.approx(0.8, rel=1e-12)


# --------------------------------------------------------------------------- the command

def _cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "vorotrack", "update-rules", *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ur") / "quick"
    res = _cli("--quick", "--threads", "1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    return out, res


def test_cli_quick_writes_everything(quick_run):
    out, res = quick_run
    with open(out / "points.csv", newline="") as fh:
        points = list(csv.DictReader(fh))
    assert len(points) == 3 * (len(EPSILONS) + len(TOLS))
    assert {(int(p["n"]), p["rule"]) for p in points} == {(n, r) for n in (8, 12, 14) for r in ("paper", "tolerance")}
    with open(out / "ratios.csv", newline="") as fh:
        ratios = list(csv.DictReader(fh))
    assert len(ratios) == 3 * len(TOLS)
    assert {"ratio_equal_max", "ratio_equal_mean", "delivered_max", "delivered_mean"} <= set(ratios[0])
    with open(out / "motion.csv", newline="") as fh:
        motion = {int(m["n"]): m for m in csv.DictReader(fh)}
    assert sorted(motion) == [8, 12, 14]
    for m in motion.values():
        assert STEP_RANGE[0] <= float(m["step_median"]) <= STEP_RANGE[1]
        assert TRAVEL_RANGE[0] <= float(m["travel_mean"]) <= TRAVEL_RANGE[1]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["polyhedra"] == 40 and summary["config"]["n_values"] == [8, 12, 14]
    assert summary["vorotrack"] == vt.__version__ and "design_estimates" in summary
    assert set(summary["summary"]) == {"8", "12", "14"}
    report = (out / "report.md").read_text()
    assert report.strip() in res.stdout
    for n in (8, 12, 14):
        assert f"ratio paper/tolerance updates at equal max error, n = {n}:" in report
    assert "ratio (max)" in report and "ratio (mean)" in report and "delivered max/tol" in report
    png = (out / "update_rules.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


def test_quick_run_science(quick_run):
    """The tolerance rule delivers about its tol (n >= 12, tol = 1e-5); the paper rule
    needs more updates for a smaller eps."""
    out, _ = quick_run
    with open(out / "points.csv", newline="") as fh:
        points = list(csv.DictReader(fh))
    for n in (12, 14):
        (p,) = [p for p in points if int(p["n"]) == n and p["rule"] == "tolerance" and float(p["value"]) == 1e-5]
        assert 0.1 <= float(p["max_abs_eps"]) / 1e-5 <= 5
    for n in (8, 12, 14):
        paper = sorted((p for p in points if int(p["n"]) == n and p["rule"] == "paper"), key=lambda p: -float(p["value"]))
        updates = [float(p["threshold_per_cell"]) for p in paper]
        assert all(a <= b for a, b in zip(updates, updates[1:])), updates
        assert updates[-1] > 10 * max(updates[0], 1.0)
        errs = [float(p["max_abs_eps"]) for p in paper]
        assert errs[-1] < errs[0] / 100


@pytest.mark.parametrize("args", [
    ["--polyhedra", "0"],
    ["--steps", "5"],
    ["--n", "3"],
    ["--n", "8,17"],
    ["--tols", "1e-5,2"],
    ["--epsilons", "0"],
    ["--threads", "0"],
])
def test_cli_bad_arguments(tmp_path, args):
    out = tmp_path / "never"
    res = _cli("--polyhedra", "2", "--steps", "20", "--n", "8", *args, "--out", str(out), timeout=120)
    assert res.returncode == 2
    assert res.stderr.startswith(f"vorotrack update-rules: error: argument {args[0]}: "), res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr
    assert not out.exists()
