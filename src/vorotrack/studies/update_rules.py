"""The two update rules of :class:`vorotrack.VolumeTracker` compared on smooth trajectories.

The paper's random polyhedra (SPEC §6; lengths in units of d0 = 1, r0 = 1/2) are moved
along smooth trajectories with fixed contact keys,

    R_t = (1 - c t / S) R_base + D_t,      t = 0 .. S,

a uniform compression (total linear strain c) plus a slowly varying random drift D_t of
every row: per component a sum of a few sinusoids with random phases and 0.25 .. 2 cycles
over the S steps (amplitudes ~ 1/frequency), scaled so that the drift moves each row by
``drift_step * r0`` per step on average.  Polyhedra whose cell becomes unbounded (or
empty) anywhere along the trajectory are redrawn.

The exact volume of every cell at every step is computed once (one batch call); then one
tracker per parameter value - the paper rule, max_kl |R - R0|_kl > eps r0 (SPEC E34),
over a grid of eps, and the tolerance rule, ||R - R0||_F > Delta, over a grid of
tol - runs through all steps, and per cell-step eps_V = (V_tracked - V_exact)/V_exact
(SPEC E35) is summarised.  The rules are compared at equal error by interpolating the
paper rule's updates-vs-error curve in log-log (:func:`loglog_interp`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import cell_volumes
from .._tracker import VolumeTracker
from .random_polyhedra import R0, Generator

#: Default grids: the paper rule's eps (1e-4 .. 2e-2, 10 values) and the tolerance rule's tol.
EPSILONS = tuple(float(f"{v:.3g}") for v in np.logspace(-4, math.log10(2e-2), 10))
TOLS = tuple(float(f"{v:.3g}") for v in np.logspace(-7, -3, 9))

#: The estimates made when the tolerance rule was designed (on other trajectories and
#: sample sizes), shown beside our measurements as a reference, not a target.
DESIGN_ESTIMATES = {
    "delivered_max_n_ge_12": (0.9, 1.2),   # max |eps_V| / tol, n >= 12
    "delivered_max_n8": 2.6,               # "up to 2.6x tol at n = 8"
    "fewer_updates_equal_max": (1.2, 1.6), # paper updates / tolerance updates at equal max |eps_V|
}

#: Documented ranges of the default trajectories (checked by the tests), in units of r0.
#: The tolerance whose runs the summary quotes (the middle of the default tol grid).
SUMMARY_TOL = 1e-5
#: Two grid values parsed from the same text are equal within this (a float comparison slack).
SAME_VALUE_RTOL = 1e-9
STEP_RANGE = (1e-5, 1e-4)   # median per-step row displacement
TRAVEL_RANGE = (0.01, 0.10)  # mean path length of a row over the trajectory


@dataclass
class UpdateRulesConfig:
    """Parameters of the study (lengths in units of r0 where marked)."""

    n_values: tuple = (8, 12, 14)
    polyhedra: int = 200
    steps: int = 1000
    epsilons: tuple = EPSILONS
    tols: tuple = TOLS
    drift_step: float = 3e-5      # mean per-step drift of a row (r0)
    compression: float = 0.01     # total linear strain of the uniform compression
    modes: int = 3                # sinusoids per component of the drift
    delta_ratio: float = 0.2      # SPEC §6
    seed: int = 2024
    threads: int | None = None    # exact batch volumes (the trackers run single-threaded)


@dataclass
class UpdateRulesResult:
    config: UpdateRulesConfig
    rows: list = field(default_factory=list)      # one dict per (n, rule, parameter)
    motion: dict = field(default_factory=dict)    # n -> measured displacements
    ratios: list = field(default_factory=list)    # one dict per (n, tol)
    summary: dict = field(default_factory=dict)   # n -> ranges of the ratios and delivered/tol
    seconds: float = 0.0


# --------------------------------------------------------------------------- trajectories

def smooth_drift(rng: np.random.Generator, shape: tuple, steps: int, modes: int = 3) -> np.ndarray:
    """A smooth random drift D of shape (steps + 1, *shape, 3) with D[0] = 0.

    Each component is a sum of ``modes`` sinusoids with 0.25 .. 2 cycles over the steps,
    random phases and normal amplitudes ~ 1/frequency; each row (last-but-one axis) is
    then scaled so that its mean per-step displacement |D[t+1] - D[t]| is 1.
    """
    if steps < 1 or modes < 1:
        raise ValueError(f"steps and modes must be at least 1, got {steps} and {modes}")
    full = tuple(shape) + (3,)
    freq = rng.uniform(0.25, 2.0, size=(modes,) + full)
    phase = rng.uniform(0.0, 2 * np.pi, size=(modes,) + full)
    amp = rng.normal(size=(modes,) + full) / freq
    s = (np.arange(steps + 1) / steps).reshape((-1,) + (1,) * (len(full) + 1))
    D = np.sum(amp * (np.sin(2 * np.pi * freq * s + phase) - np.sin(phase)), axis=1)
    speed = np.linalg.norm(np.diff(D, axis=0), axis=-1).mean(axis=0)  # shape
    return D / speed[None, ..., None]


def trajectories(R_base: np.ndarray, steps: int, rng: np.random.Generator, *, drift_step: float = 3e-5,
                 compression: float = 0.01, modes: int = 3) -> np.ndarray:
    """Smooth trajectories of polyhedra R_base (p, n, 3): array (steps + 1, p, n, 3) (length),
    R_t = (1 - compression t/steps) R_base + drift_step r0 D_t with D from :func:`smooth_drift`."""
    R_base = np.asarray(R_base, dtype=np.float64)
    if R_base.ndim != 3 or R_base.shape[2] != 3:
        raise ValueError(f"R_base must have shape (p, n, 3), got {R_base.shape}")
    if not (drift_step >= 0 and np.isfinite(drift_step)) or not (0 <= compression < 1):
        raise ValueError(f"need drift_step >= 0 and 0 <= compression < 1, got {drift_step}, {compression}")
    D = smooth_drift(rng, R_base.shape[:2], steps, modes)
    scale = 1.0 - compression * np.arange(steps + 1) / steps
    return scale[:, None, None, None] * R_base[None] + drift_step * R0 * D


def bounded_trajectories(n: int, count: int, steps: int, rng: np.random.Generator, *, drift_step: float = 3e-5,
                         compression: float = 0.01, modes: int = 3, delta_ratio: float = 0.2,
                         threads=None, max_rounds: int = 100):
    """``count`` trajectories of paper polyhedra with n faces whose cells stay bounded.

    Returns (X, V, redrawn): X (steps + 1, count, n, 3) rows (length), V (steps + 1, count)
    their exact volumes (length^3, all finite and > 0), and how many trajectories were
    dropped and redrawn because a cell became unbounded or empty on the way.
    """
    gen = Generator(n, rng, delta_ratio)
    Xs, Vs, redrawn, have = [], [], 0, 0
    for _ in range(max_rounds):
        need = count - have
        if need <= 0:
            break
        X = trajectories(gen.polyhedra(need), steps, rng, drift_step=drift_step, compression=compression,
                         modes=modes)
        V = cell_volumes(X.reshape(-1, 3), np.arange((steps + 1) * need + 1) * n,
                         threads=threads).reshape(steps + 1, need)
        ok = (np.isfinite(V) & (V > 0)).all(axis=0)
        redrawn += int((~ok).sum())
        Xs.append(X[:, ok])
        Vs.append(V[:, ok])
        have += int(ok.sum())
    else:
        raise RuntimeError(f"n = {n}: could not draw {count} bounded trajectories in {max_rounds} rounds")
    return np.concatenate(Xs, axis=1), np.concatenate(Vs, axis=1), redrawn


def motion_stats(X: np.ndarray) -> dict:
    """Measured motion of trajectories X (steps + 1, p, n, 3), in units of r0: percentiles of
    the per-step row displacement |r_k(t+1) - r_k(t)|, each row's path length (travel) and
    its largest net displacement |r_k(t) - r_k(0)|."""
    step = np.linalg.norm(np.diff(X, axis=0), axis=-1) / R0        # (steps, p, n)
    travel = step.sum(axis=0)                                      # (p, n)
    net = (np.linalg.norm(X - X[:1], axis=-1) / R0).max(axis=0)    # (p, n)
    q = np.percentile(step, [5, 50, 95])
    return {"step_p5": float(q[0]), "step_median": float(q[1]), "step_p95": float(q[2]),
            "step_mean": float(step.mean()), "step_max": float(step.max()),
            "travel_mean": float(travel.mean()), "travel_min": float(travel.min()),
            "travel_max": float(travel.max()), "net_max": float(net.max()), "net_mean": float(net.mean())}


# --------------------------------------------------------------------------- tracking

def track_errors(X: np.ndarray, V_exact: np.ndarray, rule: str, value: float) -> dict:
    """Run one tracker (``rule="paper"`` with epsilon = value, or ``"tolerance"`` with
    tol = value) through trajectories X (steps + 1, p, n, 3) with fixed keys.

    Returns threshold updates per cell, all exact updates per cell (incl. the first) and
    max/mean/99th percentile of |eps_V| = |V_tracked - V_exact| / V_exact over the cell-steps
    t = 1 .. steps (SPEC E35; V_exact of shape (steps + 1, p))."""
    S1, p, n, _ = X.shape
    kw = {"epsilon": value} if rule == "paper" else {"tol": value}
    t = VolumeTracker(r0=R0, rule=rule, **kw)
    keys = np.tile(np.arange(n, dtype=np.int64), p)
    offsets = np.arange(p + 1) * n
    err = np.empty((S1 - 1, p))
    t.step(keys, X[0].reshape(-1, 3), offsets)
    for s in range(1, S1):
        V = t.step(keys, X[s].reshape(-1, 3), offsets)
        err[s - 1] = np.abs(V - V_exact[s]) / V_exact[s]
    c = t.counters
    return {"threshold_per_cell": c["threshold"] / p, "exact_per_cell": c["exact"] / p,
            "max_abs_eps": float(err.max()), "mean_abs_eps": float(err.mean()),
            "p99_abs_eps": float(np.percentile(err, 99))}


def loglog_interp(x, y, x_new) -> np.ndarray:
    """y(x_new) by linear interpolation of log y against log x through the points (x, y).

    Points with x <= 0 or y <= 0 (or non-finite) are dropped; the rest are sorted by x.
    Returns NaN where x_new lies outside [min x, max x] of the kept points (no
    extrapolation), or where fewer than two points are left."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    x_new = np.atleast_1d(np.asarray(x_new, float))
    keep = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[keep], y[keep]
    out = np.full(x_new.shape, np.nan)
    if len(x) < 2:
        return out
    order = np.argsort(x, kind="stable")
    lx, ly = np.log(x[order]), np.log(y[order])
    ok = np.isfinite(x_new) & (x_new > 0)
    lq = np.log(np.where(ok, x_new, 1.0))
    ok &= (lq >= lx[0]) & (lq <= lx[-1])
    out[ok] = np.exp(np.interp(lq[ok], lx, ly))
    return out


def compare_rules(rows: list) -> tuple[list, dict]:
    """Per n and tol: the paper rule's threshold updates interpolated at the tolerance
    rule's max and mean |eps_V| (NaN outside the paper curve's range), the ratios
    paper/tolerance, and delivered max and mean |eps_V| / tol; plus per-n ranges [min, max]
    and medians over the tol grid (NaN entries left out)."""
    ratios, summary = [], {}
    for n in sorted({r["n"] for r in rows}):
        paper = [r for r in rows if r["n"] == n and r["rule"] == "paper"]
        tol = sorted((r for r in rows if r["n"] == n and r["rule"] == "tolerance"), key=lambda r: r["value"])
        px = {k: np.array([r[k] for r in paper]) for k in ("max_abs_eps", "mean_abs_eps")}
        pu = np.array([r["threshold_per_cell"] for r in paper])
        for r in tol:
            row = {"n": n, "tol": r["value"], "tolerance_updates": r["threshold_per_cell"],
                   "max_abs_eps": r["max_abs_eps"], "mean_abs_eps": r["mean_abs_eps"],
                   "delivered_max": r["max_abs_eps"] / r["value"], "delivered_mean": r["mean_abs_eps"] / r["value"]}
            for k, tag in (("max_abs_eps", "max"), ("mean_abs_eps", "mean")):
                u = float(loglog_interp(px[k], pu, r[k])[0])
                row[f"paper_updates_equal_{tag}"] = u
                row[f"ratio_equal_{tag}"] = u / r["threshold_per_cell"] if r["threshold_per_cell"] > 0 else math.nan
            ratios.append(row)
        mine = [q for q in ratios if q["n"] == n]

        def span(key):
            v = np.array([q[key] for q in mine], float)
            v = v[np.isfinite(v)]
            return [float(v.min()), float(v.max())] if v.size else [math.nan, math.nan]

        def median(key):
            v = np.array([q[key] for q in mine], float)
            v = v[np.isfinite(v)]
            return float(np.median(v)) if v.size else math.nan

        at = [q for q in mine if math.isclose(q["tol"], SUMMARY_TOL, rel_tol=SAME_VALUE_RTOL)]
        summary[n] = {"ratio_equal_max": span("ratio_equal_max"), "ratio_equal_mean": span("ratio_equal_mean"),
                      "delivered_max": span("delivered_max"), "delivered_mean": span("delivered_mean"),
                      "ratio_equal_max_median": median("ratio_equal_max"),
                      "ratio_equal_mean_median": median("ratio_equal_mean"),
                      "delivered_max_median": median("delivered_max"),
                      "compared_equal_max": int(sum(np.isfinite(q["ratio_equal_max"]) for q in mine)),
                      "compared_equal_mean": int(sum(np.isfinite(q["ratio_equal_mean"]) for q in mine)),
                      "delivered_max_at_1e-5": at[0]["delivered_max"] if at else math.nan}
    return ratios, summary


def run_study(config: UpdateRulesConfig, progress=None) -> UpdateRulesResult:
    """Run the study; ``progress`` is an optional callable(advance: int), one unit per tracker run."""
    t0 = time.perf_counter()
    root = np.random.default_rng(config.seed)
    result = UpdateRulesResult(config)
    for n in config.n_values:
        rng = np.random.default_rng(root.integers(0, 2**63))
        X, V, redrawn = bounded_trajectories(n, config.polyhedra, config.steps, rng, drift_step=config.drift_step,
                                             compression=config.compression, modes=config.modes,
                                             delta_ratio=config.delta_ratio, threads=config.threads)
        result.motion[n] = {"n": n, "polyhedra": config.polyhedra, "redrawn": redrawn, **motion_stats(X)}
        for rule, values in (("paper", config.epsilons), ("tolerance", config.tols)):
            for v in values:
                result.rows.append({"n": n, "rule": rule, "value": float(v), **track_errors(X, V, rule, v)})
                if progress:
                    progress(1)
    result.ratios, result.summary = compare_rules(result.rows)
    result.seconds = time.perf_counter() - t0
    return result


# --------------------------------------------------------------------------- the command

def _run_command(args) -> int:
    from pathlib import Path

    from ..cli_helpers import run_reported_study
    from ..plots import update_rules_figure
    from .update_rules_report import report_text, write_tables

    if args.quick:
        args.polyhedra = min(args.polyhedra, 40)
    n_values = args.n
    eps = args.epsilons or EPSILONS
    tols = args.tols or TOLS
    cfg = UpdateRulesConfig(n_values=n_values, polyhedra=args.polyhedra, steps=args.steps, epsilons=tuple(eps),
                            tols=tuple(tols), seed=args.seed, threads=args.threads)
    out = Path(args.out)
    paths = run_reported_study(out, "update rules", len(n_values) * (len(eps) + len(tols)),
                               lambda progress: run_study(cfg, progress=progress),
                               write_tables, update_rules_figure, report_text)
    print(f"wrote {out / 'report.md'}, points.csv, ratios.csv, motion.csv, summary.json"
          + "".join(f", {p.name}" for p in paths))
    return 0


def register(subparsers) -> None:
    """Add the ``update-rules`` command to the CLI's subparsers."""
    from ..cli_helpers import (add_command, add_out_folder_option, add_seed_option, add_threads_option, float_list,
                               int_at_least, int_list)

    p = add_command(
        subparsers, "update-rules", _run_command,
        "paper rule vs tolerance rule on smooth trajectories of random polyhedra",
        "Move the paper's random polyhedra (SPEC §6) along smooth trajectories (slow random drift plus uniform "
        "compression, fixed contacts), track their volumes with the paper rule over a grid of eps and the "
        "tolerance rule over a grid of tol, and compare the exact updates needed at equal max and mean |eps_V| "
        "(docs/update-rules.md).")
    p.add_argument("--n", default=(8, 12, 14), type=int_list(4, 16, why="the paper's generator (see random-study)"),
                   help="numbers of faces, e.g. '8,12,14' or '8-14' (default 8,12,14)")
    p.add_argument("--polyhedra", type=int_at_least(1), default=200,
                   help="polyhedra (trajectories) per n (default 200)")
    p.add_argument("--steps", type=int_at_least(10), default=1000, help="steps per trajectory (default 1000)")
    p.add_argument("--epsilons", default=None, type=float_list(0.0, what="epsilon"),
                   help="paper-rule eps grid, comma-separated, each > 0 (default 10 values, 1e-4 .. 2e-2)")
    p.add_argument("--tols", default=None, type=float_list(0.0, 1.0, what="tol (a relative volume error)"),
                   help="tolerance-rule tol grid, comma-separated, each in (0, 1) (default 1e-7 .. 1e-3, 9 values)")
    add_seed_option(p, 2024)
    add_threads_option(p, "the exact batch volumes")
    p.add_argument("--quick", action="store_true", help="at most 40 polyhedra per n (well under a minute)")
    add_out_folder_option(p, "update-rules")
