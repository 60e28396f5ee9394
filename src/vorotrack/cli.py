"""The ``vorotrack`` command line."""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from .studies.compaction import register as register_compact
from .studies.update_rules import register as register_update_rules
from .voronoi_cli import register as register_voronoi


def _volume(args) -> int:
    from . import ENGINES, cell_geometries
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


def _int_list(text: str) -> tuple:
    """'6-14' or '6,8,10' -> a tuple of ints."""
    out = []
    for part in text.split(","):
        if "-" in part:
            a, b = part.split("-")
            out.extend(range(int(a), int(b) + 1))
        else:
            out.append(int(part))
    return tuple(out)


def _float_list(text: str) -> tuple:
    return tuple(float(v) for v in text.split(","))


def progress_bar(total: int, desc: str):
    """A tqdm bar on a terminal, nothing otherwise; returns (advance, close)."""
    if not sys.stderr.isatty():
        return (lambda k=1: None), (lambda: None)
    try:
        from tqdm import tqdm
    except ImportError:
        return (lambda k=1: None), (lambda: None)
    bar = tqdm(total=total, desc=desc, unit="step")
    return bar.update, bar.close


def run_reported_study(out, desc: str, total: int, run, write_tables, figures, report_text) -> list:
    """The common part of the study commands: ``run(progress=...)`` under a progress bar of
    ``total`` steps, then its tables, figures and report.md written to ``out`` and the
    report printed.  Returns the figure paths."""
    out.mkdir(parents=True, exist_ok=True)
    advance, close = progress_bar(total, desc)
    try:
        result = run(progress=advance)
    except RuntimeError as exc:  # a jammed generator
        raise ValueError(str(exc)) from None
    finally:
        close()
    write_tables(result, out)
    paths = figures(result, out)
    text = report_text(result)
    (out / "report.md").write_text(text)
    print(text)
    return paths


def _random_study(args) -> int:
    from pathlib import Path

    from .plots import random_study_figures
    from .studies.random_polyhedra import StudyConfig, run_study
    from .studies.random_report import report_text, write_tables

    if args.quick:
        args.polyhedra, args.perturbations = min(args.polyhedra, 100), min(args.perturbations, 100)
        args.timing_cells = min(args.timing_cells, 4000)
    for name in ("polyhedra", "perturbations", "timing_cells", "timing_repeats"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be at least 1")
    n_values = _int_list(args.n)
    if min(n_values) < 4 or max(n_values) > 16:
        raise ValueError("--n must lie in 4..16: the angle rule (phi_min = 47.16 deg) jams beyond about 14 "
                         "and admits no more than 20 directions at all")
    rhos = tuple(r / 100 for r in _float_list(args.rho))
    if any(not 0 < r < 0.5 for r in rhos):
        raise ValueError("--rho values are percentages of r0 in (0, 50)")
    engines = tuple(e.strip() for e in args.engines.split(","))
    from . import ENGINES
    for e in engines:
        if e not in ENGINES or e == "auto":
            raise ValueError(f"--engines: unknown engine {e!r}; choose from {sorted(set(ENGINES) - {'auto'})}")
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


def build_parser() -> argparse.ArgumentParser:
    from . import ENGINES, __version__

    parser = argparse.ArgumentParser(prog="vorotrack", description=__doc__)
    parser.add_argument("--version", action="version", version=f"vorotrack {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("volume", help="exact volume, faces and status of cells read from a file",
                       description="Read cells (rows r_k; see vorotrack.io) from a text/CSV or .npy "
                                   "file and print each cell's volume, number of faces and status.")
    p.add_argument("file", help="text/CSV file (x y z rows, blank line between cells, or a cell "
                                "column first; optional last column f) or a .npy array")
    p.add_argument("--columns", help="column names when the file has no header, e.g. 'cell x y z'")
    p.add_argument("--engine", default="auto", choices=sorted(ENGINES))
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=_volume)

    p = sub.add_parser("random-study", help="the paper's random-polyhedra study (Figs. 3 and 4)",
                       description="Reproduce the paper's Figs. 3 and 4 with the protocol of SPEC §6; "
                                   "defaults are the paper's sizes.")
    p.add_argument("--n", default="6-14", help="numbers of faces, e.g. '6-14' or '6,10,14' (default 6-14)")
    p.add_argument("--polyhedra", type=int, default=1000, help="polyhedra per n (default 1000)")
    p.add_argument("--perturbations", type=int, default=1000, help="perturbations per polyhedron and rho (default 1000)")
    p.add_argument("--rho", default="1,2,3,4,5", help="rho/r0 in percent (default 1,2,3,4,5)")
    p.add_argument("--uniform-directions", action="store_true",
                   help="directions uniform on the sphere instead of the paper's normalised cube draws")
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--threads", type=int, default=None, help="threads for the error statistics (default: all cores)")
    p.add_argument("--engines", default="lasserre,clip",
                   help="engines to time for Fig. 4, comma-separated (default lasserre,clip; the error "
                        "statistics use the auto engine)")
    p.add_argument("--timing-cells", type=int, default=20000, help="cells per timed batch call (default 20000)")
    p.add_argument("--timing-repeats", type=int, default=5, help="repeats per timing; the median is kept (default 5)")
    p.add_argument("--quick", action="store_true", help="100 x 100 per n: a quick look (about a minute)")
    p.add_argument("--out", default="random-study", help="output folder (default ./random-study)")
    p.set_defaults(run=_random_study)
    register_voronoi(sub)
    register_compact(sub)
    register_update_rules(sub)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except ValueError as exc:
        print(f"vorotrack {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
