"""Running the die-compaction modes on LAMMPS: the modes, the start (the shipped bed, a
bed of another seed, or the shipped restart part-way down the stroke for ``--quick``),
one mode per folder with a record of what made it."""
from __future__ import annotations

import csv
import json
import math
import shutil
import time
from pathlib import Path

from ... import __version__
from ... import _lammps
from . import columns

DATA = Path(__file__).resolve().parents[2] / "data" / "compact"
DEFAULT_SEED = 4321            # the seed of the shipped bed die_bed.data
PAPER_STEPS = 3_773_748
PAPER = {  # Table 1 of the paper: updates and wall time
    "approx_1e-3": {"updates": 148_238, "time_s": 2676.0},
    "approx_1e-2": {"updates": 45_271, "time_s": 2671.0},
    "exact": {"updates": None, "time_s": 8192.0},
}
QUICK_STEPS = 20_000           # 2.8 ms of the stroke: the window where the loose bed jams
FULL_MODES = "approx,tol,exact,voronoi,bare"
# --quick leaves out voronoi (compute voronoi/atom, extrapolated from every 100th step: a
# third of the quick run's time and the noisiest number of a short window)
QUICK_MODES = "approx,tol,exact,bare"
QUICK_START = DATA / "die_quick.restart"        # part-way down the stroke (quick_start.py)
QUICK_START_INFO = DATA / "die_quick.json"      # what made it: step, time, punch heights
DEFAULT_TOLS = "1e-4,1e-5"
DEFAULT_CHECK_EVERY = 1000     # check cost: one exact evaluation per cell every K steps
COMPACT_VOLUMES = 5.0          # the fix's "compact" cells: V <= 5 particle volumes
FULL_STEPS = 3_768_116         # 0.52 s / 1.38e-7 s
SETTLE_STEPS = 700_000         # settling of a new bed (in.die_bed)
N_PARTICLES = 100
D_PARTICLE = 1.0e-3
R_DIE = 2.5e-3
TRACKED_VT = ("approx", "exact")   # the modes that run fix voronoi/track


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
        if not (low < v < high) or not math.isfinite(v):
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
    if not out:
        raise ValueError("--modes: no mode given")
    return out


# ----------------------------------------------------------------------------- the start

def quick_start_info() -> dict:
    """What made the shipped restart part-way down the stroke (``die_quick.json``)."""
    return json.loads(QUICK_START_INFO.read_text())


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
    _lammps.run(DATA / "in.die_bed", tmp, {"seed": seed, "nsettle": SETTLE_STEPS, "out": str(bed.resolve())},
                np_, log="bed.out", progress_steps=SETTLE_STEPS, desc=f"bed seed {seed}")
    return bed


def start_of(out: Path, seed: int, quick: bool, np_: int = 1) -> dict:
    """Where the modes start: ``{"kind": "data"|"restart", "file": path, ...}``.  The quick
    window starts from the shipped restart part-way down the stroke (the default seed's bed
    only); every other run from a settled bed at the top of the stroke."""
    if quick and seed == DEFAULT_SEED:
        return restart_start(QUICK_START, quick_start_info())
    return {"kind": "data", "file": str(ensure_bed(out, seed, np_)), "step": 0}


def restart_start(restart: Path, info: dict) -> dict:
    """The start of a run from a restart part-way down the stroke, with ``info`` the JSON
    quick_start.make_quick_start wrote beside it (step, time, the punch's height at time 0)."""
    return {"kind": "restart", "file": str(restart), "step": info["step"], "time_s": info["time_s"],
            "zpunch0": info["zpunch0"], "travel_m": info["travel_m"]}


def settings(nsteps: int, seed: int, start: dict, np_: int, check_every: int, quick: bool) -> dict:
    """What every mode folder of one report must share (recorded in each result.json)."""
    return {"steps": nsteps, "seed": seed, "start": Path(start["file"]).name,
            "start_step": start["step"], "np": np_, "check_every": check_every,
            "quick": bool(quick), "version": __version__}


# ----------------------------------------------------------------------------- one mode

def deck_variables(vt: str, eps: float | None, tol: float | None, nsteps: int, start: dict,
                   thermo_every: int, voronoi_every: int, check_every: int) -> dict:
    """The -var values of data/compact/in.compact for one mode."""
    v = {"vt": "none" if vt == "bare" else vt, "eps": eps if eps is not None else 1e-3,
         "nsteps": nsteps, "datadir": str(DATA), "start": str(Path(start["file"]).resolve()),
         "startkind": start["kind"], "thermoevery": thermo_every, "vevery": voronoi_every,
         "tol": tol if tol is not None else 0, "check": check_every if vt in TRACKED_VT else 0,
         "vtthermo": columns.thermo_columns(), "vtdump": columns.dump_columns(),
         "vtphi": columns.per_atom_key("solid_fraction")}
    if start["kind"] == "restart":
        v["zpunch0"] = repr(float(start["zpunch0"]))
    return v


def run_mode(out: Path, name: str, vt: str, eps: float | None, nsteps: int, start: dict,
             common: dict, np_: int = 1, thermo_every: int | None = None, voronoi_every: int = 100,
             tol: float | None = None, check_every: int = 0, made_by: dict | None = None) -> dict:
    """Run one mode in ``out/name/`` (emptied first); write thermo.csv and result.json
    (counters, times, ``settings`` = ``common`` and ``made_by``: the modes asked for with it);
    return the result."""
    mdir = out / name
    if mdir.exists():
        shutil.rmtree(mdir)
    mdir.mkdir(parents=True)
    thermo_every = thermo_every or max(1, nsteps // 200)
    variables = deck_variables(vt, eps, tol, nsteps, start, thermo_every, voronoi_every, check_every)
    t0 = time.perf_counter()
    lmp = _lammps.run(DATA / "in.compact", mdir, variables, np_, log="lammps.out",
                      progress_steps=nsteps, desc=name)
    wall = time.perf_counter() - t0
    loop, steps = lmp.loop_time()
    rows = lmp.thermo()
    last = rows[-1] if rows else {}
    tracked = vt in TRACKED_VT
    checked = tracked and check_every > 0

    def g(entry):
        return int(last.get(columns.global_key(entry), 0)) if tracked else None

    def c(entry, integer=False):
        key = columns.global_key(entry)
        if not checked or key not in last:
            return None
        return int(last[key]) if integer else float(last[key])

    fix_time = float(last[columns.global_key("fix_time")]) if tracked and last else None
    res = {"mode": name, "vt": vt, "epsilon": eps,
           "rule": ("tolerance" if tol is not None else "paper") if vt == "approx" else None,
           "tol": tol, "check_every": check_every if checked else None,
           "steps": steps, "np": np_, "settings": common, "made_by": made_by or {},
           "loop_time_s": loop, "process_time_s": wall, "us_per_step": 1e6 * loop / steps,
           # the fix's own timer (its slowest rank, setup included) and its share of the loop
           "fix_time_s": fix_time, "fix_share": None if fix_time is None else fix_time / loop,
           "bed": start["file"], "start": start, "variables": variables,
           "voronoi_every": voronoi_every if vt == "voronoi" else None,
           **{k: g(k) for k in ("exact_updates", "new_cell", "contact_change", "threshold",
                                "open_reference", "mode_exact", "approx_evals", "untied")},
           **{k: c(k, k.endswith("cell_steps")) for k in columns.GLOBAL if k.startswith("check_")},
           "records": count_records(mdir / "vt.records") if vt == "approx" else None}
    with open(mdir / "thermo.csv", "w", newline="") as fh:
        if rows:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    (mdir / "result.json").write_text(json.dumps(res, indent=1))
    return res


def count_records(path: Path) -> int:
    """Threshold-update records in a fix voronoi/track records file."""
    if not path.exists():
        return 0
    with open(path) as fh:
        return sum(1 for line in fh if line.strip() and not line.startswith("#"))
