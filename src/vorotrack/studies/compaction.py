"""``vorotrack compact``: the paper's die-compaction study on LAMMPS (issue 6).

The case: 100 spheres of d = 1 mm (1450 kg/m^3) in a cylindrical die of D = 5 mm, SI units,
the upper punch (a moving plane region) lowered at 5 mm/s onto a settled bed, the linear
spring-dashpot contact model of ``data/compact/die_contacts.lmp``, time step 0.138 us.
Each mode runs the wheel's ``lmp`` in a subprocess (under ``mpiexec`` for ``--np`` > 1)
in its own folder ``OUT/<mode>/`` and keeps its results there (``result.json``, the
thermo log, the fix's records file, a dump of the first and last step), so that modes can
be run separately; the table, Fig. 5 and ``report.md`` are assembled from every mode folder
present in ``OUT``.

Modes: ``approx_<eps>`` (fix voronoi/track mode approx epsilon eps: the paper's update rule),
``tol_<tol>`` (mode approx with ``rule tolerance tol``: issue 8's update rule), ``exact`` (mode exact,
faces no: volumes only, the paper's "exact volumes every step"), ``voronoi`` (LAMMPS'
``compute voronoi/atom`` every k steps, its cost extrapolated to every step) and ``bare``
(no fix).  With ``--check-every K`` the tracked modes also measure |eps_V| against exact
volumes every K steps (the fix's ``check K``; global vector 17-22).
"""
from __future__ import annotations

import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from ..plots import _pyplot
from .update_rules import loglog_interp

DATA = Path(__file__).resolve().parents[1] / "data" / "compact"
DEFAULT_SEED = 4321            # the seed of the shipped bed die_bed.data
PAPER_STEPS = 3_773_748
PAPER = {  # Table 1 of the paper: updates and wall time
    "approx_1e-3": {"updates": 148_238, "time_s": 2676.0},
    "approx_1e-2": {"updates": 45_271, "time_s": 2671.0},
    "exact": {"updates": None, "time_s": 8192.0},
}
QUICK_STEPS = 50_000
DEFAULT_TOLS = "1e-4,1e-5"
DEFAULT_CHECK_EVERY = 1000     # check cost: one exact evaluation per cell every K steps
COMPACT_VOLUMES = 5.0          # the fix's "compact" cells: V <= 5 particle volumes
FULL_STEPS = 3_768_116         # 0.52 s / 1.38e-7 s
N_PARTICLES = 100
D_PARTICLE = 1.0e-3
R_DIE = 2.5e-3


# ----------------------------------------------------------------------------- running

def _bin(name: str) -> str:
    cand = Path(sys.executable).parent / name
    if cand.exists():
        return str(cand)
    found = shutil.which(name)
    if not found:
        raise RuntimeError(f"`{name}` not found: install the LAMMPS plugin (pip install ./lammps "
                           "in the vorotrack repository; it brings the lammps and mpich wheels)")
    return found


def _check_plugin() -> None:
    try:
        import vorotrack_lammps  # noqa: F401
    except ImportError as exc:
        raise RuntimeError("the LAMMPS plugin fix voronoi/track is not installed: run "
                           "`pip install ./lammps` in the vorotrack repository") from exc


def eps_label(eps: float) -> str:
    """1e-3 -> '1e-3', 0.0015 -> '1.5e-3'."""
    m, e = f"{eps:e}".split("e")
    m = m.rstrip("0").rstrip(".")
    return f"{m}e{int(e)}"


def mode_name(kind: str, eps: float | None = None) -> str:
    """('approx', 1e-3) -> 'approx_1e-3', ('tol', 1e-5) -> 'tol_1e-5', ('bare',) -> 'bare'."""
    return f"{kind}_{eps_label(eps)}" if kind in ("approx", "tol") else kind


def _number_list(text: str, what: str, low: float = 0.0, high: float = math.inf) -> list[float]:
    out = []
    for e in (t.strip() for t in text.split(",")):
        if not e:
            continue
        try:
            v = float(e)
        except ValueError:
            raise ValueError(f"{what}: {e!r} is not a number") from None
        if not (low < v < high):
            raise ValueError(f"{what}: {e!r} must be > {low:g}" + (f" and < {high:g}" if high < math.inf else ""))
        out.append(v)
    return out


def mode_list(modes: str, epsilons: str, tols: str = DEFAULT_TOLS
              ) -> list[tuple[str, str, float | None, float | None]]:
    """'approx,tol,exact,bare' x '1e-3,1e-2' x '1e-4,1e-5' -> [(name, vt, eps, tol), ...]:
    approx_EPS and tol_TOL both run the fix in mode approx (vt 'approx'), the first with the
    paper's rule (epsilon EPS), the second with rule tolerance TOL (eps None)."""
    # the two tracked kinds: their value lists and the range of one value
    grids = {"approx": _number_list(epsilons, "--epsilon"), "tol": _number_list(tols, "--tol", 0.0, 1.0)}
    ranges = {"approx": (0.0, math.inf), "tol": (0.0, 1.0)}
    words = {"approx": "epsilon", "tol": "tolerance"}

    def tracked(kind: str, v: float) -> tuple:
        return (mode_name(kind, v), "approx", v if kind == "approx" else None, v if kind == "tol" else None)

    out = []
    for m in (s.strip() for s in modes.split(",")):
        if not m:
            continue
        kind, underscore, value = m.partition("_")
        if kind in grids and not underscore:
            out += [tracked(kind, v) for v in grids[kind]]
        elif kind in grids:
            v = _number_list(value, f"mode {m}", *ranges[kind])
            if len(v) != 1:
                raise ValueError(f"mode {m}: one {words[kind]} after {kind}_")
            out.append(tracked(kind, v[0]))
        elif m in ("exact", "bare", "voronoi"):
            out.append((m, m, None, None))
        else:
            raise ValueError(f"unknown mode {m!r} (approx, approx_EPS, tol, tol_TOL, exact, "
                             "voronoi, bare)")
    return out


def _lmp_cmd(np_: int) -> list[str]:
    cmd = [_bin("lmp")]
    if np_ > 1:
        cmd = [_bin("mpiexec"), "-np", str(np_)] + cmd
    return cmd


def _run_lmp(cmd: list[str], cwd: Path, variables: dict, nsteps: int, desc: str,
             log_name: str = "lammps.out") -> str:
    """Run LAMMPS, stream its output to cwd/log_name, advance a progress bar on thermo rows."""
    full = cmd + ["-in", str(DATA / variables.pop("_deck", "in.compact")), "-log", "none",
                  "-nocite"]
    for k, v in variables.items():
        full += ["-var", k, str(v)]
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    bar = None
    if sys.stderr.isatty():
        try:
            from tqdm import tqdm
            bar = tqdm(total=nsteps, desc=desc, unit="step", leave=True)
        except ImportError:
            bar = None
    lines = []
    last = 0
    with open(cwd / log_name, "w") as log:
        proc = subprocess.Popen(full, cwd=cwd, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
        for line in proc.stdout:
            log.write(line)
            log.flush()
            lines.append(line)
            if bar is not None:
                s = line.split()
                if s and s[0].isdigit() and len(s) > 3:
                    step = int(s[0])
                    if last < step <= nsteps:
                        bar.update(step - last)
                        last = step
        rc = proc.wait()
    if bar is not None:
        bar.close()
    out = "".join(lines)
    if rc != 0:
        err = re.search(r"^ERROR.*$", out, re.M)
        raise RuntimeError(f"LAMMPS failed in {cwd} ({' '.join(full)}): "
                           f"{err.group(0) if err else out[-2000:]}")
    return out


def thermo_rows(out: str) -> list[dict]:
    rows, header = [], None
    for line in out.splitlines():
        s = line.split()
        if s[:1] == ["Step"]:
            header = s
            continue
        if header and len(s) == len(header):
            try:
                rows.append(dict(zip(header, map(float, s))))
            except ValueError:
                header = None
        elif header and s[:1] == ["Loop"]:
            header = None
    return rows


def loop_time(out: str) -> tuple[float, int]:
    m = re.findall(r"Loop time of ([0-9.eE+-]+) on \d+ procs for (\d+) steps", out)
    if not m:
        raise RuntimeError("no Loop time in the LAMMPS output")
    return float(m[-1][0]), int(m[-1][1])


def ensure_bed(out: Path, seed: int, np_: int = 1) -> Path:
    """The shipped bed for the default seed, else a bed made once with in.die_bed (cached)."""
    if seed == DEFAULT_SEED:
        return DATA / "die_bed.data"
    bed = out / "beds" / f"die_bed_seed{seed}.data"
    if bed.exists():
        return bed
    bed.parent.mkdir(parents=True, exist_ok=True)
    tmp = bed.parent / f"work_seed{seed}"
    tmp.mkdir(exist_ok=True)
    shutil.copy(DATA / "die_contacts.lmp", tmp / "die_contacts.lmp")
    nsettle = 700_000
    _run_lmp(_lmp_cmd(np_), tmp, {"_deck": "in.die_bed", "seed": seed, "nsettle": nsettle,
                                  "out": str(bed.resolve())}, nsettle, f"bed seed {seed}",
             log_name="bed.out")
    return bed


def run_mode(out: Path, name: str, vt: str, eps: float | None, nsteps: int, bed: Path,
             np_: int = 1, thermo_every: int | None = None, voronoi_every: int = 100,
             tol: float | None = None, check_every: int = 0) -> dict:
    mdir = out / name
    if mdir.exists():
        shutil.rmtree(mdir)
    mdir.mkdir(parents=True)
    thermo_every = thermo_every or max(1, nsteps // 200)
    variables = {"vt": "none" if vt == "bare" else vt, "eps": eps if eps is not None else 1e-3,
                 "nsteps": nsteps, "datadir": str(DATA), "start": str(Path(bed).resolve()),
                 "thermoevery": thermo_every, "dumpevery": nsteps, "vevery": voronoi_every,
                 "tol": tol if tol is not None else 0,
                 "check": check_every if vt in ("approx", "exact") else 0}
    t0 = time.perf_counter()
    text = _run_lmp(_lmp_cmd(np_), mdir, dict(variables), nsteps, name)
    wall = time.perf_counter() - t0
    loop, steps = loop_time(text)
    rows = thermo_rows(text)
    last = rows[-1] if rows else {}

    def g(k):
        return int(last.get(f"f_vt[{k}]", 0)) if vt in ("approx", "exact") else None

    checked = vt in ("approx", "exact") and check_every > 0

    def c(k, integer=False):
        if not checked or f"f_vt[{k}]" not in last:
            return None
        return int(last[f"f_vt[{k}]"]) if integer else float(last[f"f_vt[{k}]"])

    res = {"mode": name, "vt": vt, "epsilon": eps,
           "rule": ("tolerance" if tol is not None else "paper") if vt == "approx" else None,
           "tol": tol, "check_every": check_every if checked else None,
           "steps": steps, "np": np_,
           "loop_time_s": loop, "process_time_s": wall, "us_per_step": 1e6 * loop / steps,
           "bed": str(bed), "variables": variables,
           "voronoi_every": voronoi_every if vt == "voronoi" else None,
           "exact_updates": g(1), "new_cell": g(2), "contact_change": g(3), "threshold": g(4),
           "open_reference": g(5), "mode_exact": g(6), "approx_evals": g(7),
           "untied": g(14),
           "check_max_eps_v": c(17), "check_mean_eps_v": c(18), "check_cell_steps": c(19, True),
           "check_compact_max_eps_v": c(20), "check_compact_mean_eps_v": c(21),
           "check_compact_cell_steps": c(22, True),
           "records": _count_records(mdir / "vt.records") if vt == "approx" else None}
    with open(mdir / "thermo.csv", "w", newline="") as fh:
        if rows:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    (mdir / "result.json").write_text(json.dumps(res, indent=1))
    return res


def _count_records(path: Path) -> int:
    if not path.exists():
        return 0
    with open(path) as fh:
        return sum(1 for line in fh if line.strip() and not line.startswith("#"))


def read_records(path: Path) -> np.ndarray:
    """(step, id, V0, V_exact, V_approx) rows of a records file."""
    if not path.exists() or _count_records(path) == 0:
        return np.zeros((0, 5))
    return np.atleast_2d(np.loadtxt(path, comments="#"))


def read_dump(path: Path) -> list[tuple[int, list[str], np.ndarray]]:
    """Snapshots of a dump custom file: (step, column names, rows sorted by id)."""
    snaps, lines, k = [], Path(path).read_text().splitlines(), 0
    while k < len(lines):
        if lines[k].startswith("ITEM: TIMESTEP"):
            step, n = int(lines[k + 1]), int(lines[k + 3])
            cols = lines[k + 8].split()[2:]
            data = np.array([[float(v) for v in lines[k + 9 + r].split()] for r in range(n)])
            snaps.append((step, cols, data[np.argsort(data[:, 0])]))
            k += 9 + n
        else:
            k += 1
    return snaps


# ----------------------------------------------------------------------------- report

def load_results(out: Path) -> dict[str, dict]:
    res = {}
    for f in sorted(out.glob("*/result.json")):
        r = json.loads(f.read_text())
        res[r["mode"]] = r
    order = lambda m: (0 if m.startswith("approx") else 1 if m.startswith("tol") else  # noqa: E731
                       2 if m == "exact" else 3 if m == "voronoi" else 4,
                       float(m.split("_")[1]) if "_" in m else 0)
    return dict(sorted(res.items(), key=lambda kv: order(kv[0])))


def _fmt(v, spec="{:,}"):
    return "–" if v is None else spec.format(v)


def table_rows(results: dict[str, dict]) -> list[dict]:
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
            "extrapolated_full_s": round(r["us_per_step"] * 1e-6 * PAPER_STEPS, 1),
            "paper_steps": PAPER_STEPS if name in PAPER else None,
            "paper_updates": p.get("updates"), "paper_time_s": p.get("time_s"),
            "paper_us_per_step": round(1e6 * p["time_s"] / PAPER_STEPS, 1) if p else None,
        })
    return rows


def write_table(out: Path, rows: list[dict]) -> str:
    if not rows:
        return ""
    with open(out / "table.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    head = ("| mode | steps | exact updates (all) | new cell | contact change | threshold | "
            "open reference | mode exact | wall time (s) | µs/step | ratio to bare | "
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
            _fmt(r["ratio_to_bare"], "{:.3f}"), _fmt(r["extrapolated_full_s"], "{:,.0f}"),
            _fmt(r["paper_updates"]), _fmt(r["paper_time_s"], "{:,.0f}"),
            _fmt(r["paper_us_per_step"], "{:.0f}")]) + " |")
    md = "\n".join(lines) + "\n"
    rules = rules_table(rows)
    if rules:
        md += "\n" + rules
    (out / "table.md").write_text(md)
    return md


def _sci(v) -> str:
    return "–" if v is None else f"{v:.3g}"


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


def fig5_bins(out: Path, results: dict[str, dict], nbins_per_decade: int = 2) -> list[dict]:
    """Mean and max |eps_Delta| per |dV/V0| bin (log bins), for every approx and tol mode."""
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
        edges = 10.0 ** np.arange(lo, hi + 1e-9 + 1.0 / nbins_per_decade, 1.0 / nbins_per_decade)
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


def fig5_plot(out: Path, bins: list[dict]) -> Path | None:
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(6, 4.2))
    modes = sorted({b["mode"] for b in bins}, key=lambda m: (m.startswith("tol"), float(m.split("_")[1])))
    for k, m in enumerate(modes):
        bb = [b for b in bins if b["mode"] == m]
        xc = [math.sqrt(b["dV_over_V0_lo"] * b["dV_over_V0_hi"]) for b in bb]
        c = f"C{k}"
        eps = bb[0]["epsilon"]
        what = f"ε = {100 * eps:g} %" if eps is not None else f"tol = {bb[0]['tol']:g}"
        ax.loglog(xc, [b["mean_abs_eps_delta"] for b in bb], "o-", color=c,
                  label=f"mean, {what}")
        ax.loglog(xc, [b["max_abs_eps_delta"] for b in bb], "s--", color=c, mfc="none",
                  label=f"max, {what}")
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel(r"$|\Delta V/V_0|$ at the threshold update")
    ax.set_ylabel(r"$|\varepsilon_\Delta|$")
    ax.set_title("Fig. 5: error of the volume change at threshold updates")
    if modes:
        ax.legend(fontsize=8)
    else:
        ax.text(0.5, 0.5, "no threshold-update records", transform=ax.transAxes, ha="center")
    fig.tight_layout()
    path = out / "fig5.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _picture_mode(results: dict[str, dict]) -> str | None:
    """The mode whose dump gives the pictures: exact volumes first, then approx, then bare."""
    for m in ["exact"] + [m for m in results if m.startswith("approx")] + ["bare"]:
        if m in results:
            return m
    return None


def arrangement_pictures(out: Path, results: dict[str, dict]) -> list[Path]:
    """Initial and final arrangement: spheres in the die, coloured by local solid fraction
    (grey: open cell, no solid fraction), from the first and last snapshot of a mode's dump."""
    mode = _picture_mode(results)
    if mode is None or not (out / mode / "vt.dump").exists():
        return []
    plt = _pyplot()
    from matplotlib import cm, colors

    snaps = read_dump(out / mode / "vt.dump")
    picks = [("initial", snaps[0]), ("final", snaps[-1])]
    norm = colors.Normalize(0.0, 1.0)
    cmap = cm.viridis
    u, v = np.mgrid[0:2 * np.pi:14j, 0:np.pi:8j]
    su, sv = np.cos(u) * np.sin(v), np.sin(u) * np.sin(v)
    sw = np.cos(v)
    zmax = max(float((d[:, 3] + d[:, 4]).max()) for _, (_, _, d) in picks) * 1e3
    paths = []
    for label, (step, cols, d) in picks:
        fig = plt.figure(figsize=(4.6, 5.6))
        ax = fig.add_subplot(projection="3d")
        has_phi = "f_vt[4]" in cols
        for row in d:
            x, y, z, r = row[1:5] * 1e3
            if has_phi and row[cols.index("f_vt[2]")] == 0:
                c = cmap(norm(row[cols.index("f_vt[4]")]))
            else:
                c = (0.75, 0.75, 0.75, 1.0)
            ax.plot_surface(x + r * su, y + r * sv, z + r * sw, color=c, shade=True,
                            linewidth=0, antialiased=False, rstride=1, cstride=1)
        th = np.linspace(0, 2 * np.pi, 60)
        for zz in (0.0, zmax):
            ax.plot(R_DIE * 1e3 * np.cos(th), R_DIE * 1e3 * np.sin(th), zz, color="0.4", lw=0.8)
        for a in (0, np.pi / 2, np.pi, 3 * np.pi / 2):
            ax.plot([R_DIE * 1e3 * np.cos(a)] * 2, [R_DIE * 1e3 * np.sin(a)] * 2, [0, zmax],
                    color="0.4", lw=0.5)
        ax.set_box_aspect((1, 1, zmax / (2 * R_DIE * 1e3)))
        ax.set_xlim(-2.5, 2.5)
        ax.set_ylim(-2.5, 2.5)
        ax.set_zlim(0, zmax)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_zlabel("z (mm)")
        ax.set_title(f"{label} arrangement, step {step:,} ({mode})", fontsize=9)
        if has_phi:
            sm = cm.ScalarMappable(norm=norm, cmap=cmap)
            fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.12,
                         label="local solid fraction (grey: open cell)")
        fig.tight_layout()
        path = out / f"arrangement_{label}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def _thermo(out: Path, mode: str) -> dict[str, np.ndarray]:
    path = out / mode / "thermo.csv"
    if not path.exists():
        return {}
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}


def compaction_plots(out: Path, results: dict[str, dict]) -> list[Path]:
    """Punch force vs punch displacement, solid fraction vs time, and the distribution of the
    per-particle solid fractions at the last step."""
    mode = _picture_mode(results)
    if mode is None:
        return []
    th = _thermo(out, mode)
    if not th:
        return []
    plt = _pyplot()
    paths = []
    disp = (th["v_zpunch"][0] - th["v_zpunch"]) * 1e3
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(disp, th["v_fpunch"], "-", lw=1)
    ax.set_xlabel("punch displacement (mm)")
    ax.set_ylabel("force on the upper punch (N)")
    ax.set_title(f"punch force vs displacement ({mode})", fontsize=10)
    fig.tight_layout()
    paths.append(out / "punch_force.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    vp = N_PARTICLES * math.pi * D_PARTICLE ** 3 / 6
    bulk = vp / (math.pi * R_DIE ** 2 * th["v_zpunch"])
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.plot(th["Time"] * 1e3, bulk, "-", label="bulk: particle volume / die volume below the punch")
    if "c_phi" in th:
        ax.plot(th["Time"] * 1e3, th["c_phi"], "-",
                label="mean local solid fraction of the cells (open cells count 0)")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("solid fraction")
    ax.set_title(f"solid fraction vs time ({mode})", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    paths.append(out / "solid_fraction.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    if (out / mode / "vt.dump").exists():
        step, cols, d = read_dump(out / mode / "vt.dump")[-1]
        if "f_vt[4]" in cols:
            ok = d[:, cols.index("f_vt[2]")] == 0
            fig, ax = plt.subplots(figsize=(5.5, 4))
            ax.hist(d[ok, cols.index("f_vt[4]")], bins=20, range=(0, 1))
            ax.set_xlabel("local solid fraction (bounded cells)")
            ax.set_ylabel("particles")
            ax.set_title(f"per-particle solid fraction at step {step:,}: {ok.sum()} bounded, "
                         f"{(~ok).sum()} open", fontsize=9)
            fig.tight_layout()
            paths.append(out / "solid_fraction_hist.png")
            fig.savefig(paths[-1], dpi=120)
            plt.close(fig)
    return paths


def report_text(out: Path, results: dict[str, dict], rows: list[dict], table_md: str,
                bins: list[dict]) -> str:
    steps = sorted({r["steps"] for r in results.values()})
    quick = steps and max(steps) < PAPER_STEPS // 2
    t = ["# Die compaction with fix voronoi/track: our run beside the paper", ""]
    t += [f"Modes in this folder: {', '.join(results)}; steps: {', '.join(map(str, steps))} "
          f"(the paper: {PAPER_STEPS:,} steps; the full punch travel of 0.52 s at 0.138 µs is "
          f"{FULL_STEPS:,}).", ""]
    t += ["## Table 1", "", table_md, ""]
    t += ["Columns: *exact updates (all)* is the fix's global vector 1 (every exact cell "
          "evaluation: new cells, contact changes, threshold updates, open reference cells, "
          "`mode exact`, untied radical rows); *threshold* is vector 4 (one record each in the "
          "records file); *wall time* is LAMMPS' Loop time of this run; *full run extrapolated* "
          "is µs/step × 3,773,748.  *voronoi*: `compute voronoi/atom` (voro++) invoked every k "
          "steps (k in `table.csv`, column voronoi_every); its µs/step, wall time and ratio are "
          "extrapolated to every step as bare + k × (measured − bare), not measured.  The paper's *updates* are its update counts for the whole "
          "run (it does not split them by cause).", ""]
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
            big = np.isfinite(x) & (x > 0.1)
            if big.any():
                vp = math.pi * D_PARTICLE ** 3 / 6
                t.append(f"  * {int(big.sum())} records with |ΔV/V0| > 0.1, median V0 = "
                         f"{np.median(rec[big, 2]) / vp:.3g} particle volumes: nearly open "
                         "contact cells (few rows), whose volume is far from linear in the rows, "
                         "so the linear change misses most of ΔV (|ε_Δ| near 1)")
    t += ["", "## Why our numbers differ from the paper's", ""]
    if quick:
        t += [f"* **This is a short window, not the full run.**  {max(steps):,} steps are "
              f"{100 * max(steps) / PAPER_STEPS:.2g} % of the paper's {PAPER_STEPS:,}; the window "
              "is the start of compaction, where the bed is still loose: most contact cells are "
              "open (unbounded), so exact updates are dominated by contact changes and open "
              "reference cells rather than by the threshold test, and the punch has barely moved. "
              "Update counts and times cannot be compared with Table 1 except per step "
              "(µs/step columns), and even those change as the bed densifies.  Run without "
              "`--quick` (or with `--steps`) for the full study."]
    if not quick:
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
    byname = {r["mode"]: r for r in rows}
    for m, r in byname.items():
        if r["paper_updates"] and r["threshold"] is not None:
            t.append(f"* {m}: {r['threshold']:,} threshold updates and {r['exact_updates']:,} "
                     f"exact updates of all causes in {r['steps']:,} steps; the paper: "
                     f"{r['paper_updates']:,} updates in {PAPER_STEPS:,} steps.")
        if m == "approx_1e-3" and r["ratio_to_bare"] is not None:
            met = "met" if r["ratio_to_bare"] <= 1.05 else "not met"
            t.append(f"* tracked / bare at ε = 0.1 %: {r['ratio_to_bare']:.3f} (the issue's target "
                     f"≤ 1.05: {met}).")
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
    pm = _picture_mode(results)
    th = _thermo(out, pm) if pm else {}
    if th:
        vp = N_PARTICLES * math.pi * D_PARTICLE ** 3 / 6
        zp = th["v_zpunch"]
        t += ["## Compaction", "",
              f"Bed: `{Path(results[pm]['bed']).name}`, height {1e3 * zp[0]:.3f} mm (the paper: "
              "about 5.25 mm; ours settles with sliding friction 0.5 throughout, see "
              "`in.die_bed`).  "
              f"From mode {pm}: punch travel {1e3 * (zp[0] - zp[-1]):.3f} mm (of the paper's "
              f"2.6 mm), bulk solid fraction {vp / (math.pi * R_DIE ** 2 * zp[0]):.3f} → "
              f"{vp / (math.pi * R_DIE ** 2 * zp[-1]):.3f}, final punch force "
              f"{th['v_fpunch'][-1]:.3g} N" +
              (f", mean local solid fraction of the cells {th['c_phi'][-1]:.3f} (open cells "
               "count 0)" if "c_phi" in th else "") + ".", ""]
    t += ["## Pictures", "",
          "![initial](arrangement_initial.png) ![final](arrangement_final.png)", "",
          "![punch force](punch_force.png) ![solid fraction](solid_fraction.png) "
          "![solid fraction histogram](solid_fraction_hist.png)", "",
          "The arrangement pictures and plots are from the first mode found of exact, approx, "
          "bare (local solid fraction (4/3)πa³/V of the contact cell; open cells are grey).", ""]
    t += ["## Files", "",
          "* `table.csv`, `table.md`: Table 1 and the update-rules table; `fig5.png`, "
          "`fig5_bins.csv`: Fig. 5; `rules.png`: exact updates vs measured |ε_V| for both rules",
          "* `<mode>/`: `result.json` (counters, times), `thermo.csv`, `lammps.out` (the LAMMPS "
          "output), `vt.records` (threshold-update records: step, atom, V0, exact V, approximate "
          "V), `vt.dump` (first and last step: positions, volume, status, local solid fraction)",
          ""]
    return "\n".join(t)


def rules_section(rows: list[dict]) -> list[str]:
    """Report section: the paper's update rule beside the tolerance rule (issue 8)."""
    tracked = [r for r in rows if r.get("rule")]
    if not any(r["rule"] == "tolerance" for r in tracked):
        return []
    t = ["## Update rules: the paper's ε·r0 test and rule tolerance", "", rules_table(rows), "",
         "![rules](rules.png)", ""]
    t += ["*paper, ε*: an exact update when a component of R − R0 passes ε·r0 (SPEC E34); "
          "*tolerance, tol*: when ‖R − R0‖_F passes the cell's threshold Δ, Δ = r0·√tol after a "
          "new cell, a contact change or an open reference, then adapted at each threshold "
          "update from the gradient change, or when the predicted relative volume change "
          "|G0:ΔR|/V0 passes 2√tol (fix voronoi/track `rule tolerance TOL`).  Both "
          "make an exact update at every contact change, so *new cell* and *contact change* are "
          "the same in every mode (the trajectory does not depend on the tracked volumes); "
          "*open reference* updates follow each rule's threshold.",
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


def rules_plot(out: Path, rows: list[dict]) -> Path | None:
    """Threshold updates (and exact updates of all causes) vs the measured max and mean
    |eps_V| of the compact cells, one curve per update rule."""
    tracked = [r for r in rows if r.get("rule") and r.get("compact_max_eps_v")]
    if not any(r["rule"] == "tolerance" for r in tracked):
        return None
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), sharey=True)
    for ax, measure, label in ((axes[0], "compact_max_eps_v", "max"),
                               (axes[1], "compact_mean_eps_v", "mean")):
        for rule, color, key in (("paper", "C0", "epsilon"), ("tolerance", "C3", "tol")):
            rr = sorted((r for r in tracked if r["rule"] == rule), key=lambda r: r[measure])
            if not rr:
                continue
            x = [r[measure] for r in rr]
            ax.loglog(x, [r["threshold"] for r in rr], "o-", color=color,
                      label=f"{rule}: threshold updates")
            ax.loglog(x, [r["exact_updates"] for r in rr], "s--", color=color, mfc="none",
                      label=f"{rule}: exact updates, all causes")
            for r, xv in zip(rr, x):
                ax.annotate(f"{'ε' if key == 'epsilon' else 'tol'}={r[key]:g}", (xv, r["threshold"]),
                            fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel(f"{label} |ε_V| of the compact cells (check)")
        ax.grid(True, which="both", lw=0.3)
    axes[0].set_ylabel("exact updates in the run")
    axes[0].legend(fontsize=7)
    fig.suptitle("die compaction: exact updates vs measured volume error, paper rule vs rule tolerance",
                 fontsize=10)
    fig.tight_layout()
    path = out / "rules.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def assemble(out: Path) -> dict:
    results = load_results(out)
    rows = table_rows(results)
    md = write_table(out, rows)
    bins = fig5_bins(out, results)
    fig5_plot(out, bins)
    pictures = arrangement_pictures(out, results) + compaction_plots(out, results)
    rp = rules_plot(out, rows)
    if rp:
        pictures.append(rp)
    (out / "report.md").write_text(report_text(out, results, rows, md, bins))
    return {"results": results, "rows": rows, "table_md": md, "bins": bins,
            "pictures": pictures}


# ----------------------------------------------------------------------------- CLI

def _compact(args) -> int:
    _check_plugin()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    nsteps = args.steps if args.steps is not None else (QUICK_STEPS if args.quick else FULL_STEPS)
    if nsteps < 1:
        raise ValueError("--steps must be at least 1")
    if args.voronoi_every < 1:
        raise ValueError("--voronoi-every must be at least 1")
    if args.np < 1:
        raise ValueError("--np must be at least 1")
    if args.check_every < 0:
        raise ValueError("--check-every must be >= 0 (0: no check)")
    modes = mode_list(args.modes, args.epsilon, args.tol)
    bed = ensure_bed(out, args.seed, args.np)
    for name, vt, eps, tol in modes:
        r = run_mode(out, name, vt, eps, nsteps, bed, args.np,
                     voronoi_every=args.voronoi_every, tol=tol, check_every=args.check_every)
        print(f"{name:12s} {r['steps']:>9,} steps  {r['loop_time_s']:8.2f} s  "
              f"{r['us_per_step']:8.2f} us/step" +
              (f"  exact updates {r['exact_updates']:,} (threshold {r['threshold']:,})"
               if vt in ("approx", "exact") else
               f"  (compute voronoi/atom every {args.voronoi_every} steps)"
               if vt == "voronoi" else ""), flush=True)
    a = assemble(out)
    print()
    print(a["table_md"])
    print(f"report: {out / 'report.md'}\ntable:  {out / 'table.md'}\nfig. 5: {out / 'fig5.png'}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "compact", help="the paper's die-compaction study on LAMMPS (Table 1, Fig. 5)",
        description="Run the paper's die compaction (100 spheres, d = 1 mm, die D = 5 mm) with "
                    "LAMMPS and fix voronoi/track in several modes; each mode's results go to "
                    "OUT/<mode>/, and table.md/csv, fig5.png/fig5_bins.csv and report.md are "
                    "assembled from every mode folder in OUT.  Needs `pip install ./lammps`.")
    p.add_argument("--quick", action="store_true",
                   help=f"a short window: {QUICK_STEPS:,} steps per mode (well under a minute)")
    p.add_argument("--steps", type=int, default=None,
                   help=f"steps per mode (default {FULL_STEPS:,}: the full 0.52 s; --quick "
                        f"{QUICK_STEPS:,})")
    p.add_argument("--epsilon", default="1e-3,1e-2", help="thresholds of the approx modes "
                                                         "(default 1e-3,1e-2)")
    p.add_argument("--tol", default=DEFAULT_TOLS,
                   help="tolerances of the tol modes (fix voronoi/track rule tolerance TOL, "
                        f"0 < TOL < 1; default {DEFAULT_TOLS})")
    p.add_argument("--check-every", type=int, default=DEFAULT_CHECK_EVERY,
                   help="tracked modes: measure |eps_V| against exact volumes every K steps "
                        "(fix voronoi/track check K: one exact evaluation per cell each time; "
                        f"0: off; default {DEFAULT_CHECK_EVERY})")
    p.add_argument("--modes", default="approx,tol,exact,voronoi,bare",
                   help="modes to run: approx (one per --epsilon: the paper's rule), approx_EPS, "
                        "tol (one per --tol: rule tolerance), tol_TOL, exact, voronoi "
                        "(compute voronoi/atom every --voronoi-every steps), bare "
                        "(default approx,tol,exact,voronoi,bare)")
    p.add_argument("--voronoi-every", type=int, default=100,
                   help="voronoi mode: invoke compute voronoi/atom every K steps; its time per "
                        "step is extrapolated to every step (default 100)")
    p.add_argument("--np", type=int, default=1, help="MPI ranks (mpiexec of the mpich wheel)")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED,
                   help=f"seed of the random bed (default {DEFAULT_SEED}: the shipped bed; "
                        "another seed makes a bed once and caches it in OUT/beds/)")
    p.add_argument("--out", default="compact", help="output folder (default ./compact)")
    p.set_defaults(run=_compact)
