"""The ``vorotrack`` command line."""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np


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
