"""The report of the die-models study: one table of what each model reached and cost, and
what each model does and does not claim."""
from __future__ import annotations

import json
import math
from pathlib import Path

from .runner import DESCRIBE

CLAIMS = {
    "linear": (
        "Contacts are independent springs: the force of a contact depends on its own overlap only. "
        "Nothing stops the solid volume from exceeding the space left: overlapping spheres count "
        "their shared volume twice, so cells with a local solid fraction above 1 appear once the "
        "bed is dense; the punch force beyond about 0.85 is the springs', not the material's."),
    "pressure": (
        "The linear contacts plus a pressure p = K (phi - phi_c) in each bounded cell whose local "
        "solid fraction phi exceeds phi_c, from the energy of fix voronoi/track's cell-pressure "
        "term (forces are its exact gradient through the cells' rows). It penalises solid volume "
        "pressed into too little space, the incompressibility the contacts miss; it is a "
        "penalty, not a plasticity model: K and phi_c are chosen, not measured, and a cell "
        "jumps when its contacts (and so its rows) change."),
    "mdr": (
        "LAMMPS's mechanically derived contact model: elastic-plastic contacts whose plastic "
        "deformation enlarges the particle's apparent radius (the stored radius grows, the "
        "mass does not) and a bulk elastic response under confinement. It models each "
        "particle's own deformation and free surface, not the void space around it: its "
        "parameters here (E matched to the linear stiffness, the yield stress chosen) make it "
        "a comparison, not a calibration."),
}


def table_rows(summaries: dict[str, dict]) -> list[dict]:
    base = summaries.get("linear")
    rows = []
    for m, s in summaries.items():
        per_step = s["us_per_step"] / base["us_per_step"] if base else math.nan
        per_time = (s["us_per_step"] / s["dt"]) / (base["us_per_step"] / base["dt"]) if base else math.nan
        rows.append({**{k: v for k, v in s.items() if k != "snapshots"},
                     "cost_per_step_vs_linear": per_step, "cost_per_time_vs_linear": per_time})
    return rows


def _f(v, fmt):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, fmt)


def table_markdown(rows: list[dict]) -> str:
    head = ("| model | bulk solid fraction reached | final punch force (N) | cells with local "
            "solid fraction > 1 | largest local solid fraction | largest radius growth | steps | "
            "time step (ns) | µs/step | cost per step ÷ linear | cost per simulated time ÷ linear |")
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        out.append(f"| {r['model']} | {_f(r['density_reached'], '.4f')} | {_f(r['final_punch_force_N'], '.1f')} | "
                   f"{_f(100 * r['share_phi_above_1'], '.1f')} % of {r['bounded_cells_final']} | "
                   f"{_f(r['max_local_phi'], '.3f')} | {_f(100 * r['max_radius_growth'], '.2f')} % | "
                   f"{r['steps']:,} | {_f(1e9 * r['dt'], '.1f')} | {_f(r['us_per_step'], '.1f')} | "
                   f"{_f(r['cost_per_step_vs_linear'], '.2f')} | {_f(r['cost_per_time_vs_linear'], '.2f')} |")
    return "\n".join(out)


def report_text(out: Path, settings: dict, rows: list[dict], table: str, pictures: list[Path]) -> str:
    s = settings
    lines = [
        "# The die to full density: three contact models side by side",
        "",
        f"The paper's die (100 spheres of d = 1 mm, 1450 kg/m^3, die diameter 5 mm), the upper "
        f"punch lowered at {1e3 * s['speed']:g} mm/s until the bulk solid fraction (true solid "
        f"volume over the die volume below the punch) reaches {s['target']:g}, with "
        + "; ".join(f"**{m}**: {DESCRIBE[m]}" for m in (r["model"] for r in rows)) + ".",
        "",
        f"Cell-pressure term: K = {s['K']:.3g} Pa (K d equals the contacts' 100 N/mm), "
        f"phi_c = {s['phi_c']:g} (where contacts stop being independent).  MDR: E = {s['mdr']['E']:.3g} Pa "
        f"(its elastic contact stiffness equals 100 N/mm at an overlap of 1 % of d), nu = {s['mdr']['nu']:g}, "
        f"yield stress {s['mdr']['Y']:.3g} Pa (the punch pressure the linear model needs at 0.95), no "
        f"adhesion, time step 0.08 sqrt(m / (kappa R)).  Local solid fractions are (m / rho_s) / V "
        f"of the bounded Voronoi cells (fix voronoi/track, contact mode, walls as faces): the mass, "
        f"because MDR enlarges the stored radius.",
        "",
    ]
    if s.get("quick"):
        lines += [f"**Quick run**: the punch moves {s['speed'] / 5e-3:g} times faster than the paper's, "
                  "so the bed is not quasi-static (inertia adds to the punch force); the full run "
                  "(`vorotrack die-models` without --quick) is the comparison to quote.", ""]
    lines += [table, ""]
    for r in rows:
        lines.append(f"* **{r['model']}**: {CLAIMS[r['model']]}")
    lines += ["", "Figures: " + ", ".join(f"`{p.name}`" for p in pictures), ""]
    return "\n".join(lines)


def write_summary(out: Path, settings: dict, rows: list[dict]) -> Path:
    path = Path(out) / "summary.json"
    path.write_text(json.dumps({"settings": settings, "models": rows}, indent=1))
    return path
