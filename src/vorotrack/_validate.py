"""Input validation at the entry points: every error names the cell and the row."""
from __future__ import annotations

import numpy as np

from . import _core

MAX_ROWS: int = int(_core.MAX_ROWS)


def _cell_of(row: int, offsets: np.ndarray | None) -> tuple[int, int]:
    """(cell, row within the cell) of a stacked row index."""
    if offsets is None:
        return 0, row
    cell = int(np.searchsorted(offsets, row, side="right") - 1)
    return cell, row - int(offsets[cell])


def as_rows(R, offsets: np.ndarray | None = None, name: str = "R") -> np.ndarray:
    """R as a C-contiguous float64 (n, 3) array with finite values, or ValueError."""
    try:
        arr = np.ascontiguousarray(R, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (n, 3): {exc}") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr).all(axis=1))
    if bad.size:
        cell, row = _cell_of(int(bad[0]), offsets)
        raise ValueError(f"cell {cell}, row {row}: non-finite value in {name}: {arr[bad[0]].tolist()}")
    return arr


def as_offsets_f(f, n: int, offsets: np.ndarray | None) -> np.ndarray | None:
    """f as a finite float64 (n,) array, None for tied f, or ValueError."""
    if f is None:
        return None
    try:
        arr = np.ascontiguousarray(f, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"f must be a numeric array of shape ({n},): {exc}") from None
    if arr.shape != (n,):
        raise ValueError(f"f must have shape ({n},) (one value per row of R), got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        cell, row = _cell_of(int(bad[0]), offsets)
        raise ValueError(f"cell {cell}, row {row}: non-finite value in f: {arr[bad[0]]}")
    return arr


def as_csr_offsets(offsets, n_rows: int) -> np.ndarray:
    """CSR offsets as int64 (m + 1,): start at 0, non-decreasing, end at n_rows."""
    arr = np.asarray(offsets)
    if arr.ndim != 1 or arr.size < 1:
        raise ValueError(f"offsets must be a 1-D array of m + 1 integers, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if not (np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr))):
            raise ValueError(f"offsets must be integers, got dtype {arr.dtype}")
    arr = np.ascontiguousarray(arr, dtype=np.int64)
    if arr[0] != 0:
        raise ValueError(f"offsets must start at 0, got offsets[0] = {arr[0]}")
    steps = np.diff(arr)
    dec = np.flatnonzero(steps < 0)
    if dec.size:
        c = int(dec[0])
        raise ValueError(f"offsets must be non-decreasing: cell {c} has offsets[{c}] = {arr[c]} > offsets[{c + 1}] = {arr[c + 1]}")
    if arr[-1] != n_rows:
        raise ValueError(f"offsets must end at len(R) = {n_rows}, got offsets[-1] = {arr[-1]}")
    big = np.flatnonzero(steps > MAX_ROWS)
    if big.size:
        c = int(big[0])
        raise ValueError(f"cell {c}, row {MAX_ROWS}: the cell has {steps[c]} rows; at most {MAX_ROWS} rows per cell are supported")
    return arr
