"""Writing the update-rules study: CSV/JSON of every point and the report (the figure is
:func:`vorotrack.plots.update_rules_figure`)."""
from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict
from pathlib import Path

from .. import __version__


from .update_rules import DESIGN_ESTIMATES


def _csv(path: Path, rows: list) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def write_tables(result, out: Path) -> dict:
    """points.csv (one row per n, rule, parameter), ratios.csv (one per n, tol), motion.csv
    (measured displacements per n, units of r0) and summary.json (config, summary, the
    design estimates)."""
    out = Path(out)
    _csv(out / "points.csv", result.rows)
    _csv(out / "ratios.csv", result.ratios)
    _csv(out / "motion.csv", [result.motion[n] for n in sorted(result.motion)])
    summary = {"vorotrack": __version__, "config": asdict(result.config), "seconds": result.seconds,
               "summary": {str(n): s for n, s in result.summary.items()},
               "motion": {str(n): m for n, m in result.motion.items()}, "design_estimates": DESIGN_ESTIMATES}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def _g(v, fmt=".3g") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def _span(s, fmt=".2f") -> str:
    lo, hi = s
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "–"
    return f"{lo:{fmt}}–{hi:{fmt}}"


def report_text(result) -> str:
    cfg = result.config
    lines = [
        "# Update rules: paper (ε) vs tolerance (tol) on smooth trajectories",
        "",
        f"n = {', '.join(map(str, cfg.n_values))}; {cfg.polyhedra} polyhedra x {cfg.steps} steps per n; drift "
        f"{cfg.drift_step:g} r0 per step ({cfg.modes} sinusoids per component) + uniform compression "
        f"{cfg.compression:g} (total strain); fixed contacts; seed {cfg.seed}; {result.seconds:.1f} s.",
        "Updates are threshold updates per cell over the trajectory; |ε_V| is over every cell-step "
        "t = 1..steps (SPEC E35).",
        "",
        "## Measured motion (units of r0)",
        "",
        "| n | per-step row displacement p5 / median / p95 / max | row travel mean (min–max) | max net displacement | redrawn |",
        "|---|---|---|---|---|",
    ]
    for n in sorted(result.motion):
        m = result.motion[n]
        lines.append(f"| {n} | {m['step_p5']:.2e} / {m['step_median']:.2e} / {m['step_p95']:.2e} / {m['step_max']:.2e} "
                     f"| {m['travel_mean']:.4f} ({m['travel_min']:.4f}–{m['travel_max']:.4f}) | {m['net_max']:.4f} "
                     f"| {m['redrawn']} |")
    lines += ["", "## Points", "", "| n | rule | ε or tol | updates/cell | max abs(ε_V) | mean abs(ε_V) | max/tol | mean/tol |",
              "|---|---|---|---|---|---|---|---|"]
    for r in sorted(result.rows, key=lambda r: (r["n"], r["rule"], r["value"])):
        tolr = r["rule"] == "tolerance"
        lines.append(f"| {r['n']} | {r['rule']} | {r['value']:.3g} | {r['threshold_per_cell']:.3g} | "
                     f"{r['max_abs_eps']:.3g} | {r['mean_abs_eps']:.3g} | "
                     f"{_g(r['max_abs_eps'] / r['value'] if tolr else None)} | "
                     f"{_g(r['mean_abs_eps'] / r['value'] if tolr else None)} |")
    lines += ["", "## Paper/tolerance update ratio at equal error (paper curve interpolated in log-log; "
              "– = outside the paper curve's range)", "",
              "| n | tol | tolerance updates/cell | max abs(ε_V) | paper updates at equal max | ratio (max) | "
              "mean abs(ε_V) | paper updates at equal mean | ratio (mean) | delivered max/tol | delivered mean/tol |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for q in result.ratios:
        lines.append(f"| {q['n']} | {q['tol']:.3g} | {q['tolerance_updates']:.3g} | {q['max_abs_eps']:.3g} | "
                     f"{_g(q['paper_updates_equal_max'])} | {_g(q['ratio_equal_max'], '.2f')} | {q['mean_abs_eps']:.3g} | "
                     f"{_g(q['paper_updates_equal_mean'])} | {_g(q['ratio_equal_mean'], '.2f')} | "
                     f"{q['delivered_max']:.2f} | {q['delivered_mean']:.3f} |")
    lines += ["", "## Summary per n (ranges over the tol grid)", "",
              "| n | ratio at equal max error: median (range) | ratio at equal mean error: median (range) | "
              "delivered max/tol: median (range) | delivered max/tol at tol = 1e-5 | delivered mean/tol |",
              "|---|---|---|---|---|---|"]
    for n in sorted(result.summary):
        s = result.summary[n]
        lines.append(f"| {n} | {_g(s['ratio_equal_max_median'], '.2f')} ({_span(s['ratio_equal_max'])}; "
                     f"{s['compared_equal_max']} tol) | {_g(s['ratio_equal_mean_median'], '.2f')} "
                     f"({_span(s['ratio_equal_mean'])}; {s['compared_equal_mean']} tol) | "
                     f"{_g(s['delivered_max_median'], '.2f')} ({_span(s['delivered_max'])}) | "
                     f"{_g(s['delivered_max_at_1e-5'], '.2f')} | {_span(s['delivered_mean'], '.3f')} |")
    lines += ["", "## Beside the estimates made when the tolerance rule was designed", ""]
    lo, hi = DESIGN_ESTIMATES["delivered_max_n_ge_12"]
    big = [n for n in result.summary if n >= 12]
    for n in sorted(big):
        s = result.summary[n]["delivered_max"]
        verdict = "inside" if lo <= s[0] and s[1] <= hi else "outside"
        lines.append(f"- delivered max abs(ε_V)/tol at n = {n}: estimate {lo}–{hi}, ours {_span(s)} ({verdict} the estimated range)")
    if 8 in result.summary:
        lines.append(f"- delivered max abs(ε_V)/tol at n = 8: estimate up to {DESIGN_ESTIMATES['delivered_max_n8']}, "
                     f"ours {_span(result.summary[8]['delivered_max'])}")
    lo, hi = DESIGN_ESTIMATES["fewer_updates_equal_max"]
    for n in sorted(result.summary):
        s = result.summary[n]
        lines.append(f"- ratio paper/tolerance updates at equal max error, n = {n}: estimate {lo}–{hi}, ours "
                     f"{_span(s['ratio_equal_max'])} (median {_g(s['ratio_equal_max_median'], '.2f')}); at equal "
                     f"mean error ours {_span(s['ratio_equal_mean'])} (median {_g(s['ratio_equal_mean_median'], '.2f')}; "
                     "no estimate)")
    lines += ["", "Maxima grow with the sample size (polyhedra x steps) and depend on the trajectories' spectrum, "
              "so the design estimates (other trajectories, other sizes) are a reference, not a target; "
              "see docs/update-rules.md for the discussion."]
    return "\n".join(lines) + "\n"
