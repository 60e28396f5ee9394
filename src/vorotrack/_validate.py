"""Input validation at the entry points: every error names the argument, and the cell and
row where there is one.

Numbers are taken only as what they are: a float array must hold real numbers (integers
or floats of any width and byte order, any memory layout), never complex values (whose
imaginary part numpy would drop), bools, strings or objects (which numpy would convert);
an id must be an integer within int64, never a float that would be truncated.
"""
from __future__ import annotations

import operator

import numpy as np

from . import _core

MAX_ROWS: int = int(_core.MAX_ROWS)
_INT64 = np.iinfo(np.int64)
#: dtype kinds accepted as real numbers: signed and unsigned integers, floats.
_REAL_KINDS = "iuf"


class InputTypeError(TypeError, ValueError):
    """An argument of the wrong type (complex, bool, str, object, a float where an integer is
    needed).  Both a TypeError and, for callers that catch bad input as ValueError, a
    ValueError."""


def _array(x, name: str) -> np.ndarray:
    try:
        return np.asarray(x)
    except (TypeError, ValueError) as exc:  # ragged nesting, unconvertible objects
        raise InputTypeError(f"{name} must be a numeric array: {exc}") from None


def as_real_array(x, name: str, dtype=np.float64) -> np.ndarray:
    """x as a C-contiguous native-endian array of `dtype`, if it holds real numbers; else
    InputTypeError naming `name`."""
    arr = _array(x, name)
    if arr.dtype.kind not in _REAL_KINDS:
        raise InputTypeError(f"{name} must hold real numbers (integers or floats), got dtype {arr.dtype}")
    return np.ascontiguousarray(arr, dtype=dtype)


def as_real(x, name: str) -> float:
    """A real scalar (int, float or a numpy one; not bool, complex or str) as a float."""
    if isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{name} must be a real number, got {x!r}")
    try:
        return float(x)
    except OverflowError:  # an int beyond the float range
        raise ValueError(f"{name} is too large for a float64: {x!r}") from None


def as_int64(x, name: str) -> int:
    """An integer (int or numpy integer; not bool or float) within int64."""
    if isinstance(x, (bool, np.bool_)):
        raise InputTypeError(f"{name} must be an integer, got {x!r}")
    try:
        v = operator.index(x)
    except TypeError:
        raise InputTypeError(f"{name} must be an integer, got {x!r}") from None
    if not _INT64.min <= v <= _INT64.max:
        raise ValueError(f"{name} must fit in a signed 64-bit integer, got {v}")
    return v


def as_int64_array(x, name: str) -> np.ndarray:
    """x as a C-contiguous int64 array of integers (integer dtype, values within int64)."""
    arr = _array(x, name)
    if arr.dtype == object and arr.size and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                                                for v in arr.flat):
        # Python ints: numpy makes an object array of them when one is beyond (u)int64.
        big = [int(v) for v in arr.flat if not _INT64.min <= int(v) <= _INT64.max]
        if big:
            raise ValueError(f"{name} must fit in signed 64-bit integers, got {big[0]}")
        return np.ascontiguousarray(arr.astype(np.int64))
    if arr.size and arr.dtype.kind not in "iu":
        raise InputTypeError(f"{name} must be integers, got dtype {arr.dtype}")
    if arr.dtype.kind == "u" and arr.size and int(arr.max()) > _INT64.max:
        raise ValueError(f"{name} must fit in signed 64-bit integers, got {int(arr.max())}")
    return np.ascontiguousarray(arr, dtype=np.int64)


def _cell_of(row: int, offsets: np.ndarray | None) -> tuple[int, int]:
    """(cell, row within the cell) of a stacked row index."""
    if offsets is None:
        return 0, row
    cell = int(np.searchsorted(offsets, row, side="right") - 1)
    return cell, row - int(offsets[cell])


def as_rows(R, offsets: np.ndarray | None = None, name: str = "R", finite: bool = True) -> np.ndarray:
    """R as a C-contiguous float64 (n, 3) array with finite values, or ValueError.  With
    finite=False the values are not tested here: for a caller whose C++ core tests every
    value anyway and names the cell and row (non_finite_error)."""
    arr = as_real_array(R, name)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {arr.shape}")
    if finite and not np.isfinite(arr).all():  # one pass on the common path; the row only on failure
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        cell, row = _cell_of(bad, offsets)
        raise ValueError(f"cell {cell}, row {row}: non-finite value in {name}: {arr[bad].tolist()}")
    return arr


def as_offsets_f(f, n: int, offsets: np.ndarray | None, finite: bool = True) -> np.ndarray | None:
    """f as a finite float64 (n,) array, None for tied f, or ValueError (finite=False: as in
    as_rows)."""
    if f is None:
        return None
    arr = as_real_array(f, "f")
    if arr.shape != (n,):
        raise ValueError(f"f must have shape ({n},) (one value per row of R), got {arr.shape}")
    if finite and not np.isfinite(arr).all():
        bad = int(np.flatnonzero(~np.isfinite(arr))[0])
        cell, row = _cell_of(bad, offsets)
        raise ValueError(f"cell {cell}, row {row}: non-finite value in f: {arr[bad]}")
    return arr


def non_finite_error(R: np.ndarray, f: np.ndarray | None, offsets: np.ndarray, cell: int, row: int) -> ValueError:
    """The error for row `row` of cell `cell` found non-finite by the core (in R, else in f),
    worded as as_rows and as_offsets_f word it."""
    k = int(offsets[cell]) + row
    if f is None or not np.isfinite(R[k]).all():
        return ValueError(f"cell {cell}, row {row}: non-finite value in R: {R[k].tolist()}")
    return ValueError(f"cell {cell}, row {row}: non-finite value in f: {f[k]}")


def offset_integers(offsets) -> np.ndarray:
    """offsets as a 1-D int64 array of m + 1 >= 1 integers (whole floats are taken too)."""
    arr = _array(offsets, "offsets")
    if arr.ndim != 1 or arr.size < 1:
        raise ValueError(f"offsets must be a 1-D array of m + 1 integers, got shape {arr.shape}")
    if arr.dtype.kind == "f":  # beyond 2**53 a float is not an exact count
        if not (np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)) and np.all(np.abs(arr) <= 2.0**53)):
            raise InputTypeError(f"offsets must be integers, got dtype {arr.dtype} with non-integer values")
        arr = arr.astype(np.int64)
    return as_int64_array(arr, "offsets")


def as_csr_offsets(offsets, n_rows: int) -> np.ndarray:
    """CSR offsets as int64 (m + 1,): start at 0, non-decreasing, end at n_rows."""
    arr = offset_integers(offsets)
    if arr[0] != 0:
        raise ValueError(f"offsets must start at 0, got offsets[0] = {arr[0]}")
    steps = np.diff(arr)
    # Two reductions on the common path; the offending cell is searched for only on failure.
    lowest, highest = (int(steps.min()), int(steps.max())) if steps.size else (0, 0)
    if lowest < 0:
        c = int(np.flatnonzero(steps < 0)[0])
        raise ValueError(f"offsets must be non-decreasing: cell {c} has offsets[{c}] = {arr[c]} > offsets[{c + 1}] = {arr[c + 1]}")
    if arr[-1] != n_rows:
        raise ValueError(f"offsets must end at len(R) = {n_rows}, got offsets[-1] = {arr[-1]}")
    if highest > MAX_ROWS:
        big = np.flatnonzero(steps > MAX_ROWS)
        c = int(big[0])
        raise ValueError(f"cell {c}, row {MAX_ROWS}: the cell has {steps[c]} rows; at most {MAX_ROWS} rows per cell are supported")
    return arr
