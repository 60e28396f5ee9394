"""Writing the random-polyhedra study: CSV/JSON of every statistic, and the comparison
with the paper's numbers."""
from __future__ import annotations

import csv
import json
from dataclasses import asdict
from pathlib import Path

from .. import __version__

#: rho/r0 values are percentages divided by 100 (0.03 is not exactly 3/100 in binary): a
#: run at "1 %" belongs to the rows "rho/r0 <= 1 %" within this slack.
RHO_RATIO_SLACK = 1e-12

#: The paper's statements about its Figs. 3 and 4 (the figures' data were not published).
PAPER = {
    "max_eps_rho_le_1pct": 0.002,   # "a maximal error of about 0.2% ... rho/r0 did not exceed 1%"
    "max_eps_rho_le_2pct": 0.01,    # "about 1% ... at most 2%"
    "n_exponent": 1.5,              # mean |eps| = C/n^1.5
    "C_exponent_in_rho": 2.0,       # C proportional to (rho/r0)^2
    "speedup_n14": 450.0,           # exact / approximate at n = 14
    "gradient_overhead_n6": 0.50,   # (full - exact)/exact
    "gradient_overhead_n14": 0.10,
}


def write_tables(result, out: Path) -> dict:
    out = Path(out)
    with open(out / "error_stats.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(result.rows[0]))
        w.writeheader()
        w.writerows(result.rows)
    with open(out / "acceptance.csv", "w", newline="") as fh:
        rows = [result.acceptance[n] for n in sorted(result.acceptance)]
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    if result.timing:
        with open(out / "timing.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(result.timing[0]))
            w.writeheader()
            w.writerows(result.timing)
    summary = {"vorotrack": __version__, "config": asdict(result.config), "fits": result.fits, "seconds": result.seconds,
               "comparison": comparison(result)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    return summary


def comparison(result) -> list[dict]:
    """Each of the paper's statements beside our number."""
    rows = result.rows
    items = []

    def add(what, paper, ours, note=""):
        ratio = ours / paper if paper and ours == ours else float("nan")
        items.append({"what": what, "paper": paper, "ours": ours, "ours_over_paper": ratio, "note": note})

    for limit, key in ((0.01, "max_eps_rho_le_1pct"), (0.02, "max_eps_rho_le_2pct")):
        sel = [r["max_abs_eps"] for r in rows if r["rho_ratio"] <= limit + RHO_RATIO_SLACK]
        if sel:
            add(f"max abs(eps) for rho/r0 <= {limit:.0%}", PAPER[key], max(sel),
                "a maximum over all n; grows with the sample size")
    if "n_exponent" in result.fits:
        add("exponent p in mean abs(eps) ~ n^-p", PAPER["n_exponent"], result.fits["n_exponent"], "free fit over all rho")
    add("exponent q in C ~ (rho/r0)^q", PAPER["C_exponent_in_rho"], result.fits.get("C_exponent_in_rho", float("nan")))
    for t in result.timing:
        if t["engine"] != "lasserre":
            continue
        if t["n"] == 14:
            add("speed-up exact/approximate at n = 14 (Lasserre)", PAPER["speedup_n14"], t["exact_s"] / t["approx_s"],
                "ours: C++ batch, approximate = tracker step incl. key check and threshold test")
            add("gradient overhead at n = 14 (Lasserre)", PAPER["gradient_overhead_n14"], t["full_s"] / t["exact_s"] - 1)
        if t["n"] == 6:
            add("gradient overhead at n = 6 (Lasserre)", PAPER["gradient_overhead_n6"], t["full_s"] / t["exact_s"] - 1)
    return items


def report_text(result) -> str:
    cfg = result.config
    lines = [
        "# Random-polyhedra study (paper Figs. 3 and 4)",
        "",
        f"n = {min(cfg.n_values)}..{max(cfg.n_values)}, {cfg.polyhedra} polyhedra x {cfg.perturbations} perturbations, "
        f"rho/r0 = {', '.join(f'{r:.0%}' for r in cfg.rho_ratios)}, delta_max/d0 = {cfg.delta_ratio}, "
        f"directions: {'uniform on the sphere' if cfg.uniform_directions else 'as worded (normalised U[-1,1]^3)'}, "
        f"seed {cfg.seed}; {result.seconds:.1f} s.",
        "",
        "| statement | paper | ours | ours/paper | note |",
        "|---|---|---|---|---|",
    ]
    for c in comparison(result):
        lines.append(f"| {c['what']} | {c['paper']:.4g} | {c['ours']:.4g} | {c['ours_over_paper']:.3g} | {c['note']} |")
    lines += ["", "| n | accepted / candidates | acceptance | jam restarts |", "|---|---|---|---|"]
    for n in sorted(result.acceptance):
        a = result.acceptance[n]
        lines.append(f"| {n} | {a['accepted']} / {a['candidates']} | {a['acceptance_rate']:.3g} | {a['jam_restarts']} |")
    if result.timing:
        lines += ["", "| engine | n | exact V (µs) | V + G (µs) | approximate (µs) | exact/approx | gradient overhead |",
                  "|---|---|---|---|---|---|---|"]
        for t in result.timing:
            lines.append(f"| {t['engine']} | {t['n']} | {t['exact_s'] * 1e6:.3g} | {t['full_s'] * 1e6:.3g} | "
                         f"{t['approx_s'] * 1e6:.3g} | {t['exact_s'] / t['approx_s']:.0f} | {t['full_s'] / t['exact_s'] - 1:.0%} |")
    return "\n".join(lines) + "\n"
