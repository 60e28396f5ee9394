"""Reading particles (positions, radii, box) from LAMMPS dumps, CSV and NPY files.

LAMMPS text dumps (``dump custom`` / ``write_dump ... custom``):

* ``ITEM: BOX BOUNDS`` with boundary flags per axis (``pp`` periodic; ``ff``, ``ss``,
  ``fm``, ... not periodic), orthorhombic (``xlo xhi`` per line) or triclinic restricted
  (``ITEM: BOX BOUNDS xy xz yz ..``: ``xlo_bound xhi_bound xy`` per line, converted to
  xlo, xhi with LAMMPS's rule xlo = xlo_bound - min(0, xy, xz, xy + xz), ...);
* ``ITEM: ATOMS`` columns: ``id`` (optional), positions as ``x y z``, ``xu yu zu``
  (unwrapped), ``xs ys zs`` or ``xsu ysu zsu`` (scaled: x = lo + H s), and ``radius`` or
  ``diameter`` (optional; else a radius must be given);
* several frames: ``frame`` picks one (default the last); ``UNITS`` and ``TIME`` items are
  skipped.  Atoms are returned sorted by id.

Reading is strict (docs/robustness.md): every frame must be complete (each of TIMESTEP,
NUMBER OF ATOMS, BOX BOUNDS at most once, then ATOMS with exactly that many lines of
exactly as many fields as it names columns); numbers must be finite, in plain decimal
notation; ids whole and unique, radii >= 0.  Anything else raises
:class:`FileFormatError` (a ``ValueError``) naming the file and line.

CSV / text: a header line naming the columns (``id``, ``x``, ``y``, ``z``, ``radius`` or
``r`` or ``diameter``; fields separated by commas or whitespace; ``#`` lines are comments)
or, without a header, 3 columns ``x y z``, 4 ``x y z radius`` or 5 ``id x y z radius``.
NPY: a 2-D array with 3, 4 or 5 columns read the same way, or a structured array with
those field names.  CSV and NPY files carry no box.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._particles import Box
from ._readers import (FileFormatError, finite_columns, integer_ids, is_name_row, is_number_row, load_npy,
                       number_lines, number_table, read_lines, split_fields)
from ._validate import InputTypeError

__all__ = ["Snapshot", "read_lammps_dump", "read_lammps_dump_frames", "read_particles", "lammps_box",
           "FileFormatError"]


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


_INT_TOKEN = re.compile(r"[+-]?[0-9]+")


@dataclass(frozen=True)
class _Frame:
    """One frame's header and where its atom lines are (index into the file's lines)."""

    timestep: int | None
    box: Box
    names: list
    first_atom: int
    natoms: int


def _value_line(lines, k: int, item: str, path) -> str:
    """The line after an ``ITEM:`` line that must hold its value."""
    if k + 1 >= len(lines) or not lines[k + 1].strip() or lines[k + 1].lstrip().startswith("ITEM:"):
        raise FileFormatError(path, f"'ITEM: {item}' has no value on the next line", k + 1)
    return lines[k + 1].strip()


def _count(lines, k: int, item: str, path) -> int:
    text = _value_line(lines, k, item, path)
    if not _INT_TOKEN.fullmatch(text) or int(text) < 0:
        raise FileFormatError(path, f"'ITEM: {item}' needs a whole number >= 0, got {text[:40]!r}", k + 2)
    return int(text)


def _box_item(lines, k: int, words, path) -> Box:
    if "abc" in words:
        raise FileFormatError(path, "general triclinic boxes ('BOX BOUNDS abc origin') are not supported; "
                                    "write the dump with the restricted triclinic form", k + 1)
    tilt_form = words[:3] == ["xy", "xz", "yz"]
    flags = words[3:] if tilt_form else words
    if not flags:
        flags = ["pp", "pp", "pp"]  # very old dumps carry no flags
    if k + 4 > len(lines):
        raise FileFormatError(path, "the dump ends inside BOX BOUNDS (3 lines of bounds expected)", k + 1)
    rows = [lines[k + 1 + a].split() for a in range(3)]
    bounds = number_table(rows, [k + 2, k + 3, k + 4], path, "BOX BOUNDS line")
    width = 3 if tilt_form else 2
    if bounds.shape[1] != width:
        form = "'lo_bound hi_bound tilt' (triclinic)" if tilt_form else "'lo hi' (orthogonal box)"
        raise FileFormatError(path, f"BOX BOUNDS lines need {width} numbers each, {form}; got {bounds.shape[1]}",
                              k + 2)
    try:
        return lammps_box(bounds, flags, tilt_form)
    except ValueError as exc:
        raise FileFormatError(path, f"BOX BOUNDS: {exc}", k + 1) from None


def _frames(lines, path) -> list:
    """Every frame of a dump.  A frame is TIMESTEP (optional), NUMBER OF ATOMS and BOX BOUNDS, each
    at most once and in any order, then ATOMS; UNITS and TIME may appear anywhere.  Anything
    else, a repeated item, a missing value or a frame cut short is an error naming the line."""
    frames, k, n = [], 0, len(lines)
    head, head_line = {}, None  # the current frame's items so far, the line it started at
    while k < n:
        line = lines[k].strip()
        if not line:
            k += 1
            continue
        if not line.startswith("ITEM:"):
            raise FileFormatError(path, f"expected an 'ITEM:' line, got {line[:60]!r}", k + 1)
        words = line[5:].split()
        item = " ".join(words)
        if item in ("UNITS", "TIME"):
            value = _value_line(lines, k, item, path)
            if item == "TIME" and not is_number_row([value]):
                raise FileFormatError(path, f"'ITEM: TIME' needs a number, got {value[:40]!r}", k + 2)
            k += 2
            continue
        key = "ATOMS" if words[:1] == ["ATOMS"] else "BOX BOUNDS" if words[:2] == ["BOX", "BOUNDS"] else item
        if key not in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS", "ATOMS"):
            raise FileFormatError(path, f"unknown item {line[:60]!r} (a dump custom file has TIMESTEP, NUMBER OF "
                                        "ATOMS, BOX BOUNDS, ATOMS, UNITS and TIME)", k + 1)
        if key in head:
            raise FileFormatError(path, f"a second 'ITEM: {key}' in the frame that starts at line {head_line}", k + 1)
        if head_line is None:
            head_line = k + 1
        if key == "TIMESTEP":
            head[key] = _count(lines, k, key, path)
            k += 2
        elif key == "NUMBER OF ATOMS":
            head[key] = _count(lines, k, key, path)
            k += 2
        elif key == "BOX BOUNDS":
            head[key] = _box_item(lines, k, words[2:], path)
            k += 4
        else:
            missing = [it for it in ("NUMBER OF ATOMS", "BOX BOUNDS") if it not in head]
            if missing:
                raise FileFormatError(path, f"'ITEM: ATOMS' without 'ITEM: {missing[0]}' before it in its frame",
                                      k + 1)
            names = words[1:]
            if not names:
                raise FileFormatError(path, "'ITEM: ATOMS' names no columns", k + 1)
            dup = [c for c in names if names.count(c) > 1]
            if dup:
                raise FileFormatError(path, f"column {dup[0]!r} is named twice in 'ITEM: ATOMS'", k + 1)
            natoms = head["NUMBER OF ATOMS"]
            have = min(natoms, n - k - 1)
            if have < natoms:
                raise FileFormatError(path, f"the dump ends after {have} of the {natoms} atoms of this frame", k + 1)
            frames.append(_Frame(head.get("TIMESTEP"), head["BOX BOUNDS"], names, k + 1, natoms))
            k += 1 + natoms
            head, head_line = {}, None
    if head:
        raise FileFormatError(path, "the dump ends in a frame without 'ITEM: ATOMS'", head_line)
    return frames


def _frame_index(frame, count: int, path) -> int:
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
        raise InputTypeError(f"frame must be an integer (a frame index; -1 is the last), got {frame!r}")
    if not -count <= frame < count:
        raise FileFormatError(path, f"frame {frame} out of range ({count} frames)")
    return int(frame) % count


def read_lammps_dump(path, *, frame: int = -1) -> Snapshot:
    """Read one frame (default the last) of a LAMMPS text dump.  See the module doc."""
    return _read_dump_lines(read_lines(path), path, frame)


def _read_dump_lines(lines, path, frame) -> Snapshot:
    frames = _frames(lines, path)
    if not frames:
        raise FileFormatError(path, "no 'ITEM: ATOMS' section: not a LAMMPS dump")
    fr = frames[_frame_index(frame, len(frames), path)]
    names = fr.names
    linenos = range(fr.first_atom + 1, fr.first_atom + 1 + fr.natoms)
    data = number_lines(lines[fr.first_atom:fr.first_atom + fr.natoms], fr.first_atom + 1, len(names), path,
                        f"atom line (ATOMS names {len(names)} columns)")
    cols = {name: data[:, c] for c, name in enumerate(names)}
    if "id" in cols:
        ids = integer_ids(cols["id"], path, "atom id", linenos)
    else:
        ids = np.arange(1, fr.natoms + 1, dtype=np.int64)
    order = np.argsort(ids, kind="stable")
    cols = {name: v[order] for name, v in cols.items()}
    ids = ids[order]
    pos = None
    box = fr.box
    for trio, scaled in ((("x", "y", "z"), False), (("xu", "yu", "zu"), False),
                         (("xs", "ys", "zs"), True), (("xsu", "ysu", "zsu"), True)):
        if all(t in cols for t in trio):
            p = np.column_stack([cols[t] for t in trio])
            pos = box.lo + p @ box.matrix.T if scaled else p
            break
    if pos is None:
        raise FileFormatError(path, f"no position columns (x y z, xu yu zu, xs ys zs or xsu ysu zsu) in {names}",
                              fr.first_atom)
    radii = _radii(cols, _DUMP_RADIUS_NAMES, path, [linenos[i] for i in order])
    return Snapshot(np.ascontiguousarray(pos), radii, ids, box, fr.timestep, cols)


def _radii(cols: dict, names, path, linenos) -> np.ndarray | None:
    """The first of the radius columns `names` there is (a diameter halved), >= 0; None without one."""
    for name in names:
        if name in cols:
            v = cols[name]
            neg = np.flatnonzero(v < 0)
            if neg.size:
                i = int(neg[0])
                raise FileFormatError(path, f"negative {name} {v[i]!r}", None if linenos is None else linenos[i])
            return np.ascontiguousarray(v * (0.5 if name in ("diameter", "d") else 1.0))
    return None


#: Radius columns of a CSV/NPY table, in the order they are looked for ("diameter" and "d"
#: are halved); a dump's are only "radius" and "diameter", LAMMPS's names.
_RADIUS_NAMES = ("radius", "r", "diameter", "d")
_DUMP_RADIUS_NAMES = ("radius", "diameter")
_HEADER_WORDS = ("id", "x", "y", "z", *_RADIUS_NAMES, "type")


def _from_table(data: np.ndarray, names, path, linenos=None) -> Snapshot:
    """A Snapshot from a finite table and its column names (``linenos[i]``: row i's line, if any)."""
    names = [str(n).strip().lower() for n in names]
    if len(names) != data.shape[1]:
        raise FileFormatError(path, f"{len(names)} column names ({' '.join(names)}) for {data.shape[1]} columns")
    dup = [c for c in names if names.count(c) > 1]
    if dup:
        raise FileFormatError(path, f"column {dup[0]!r} is named twice")
    if data.shape[0] == 0:
        raise FileFormatError(path, "no particles")
    cols = {n: data[:, k] for k, n in enumerate(names)}
    missing = [c for c in ("x", "y", "z") if c not in cols]
    if missing:
        raise FileFormatError(path, f"no column {missing[0]!r} (columns: {names})")
    pos = np.column_stack([cols["x"], cols["y"], cols["z"]])
    radii = _radii(cols, _RADIUS_NAMES, path, linenos)
    if "id" in cols:
        ids = integer_ids(cols["id"], path, "id", linenos)
    else:
        ids = np.arange(1, len(pos) + 1, dtype=np.int64)
    return Snapshot(np.ascontiguousarray(pos), radii, ids, None, None, cols)


_DEFAULT_NAMES = {3: ("x", "y", "z"), 4: ("x", "y", "z", "radius"), 5: ("id", "x", "y", "z", "radius")}


def _default_names(ncol, path):
    try:
        return _DEFAULT_NAMES[ncol]
    except KeyError:
        raise FileFormatError(path, f"{ncol} columns without a header; expected 3 (x y z), 4 (x y z radius) or "
                                    "5 (id x y z radius), or a header line naming them") from None


def _read_csv_lines(lines, path) -> Snapshot:
    header = None
    rows, linenos = [], []
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            words = line.lstrip("#").replace(",", " ").split()
            if header is None and not rows and words and all(w.lower() in _HEADER_WORDS for w in words):
                header = words
            continue
        fields = split_fields(line, path, lineno)
        if header is None and not rows and is_name_row(fields):
            header = fields  # a header line without '#'
            continue
        rows.append(fields)
        linenos.append(lineno)
    if not rows:
        raise FileFormatError(path, "no particles (no rows of numbers)")
    data = number_table(rows, linenos, path)
    return _from_table(data, header if header is not None else _default_names(data.shape[1], path), path, linenos)


def _read_npy(path) -> Snapshot:
    arr = load_npy(path)
    if arr.dtype.names:
        if arr.ndim != 1:
            raise FileFormatError(path, f"expected a 1-D structured array (one record per particle), got shape "
                                        f"{arr.shape}")
        names = list(arr.dtype.names)
        data = np.column_stack([np.asarray(arr[n], dtype=np.float64) for n in names]) if len(arr) else \
            np.zeros((0, len(names)))
    else:
        if arr.ndim != 2:
            raise FileFormatError(path, f"expected a 2-D array (N, 3..5), got shape {arr.shape}")
        names = _default_names(arr.shape[1], path)
        data = np.asarray(arr, dtype=np.float64)
    finite_columns(data, names, path)
    return _from_table(data, names, path)


def read_particles(path, *, frame: int = -1) -> Snapshot:
    """Particles from a LAMMPS dump (recognised by its 'ITEM:' first line), a ``.npy``
    file or a CSV/text table.

    Raises
    ------
    FileFormatError
        (a ValueError) naming the file, and the line where one is at fault, for anything
        the file does not say plainly: a truncated frame, a wrong count, a missing or
        repeated column, a field that is not a finite number, a repeated id, a bad box.
    OSError
        When the file cannot be read (a directory, no permission).
    """
    p = Path(path)
    if p.suffix.lower() == ".npy":
        return _read_npy(p)
    lines = read_lines(p)
    first = next((line.strip() for line in lines if line.strip()), "")
    if first.startswith("ITEM:"):
        return _read_dump_lines(lines, path, frame)
    return _read_csv_lines(lines, path)


# The words LAMMPS writes for non-finite per-atom values (e.g. the volume of an invalid cell).
_NON_FINITE_WORDS = {"nan": np.nan, "-nan": np.nan, "+nan": np.nan, "inf": np.inf, "+inf": np.inf, "-inf": -np.inf}


def _values_with_non_finite(lines, first_lineno: int, width: int, path) -> np.ndarray:
    """Atom lines as a float table in which nan and inf are values (a per-atom output may be
    NaN or inf by definition); every other field must be a plain finite number."""
    rows = [line.split() for line in lines]
    special = [(i, j, _NON_FINITE_WORDS[f.lower()]) for i, r in enumerate(rows) for j, f in enumerate(r)
               if f.lower() in _NON_FINITE_WORDS]
    for i, j, _ in special:
        rows[i][j] = "0"
    table = number_table(rows, range(first_lineno, first_lineno + len(rows)), path,
                         f"atom line (ATOMS names {width} columns)", width)
    for i, j, value in special:
        table[i, j] = value
    return table


def read_lammps_dump_frames(path) -> list[tuple[int, list[str], np.ndarray]]:
    """Every frame of a LAMMPS text dump, whatever its columns: (timestep, ATOMS column
    names, rows as floats sorted by the ``id`` column when there is one).  For dumps that
    are not particles (no positions needed), e.g. a fix's per-atom outputs, so ``nan`` and
    ``inf`` are read as values.  Raises FileFormatError as `read_particles` does."""
    p = Path(path)
    lines = read_lines(p)
    out = []
    for fr in _frames(lines, p):
        names = list(fr.names)
        data = _values_with_non_finite(lines[fr.first_atom:fr.first_atom + fr.natoms], fr.first_atom + 1,
                                       len(names), p)
        if "id" in names and fr.natoms:
            linenos = range(fr.first_atom + 1, fr.first_atom + 1 + fr.natoms)
            ids = integer_ids(data[:, names.index("id")], p, "atom id", linenos)
            data = data[np.argsort(ids, kind="stable")]
        out.append((fr.timestep, names, data))
    return out
