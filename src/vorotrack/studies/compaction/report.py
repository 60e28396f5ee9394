"""The compaction study's tables (table.csv, table.md) and report.md."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from . import columns
from .figures import bulk_solid_fraction, punch_displacement
from .results import equal_error, picture_mode, read_records, thermo
from .runner import COMPACT_VOLUMES, D_PARTICLE, FULL_STEPS, PAPER_STEPS

#: A threshold update whose relative volume change |dV/V0| exceeds this is far outside the
#: linear range (the report lists such records apart: nearly open contact cells).
LARGE_CHANGE = 0.1

#: The cost target of the tracked mode at the paper's ε = 0.1 %: at most this × bare LAMMPS.
TARGET_RATIO_TO_BARE = 1.05
#: The same target measured by the fix's own timer (fix_time): 1 + fix time / loop time.
TARGET_FIX_TIMER_RATIO = 1.10


def _fmt(v, spec="{:,}"):
    return "–" if v is None else spec.format(v)


def _sci(v) -> str:
    return "–" if v is None else f"{v:.3g}"


def table1(rows: list[dict]) -> str:
    """Table 1 (every mode) as markdown."""
    head = ("| mode | steps | exact updates (all) | new cell | contact change | threshold | "
            "open reference | mode exact | wall time (s) | µs/step | ratio to bare | fix share | "
            "full run extrapolated (s) | paper updates | paper time (s) | paper µs/step |")
    lines = [head, "|" + " --- |" * head.count(" | ") + " --- |"]
    for r in rows:
        label = r["mode"]
        if r.get("voronoi_every"):
            label = f"voronoi (compute voronoi/atom every {r['voronoi_every']} steps, extrapolated)"
        lines.append("| " + " | ".join([
            label, _fmt(r["steps"]), _fmt(r["exact_updates"]), _fmt(r["new_cell"]),
            _fmt(r["contact_change"]), _fmt(r["threshold"]), _fmt(r["open_reference"]),
            _fmt(r["mode_exact"]), f"{r['wall_time_s']:.3f}", f"{r['us_per_step']:.2f}",
            _fmt(r["ratio_to_bare"], "{:.3f}"), _fmt(r.get("fix_share"), "{:.3f}"),
            _fmt(r["extrapolated_full_s"], "{:,.0f}"),
            _fmt(r["paper_updates"]), _fmt(r["paper_time_s"], "{:,.0f}"),
            _fmt(r["paper_us_per_step"], "{:.0f}")]) + " |")
    return "\n".join(lines) + "\n"


def rules_table(rows: list[dict]) -> str:
    """The update rules side by side (tracked modes): exact updates by cause, |eps_V| measured
    by the fix's check against exact volumes, time.  Empty when no tracked mode ran."""
    tracked = [r for r in rows if r.get("rule")]
    if not tracked:
        return ""
    head = ("| mode | rule | new cell | contact change | threshold | open reference | "
            "exact updates (all) | max \\|ε_V\\| compact | mean \\|ε_V\\| compact | "
            "max \\|ε_V\\| all bounded | mean \\|ε_V\\| all bounded | checked cell-steps "
            "(compact / all) | check every | µs/step | ratio to bare |")
    lines = [head, "|" + " --- |" * head.count(" | ") + " --- |"]
    for r in tracked:
        rule = f"paper, ε = {r['epsilon']:g}" if r["rule"] == "paper" else f"tolerance, tol = {r['tol']:g}"
        checked = (f"{_fmt(r['compact_checked_cell_steps'])} / {_fmt(r['checked_cell_steps'])}"
                   if r.get("checked_cell_steps") is not None else "–")
        lines.append("| " + " | ".join([
            r["mode"], rule, _fmt(r["new_cell"]), _fmt(r["contact_change"]), _fmt(r["threshold"]),
            _fmt(r["open_reference"]), _fmt(r["exact_updates"]), _sci(r.get("compact_max_eps_v")),
            _sci(r.get("compact_mean_eps_v")), _sci(r.get("max_eps_v")), _sci(r.get("mean_eps_v")),
            checked, _fmt(r.get("check_every")), f"{r['us_per_step']:.2f}",
            _fmt(r["ratio_to_bare"], "{:.3f}")]) + " |")
    return "\n".join(lines) + "\n"


def write_table(out: Path, rows: list[dict]) -> str:
    """table.csv (every column) and table.md (Table 1, then the update-rules table when a
    tolerance mode ran); returns the markdown."""
    if not rows:
        return ""
    with open(out / "table.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    md = table1(rows)
    if _has_tolerance_mode(rows):
        md += "\n" + rules_table(rows)
    (out / "table.md").write_text(md)
    return md


def _has_tolerance_mode(rows: list[dict]) -> bool:
    return any(r.get("rule") == "tolerance" for r in rows)


def rules_section(rows: list[dict]) -> list[str]:
    """Report section: the paper's update rule beside the tolerance rule (the table itself
    is in Table 1's section, printed once)."""
    tracked = [r for r in rows if r.get("rule")]
    if not _has_tolerance_mode(rows):
        return []
    t = ["## Update rules: the paper's ε·r0 test and rule tolerance", "",
         "The second table under Table 1 puts the rules side by side.", "",
         "![rules](rules.png)", ""]
    t += ["*paper, ε*: an exact update when a component of R − R0 passes ε·r0 (SPEC E34); "
          "*tolerance, tol*: when ‖R − R0‖_F passes the cell's threshold Δ, Δ = r0·√tol after a "
          "new cell, a contact change or an open reference, then adapted at each threshold "
          "update from the gradient change, or when the predicted relative volume change "
          "|G0:ΔR|/V0 passes 2√tol (fix voronoi/track `rule tolerance TOL`).  Both "
          "make an exact update at every contact change, so *new cell* and *contact change* are "
          "the same in every mode (the trajectory does not depend on the tracked volumes); "
          "*open reference* updates follow each rule's threshold.  In `rules.png` a mode "
          "without threshold updates (possible in a short window) sits on the lower edge, "
          "marked ▼ and named: a log axis has no 0.",
          "",
          f"|ε_V| = |V_tracked − V_exact| / V_exact is measured by the fix's `check K` every "
          f"*check every* steps on every bounded cell (cells updated exactly at that step count "
          f"with error 0).  *compact*: cells of at most {COMPACT_VOLUMES:g} particle volumes; "
          "*all bounded* includes the nearly open contact cells of the loose bed (a few rows, up "
          "to millions of particle volumes), whose volume is far from linear in the rows: the "
          "paper rule's threshold on the rows does not control their error (it sets the *all "
          "bounded* maximum whatever ε); the tolerance rule's second test, on the predicted "
          "relative volume change |G0:ΔR|/V0 > 2√tol, does.  The rules are compared on the "
          "compact cells, where both are in control.  "
          "The check costs one exact evaluation per cell every K steps and is included in "
          "µs/step (not in any counter).", ""]
    for r in tracked:
        total = r["exact_updates"] or 0
        if total:
            t.append(f"* {r['mode']}: contact changes are {100 * r['contact_change'] / total:.1f} % "
                     f"of all exact updates, threshold updates {100 * r['threshold'] / total:.1f} %.")
    t.append("")
    for measure, label in (("compact_max_eps_v", "max |ε_V| (compact cells)"),
                           ("compact_mean_eps_v", "mean |ε_V| (compact cells)")):
        for q in (("threshold", "threshold updates"), ("exact_updates", "exact updates of all causes")):
            for e in equal_error(rows, measure, q[0]):
                if e["paper_updates_same_error"] is None:
                    t.append(f"* {e['mode']}: {label} = {e['error']:.3g} with {e['updates']:,} "
                             f"{q[1]}; outside the range of the paper-rule modes run, no "
                             "interpolation.")
                else:
                    t.append(f"* {e['mode']}: {label} = {e['error']:.3g} with {e['updates']:,} "
                             f"{q[1]}; the paper rule at the same error (log-log interpolation "
                             f"between its ε): {e['paper_updates_same_error']:,.0f}, ratio "
                             f"{e['ratio']:.2f}.")
    t.append("")
    return t


def _quick_window(results: dict[str, dict]) -> list[str]:
    """Why a short window is not the full run, and where it starts."""
    steps = max(r["steps"] for r in results.values())
    start = next(iter(results.values())).get("start", {})
    t = [f"* **This is a short window, not the full run.**  {steps:,} steps are "
         f"{100 * steps / PAPER_STEPS:.2g} % of the paper's {PAPER_STEPS:,}."]
    if start.get("kind") == "restart":
        t[0] += (f"  So that it shows compaction, the window starts part-way down the stroke: "
                 f"from `{Path(start['file']).name}`, a restart of a bare run of this case written "
                 f"at step {start['step']:,} (time {1e3 * start['time_s']:.1f} ms, punch travel "
                 f"{1e3 * start['travel_m']:.3f} mm of 2.6 mm; made by "
                 "`python -m vorotrack.studies.compaction.quick_start`).  The restart keeps the "
                 "velocities, the contact histories and the time, so the window is steps "
                 f"{start['step']:,} to {start['step'] + steps:,} of the full stroke; the fix "
                 "starts there with new cells (the *new cell* updates).  The window is where the "
                 "loose bed jams: contacts form, most open cells close and the punch force "
                 "starts to rise, so its update counts and times are not those of an average "
                 "stretch of the stroke: compare them with Table 1 per step (µs/step columns) "
                 "only, and even those change as the bed densifies.")
    else:
        t[0] += ("  The window is the start of compaction, where the bed is still loose: most "
                 "contact cells are open (unbounded), so exact updates are dominated by contact "
                 "changes and open reference cells rather than by the threshold test, and the "
                 "punch has barely moved.  Update counts and times cannot be compared with "
                 "Table 1 except per step (µs/step columns).")
    t[0] += "  Run without `--quick` (or with `--steps`) for the full study."
    return t


def _compaction_section(out: Path, results: dict[str, dict]) -> list[str]:
    pm = picture_mode(results)
    th = thermo(out, pm) if pm else {}
    if not th:
        return []
    start = results[pm].get("start", {"kind": "data"})
    zp = th["v_zpunch"]
    travel = punch_displacement(th, start)
    bulk = bulk_solid_fraction(zp)
    text = (f"From mode {pm}, steps {int(th['Step'][0]):,} to {int(th['Step'][-1]):,}: punch travel "
            f"{1e3 * travel[0]:.3f} → {1e3 * travel[-1]:.3f} mm (of the paper's 2.6 mm), punch "
            f"force {th['v_fpunch'][0]:.3g} → {th['v_fpunch'][-1]:.3g} N (final), bulk solid "
            f"fraction {bulk[0]:.3f} → {bulk[-1]:.3f}")
    if "c_phi" in th:
        text += (f", mean local solid fraction of the cells {th['c_phi'][0]:.3f} → "
                 f"{th['c_phi'][-1]:.3f} (final; open cells count 0)")
    open_key = columns.global_key("open_cells")
    if open_key in th:
        text += f", open cells {int(th[open_key][0])} → {int(th[open_key][-1])}"
    bed = Path(results[pm]["bed"]).name
    head = (f"Bed: `{bed}`" if start.get("kind") != "restart" else
            f"Start: `{bed}`, part-way down the stroke of the shipped bed `die_bed.data`")
    return ["## Compaction", "",
            f"{head} (bed height {1e3 * float(start.get('zpunch0', zp[0])):.3f} mm at the top of the "
            "stroke; the paper: about 5.25 mm; ours settles with sliding friction 0.5 throughout, "
            "see `in.die_bed`).  " + text + ".", ""]


def report_text(out: Path, results: dict[str, dict], rows: list[dict], table_md: str,
                bins: list[dict]) -> str:
    """report.md: the tables, Fig. 5, why our numbers differ from the paper's, the
    compaction itself, the pictures and the files."""
    steps = sorted({r["steps"] for r in results.values()})
    quick = bool(steps) and max(steps) < PAPER_STEPS // 2
    t = ["# Die compaction with fix voronoi/track: our run beside the paper", ""]
    t += [f"Modes in this folder: {', '.join(results)}; steps: {', '.join(map(str, steps))} "
          f"(the paper: {PAPER_STEPS:,} steps; the full punch travel of 0.52 s at 0.138 µs is "
          f"{FULL_STEPS:,}).", ""]
    t += ["## Table 1", "", table_md, ""]
    voronoi = ("  *voronoi*: `compute voronoi/atom` (voro++) invoked every k steps (k in `table.csv`, "
               "column voronoi_every); its µs/step, wall time and ratio are extrapolated to every step "
               "as bare + k × (measured − bare), not measured." if "voronoi" in results else "")
    t += [f"Columns: *exact updates (all)* is the fix's `{columns.global_key('exact_updates')}` (every "
          "exact cell evaluation: new cells, contact changes, threshold updates, open reference cells, "
          f"`mode exact`; cells with an untied row are tracked and counted there too); *threshold* is `{columns.global_key('threshold')}` (one "
          "record each in the records file); *wall time* is LAMMPS' Loop time of this run; *full run "
          f"extrapolated* is µs/step × {PAPER_STEPS:,}.{voronoi}  The paper's *updates* are its update "
          "counts for the whole run (it does not split them by cause).", ""]
    t += ["## Fig. 5", "", "![Fig. 5](fig5.png)", "",
          "Bins of |ΔV/V0| (half decades) of the threshold-update records, mean and max of "
          "|ε_Δ| = |(V_approx − V)/(V − V0)| (records with ΔV = 0 left out); the bins are in "
          "`fig5_bins.csv`.", ""]
    for m in sorted({b["mode"] for b in bins}):
        n = sum(b["count"] for b in bins if b["mode"] == m)
        mx = max(b["max_abs_eps_delta"] for b in bins if b["mode"] == m)
        t.append(f"* {m}: {n} records, max |ε_Δ| = {mx:.3g}")
        rec = read_records(out / m / "vt.records")
        if len(rec):
            x = np.abs((rec[:, 3] - rec[:, 2]) / rec[:, 2])
            big = np.isfinite(x) & (x > LARGE_CHANGE)
            if big.any():
                vp = math.pi * D_PARTICLE ** 3 / 6
                t.append(f"  * {int(big.sum())} records with |ΔV/V0| > {LARGE_CHANGE:g}, median V0 = "
                         f"{np.median(rec[big, 2]) / vp:.3g} particle volumes: nearly open "
                         "contact cells (few rows), whose volume is far from linear in the rows, "
                         "so the linear change misses most of ΔV (|ε_Δ| near 1)")
    t += ["", "## Why our numbers differ from the paper's", ""]
    if quick:
        t += _quick_window(results)
    else:
        t += ["* **Update counts of the full run.**  Our threshold test (E34) compares every "
              "component of every row (particles and walls) with ε·r0, r0 = the particle radius "
              "(the fix's default); if the paper's r0 was another length (e.g. the diameter) "
              "or it tested fewer rows, its counts are lower for the same ε.  Its counts may also "
              "include or exclude contact-change updates (the table splits them)."]
    t += ["* **Different machine, code and DEM engine.**  The paper's times are its own DEM code "
          "on its hardware; ours are LAMMPS (the PyPI wheel) with the plugin.  Compare ratios "
          "(tracked / bare, exact / tracked), not seconds.  Table 1 has no bare-DEM time; "
          "its exact/approx ratio is 8192/2676 = 3.06.",
          "* **Cells.**  Ours are the paper's contact cells (rows from particles in contact and "
          "from the die, lower punch and upper punch), capped by the walls; open cells report "
          "volume 0 and are recomputed while their rows move (the fix's README).",
          "* **Update counts.**  The paper's counts are not split by cause; ours are (table).  "
          "Contact changes depend on the contact model and the bed (ours: the bed of "
          "`in.die_bed`, rolling stiffness 1e4 N/m and no rolling damping, our choices).",
          "* **Fig. 5.**  As in the paper, |ε_Δ| grows as |ΔV/V0| falls and can exceed 1 "
          "(SPEC E37): when ΔV is small the first-order terms cancel and the second-order term "
          "dominates.  A short window gives few records, so the bins are noisy.", ""]
    for r in rows:
        m = r["mode"]
        if r["paper_updates"] and r["threshold"] is not None:
            t.append(f"* {m}: {r['threshold']:,} threshold updates and {r['exact_updates']:,} "
                     f"exact updates of all causes in {r['steps']:,} steps; the paper: "
                     f"{r['paper_updates']:,} updates in {PAPER_STEPS:,} steps.")
        if m == "approx_1e-3" and r["ratio_to_bare"] is not None:
            met = "met" if r["ratio_to_bare"] <= TARGET_RATIO_TO_BARE else "not met"
            t.append(f"* tracked / bare at ε = 0.1 %: {r['ratio_to_bare']:.3f} (the cost target, "
                     f"at most {TARGET_RATIO_TO_BARE} × bare LAMMPS: {met}).")
        if m == "approx_1e-3" and r.get("fix_share") is not None:
            met = "met" if 1.0 + r["fix_share"] <= TARGET_FIX_TIMER_RATIO else "not met"
            t.append(f"* the fix's own timer at ε = 0.1 %: {r['fix_share']:.3f} of the loop time, so "
                     f"about {1.0 + r['fix_share']:.3f} × the loop without it (target at most "
                     f"{TARGET_FIX_TIMER_RATIO} ×: {met}; a timer inside the run, so it does not "
                     "depend on the noise between the tracked and the bare run).")
        if m == "voronoi" and r["ratio_to_bare"] is not None:
            t.append(f"* compute voronoi/atom every step / bare: {r['ratio_to_bare']:.1f} "
                     f"(extrapolated from every {r['voronoi_every']} steps).")
    if "exact" in results and any(r["vt"] == "approx" for r in results.values()):
        ex = results["exact"]["us_per_step"]
        for m, r in results.items():
            if r["vt"] == "approx" and r.get("rule") != "tolerance":
                t.append(f"* exact / {m} time per step: {ex / r['us_per_step']:.2f} "
                         "(the paper: 3.06 at 0.1 %, 3.07 at 1 %)")
        t.append("")
    t += rules_section(rows)
    t += _compaction_section(out, results)
    t += ["## Pictures", "",
          "![initial](arrangement_initial.png) ![final](arrangement_final.png)", "",
          "![punch force](punch_force.png) ![solid fraction](solid_fraction.png) "
          "![solid fraction histogram](solid_fraction_hist.png)", "",
          "The arrangement pictures and plots are from the first mode found of exact, approx, "
          "bare (local solid fraction (4/3)πa³/V of the contact cell; open cells are grey).", ""]
    t += ["## Files", "",
          "* `table.csv`, `table.md`: Table 1 and the update-rules table; `fig5.png`, "
          "`fig5_bins.csv`: Fig. 5; `rules.png`: exact updates vs measured |ε_V| for both rules",
          "* `<mode>/`: `result.json` (counters, times, and under `settings` what made the run: "
          "steps, start, seed, ranks, check, version), `thermo.csv`, `lammps.out` (the LAMMPS "
          "output), `vt.records` (threshold-update records: step, atom, V0, exact V, approximate "
          "V), `vt.dump` (first and last step: positions, volume, status, local solid fraction)",
          ""]
    return "\n".join(t)
