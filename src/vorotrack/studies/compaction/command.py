"""``vorotrack compact``: run the modes, then assemble the report from the mode folders."""
from __future__ import annotations

from pathlib import Path

from ... import _lammps
from ...cli_helpers import add_command, add_out_folder_option, add_seed_option, float_list, int_at_least
from .figures import arrangement_pictures, compaction_plots, fig5_plot, rules_plot
from .report import report_text, write_table
from .results import fig5_bins, load_results, mixed_settings, read_results, table_rows
from .runner import (DEFAULT_CHECK_EVERY, DEFAULT_SEED, DEFAULT_TOLS, FULL_MODES, FULL_STEPS, QUICK_MODES,
                     QUICK_STEPS, mode_list, run_mode, settings, start_of)


def assemble(out: Path) -> dict:
    """Tables, figures and report.md from every mode folder in ``out`` (one setting)."""
    results = load_results(out)
    rows = table_rows(results)
    md = write_table(out, rows)
    bins = fig5_bins(out, results)
    pictures = [fig5_plot(out, bins)] + arrangement_pictures(out, results) + compaction_plots(out, results)
    rp = rules_plot(out, rows)
    if rp:
        pictures.append(rp)
    (out / "report.md").write_text(report_text(out, results, rows, md, bins))
    return {"results": results, "rows": rows, "table_md": md, "bins": bins, "pictures": pictures}


def _compact(args) -> int:
    _lammps.require_plugin()
    out = Path(args.out)
    nsteps = args.steps if args.steps is not None else (QUICK_STEPS if args.quick else FULL_STEPS)
    asked = args.modes or (QUICK_MODES if args.quick else FULL_MODES)
    modes = mode_list(asked, args.epsilon, args.tol)
    quick_start = args.quick and args.seed == DEFAULT_SEED
    # the settings of this run, checked against the folders it will sit beside before running
    planned = {"kind": "restart" if quick_start else "data", "step": 0, "file": "die_bed.data"}
    if quick_start:
        from .runner import QUICK_START, quick_start_info
        planned = {"kind": "restart", "file": str(QUICK_START), "step": quick_start_info()["step"]}
    elif args.seed != DEFAULT_SEED:
        planned["file"] = f"die_bed_seed{args.seed}.data"
    want = settings(nsteps, args.seed, planned, args.np, args.check_every, args.quick)
    others = {m: r for m, r in read_results(out).items() if m not in {name for name, *_ in modes}}
    problem = mixed_settings(others, out, want)
    if problem:
        raise ValueError(problem)
    out.mkdir(parents=True, exist_ok=True)
    start = start_of(out, args.seed, args.quick, args.np)
    common = settings(nsteps, args.seed, start, args.np, args.check_every, args.quick)
    made_by = {"modes": [name for name, *_ in modes], "quick": bool(args.quick),
               "epsilon": args.epsilon, "tol": args.tol, "voronoi_every": args.voronoi_every}
    for name, vt, eps, tol in modes:
        r = run_mode(out, name, vt, eps, nsteps, start, common, args.np,
                     voronoi_every=args.voronoi_every, tol=tol, check_every=args.check_every,
                     made_by=made_by)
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
    """Add the ``compact`` command to the CLI's subparsers."""
    p = add_command(
        subparsers, "compact", _compact, "the paper's die-compaction study on LAMMPS (Table 1, Fig. 5)",
        "Run the paper's die compaction (100 spheres, d = 1 mm, die D = 5 mm) with LAMMPS and fix "
        "voronoi/track in several modes; each mode's results go to OUT/<mode>/, and table.md/csv, "
        "fig5.png/fig5_bins.csv and report.md are assembled from every mode folder in OUT (all made with the "
        "same settings: anything else is an error naming the folders).  Needs `pip install ./lammps`.")
    p.add_argument("--quick", action="store_true",
                   help=f"a short window of {QUICK_STEPS:,} steps per mode in the modes {QUICK_MODES} (about 25 s "
                        "of CPU time, longer on a loaded machine), started part-way down the stroke from a shipped restart so that it shows "
                        "compaction")
    p.add_argument("--steps", type=int_at_least(1), default=None,
                   help=f"steps per mode (default {FULL_STEPS:,}: the full 0.52 s; --quick "
                        f"{QUICK_STEPS:,})")
    p.add_argument("--epsilon", default="1e-3,1e-2", type=_list_text(float_list(0.0, what="epsilon")),
                   help="thresholds of the approx modes (default 1e-3,1e-2)")
    p.add_argument("--tol", default=DEFAULT_TOLS, type=_list_text(float_list(0.0, 1.0, what="tolerance")),
                   help="tolerances of the tol modes (fix voronoi/track rule tolerance TOL, "
                        f"0 < TOL < 1; default {DEFAULT_TOLS})")
    p.add_argument("--check-every", type=int_at_least(0), default=DEFAULT_CHECK_EVERY,
                   help="tracked modes: measure |eps_V| against exact volumes every K steps "
                        "(fix voronoi/track check K: one exact evaluation per cell each time; "
                        f"0: off; default {DEFAULT_CHECK_EVERY})")
    p.add_argument("--modes", default=None, type=_checked_modes,
                   help="modes to run: approx (one per --epsilon: the paper's rule), approx_EPS, "
                        "tol (one per --tol: rule tolerance), tol_TOL, exact, voronoi "
                        "(compute voronoi/atom every --voronoi-every steps), bare "
                        f"(default {FULL_MODES}; --quick {QUICK_MODES})")
    p.add_argument("--voronoi-every", type=int_at_least(1), default=100,
                   help="voronoi mode: invoke compute voronoi/atom every K steps; its time per "
                        "step is extrapolated to every step (default 100)")
    p.add_argument("--np", type=int_at_least(1), default=1, help="MPI ranks (mpiexec of the mpich wheel)")
    add_seed_option(p, DEFAULT_SEED, "seed of the random bed (the default is the shipped bed; another seed "
                                      "makes a bed once and caches it in OUT/beds/; --quick then starts at the "
                                      "top of the stroke)")
    add_out_folder_option(p, "compact")


def _list_text(parse):
    """An argparse type that checks a comma-separated list with ``parse`` and keeps the text
    (mode_list expands it per mode)."""
    def check(text: str) -> str:
        parse(text)
        return text
    return check


def _checked_modes(text: str) -> str:
    import argparse

    try:
        mode_list(text, "1e-3")
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text
