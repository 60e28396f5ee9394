"""``vorotrack voronoi FILE``: per-particle cell volumes and solid fractions from a LAMMPS
dump, CSV or NPY file; writes a CSV table and a histogram PNG."""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from .cli_helpers import add_command, add_threads_option, input_file, output_prefix, positive_float


def _box_from_args(text: str, periodic: str):
    from ._particles import Box

    try:
        v = [float(t) for t in text.replace(",", " ").split()]
    except ValueError:
        raise ValueError(f"--box: expected numbers, got {text!r}") from None
    per = _periodic(periodic)
    if len(v) == 1:
        return Box(v[0], periodic=per)
    if len(v) == 3:
        return Box(v, periodic=per)
    if len(v) in (6, 9):
        lo, hi = v[0:6:2], v[1:6:2]
        tilt = v[6:9] if len(v) == 9 else (0.0, 0.0, 0.0)
        return Box.from_bounds(lo, hi, tilt=tilt, periodic=per)
    raise ValueError("--box takes L, 'Lx,Ly,Lz', 'xlo,xhi,ylo,yhi,zlo,zhi' or those plus ',xy,xz,yz'")


def _periodic(text: str):
    from ._particles import periodic_flags

    return periodic_flags(text, "--periodic")


def _run(args) -> int:
    from ._particles import ParticleCells
    from .dump import read_particles

    snap = read_particles(args.file, frame=args.frame)
    box = snap.box
    if args.box is not None:
        box = _box_from_args(args.box, args.periodic or "ppp")
    elif args.periodic is not None:
        if box is None:
            raise ValueError("--periodic needs a box (--box, or a dump's header)")
        from ._particles import Box

        box = Box(box.lengths, lo=box.lo, tilt=box.tilt, periodic=_periodic(args.periodic))
    radii = snap.radii
    if args.radius is not None:
        radii = np.full(len(snap.positions), args.radius)
    if radii is None:
        raise ValueError(f"{args.file}: no radius column (radius or diameter); give --radius")
    kwargs = dict(box=box, radical=not args.no_radical, faces=False, derivatives=False, threads=args.threads)
    if args.contact:
        kwargs["neighbors"] = "contact"
    else:
        kwargs["cutoff"] = args.cutoff
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cells = ParticleCells(snap.positions, radii, **kwargs)
    out = args.out if args.out else output_prefix(Path(args.file).stem + "_voronoi")
    out.parent.mkdir(parents=True, exist_ok=True)
    csv_path = out.with_name(out.name + ".csv")
    png_path = out.with_name(out.name + ".png")
    phi = cells.solid_fraction
    with open(csv_path, "w") as fh:
        fh.write("id,x,y,z,radius,volume,solid_fraction,n_faces,status\n")
        for k in range(len(cells)):
            x, y, z = cells.positions[k]
            fh.write(f"{snap.ids[k]},{x:.17g},{y:.17g},{z:.17g},{radii[k]:.17g},{cells.volumes[k]:.17g},"
                     f"{phi[k]:.17g},{cells.n_faces[k]},{cells.status[k]}\n")
    finite = np.isfinite(cells.volumes)
    mode = "contact" if args.contact else ("radical" if not args.no_radical else "Voronoi")
    print(f"{args.file}: {len(cells)} particles, box {box!r}, {mode} cells")
    counts = {s: int(np.sum(cells.status == s)) for s in ("bounded", "unbounded", "empty", "incomplete")}
    print("cells: " + ", ".join(f"{v} {k}" for k, v in counts.items() if v))
    if finite.any():
        v = cells.volumes[finite]
        print(f"volume: mean {v.mean():.6g}, min {v.min():.6g}, max {v.max():.6g}")
        p = phi[finite & (cells.volumes > 0)]
        if p.size:
            print(f"solid fraction: mean {p.mean():.6g}, min {p.min():.6g}, max {p.max():.6g}; "
                  f"global {cells.particle_volumes.sum() / v.sum():.6g}")
    check = cells.partition
    print(f"partition: {check}" if check is not None else f"partition: not checked ({cells.partition_note})")
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    if not args.no_plot:
        from .plots import particle_histograms

        particle_histograms(png_path, cells.volumes, phi,
                            f"{Path(args.file).name}: {len(cells)} particles ({mode} cells)")
        print(f"wrote {csv_path} and {png_path}")
    else:
        print(f"wrote {csv_path}")
    return 0


def register(subparsers) -> None:
    """Add the ``voronoi`` command to the CLI's subparsers."""
    p = add_command(
        subparsers, "voronoi", _run,
        "per-particle Voronoi / radical cell volumes from a LAMMPS dump, CSV or NPY file",
        "Read particles (a LAMMPS dump with id x y z radius columns and its box, or a CSV/NPY table of x y z "
        "radius) and write each particle's cell volume and local solid fraction to OUT.csv, with a histogram "
        "in OUT.png.")
    p.add_argument("file", type=input_file, help="LAMMPS text dump, .csv/.txt table or .npy array")
    p.add_argument("--box", help="box for CSV/NPY (overrides a dump's): L, 'Lx,Ly,Lz', "
                                 "'xlo,xhi,ylo,yhi,zlo,zhi' or that plus ',xy,xz,yz'; without one the system is open")
    p.add_argument("--periodic", help="periodicity per axis, e.g. ppp (default with --box) or ppf")
    p.add_argument("--radius", type=positive_float, help="one radius for all particles (when the file has none)")
    p.add_argument("--cutoff", type=positive_float, help="initial neighbour search radius (default from the density; "
                                                "grown per particle until each cell is certified)")
    p.add_argument("--contact", action="store_true", help="cells from contacts only (the paper's cells)")
    p.add_argument("--no-radical", action="store_true", help="plain Voronoi bisectors instead of radical planes")
    p.add_argument("--frame", type=int, default=-1, help="dump frame (default the last)")
    add_threads_option(p, "the cells")
    p.add_argument("--out", type=output_prefix,
                   help="output prefix: writes OUT.csv and OUT.png (default FILESTEM_voronoi in the "
                        "current directory)")
    p.add_argument("--no-plot", action="store_true", help="skip the histogram PNG")
