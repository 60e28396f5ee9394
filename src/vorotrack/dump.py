"""Reading particles (positions, radii, box) from LAMMPS dumps, CSV and NPY files.

LAMMPS text dumps (``dump custom`` / ``write_dump ... custom``):

* ``ITEM: BOX BOUNDS`` with boundary flags per axis (``pp`` periodic; ``ff``, ``ss``,
  ``fm``, ... not periodic), orthorhombic (``xlo xhi`` per line) or triclinic restricted
  (``ITEM: BOX BOUNDS xy xz yz ..``: ``xlo_bound xhi_bound xy`` per line, converted to
  xlo, xhi with LAMMPS's rule xlo = xlo_bound - min(0, xy, xz, xy + xz), ...);
* ``ITEM: ATOMS`` columns: ``id`` (optional), positions as ``x y z``, ``xu yu zu``
  (unwrapped), ``xs ys zs`` or ``xsu ysu zsu`` (scaled: x = lo + H s), and ``radius`` or
  ``diameter`` (optional; else a radius must be given);
* several frames: ``frame`` picks one (default the last); other ``ITEM:`` sections
  (``UNITS``, ``TIME``) are skipped.  Atoms are returned sorted by id.

CSV / text: a header line naming the columns (``id``, ``x``, ``y``, ``z``, ``radius`` or
``r`` or ``diameter``; fields separated by commas or whitespace; ``#`` lines are comments)
or, without a header, 3 columns ``x y z``, 4 ``x y z radius`` or 5 ``id x y z radius``.
NPY: a 2-D array with 3, 4 or 5 columns read the same way, or a structured array with
those field names.  CSV and NPY files carry no box.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._particles import Box

__all__ = ["Snapshot", "read_lammps_dump", "read_lammps_dump_frames", "read_particles", "lammps_box"]


@dataclass(frozen=True)
class Snapshot:
    """Particles read from a file.

    Attributes
    ----------
    positions : ndarray, shape (N, 3)
    radii : ndarray, shape (N,) or None
        None when the file has no radius column.
    ids : ndarray of int64, shape (N,)
        The file's ids (1..N when it has none); rows are sorted by id for dumps.
    box : Box or None
        From a dump's header; None for CSV/NPY.
    timestep : int or None
    columns : dict of str -> ndarray
        Every column of the file (dumps: every ATOMS column).
    """

    positions: np.ndarray
    radii: np.ndarray | None
    ids: np.ndarray
    box: Box | None = None
    timestep: int | None = None
    columns: dict = field(default_factory=dict)


def lammps_box(bounds, flags, tilt_form: bool) -> Box:
    """A Box from the three lines of ``ITEM: BOX BOUNDS`` (a (3, 2) or (3, 3) array) and
    the flags (e.g. ['pp', 'pp', 'fm'])."""
    b = np.asarray(bounds, dtype=np.float64)
    if len(flags) != 3:
        raise ValueError(f"BOX BOUNDS needs 3 boundary flags, got {flags!r}")
    periodic = []
    for f in flags:
        f = f.lower()
        if len(f) != 2 or any(ch not in "pfsm" for ch in f) or ((f[0] == "p") != (f[1] == "p")):
            raise ValueError(f"bad boundary flag {f!r} in BOX BOUNDS (expected pp, ff, fs, sm, ...)")
        periodic.append(f == "pp")
    if tilt_form:
        if b.shape != (3, 3):
            raise ValueError("triclinic BOX BOUNDS need 3 numbers per line (lo_bound hi_bound tilt)")
        xy, xz, yz = b[0, 2], b[1, 2], b[2, 2]
        xlo = b[0, 0] - min(0.0, xy, xz, xy + xz)
        xhi = b[0, 1] - max(0.0, xy, xz, xy + xz)
        ylo = b[1, 0] - min(0.0, yz)
        yhi = b[1, 1] - max(0.0, yz)
        zlo, zhi = b[2, 0], b[2, 1]
        tilt = (xy, xz, yz)
    else:
        if b.shape != (3, 2):
            raise ValueError("BOX BOUNDS need 2 numbers per line (lo hi)")
        (xlo, xhi), (ylo, yhi), (zlo, zhi) = b
        tilt = (0.0, 0.0, 0.0)
    return Box.from_bounds((xlo, ylo, zlo), (xhi, yhi, zhi), tilt=tilt, periodic=tuple(periodic))


def _frames(lines):
    """Yield (timestep, box, column names, atom lines) per frame."""
    k, n = 0, len(lines)
    timestep, natoms, box = None, None, None
    while k < n:
        line = lines[k].strip()
        if not line:
            k += 1
            continue
        if not line.startswith("ITEM:"):
            raise ValueError(f"line {k + 1}: expected an 'ITEM:' line, got {line[:60]!r}")
        item = line[5:].strip()
        if item.startswith("TIMESTEP"):
            timestep = int(lines[k + 1].split()[0])
            k += 2
        elif item.startswith("NUMBER OF ATOMS"):
            natoms = int(lines[k + 1].split()[0])
            k += 2
        elif item.startswith("BOX BOUNDS"):
            words = item.split()[2:]
            if "abc" in words:
                raise ValueError(f"line {k + 1}: general triclinic boxes ('BOX BOUNDS abc origin') are not "
                                 "supported; write the dump with the restricted triclinic form")
            tilt_form = words[:3] == ["xy", "xz", "yz"]
            flags = words[3:] if tilt_form else words
            if not flags:
                flags = ["pp", "pp", "pp"]  # very old dumps carry no flags
            try:
                bounds = [[float(v) for v in lines[k + 1 + a].split()] for a in range(3)]
            except (IndexError, ValueError):
                raise ValueError(f"line {k + 2}: bad BOX BOUNDS values") from None
            box = lammps_box(bounds, flags, tilt_form)
            k += 4
        elif item.startswith("ATOMS"):
            names = item.split()[1:]
            if natoms is None:
                raise ValueError(f"line {k + 1}: ATOMS before NUMBER OF ATOMS")
            atoms = lines[k + 1:k + 1 + natoms]
            if len(atoms) < natoms:
                raise ValueError(f"line {k + 1}: the dump ends after {len(atoms)} of {natoms} atoms")
            yield timestep, box, names, atoms
            k += 1 + natoms
        else:  # UNITS, TIME, ...: skip to the next ITEM
            k += 1
            while k < n and not lines[k].lstrip().startswith("ITEM:"):
                k += 1


def read_lammps_dump(path, *, frame: int = -1) -> Snapshot:
    """Read one frame (default the last) of a LAMMPS text dump.  See the module doc."""
    text = Path(path).read_text()
    frames = list(_frames(text.splitlines()))
    if not frames:
        raise ValueError(f"{path}: no 'ITEM: ATOMS' section: not a LAMMPS dump")
    try:
        timestep, box, names, atoms = frames[frame]
    except IndexError:
        raise ValueError(f"{path}: frame {frame} out of range ({len(frames)} frames)") from None
    if box is None:
        raise ValueError(f"{path}: no 'ITEM: BOX BOUNDS' before the atoms")
    ncol = len(names)
    try:
        data = np.array(" ".join(atoms).split(), dtype=np.float64)
    except ValueError:
        raise ValueError(f"{path}: non-numeric ATOMS values (only numeric columns are supported)") from None
    if data.size != ncol * len(atoms):
        raise ValueError(f"{path}: ATOMS rows do not all have {ncol} columns ({names})")
    data = data.reshape(len(atoms), ncol)
    cols = {name: data[:, c] for c, name in enumerate(names)}
    ids = cols["id"].astype(np.int64) if "id" in cols else np.arange(1, len(atoms) + 1, dtype=np.int64)
    order = np.argsort(ids, kind="stable")
    cols = {name: v[order] for name, v in cols.items()}
    ids = ids[order]
    pos = None
    for trio, scaled in ((("x", "y", "z"), False), (("xu", "yu", "zu"), False),
                         (("xs", "ys", "zs"), True), (("xsu", "ysu", "zsu"), True)):
        if all(t in cols for t in trio):
            p = np.column_stack([cols[t] for t in trio])
            pos = box.lo + p @ box.matrix.T if scaled else p
            break
    if pos is None:
        raise ValueError(f"{path}: no position columns (x y z, xu yu zu, xs ys zs or xsu ysu zsu) in {names}")
    radii = cols["radius"] if "radius" in cols else (0.5 * cols["diameter"] if "diameter" in cols else None)
    return Snapshot(np.ascontiguousarray(pos), None if radii is None else np.ascontiguousarray(radii), ids, box,
                    timestep, cols)


_RADIUS_NAMES = ("radius", "r", "diameter", "d")


def _from_table(data: np.ndarray, names, path) -> Snapshot:
    names = [str(n).strip().lower() for n in names]
    if len(names) != data.shape[1]:
        raise ValueError(f"{path}: {len(names)} column names for {data.shape[1]} columns")
    cols = {n: data[:, k] for k, n in enumerate(names)}
    missing = [c for c in ("x", "y", "z") if c not in cols]
    if missing:
        raise ValueError(f"{path}: no column {missing[0]!r} (columns: {names})")
    pos = np.column_stack([cols["x"], cols["y"], cols["z"]])
    radii = None
    for rn in _RADIUS_NAMES:
        if rn in cols:
            radii = cols[rn] * (0.5 if rn in ("diameter", "d") else 1.0)
            break
    if "id" in cols:
        ids = cols["id"].astype(np.int64)
    else:
        ids = np.arange(1, len(pos) + 1, dtype=np.int64)
    return Snapshot(np.ascontiguousarray(pos), None if radii is None else np.ascontiguousarray(radii), ids,
                    None, None, cols)


_DEFAULT_NAMES = {3: ("x", "y", "z"), 4: ("x", "y", "z", "radius"), 5: ("id", "x", "y", "z", "radius")}


def _default_names(ncol, path):
    try:
        return _DEFAULT_NAMES[ncol]
    except KeyError:
        raise ValueError(f"{path}: {ncol} columns without a header; expected 3 (x y z), 4 (x y z radius) or "
                         "5 (id x y z radius), or a header line naming them") from None


def _read_csv(path) -> Snapshot:
    header = None
    rows = []
    for lineno, raw in enumerate(Path(path).read_text().splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            words = line.lstrip("#").replace(",", " ").split()
            if header is None and not rows and words and all(w.lower() in ("id", "x", "y", "z", *_RADIUS_NAMES, "type")
                                                              for w in words):
                header = words
            continue
        fields = line.replace(",", " ").split()
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            if header is None and not rows:
                header = fields
                continue
            raise ValueError(f"{path}, line {lineno}: non-numeric value in {line[:60]!r}") from None
    if not rows:
        raise ValueError(f"{path}: no particles")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise ValueError(f"{path}: rows have different numbers of columns {sorted(widths)}")
    data = np.array(rows)
    return _from_table(data, header if header is not None else _default_names(data.shape[1], path), path)


def _read_npy(path) -> Snapshot:
    arr = np.load(path, allow_pickle=False)
    if arr.dtype.names:
        names = list(arr.dtype.names)
        data = np.column_stack([np.asarray(arr[n], dtype=np.float64) for n in names])
        return _from_table(data, names, path)
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim != 2:
        raise ValueError(f"{path}: expected a 2-D array (N, 3..5), got shape {arr.shape}")
    return _from_table(arr, _default_names(arr.shape[1], path), path)


def read_particles(path, *, frame: int = -1) -> Snapshot:
    """Particles from a LAMMPS dump (recognised by its 'ITEM:' first line), a ``.npy``
    file or a CSV/text table."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{path}: no such file")
    if p.suffix.lower() == ".npy":
        return _read_npy(p)
    with open(p, "r", errors="replace") as fh:
        first = ""
        for line in fh:
            if line.strip():
                first = line.strip()
                break
    if first.startswith("ITEM:"):
        return read_lammps_dump(p, frame=frame)
    return _read_csv(p)


def read_lammps_dump_frames(path) -> list[tuple[int, list[str], np.ndarray]]:
    """Every frame of a LAMMPS text dump, whatever its columns: (timestep, ATOMS column
    names, rows as floats sorted by the ``id`` column when there is one).  For dumps that
    are not particles (no positions needed), e.g. a fix's per-atom outputs."""
    out = []
    for timestep, _box, names, atoms in _frames(Path(path).read_text().splitlines()):
        try:
            data = np.array(" ".join(atoms).split(), dtype=np.float64)
        except ValueError:
            raise ValueError(f"{path}: non-numeric ATOMS values at timestep {timestep}") from None
        if data.size != len(names) * len(atoms):
            raise ValueError(f"{path}: ATOMS rows at timestep {timestep} do not all have {len(names)} columns")
        data = data.reshape(len(atoms), len(names))
        if "id" in names and len(atoms):
            data = data[np.argsort(data[:, names.index("id")], kind="stable")]
        out.append((timestep, list(names), data))
    return out
