"""``vorotrack die-models``: run the die to full density with each contact model, then
assemble the report from the model folders."""
from __future__ import annotations

from pathlib import Path

from ... import _lammps
from ...cli_helpers import int_at_least, output_folder, positive_float
from .figures import compact_pictures, distribution_plot, force_plot
from .report import report_text, table_markdown, table_rows, write_summary
from .results import mixed_settings, read_results, summary
from .runner import (DEFAULT_K, DEFAULT_PHI_C, MDR_NU, MDR_YIELD, MODELS, QUICK_SPEED, SPEED, TARGET,
                     mdr_modulus, run_model, settings)


def model_list(text: str) -> list[str]:
    models = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in models if m not in MODELS]
    if bad or not models:
        raise ValueError(f"--models: {', '.join(bad) or 'none given'}: choose from {', '.join(MODELS)}")
    return list(dict.fromkeys(models))


def assemble(out: Path) -> dict:
    """Table, figures, summary.json and report.md from every model folder in ``out``."""
    from vorotrack_lammps import reference

    results = read_results(out)
    if not results:
        raise ValueError(f"{out}: no model folder (run some models first)")
    problem = mixed_settings(results, out)
    if problem:
        raise ValueError(problem)
    vkey, skey = reference("vt", "volume"), reference("vt", "status")
    summaries = {m: summary(out, m, r, vkey, skey) for m, r in results.items()}
    rows = table_rows(summaries)
    table = table_markdown(rows)
    common = next(iter(results.values()))["settings"]
    pictures = [force_plot(out, summaries), distribution_plot(out, summaries)]
    pictures += compact_pictures(out, summaries, vkey, skey)
    write_summary(out, common, rows)
    (out / "table.md").write_text(table + "\n")
    (out / "report.md").write_text(report_text(out, common, rows, table, pictures))
    return {"rows": rows, "table_md": table, "pictures": pictures}


def _die_models(args) -> int:
    _lammps.require_plugin()
    out = Path(args.out)
    models = model_list(args.models)
    speed = args.speed if args.speed is not None else (QUICK_SPEED if args.quick else SPEED)
    mdr = {"E": args.mdr_E if args.mdr_E is not None else mdr_modulus(args.mdr_nu),
           "nu": args.mdr_nu, "Y": args.mdr_Y}
    common = settings(models, speed, args.target, args.K, args.phi_c, mdr, args.np, args.quick)
    others = {m: r for m, r in read_results(out).items() if m not in models}
    problem = mixed_settings(others, out, common)
    if problem:
        raise ValueError(problem)
    out.mkdir(parents=True, exist_ok=True)
    for m in models:
        r = run_model(out, m, common)
        print(f"{m:9s} {r['steps']:>10,} steps  {r['loop_time_s']:8.2f} s  {r['us_per_step']:8.2f} us/step",
              flush=True)
    a = assemble(out)
    print()
    print(a["table_md"])
    print(f"report: {out / 'report.md'}")
    return 0


def _fraction(text: str) -> float:
    import argparse

    v = positive_float(text)
    if not v < 1.0:
        raise argparse.ArgumentTypeError(f"{text}: must be < 1")
    return v


def _poisson(text: str) -> float:
    import argparse

    v = positive_float(text)
    if not v < 0.5:
        raise argparse.ArgumentTypeError(f"{text}: a Poisson's ratio below 0.5 (MDR's bulk modulus "
                                         "E / (3 (1 - 2 nu)) sets its time step)")
    return v


def _models_arg(text: str) -> str:
    import argparse

    try:
        model_list(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def register(subparsers) -> None:
    """Add the ``die-models`` command to the CLI's subparsers."""
    p = subparsers.add_parser(
        "die-models", help="the paper's die to full density: linear contacts, the cell-pressure term, MDR",
        description="Drive the paper's die (100 spheres, d = 1 mm, die D = 5 mm) to a bulk solid "
                    "fraction of --target with the paper's linear contacts, the same plus fix "
                    "voronoi/track's cell-pressure term, and LAMMPS's MDR model; each model's run "
                    "goes to OUT/<model>/, and report.md, table.md, summary.json and the figures "
                    "are assembled from every model folder in OUT (one setting only).  Needs "
                    "`pip install ./lammps`.")
    p.add_argument("--models", default=",".join(MODELS), type=_models_arg,
                   help=f"models to run, comma-separated (default {','.join(MODELS)})")
    p.add_argument("--quick", action="store_true",
                   help=f"press at {QUICK_SPEED:g} m/s instead of the paper's {SPEED * 1e3:g} mm/s "
                        "(about a minute for the three models; not quasi-static)")
    p.add_argument("--speed", type=positive_float, default=None, help="punch speed in m/s (overrides --quick)")
    p.add_argument("--target", type=_fraction, default=TARGET,
                   help=f"stop at this bulk solid fraction (default {TARGET:g})")
    p.add_argument("--K", type=positive_float, default=DEFAULT_K,
                   help=f"cell-pressure modulus K in Pa (default {DEFAULT_K:g}: K d = the contacts' 100 N/mm)")
    p.add_argument("--phi-c", type=_fraction, default=DEFAULT_PHI_C,
                   help=f"cell-pressure critical solid fraction (default {DEFAULT_PHI_C:g})")
    p.add_argument("--mdr-E", type=positive_float, default=None,
                   help="MDR Young's modulus in Pa (default: matched to the linear contact stiffness)")
    p.add_argument("--mdr-nu", type=_poisson, default=MDR_NU, help=f"MDR Poisson's ratio (default {MDR_NU:g})")
    p.add_argument("--mdr-Y", type=positive_float, default=MDR_YIELD,
                   help=f"MDR yield stress in Pa (default {MDR_YIELD:g})")
    p.add_argument("--np", type=int_at_least(1), default=1, help="MPI ranks (mpiexec of the mpich wheel)")
    p.add_argument("--out", default="die_models", type=output_folder,
                   help="output folder (default ./die_models)")
    p.set_defaults(run=_die_models)
