"""Variants of the tolerance rule, simulated in numpy on the trajectories of the default
`vorotrack update-rules` run (same seed, same polyhedra); nothing in the product changes.

The tracker's rule (include/vorotrack/tracker.hpp, UpdateRule::tolerance):

    update when ||R - R0||_F > Delta;  Delta = r0 sqrt(tol) at the start, then
    Delta = d clip(sqrt(tol / (safety e)), lo, hi) <= 0.1 r0,
    e = floor * d ||G1 - G0||_F / (2 V1)   (floor = safety = 1: the Cauchy-Schwarz bound).

Variants:
  * ``measured`` - the improvement tried: the error the linearisation really made on the
    interval, e = max(|V1 - V_approx| / V1, floor * bound) with floor 0.5 (so that a
    cancelling signed error cannot let Delta run away) and safety 1.4 (calibration);
  * ``alpha < 1`` - exponential smoothing of the curvature estimate e / d^2 over a cell's
    intervals;
  * ``fixed`` - no adaptation at all (Delta = r0 sqrt(tol) always): separates the effect
    of the Frobenius norm from the effect of the per-cell adaptation.

The baseline is checked against the C++ tracker (update counts and errors).
Run:  python docs/update-rules/variants.py   (writes variants.csv and prints a table; the
first six tol values, 1e-7 .. 3.16e-5, are those with >= 10 updates per cell).
"""
from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

import vorotrack as vt
from vorotrack.studies.update_rules import (TOLS, UpdateRulesConfig, bounded_trajectories, loglog_interp,
                                            track_errors)

R0 = 0.5


def simulate(X, V_exact, tol, measured=False, floor=1.0, safety=1.0, alpha=1.0, lo=0.2, hi=2.0, cap=0.1,
             fixed=False):
    """Threshold updates per cell and max/mean |eps_V| of a tolerance-rule variant on
    trajectories X (steps + 1, p, n, 3) with exact volumes V_exact (steps + 1, p)."""
    S1, p, n, _ = X.shape
    offs = lambda m: np.arange(m + 1) * n  # noqa: E731
    geo = vt.cell_geometries(X[0].reshape(-1, 3), offs(p))
    Rref, V0, G0 = X[0].copy(), geo.volumes.copy(), geo.gradient.reshape(p, n, 3).copy()
    delta = np.full(p, R0 * math.sqrt(tol))
    c_prev = np.full(p, np.nan)   # the smoothed curvature e / d^2 (alpha < 1)
    updates, err_max, err_sum = 0, 0.0, 0.0
    for s in range(1, S1):
        dR = X[s] - Rref
        d = np.sqrt(np.einsum("ckl,ckl->c", dR, dR))
        V = V0 + np.einsum("ckl,ckl->c", G0, dR)
        u = np.flatnonzero(d > delta)
        if u.size:
            g = vt.cell_geometries(X[s, u].reshape(-1, 3), offs(len(u)))
            V1, G1 = g.volumes, g.gradient.reshape(len(u), n, 3)
            if not fixed:
                e = floor * d[u] * np.linalg.norm((G1 - G0[u]).reshape(len(u), -1), axis=1) / (2 * V1)
                if measured:
                    e = np.maximum(np.abs(V1 - V[u]) / V1, e)
                c = e / d[u] ** 2
                ceff = np.where(np.isnan(c_prev[u]), c, alpha * c + (1 - alpha) * c_prev[u])
                with np.errstate(divide="ignore", invalid="ignore"):
                    factor = np.where(ceff > 0, np.sqrt(tol / (safety * ceff * d[u] ** 2)), hi)
                delta[u] = np.minimum(d[u] * np.clip(factor, lo, hi), cap * R0)
                c_prev[u] = ceff
            V[u] = V1
            Rref[u], V0[u], G0[u] = X[s, u], V1, G1
            updates += u.size
        e = np.abs(V - V_exact[s]) / V_exact[s]
        err_max = max(err_max, float(e.max()))
        err_sum += float(e.sum())
    return {"threshold_per_cell": updates / p, "max_abs_eps": err_max, "mean_abs_eps": err_sum / (p * (S1 - 1))}


VARIANTS = {"C++ rule": dict(),
            "measured error, floor 0.5 x bound, safety 1.4": dict(measured=True, floor=0.5, safety=1.4),
            "smoothed, alpha = 0.5": dict(alpha=0.5),
            "smoothed, alpha = 0.25": dict(alpha=0.25),
            "no adaptation (fixed Delta)": dict(fixed=True)}


def main(out: Path) -> int:
    t0 = time.perf_counter()
    cfg = UpdateRulesConfig()               # the default study: same seeds, same trajectories
    root = np.random.default_rng(cfg.seed)
    rows = []
    for n in cfg.n_values:
        rng = np.random.default_rng(root.integers(0, 2**63))
        X, V, _ = bounded_trajectories(n, cfg.polyhedra, cfg.steps, rng, drift_step=cfg.drift_step,
                                       compression=cfg.compression, modes=cfg.modes, delta_ratio=cfg.delta_ratio)
        paper = [track_errors(X, V, "paper", e) for e in cfg.epsilons]
        for tol in TOLS:
            cpp = track_errors(X, V, "tolerance", tol)
            for name, kw in VARIANTS.items():
                r = simulate(X, V, tol, **kw)
                rows.append({"n": n, "variant": name, "tol": tol, **r,
                             "cpp_threshold_per_cell": cpp["threshold_per_cell"], "cpp_max_abs_eps": cpp["max_abs_eps"]})
        for r in (q for q in rows if q["n"] == n):
            for key, tag in (("max_abs_eps", "max"), ("mean_abs_eps", "mean")):
                pu = loglog_interp([p[key] for p in paper], [p["threshold_per_cell"] for p in paper], r[key])[0]
                r[f"paper_over_variant_equal_{tag}"] = pu / r["threshold_per_cell"]
            base = [q for q in rows if q["n"] == n and q["variant"] == "C++ rule"]
            bu = loglog_interp([b["max_abs_eps"] for b in base], [b["threshold_per_cell"] for b in base],
                               r["max_abs_eps"])[0]
            r["baseline_over_variant_equal_max"] = bu / r["threshold_per_cell"]
    with open(out / "variants.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    base = [r for r in rows if r["variant"] == "C++ rule"]
    dev = max(abs(r["threshold_per_cell"] / r["cpp_threshold_per_cell"] - 1) for r in base)
    edev = max(abs(r["max_abs_eps"] / r["cpp_max_abs_eps"] - 1) for r in base)
    print(f"numpy baseline vs C++ tracker: updates within {dev:.2e}, max |eps_V| within {edev:.2e} (relative)")
    print("| n | variant | baseline/variant updates at equal max: median (range) | paper/variant at equal max: "
          "median | the same, tol <= 3.16e-5 | paper/variant at equal mean: median | delivered max/tol: median "
          "(range) |")
    print("|---|---|---|---|---|---|---|")
    for n in cfg.n_values:
        for name in VARIANTS:
            sel = [r for r in rows if r["n"] == n and r["variant"] == name]

            def med(k):
                v = np.array([r[k] for r in sel], float)
                v = v[np.isfinite(v)]
                return float(np.median(v)), float(v.min()), float(v.max())

            b, p, m = med("baseline_over_variant_equal_max"), med("paper_over_variant_equal_max"), \
                med("paper_over_variant_equal_mean")
            resolved = np.array([r["paper_over_variant_equal_max"] for r in sel if r["tol"] <= 3.2e-5], float)
            pr = float(np.median(resolved[np.isfinite(resolved)]))
            dl = np.array([r["max_abs_eps"] / r["tol"] for r in sel])
            print(f"| {n} | {name} | {b[0]:.2f} ({b[1]:.2f}–{b[2]:.2f}) | {p[0]:.2f} | {pr:.2f} | {m[0]:.2f} | "
                  f"{np.median(dl):.2f} ({dl.min():.2f}–{dl.max():.2f}) |")
    print(f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent))
