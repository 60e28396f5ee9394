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
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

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


def _parse_columns(spec) -> tuple[str, ...]:
    cols = tuple(spec.replace(",", " ").split()) if isinstance(spec, str) else tuple(spec)
    if not {"x", "y", "z"} <= set(cols) or any(c not in _KNOWN for c in cols) or len(set(cols)) != len(cols):
        raise ValueError(f"columns must name x, y, z and optionally cell and f, got {' '.join(cols)!r}")
    return cols


def _header_columns(line: str):
    words = line.lstrip("#").replace(",", " ").split()
    if words and all(w.lower() in _KNOWN for w in words):
        return _parse_columns(" ".join(w.lower() for w in words))
    return None


def _resolve_columns(width: int, header, columns, source: str) -> tuple[str, ...]:
    cols = _parse_columns(columns) if columns is not None else header
    if cols is None:
        if width not in _DEFAULT:
            raise ValueError(f"{source}: {width} columns are ambiguous; add a header such as "
                             "'# cell x y z' or '# x y z f', or pass columns=")
        cols = _DEFAULT[width]
    if len(cols) != width:
        raise ValueError(f"{source}: the columns {' '.join(cols)!r} do not match the {width} columns of the data")
    return cols


def _assemble(table: np.ndarray, blocks: np.ndarray, cols, source: str) -> CellFile:
    idx = {c: i for i, c in enumerate(cols)}
    R = np.ascontiguousarray(table[:, [idx["x"], idx["y"], idx["z"]]], dtype=np.float64)
    f = np.ascontiguousarray(table[:, idx["f"]], dtype=np.float64) if "f" in idx else None
    if "cell" in idx:
        ids = table[:, idx["cell"]]
        if not np.all(np.isfinite(ids)) or not np.all(ids == np.round(ids)):
            raise ValueError(f"{source}: the cell column must hold integers")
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
    """
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    if path.suffix == ".npy":
        table = np.load(path, allow_pickle=False)
        if table.ndim != 2 or table.shape[0] == 0:
            raise ValueError(f"{path}: expected a 2-D array with one row per r_k, got shape {table.shape}")
        cols = _resolve_columns(table.shape[1], None, columns, str(path))
        return _assemble(np.asarray(table, dtype=np.float64), np.zeros(len(table), np.int64), cols, str(path))
    rows, blocks, header, block, width = [], [], None, 0, None
    for lineno, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.strip()
        if not line:
            if rows and blocks[-1] == block:
                block += 1
            continue
        if line.startswith("#"):
            if not rows and header is None:
                header = _header_columns(line)
            continue
        if not rows and header is None and _header_columns(line) is not None:
            header = _header_columns(line)  # a CSV header without '#'
            continue
        fields = line.replace(",", " ").split()
        try:
            values = [float(v) for v in fields]
        except ValueError:
            raise ValueError(f"{path}, line {lineno}: not a row of numbers: {raw!r}") from None
        if width is None:
            width = len(values)
        elif len(values) != width:
            raise ValueError(f"{path}, line {lineno}: {len(values)} columns, expected {width}")
        rows.append(values)
        blocks.append(block)
    if not rows:
        raise ValueError(f"{path}: no rows found")
    cols = _resolve_columns(width, header, columns, str(path))
    return _assemble(np.array(rows, dtype=np.float64), np.array(blocks, np.int64), cols, str(path))
