"""Reading the mode folders back: results (one set of settings per report), Table 1 rows,
equal-error comparisons of the rules, the Fig. 5 bins, thermo and dump data."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from ... import _lammps
from ..update_rules import loglog_interp
from .runner import PAPER, PAPER_STEPS, count_records

#: Slack (in decades) added to the last bin edge of Fig. 5 so that rounding of lo + k / n
#: cannot drop it.
EDGE_SLACK = 1e-9


def _mode_order(m: str):
    kind = (0 if m.startswith("approx") else 1 if m.startswith("tol") else
            2 if m == "exact" else 3 if m == "voronoi" else 4)
    return kind, float(m.split("_")[1]) if "_" in m else 0.0


def read_results(out: Path) -> dict[str, dict]:
    """Every mode folder's result.json in ``out``, in table order."""
    res = {}
    for f in sorted(Path(out).glob("*/result.json")):
        r = json.loads(f.read_text())
        res[r["mode"]] = r
    return dict(sorted(res.items(), key=lambda kv: _mode_order(kv[0])))


def _describe(s: dict | None) -> str:
    if not s:
        return "settings not recorded"
    return (f"{s['steps']:,} steps from {s['start']} (step {s['start_step']:,}), seed {s['seed']}, "
            f"{s['np']} rank(s), check every {s['check_every']}, vorotrack {s['version']}")


def mixed_settings(results: dict[str, dict], out: Path, want: dict | None = None) -> str | None:
    """None when every mode folder (and ``want``, the settings of a run about to be made)
    has the same settings, else a message naming the folders of each setting."""
    groups: dict[str, list[str]] = {}
    if want is not None:
        groups.setdefault(_describe(want), []).append("this run")
    for name, r in results.items():
        groups.setdefault(_describe(r.get("settings")), []).append(str(Path(out) / name))
    if len(groups) <= 1:
        return None
    parts = [f"{', '.join(folders)}: {what}" for what, folders in groups.items()]
    return ("one report holds runs of one setting, but " + "; ".join(parts) +
            f".  Use another --out, or remove the other mode folders of {out}")


def load_results(out: Path) -> dict[str, dict]:
    """The results of one report: every mode folder in ``out``; ValueError naming the
    folders when they were made with different settings."""
    results = read_results(out)
    problem = mixed_settings(results, out)
    if problem:
        raise ValueError(problem)
    return results


def table_rows(results: dict[str, dict]) -> list[dict]:
    """One Table 1 row per mode (the voronoi mode's cost extrapolated to every step)."""
    bare = results.get("bare")
    rows = []
    for name, r in results.items():
        p = PAPER.get(name, {})
        r = dict(r)
        if r["vt"] == "voronoi":
            # compute voronoi/atom ran every k steps: extrapolate to every step
            k = r["voronoi_every"]
            r["measured_us_per_step"] = r["us_per_step"]
            if bare:
                r["us_per_step"] = bare["us_per_step"] + k * (r["us_per_step"] - bare["us_per_step"])
            else:
                r["us_per_step"] = k * r["us_per_step"]        # an upper bound
            r["loop_time_s"] = r["us_per_step"] * 1e-6 * r["steps"]
        ratio = r["us_per_step"] / bare["us_per_step"] if bare else None
        rows.append({
            "mode": name, "steps": r["steps"], "np": r.get("np", 1),
            "exact_updates": r["exact_updates"], "new_cell": r["new_cell"],
            "contact_change": r["contact_change"], "threshold": r["threshold"],
            "open_reference": r["open_reference"], "mode_exact": r["mode_exact"],
            "untied": r["untied"], "records": r["records"],
            "voronoi_every": r.get("voronoi_every"),
            "rule": r.get("rule"), "epsilon": r.get("epsilon"), "tol": r.get("tol"),
            "check_every": r.get("check_every"),
            "max_eps_v": r.get("check_max_eps_v"), "mean_eps_v": r.get("check_mean_eps_v"),
            "checked_cell_steps": r.get("check_cell_steps"),
            "compact_max_eps_v": r.get("check_compact_max_eps_v"),
            "compact_mean_eps_v": r.get("check_compact_mean_eps_v"),
            "compact_checked_cell_steps": r.get("check_compact_cell_steps"),
            "wall_time_s": round(r["loop_time_s"], 3),
            "us_per_step": round(r["us_per_step"], 2),
            "ratio_to_bare": None if ratio is None else round(ratio, 3),
            "fix_share": None if r.get("fix_share") is None else round(r["fix_share"], 4),
            "extrapolated_full_s": round(r["us_per_step"] * 1e-6 * PAPER_STEPS, 1),
            "paper_steps": PAPER_STEPS if name in PAPER else None,
            "paper_updates": p.get("updates"), "paper_time_s": p.get("time_s"),
            "paper_us_per_step": round(1e6 * p["time_s"] / PAPER_STEPS, 1) if p else None,
        })
    return rows


def equal_error(rows: list[dict], measure: str = "compact_max_eps_v",
                updates: str = "threshold") -> list[dict]:
    """For every tolerance mode: the paper rule's updates (log-log interpolated between the
    paper modes, :func:`~vorotrack.studies.update_rules.loglog_interp`) at the same measured
    error, and the ratio.  None where the tolerance mode's error is outside the paper modes'
    range (no extrapolation)."""
    paper = [r for r in rows if r.get("rule") == "paper" and r.get(measure)]
    xs = [p[measure] for p in paper]
    ys = [float(p[updates]) for p in paper]
    out = []
    for r in rows:
        if r.get("rule") != "tolerance" or not r.get(measure):
            continue
        need = float(loglog_interp(xs, ys, r[measure])[0])
        need = None if math.isnan(need) else need
        out.append({"mode": r["mode"], "measure": measure, "error": r[measure],
                    "updates": r[updates], "paper_updates_same_error": need,
                    "ratio": None if need is None or not r[updates] else need / r[updates]})
    return out


def read_records(path: Path) -> np.ndarray:
    """(step, id, V0, V_exact, V_approx) rows of a records file."""
    if not Path(path).exists() or count_records(path) == 0:
        return np.zeros((0, 5))
    return np.atleast_2d(np.loadtxt(path, comments="#"))


def fig5_bins(out: Path, results: dict[str, dict], nbins_per_decade: int = 2) -> list[dict]:
    """Mean and max |eps_Delta| per |dV/V0| bin (log bins), for every approx and tol mode;
    written to fig5_bins.csv."""
    bins = []
    for name, r in results.items():
        if r["vt"] != "approx":
            continue
        rec = read_records(out / name / "vt.records")
        if len(rec) == 0:
            continue
        V0, V, Va = rec[:, 2], rec[:, 3], rec[:, 4]
        dV = V - V0
        ok = np.isfinite(V0) & np.isfinite(V) & np.isfinite(Va) & (dV != 0) & (V0 > 0)
        x = np.abs(dV[ok] / V0[ok])
        e = np.abs((Va[ok] - V[ok]) / dV[ok])
        if len(x) == 0:
            continue
        lo = math.floor(math.log10(x.min()) * nbins_per_decade) / nbins_per_decade
        hi = math.ceil(math.log10(x.max()) * nbins_per_decade) / nbins_per_decade
        # the last edge included: np.arange stops before its end, which rounding may move
        edges = 10.0 ** np.arange(lo, hi + EDGE_SLACK + 1.0 / nbins_per_decade, 1.0 / nbins_per_decade)
        idx = np.digitize(x, edges) - 1
        for b in range(len(edges) - 1):
            sel = idx == b
            if sel.any():
                bins.append({"mode": name, "epsilon": r["epsilon"], "tol": r.get("tol"),
                             "dV_over_V0_lo": edges[b],
                             "dV_over_V0_hi": edges[b + 1], "count": int(sel.sum()),
                             "mean_abs_eps_delta": float(e[sel].mean()),
                             "max_abs_eps_delta": float(e[sel].max())})
    with open(out / "fig5_bins.csv", "w", newline="") as fh:
        fields = ["mode", "epsilon", "tol", "dV_over_V0_lo", "dV_over_V0_hi", "count",
                  "mean_abs_eps_delta", "max_abs_eps_delta"]
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(bins)
    return bins


def picture_mode(results: dict[str, dict]) -> str | None:
    """The mode whose dump gives the pictures: exact volumes first, then approx, then bare."""
    for m in ["exact"] + [m for m in results if m.startswith("approx")] + ["bare"]:
        if m in results:
            return m
    return None


def thermo(out: Path, mode: str) -> dict[str, np.ndarray]:
    """A mode's thermo.csv as columns."""
    path = Path(out) / mode / "thermo.csv"
    if not path.exists():
        return {}
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}


def dump_frames(out: Path, mode: str) -> list[_lammps.DumpFrame]:
    """The first and last frame of a mode's vt.dump (empty when it has none)."""
    path = Path(out) / mode / "vt.dump"
    if not path.exists():
        return []
    return _lammps.read_dump_frames(path, frames=(0, -1))
