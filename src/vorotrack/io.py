"""Reading cells from files.

A cell file holds rows r_k (the vectors themselves, not neighbour positions), one per
line, as text/CSV or as a 2-D ``.npy`` array.  Columns:

* ``x y z`` — one cell per block, blocks separated by blank lines;
* ``cell x y z`` — a cell-id first column (rows of a cell need not be adjacent; cells
  are reported in order of first appearance);
* an optional last column ``f`` gives general offsets f_k (default tied, f_k = |r_k|^2).

Three columns mean ``x y z`` and five ``cell x y z f``; four are ambiguous, so they need
a header line (``# cell x y z`` / ``x,y,z,f``) or ``columns=``.  Lines starting with
``#`` are comments; fields are separated by whitespace or commas.

Reading is strict: every row must have as many fields as the first, each a finite number
in plain decimal notation (``nan``, ``inf``, ``1_0`` are refused), a cell id a whole
number.  Anything else raises :class:`FileFormatError` (a ``ValueError``) naming the file
and line (docs/robustness.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._readers import (MAX_EXACT_INTEGER, FileFormatError, finite_columns, load_npy, number_table, read_lines,
                       split_fields)

__all__ = ["CellFile", "read_cells", "FileFormatError"]

_KNOWN = ("cell", "x", "y", "z", "f")
_DEFAULT = {3: ("x", "y", "z"), 5: ("cell", "x", "y", "z", "f")}


@dataclass(frozen=True)
class CellFile:
    """Cells read from a file: stacked rows R (N, 3), CSR offsets (m + 1,), optional f (N,),
    and the cell labels (m,) as written in the file (block numbers for blank-line files)."""

    R: np.ndarray
    offsets: np.ndarray
    f: np.ndarray | None
    labels: list


def _parse_columns(spec, source=None) -> tuple[str, ...]:
    try:
        cols = tuple(spec.replace(",", " ").split()) if isinstance(spec, str) else tuple(spec)
    except TypeError:
        raise ValueError(f"columns must be a string such as 'cell x y z' or a sequence of names, "
                         f"got {spec!r}") from None
    if not {"x", "y", "z"} <= set(cols) or any(c not in _KNOWN for c in cols) or len(set(cols)) != len(cols):
        message = f"columns must name x, y, z and optionally cell and f, each once, got {' '.join(map(str, cols))!r}"
        raise ValueError(message) if source is None else FileFormatError(source, message)
    return cols


def _header_columns(line: str, path, lineno: int):
    words = line.lstrip("#").replace(",", " ").split()
    if words and all(w.lower() in _KNOWN for w in words):
        try:
            return _parse_columns(" ".join(w.lower() for w in words))
        except ValueError as exc:
            raise FileFormatError(path, f"header: {exc}", lineno) from None
    return None


def _resolve_columns(width: int, header, columns, source) -> tuple[str, ...]:
    cols = _parse_columns(columns) if columns is not None else header
    if cols is None:
        if width not in _DEFAULT:
            raise FileFormatError(source, f"{width} columns are ambiguous; add a header such as "
                                          "'# cell x y z' or '# x y z f', or pass columns=")
        cols = _DEFAULT[width]
    if len(cols) != width:
        raise FileFormatError(source, f"the columns {' '.join(cols)!r} do not match the {width} columns of the data")
    return cols


def _assemble(table: np.ndarray, blocks: np.ndarray, cols, source, linenos=None) -> CellFile:
    idx = {c: i for i, c in enumerate(cols)}
    R = np.ascontiguousarray(table[:, [idx["x"], idx["y"], idx["z"]]], dtype=np.float64)
    f = np.ascontiguousarray(table[:, idx["f"]], dtype=np.float64) if "f" in idx else None
    if "cell" in idx:
        ids = table[:, idx["cell"]]
        bad = np.flatnonzero((ids != np.round(ids)) | (np.abs(ids) > MAX_EXACT_INTEGER))
        if bad.size:
            i = int(bad[0])
            raise FileFormatError(source, f"the cell column must hold integers (at most 2**53 in magnitude), got "
                                          f"{ids[i]!r}", None if linenos is None else linenos[i])
        ids = ids.astype(np.int64)
    else:
        ids = blocks
    labels, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # cells in order of first appearance
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    cell_of_row = rank[inverse.ravel()]
    perm = np.argsort(cell_of_row, kind="stable")
    counts = np.bincount(cell_of_row, minlength=len(labels))
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    return CellFile(R[perm], offsets, None if f is None else f[perm],
                    [int(labels[o]) for o in order])


def read_cells(path, columns=None) -> CellFile:
    """Read cells from a text/CSV file or a ``.npy`` array (see the module docstring).

    Parameters
    ----------
    path : str or Path
    columns : str or sequence of str, optional
        Column names, e.g. ``"cell x y z"``; default from the header or the width.

    Raises
    ------
    FileFormatError
        (a ValueError) naming the file, and the line where one is at fault: a field that is
        not a finite number, rows of different widths, ambiguous or repeated columns, a
        non-integer cell id, a damaged ``.npy`` file.
    OSError
        When the file cannot be read (a directory, no permission).
    """
    if columns is not None:
        _parse_columns(columns)  # a bad option is named as such, before the file is read
    path = Path(path)
    if path.suffix.lower() == ".npy":
        table = load_npy(path)
        if table.dtype.names or table.ndim != 2 or table.shape[0] == 0:
            raise FileFormatError(path, f"expected a plain 2-D array with one row per r_k, got shape {table.shape}"
                                        f"{' (a structured array)' if table.dtype.names else ''}")
        cols = _resolve_columns(table.shape[1], None, columns, path)
        table = np.asarray(table, dtype=np.float64)
        finite_columns(table, cols, path)
        return _assemble(table, np.zeros(len(table), np.int64), cols, path)
    rows, linenos, blocks, header, block = [], [], [], None, 0
    for lineno, raw in enumerate(read_lines(path), start=1):
        line = raw.strip()
        if not line:
            if rows and blocks[-1] == block:
                block += 1
            continue
        if line.startswith("#"):
            if not rows and header is None:
                header = _header_columns(line, path, lineno)
            continue
        if not rows and header is None:
            header = _header_columns(line, path, lineno)  # a CSV header without '#'
            if header is not None:
                continue
        rows.append(split_fields(line, path, lineno))
        linenos.append(lineno)
        blocks.append(block)
    if not rows:
        raise FileFormatError(path, "no rows found")
    table = number_table(rows, linenos, path)
    cols = _resolve_columns(table.shape[1], header, columns, path)
    return _assemble(table, np.array(blocks, np.int64), cols, path, linenos)
