"""Exact volume, face areas, centroids and gradients of cells P = {x : R x <= f}.

A cell is given by n rows r_k (an (n, 3) array R, in length units) and offsets f_k
(area units; by default tied, f_k = |r_k|^2, which is the bisector of a neighbour at
2 r_k).  SPEC (E1), (E2).  Many cells are passed stacked, with CSR offsets: cell c owns
rows offsets[c] .. offsets[c+1] - 1.
"""
from __future__ import annotations

from collections.abc import Sequence

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._names import ENGINES, STATUS_NAMES, TOLERANCES
from ._validate import InputTypeError, as_csr_offsets, as_int64, as_offsets_f, as_rows, non_finite_error

_STATUS_NAME_ARRAY = np.array(STATUS_NAMES)  # a numpy str array: names of m cells by one take()
_NON_FINITE = STATUS_NAMES.index("non_finite")
#: The per-row outputs of cell_geometries, in the core's order; ``outputs=`` picks a subset.
ROW_OUTPUTS = ("face_areas", "face_centroids", "gradient", "gradient_R", "gradient_f")
_ROW_SHAPES = {"face_areas": (), "face_centroids": (3,), "gradient": (3,), "gradient_R": (3,), "gradient_f": ()}
#: The core's one geometric tolerance (relative zero tests, SPEC §3.8).
TOLERANCE: float = float(TOLERANCES["tolerance"])


def _engine_code(engine: str) -> int:
    try:
        return ENGINES[engine]
    except (KeyError, TypeError):
        raise ValueError(f"engine must be one of {sorted(ENGINES)}, got {engine!r}") from None


#: More worker threads than this are refused (each is an OS thread; the work is split per cell).
MAX_THREADS = 1024


def _threads(threads) -> int:
    if threads is None:
        return 0
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)):
        raise InputTypeError(f"threads must be a positive integer or None (all cores), got {threads!r}")
    if not 1 <= threads <= MAX_THREADS:
        raise ValueError(f"threads must be a positive integer (at most {MAX_THREADS}) or None (all cores), "
                         f"got {threads!r}")
    return int(threads)


@dataclass(frozen=True)
class CellGeometry:
    """Geometry of one cell.

    Attributes
    ----------
    volume : float
        Cell volume (length^3); ``inf`` if unbounded, 0 if empty.
    face_areas : ndarray, shape (n,)
        Area A_k of the face on row k (length^2); 0 for rows that are not faces.
    face_centroids : ndarray, shape (n, 3)
        Centroid c_k of face k (length); zeros for rows that are not faces.
    gradient : ndarray, shape (n, 3)
        G = dV/dR for tied f, G_k = (A_k/|r_k|)(2 r_k - c_k) (length^2), SPEC (E20);
        for general f, G^R + 2 diag(G^f) R, SPEC (E21).
    gradient_R : ndarray, shape (n, 3)
        dV/dR at fixed f (length^2), SPEC (E21).
    gradient_f : ndarray, shape (n,)
        dV/df at fixed R (length), SPEC (E21).
    status : str
        "bounded", "unbounded" or "empty".
    n_faces : int
        Number of rows with a face of non-zero area (0 unless bounded).

    For an unbounded cell every per-row array is NaN; for an empty cell, zeros.
    """

    volume: float
    face_areas: np.ndarray
    face_centroids: np.ndarray
    gradient: np.ndarray
    gradient_R: np.ndarray
    gradient_f: np.ndarray
    status: str
    n_faces: int


@dataclass(frozen=True)
class CellGeometries:
    """Geometry of m stacked cells (N rows in all); cell c owns rows offsets[c]:offsets[c+1].

    Attributes
    ----------
    volumes : ndarray, shape (m,)
    status : ndarray of str, shape (m,)
    n_faces : ndarray of int, shape (m,)
    offsets : ndarray of int64, shape (m + 1,)
    face_areas : ndarray, shape (N,)
    face_centroids, gradient, gradient_R : ndarray, shape (N, 3)
    gradient_f : ndarray, shape (N,)

    Units and conventions as in :class:`CellGeometry`.  A per-row output left out by
    ``cell_geometries(..., outputs=...)`` is None (here and in ``cell(c)``).
    """

    volumes: np.ndarray
    status: np.ndarray
    n_faces: np.ndarray
    offsets: np.ndarray
    face_areas: np.ndarray | None
    face_centroids: np.ndarray | None
    gradient: np.ndarray | None
    gradient_R: np.ndarray | None
    gradient_f: np.ndarray | None

    def __len__(self) -> int:
        return len(self.volumes)

    def cell(self, c: int) -> CellGeometry:
        """The geometry of cell c alone; c indexes like a Python sequence (-1 is the last cell)."""
        m = len(self.volumes)
        c = as_int64(c, "c (the cell index)")
        if not -m <= c < m:
            raise IndexError(f"cell index {c} out of range for {m} cells")
        c %= m
        a, b = int(self.offsets[c]), int(self.offsets[c + 1])
        rows = (None if x is None else x[a:b] for x in (self.face_areas, self.face_centroids, self.gradient,
                                                         self.gradient_R, self.gradient_f))
        return CellGeometry(float(self.volumes[c]), *rows, str(self.status[c]), int(self.n_faces[c]))


def _row_outputs(outputs) -> tuple:
    """The per-row outputs asked for (None: all of them), as a tuple of flags in ROW_OUTPUTS order."""
    if outputs is None:
        return (True,) * len(ROW_OUTPUTS)
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        names = list(outputs)
    except TypeError:
        raise InputTypeError(f"outputs must be None or a sequence of names from {ROW_OUTPUTS}, got {outputs!r}") from None
    for name in names:
        if not isinstance(name, str) or name not in _ROW_SHAPES:
            raise ValueError(f"outputs: unknown output {name!r}; choose from {ROW_OUTPUTS}")
    return tuple(name in names for name in ROW_OUTPUTS)


def _run(R, offsets, f, engine, threads, with_faces):
    """Validate, allocate, call the core once; returns the raw arrays.  with_faces: False
    (none), True (all per-row outputs) or a tuple of flags in ROW_OUTPUTS order; the
    per-row arrays not asked for are None and are not computed.

    R and f are tested for non-finite values by the core (every engine tests every row
    before it computes), not by a second pass here: it reports the first such cell and its
    row, and the error is worded here."""
    code, n_threads = _engine_code(engine), _threads(threads)
    R = as_rows(R, finite=False)
    # A single cell is the batch [0, n]: the capacity check there names cell 0 and its row.
    offs = as_csr_offsets(np.array([0, len(R)]) if offsets is None else offsets, len(R))
    f = as_offsets_f(f, len(R), offs, finite=False)
    m, N = len(offs) - 1, len(R)
    volumes = np.empty(m)
    status = np.empty(m, dtype=np.int32)
    n_faces = np.empty(m, dtype=np.int32)
    bad_row = np.empty(m, dtype=np.int32)
    wanted = (with_faces,) * len(ROW_OUTPUTS) if isinstance(with_faces, bool) else with_faces
    faces = tuple(np.empty((N,) + _ROW_SHAPES[name]) if w else None for name, w in zip(ROW_OUTPUTS, wanted))
    bad = _core.compute_cells(R, f, offs, code, n_threads, volumes, status, n_faces, bad_row, *faces)
    if bad >= 0:  # never return garbage
        row = int(bad_row[bad])
        if status[bad] == _NON_FINITE:
            raise non_finite_error(R, f, offs, bad, row)
        raise ValueError(f"cell {bad}, row {row}: {STATUS_NAMES[status[bad]]}")  # validated above: unreachable
    return offs, volumes, status, n_faces, faces


def cell_volume(R: ArrayLike, f: ArrayLike | None = None, *, engine: str = "auto") -> float:
    """Exact volume of the cell {x : R x <= f}.

    Parameters
    ----------
    R : array_like, shape (n, 3)
        Rows r_k (length).  Zero rows are ignored with tied f (coincident centres).
    f : array_like, shape (n,), optional
        Offsets f_k (length^2).  Default: tied, f_k = |r_k|^2.
    engine : {"auto", "lasserre", "clip", "fast"}
        Exact engine: "lasserre" is Lasserre's recursive projection (the reference),
        "clip" incremental plane clipping, "fast" the same clipping filtered (clip's
        polytope, built once in one box; outputs equal clip's to rounding; cells with a
        vertex near a cut plane go to clip); "auto" is fast.  Clip hands the cells it cannot settle (unbounded, empty, flat, huge) to
        Lasserre.

    Returns
    -------
    float
        Volume (length^3); ``inf`` if the cell is unbounded, 0 if it is empty.
    """
    _, volumes, _, _, _ = _run(R, None, f, engine, 1, False)
    return float(volumes[0])


def cell_geometry(R: ArrayLike, f: ArrayLike | None = None, *, engine: str = "auto") -> CellGeometry:
    """Volume, face areas, face centroids and gradients of the cell {x : R x <= f}.

    Parameters as in :func:`cell_volume`.  Returns a :class:`CellGeometry`.
    """
    _, volumes, status, n_faces, faces = _run(R, None, f, engine, 1, True)
    return CellGeometry(float(volumes[0]), *faces, STATUS_NAMES[status[0]], int(n_faces[0]))


def cell_volumes(R: ArrayLike, offsets: ArrayLike, f: ArrayLike | None = None, *, engine: str = "auto",
                 threads: int | None = None) -> np.ndarray:
    """Exact volumes of m cells given as stacked rows with CSR offsets.

    Parameters
    ----------
    R : array_like, shape (N, 3)
        All rows, cell by cell (length).
    offsets : array_like of int, shape (m + 1,)
        Cell c owns rows offsets[c] .. offsets[c+1] - 1; offsets[0] = 0, offsets[m] = N.
    f : array_like, shape (N,), optional
        Offsets f_k (length^2); default tied.
    engine : {"auto", "lasserre", "clip", "fast"}
    threads : int, optional
        Worker threads (default: all cores).  Results do not depend on it.

    Returns
    -------
    ndarray, shape (m,)
        Volumes (length^3); ``inf`` for unbounded cells, 0 for empty ones.
    """
    _, volumes, _, _, _ = _run(R, offsets, f, engine, threads, False)
    return volumes


def cell_geometries(R: ArrayLike, offsets: ArrayLike, f: ArrayLike | None = None, *, engine: str = "auto",
                    threads: int | None = None, outputs: Sequence[str] | None = None) -> CellGeometries:
    """Volumes, face areas, centroids and gradients of m stacked cells (CSR offsets).

    Parameters as in :func:`cell_volumes`, and

    outputs : sequence of str, optional
        The per-row outputs to compute, a subset of ``ROW_OUTPUTS`` ("face_areas",
        "face_centroids", "gradient", "gradient_R", "gradient_f"); default all.  The others
        are neither computed nor allocated: their attributes are None.  ``outputs=()`` gives
        volumes, status and face counts only.

    Returns a :class:`CellGeometries` whose per-row arrays are stacked like R.
    """
    offs, volumes, status, n_faces, faces = _run(R, offsets, f, engine, threads, _row_outputs(outputs))
    names = _STATUS_NAME_ARRAY.take(status)  # take: a third faster than a[status]
    return CellGeometries(volumes, names, n_faces.astype(np.int64), offs, *faces)
