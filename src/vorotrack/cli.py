"""vorotrack: exact and tracked Voronoi-cell volumes.  Commands: volume (cells from a
file), voronoi (particles from a LAMMPS dump, CSV or NPY file), and the paper's studies:
random-study, update-rules, compact (die compaction on LAMMPS), and die-models (the die to
full density with three contact models)."""
from __future__ import annotations

import json
import math
import sys

from ._lammps import LammpsError
from .cli_helpers import (ArgumentParser, add_command, add_out_folder_option, add_seed_option, add_threads_option,
                          fail, float_list, input_file, int_at_least, int_list, run_reported_study)
from .studies.compaction import register as register_compact
from .studies.die_models import register as register_die_models
from .studies.update_rules import register as register_update_rules
from .voronoi_cli import register as register_voronoi

#: The random generator's range of face counts (SPEC §6): the angle rule phi_min = 47.16 deg
#: jams beyond about 14 faces and admits no more than 20 directions at all.
RANDOM_N_RANGE = (4, 16)


def _volume(args) -> int:
    from . import cell_geometries
    from .io import read_cells

    cells = read_cells(args.file, columns=args.columns)
    geo = cell_geometries(cells.R, cells.offsets, cells.f, engine=args.engine)
    records = []
    for c, label in enumerate(cells.labels):
        v = float(geo.volumes[c])
        records.append({"cell": label, "rows": int(cells.offsets[c + 1] - cells.offsets[c]),
                        "volume": v if math.isfinite(v) else None if math.isnan(v) else "inf",
                        "faces": int(geo.n_faces[c]), "status": str(geo.status[c])})
    if args.json:
        json.dump({"file": str(args.file), "engine": args.engine, "cells": records}, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"{'cell':>6} {'rows':>5} {'volume':>22} {'faces':>5}  status")
    for r in records:
        vol = r["volume"] if isinstance(r["volume"], str) else f"{r['volume']:.15g}"
        faces = r["faces"] if r["status"] == "bounded" else "-"
        print(f"{r['cell']:>6} {r['rows']:>5} {vol:>22} {faces:>5}  {r['status']}")
    return 0


def _random_study(args) -> int:
    from pathlib import Path

    from .plots import random_study_figures
    from .studies.random_polyhedra import StudyConfig, run_study
    from .studies.random_report import report_text, write_tables

    if args.quick:
        args.polyhedra, args.perturbations = min(args.polyhedra, 100), min(args.perturbations, 100)
        args.timing_cells = min(args.timing_cells, 4000)
    n_values = args.n
    rhos = tuple(r / 100 for r in args.rho)
    engines = args.engines
    cfg = StudyConfig(n_values=n_values, polyhedra=args.polyhedra, perturbations=args.perturbations,
                      rho_ratios=rhos, uniform_directions=args.uniform_directions, seed=args.seed,
                      threads=args.threads, engines=engines, timing_cells=args.timing_cells,
                      timing_repeats=args.timing_repeats)
    out = Path(args.out)
    figures = run_reported_study(out, "random study", len(n_values) * len(rhos),
                                 lambda progress: run_study(cfg, progress=progress),
                                 write_tables, random_study_figures, report_text)
    print(f"wrote {out / 'report.md'}, error_stats.csv, acceptance.csv, timing.csv, summary.json and "
          + ", ".join(p.name for p in figures))
    return 0


def _engine_list(text: str) -> tuple:
    """An argparse type: comma-separated engines to time (not 'auto')."""
    import argparse

    from . import ENGINES

    engines = tuple(e.strip() for e in text.split(","))
    for e in engines:
        if e not in ENGINES or e == "auto":
            raise argparse.ArgumentTypeError(f"unknown engine {e!r}; choose from "
                                             f"{', '.join(sorted(set(ENGINES) - {'auto'}))}")
    return engines


def build_parser() -> ArgumentParser:
    """The parser of every ``vorotrack`` command."""
    from . import ENGINES, __version__

    parser = ArgumentParser(prog="vorotrack", description=__doc__)
    parser.add_argument("--version", action="version", version=f"vorotrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = add_command(sub, "volume", _volume, "exact volume, faces and status of cells read from a file",
                    "Read cells (rows r_k; see vorotrack.io) from a text/CSV or .npy file and print each "
                    "cell's volume, number of faces and status.")
    p.add_argument("file", type=input_file,
                   help="text/CSV file (x y z rows, blank line between cells, or a cell "
                        "column first; optional last column f) or a .npy array")
    p.add_argument("--columns", help="column names when the file has no header, e.g. 'cell x y z'")
    p.add_argument("--engine", default="auto", choices=sorted(ENGINES),
                   help="exact engine: lasserre (the reference), clip (the fast one) or auto "
                        "(default: the core picks per cell)")
    p.add_argument("--json", action="store_true", help="machine-readable output")

    p = add_command(sub, "random-study", _random_study, "the paper's random-polyhedra study (Figs. 3 and 4)",
                    "Reproduce the paper's Figs. 3 and 4 with the protocol of SPEC §6; defaults are the "
                    "paper's sizes.")
    p.add_argument("--n", default=(6, 7, 8, 9, 10, 11, 12, 13, 14),
                   type=int_list(*RANDOM_N_RANGE, why="the angle rule (phi_min = 47.16 deg) jams beyond "
                                 "about 14 faces and admits no more than 20 directions at all"),
                   help="numbers of faces, e.g. '6-14' or '6,10,14' (default 6-14)")
    p.add_argument("--polyhedra", type=int_at_least(1), default=1000, help="polyhedra per n (default 1000)")
    p.add_argument("--perturbations", type=int_at_least(1), default=1000,
                   help="perturbations per polyhedron and rho (default 1000)")
    p.add_argument("--rho", default=(1.0, 2.0, 3.0, 4.0, 5.0), type=float_list(0.0, 50.0, what="rho/r0 (in %)"),
                   help="rho/r0 in percent, each in (0, 50) (default 1,2,3,4,5)")
    p.add_argument("--uniform-directions", action="store_true",
                   help="directions uniform on the sphere instead of the paper's normalised cube draws")
    add_seed_option(p, 2024)
    add_threads_option(p, "the error statistics")
    p.add_argument("--engines", default=("lasserre", "clip"), type=_engine_list,
                   help="engines to time for Fig. 4, comma-separated (default lasserre,clip; the error "
                        "statistics use the auto engine)")
    p.add_argument("--timing-cells", type=int_at_least(1), default=20000,
                   help="cells per timed batch call (default 20000)")
    p.add_argument("--timing-repeats", type=int_at_least(1), default=5,
                   help="repeats per timing; the median is kept (default 5)")
    p.add_argument("--quick", action="store_true", help="100 x 100 per n: a quick look (about a minute)")
    add_out_folder_option(p, "random-study")
    register_voronoi(sub)
    register_compact(sub)
    register_die_models(sub)
    register_update_rules(sub)
    return parser


def main(argv=None) -> int:
    """Run one command; bad input (an option, a file) is one line on stderr and exit 2."""
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except UnicodeDecodeError:
        return fail(args.command, f"{args.file}: not a text file (binary content); expected "
                                  + ("a text/CSV table or a .npy array" if args.command == "volume" else
                                     "a LAMMPS text dump, a CSV/text table or a .npy array"))
    except OSError as exc:
        where = exc.filename if exc.filename is not None else getattr(args, "file", None)
        return fail(args.command, f"{where}: {exc.strerror or exc}" if where is not None else str(exc))
    except (ValueError, LammpsError) as exc:
        message = " ".join(str(exc).split())          # one line
        file = getattr(args, "file", None)
        if isinstance(exc, ValueError) and file is not None and str(file) not in message:
            message = f"{file}: {message}"           # say which input was bad
        return fail(args.command, message)


if __name__ == "__main__":
    sys.exit(main())
