"""Linearised volume tracking: V ~ V0 + G0 : (R - R0) between exact updates (SPEC §5)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _cells, _core
from ._cells import _engine_code, _threads
# EVALUATIONS names the per-cell codes VolumeTracker.step returns; MODES and RULES (when an
# unchanged cell is updated exactly, see VolumeTracker) code the tracker's options.
from ._names import EVALUATIONS, TRACK_MODES as MODES, UPDATE_RULES as RULES
from ._validate import MAX_ROWS, as_csr_offsets, as_int64, as_int64_array, as_real, as_real_array


#: The paper rule's default threshold, eps = 0.1 % of r0 (the paper's finer setting).
DEFAULT_EPSILON = 1e-3
#: The tolerance the core is given when the rule does not use it (a valid value in (0, 1)).
DEFAULT_TOL = 1e-5


@dataclass(frozen=True)
class UpdateErrors:
    """The exact and approximate volume just before each threshold update (SPEC E35).

    Attributes (all shape (u,)): ``step`` (step label), ``cell_id``, ``V0`` (volume at the
    previous exact update), ``V_exact``, ``V_approx``; and derived ``epsilon`` = relative
    volume error (V_approx - V)/V and ``epsilon_delta`` = (dV_approx - dV)/dV.
    """

    step: np.ndarray
    cell_id: np.ndarray
    V0: np.ndarray
    V_exact: np.ndarray
    V_approx: np.ndarray

    def __len__(self) -> int:
        return len(self.step)

    @property
    def epsilon(self) -> np.ndarray:
        return (self.V_approx - self.V_exact) / self.V_exact

    @property
    def epsilon_delta(self) -> np.ndarray:
        dV = self.V_exact - self.V0
        with np.errstate(divide="ignore", invalid="ignore"):
            return ((self.V_approx - self.V0) - dV) / dV


def _r0_value(r0) -> float:
    r = as_real(r0, "r0")
    if not np.isfinite(r) or r <= 0:
        raise ValueError(f"r0 must be a positive finite length, got {r0!r}")
    return r


def _choice(value, options: dict, name: str):
    """The code of `value`, one of the string keys of `options`, or ValueError naming `name`."""
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {', '.join(repr(k) for k in options)}, got {value!r}")
    return options[value]


def _name_of(options: dict, code: float, name: str) -> str:
    """The key of `options` whose code a save holds, or ValueError naming `name`."""
    for key, value in options.items():
        if code == value:
            return key
    raise ValueError(f"not a valid saved tracker: the {name} code {float(code)!r} is not one of "
                     f"{sorted(options.values())}")


def _saved_parameters(saved: np.ndarray) -> tuple:
    """(mode, engine, rule) of a save (the layout of VolumeTracker::save in tracker.hpp;
    format 2, of the paper-rule-only tracker, has no rule and tol), decoded before anything
    is replaced; the C++ side checks everything else."""
    if len(saved) < 8 or saved[1] not in (2.0, 3.0, 4.0):
        raise ValueError("not a valid saved tracker: too short, or not format 2, 3 or 4")
    mode = _name_of(MODES, saved[4], "mode")
    engine = _name_of(_cells.ENGINES, saved[5], "engine")
    rule = _name_of(RULES, saved[6], "rule") if saved[1] >= 3 else "paper"
    return mode, engine, rule


def rule_parameters(rule, epsilon, tol) -> tuple:
    """(rule code, epsilon, tol) of an update rule and its parameter: the paper rule takes
    epsilon (default 1e-3), the tolerance rule tol (required, 0 < tol < 1); the other
    rule's parameter is a ValueError.  The unused one gets the core's default."""
    rule_code = _choice(rule, RULES, "rule")
    if rule == "paper":
        if tol is not None:
            raise ValueError("tol is the tolerance rule's parameter: pass rule='tolerance' "
                             "(the paper rule takes epsilon)")
        eps = DEFAULT_EPSILON if epsilon is None else as_real(epsilon, "epsilon")
        if not np.isfinite(eps) or eps <= 0:
            raise ValueError(f"epsilon must be a positive finite number, got {epsilon!r}")
        tol_value = DEFAULT_TOL  # unused by the rule
    else:
        if epsilon is not None:
            raise ValueError("epsilon is the paper rule's parameter; the tolerance rule takes tol")
        if tol is None:
            raise ValueError("rule='tolerance' needs tol, the target relative volume error (e.g. 1e-5)")
        tol_value = as_real(tol, "tol")
        if not (np.isfinite(tol_value) and 0 < tol_value < 1):
            raise ValueError(f"tol must be a relative volume error in (0, 1), got {tol!r}")
        eps = DEFAULT_EPSILON  # unused by the rule
    return rule_code, eps, tol_value


def _untied_inputs(f, untied, rows: int, m: int):
    """The step's offsets (N,) and per-cell untied flags (m,) as the core takes them, or None."""
    if f is None:
        if untied is not None:
            raise ValueError("untied cells need their offsets: pass f (one per row of R)")
        return None, None
    fs = as_real_array(f, "f")  # non-finite offsets are allowed: they make their cell invalid
    if fs.shape != (rows,):
        raise ValueError(f"f must have shape ({rows},) (one per row of R), got {fs.shape}")
    if untied is None:
        return fs, None
    flags = np.asarray(untied)
    if flags.dtype != np.bool_:
        raise ValueError(f"untied must be booleans (one per cell), got dtype {flags.dtype}")
    if flags.shape != (m,):
        raise ValueError(f"untied must be {m} booleans (one per cell), got shape {flags.shape}")
    return fs, np.ascontiguousarray(flags, dtype=np.uint8)


class VolumeTracker:
    """Tracked cell volumes: exact at updates, V0 + G0 : (R - R0) in between.

    A cell is updated exactly (SPEC §5) when it is new, when its set of contact keys
    changed (rows are matched by key: a reordering is not a change), or when its rows
    moved past the rule's threshold; otherwise the step returns V0 + G0 : (R - R0)
    (SPEC E33).  Rows are tied (f_k = |r_k|^2) unless :meth:`step` is given offsets ``f``:
    an untied cell {x : R x <= f} (SPEC §3.6, E48: a wall through the centre, a radical row
    with lambda <= 0) is tracked in (R, f), V0 + G^R0 : (R - R0) + G^f0 . (f - f0) with
    G^R = dV/dR at fixed f and G^f = dV/df = A_k / |r_k| (SPEC E21); each row's plane shift
    at fixed normal, |f - f0|_k / |r0_k|, counts beside |R - R0| in the threshold.

    An open (unbounded) cell keeps, from its exact update, a recession direction u with
    r_k . u < 0 for every row; while every row keeps r_k . u <= 0 (untied: and f_k >= 0,
    the centre inside) the cell is open for certain and is not recomputed, however far its
    rows move.  An open cell whose rows leave no such direction with a margin (a slab, a
    prism open along a line) is recomputed once its rows pass the threshold.

    Two rules set the threshold:

    * ``rule="paper"`` (default): max_kl |R - R0|_kl > epsilon * r0 (SPEC E34).
    * ``rule="tolerance"``: ||R - R0||_F > Delta, a per-cell threshold that keeps the
      relative volume error |eps_V| (SPEC E35) near ``tol``.  Delta starts at
      r0 * sqrt(tol) (new cell, contact change); at each threshold update it becomes
      d * clip(sqrt(tol / e), 0.2, 2), with d = ||R1 - R0||_F and the error estimate
      e = d ||G1 - G0||_F / (2 V1); at most 0.1 r0.  A cell is also updated when the
      predicted relative volume change |G0 : (R - R0)| / V0 passes 2 sqrt(tol) (which
      holds loose, nearly open cells near tol).  See docs/update-rules.md.

    Parameters
    ----------
    epsilon : float, optional
        Threshold of the paper rule (dimensionless), default 1e-3.  Not used by the
        tolerance rule (giving both is an error).
    r0 : float
        Length scale of the threshold (e.g. the particle radius); per-cell values can be
        passed to :meth:`step`.
    mode : {"approx", "exact"}
        "approx" tracks with the rule; "exact" computes every cell exactly at every step.
    engine : {"auto", "lasserre", "clip"}
        Exact engine used at updates.
    rule : {"paper", "tolerance"}
        When an unchanged cell is updated exactly (above).
    tol : float, optional
        Target relative volume error of the tolerance rule, 0 < tol < 1 (e.g. 1e-5);
        required with ``rule="tolerance"``.
    """

    def __init__(self, epsilon: float | None = None, r0: float = 1.0, mode: str = "approx",
                 engine: str = "auto", rule: str = "paper", tol: float | None = None):
        rule_code, eps, tol_value = rule_parameters(rule, epsilon, tol)
        mode_code = _choice(mode, MODES, "mode")
        r0_value = _r0_value(r0)
        self._t = _core.Tracker(eps, r0_value, mode_code, _engine_code(engine), rule_code, tol_value)
        self.mode, self.engine = mode, engine
        self._set_parameters(eps, r0_value, rule, tol_value)
        self.last_evaluations = np.empty(0, dtype=np.int32)
        self.last_vertex_radius = np.empty(0)
        self.last_update_threshold = np.empty(0)

    def _set_parameters(self, eps: float, r0: float, rule: str, tol: float) -> None:
        self.rule, self.r0 = rule, r0
        self.epsilon = eps if rule == "paper" else None
        self.tol = tol if rule == "tolerance" else None

    def step(self, keys: ArrayLike, R: ArrayLike, offsets: ArrayLike, cell_ids: ArrayLike | None = None, *,
             r0: float | ArrayLike | None = None, threads: int | None = 1, step_number: int | None = None,
             f: ArrayLike | None = None, untied: ArrayLike | None = None) -> np.ndarray:
        """Volumes of m cells at this step.

        Parameters
        ----------
        keys : array_like of int, shape (N,)
            Contact key of each row (a neighbour id, a wall id, ...), unique within a cell.
        R : array_like, shape (N, 3)
            Current rows r_k (length), cell by cell.
        offsets : array_like of int, shape (m + 1,)
            CSR offsets: cell c owns rows offsets[c] .. offsets[c+1] - 1.
        cell_ids : array_like of int, shape (m,), optional
            Ids of the cells (default 0 .. m-1); unseen ids are new cells.
        r0 : array_like, shape (m,), optional
            Per-cell length scale of the threshold (default: the tracker's r0).
        threads : int, optional
            Worker threads (default 1; None = all cores).  Results do not depend on it.
        step_number : int, optional
            Label for the update records (default: the number of steps so far).
        f : array_like, shape (N,), optional
            Offsets of the rows (length^2): the untied cells are {x : R x <= f}.  Default:
            every cell tied (f_k = |r_k|^2).
        untied : array_like of bool, shape (m,), optional
            Which cells are untied (their f is read); the others are tied and their entries
            of ``f`` unused.  Default with ``f``: every cell.  A cell that changes form
            (tied <-> untied) is updated exactly, counted as a contact change.

        Returns
        -------
        ndarray, shape (m,)
            Volumes (length^3); ``inf`` for unbounded cells.  How each cell was evaluated
            is in :attr:`last_evaluations` (codes in :data:`EVALUATIONS`); the largest
            vertex distance |v| of each cell at its last exact update (length; inf if
            unbounded) in :attr:`last_vertex_radius`; each cell's threshold after the step
            (length: epsilon * r0 on max |R - R0| for the paper rule, Delta on
            ||R - R0||_F for the tolerance rule; NaN for an invalid cell) in
            :attr:`last_update_threshold`.

        Raises
        ------
        ValueError
            Naming the cell and row, for bad offsets, keys of the wrong length, non-finite
            rows or a key repeated within a cell.  The valid cells of the step are still
            updated; an invalid cell loses its reference state, so its next valid step is
            an exact update (counted as ``new_cell``).
        """
        R = as_real_array(R, "R")  # non-finite rows are allowed: they make their cell invalid
        if R.ndim != 2 or R.shape[1] != 3:
            raise ValueError(f"R must have shape (N, 3), got {R.shape}")
        offs = as_csr_offsets(offsets, len(R))
        keys = as_int64_array(keys, "keys")
        if keys.shape != (len(R),):
            raise ValueError(f"keys must have shape ({len(R)},) (one per row of R), got {keys.shape}")
        m = len(offs) - 1
        ids = None
        if cell_ids is not None:
            ids = as_int64_array(cell_ids, "cell_ids")
            if ids.shape != (m,):
                raise ValueError(f"cell_ids must be {m} integers (one per cell), got shape {ids.shape}")
            if len(np.unique(ids)) != m:
                raise ValueError("cell_ids must be unique within a step")
        label = -1
        if step_number is not None:
            label = as_int64(step_number, "step_number")
            if label < 0:
                raise ValueError(f"step_number must be >= 0, got {label}")
        r0s = None
        if r0 is not None:
            r0s = as_real_array(r0, "r0")
            try:
                r0s = np.ascontiguousarray(np.broadcast_to(r0s, (m,)))
            except ValueError:
                raise ValueError(f"r0 must be one number or {m} (one per cell), got shape {r0s.shape}") from None
            bad = np.flatnonzero(~(np.isfinite(r0s) & (r0s > 0)))
            if bad.size:
                raise ValueError(f"cell {bad[0]}: r0 must be positive and finite, got {r0s[bad[0]]}")
        fs, flags = _untied_inputs(f, untied, len(R), m)
        volumes = np.empty(m)
        evaluations = np.empty(m, dtype=np.int32)
        vertex_radius = np.empty(m)
        update_threshold = np.empty(m)
        self._t.step(R, keys, offs, ids, r0s, volumes, evaluations, vertex_radius, update_threshold,
                     _threads(threads), label, fs, flags)
        self.last_evaluations = evaluations
        self.last_vertex_radius = vertex_radius
        self.last_update_threshold = update_threshold
        bad = np.flatnonzero(evaluations < 0)
        if bad.size:
            c = int(bad[0])
            cell_f = None if fs is None or (flags is not None and not flags[c]) else fs
            raise ValueError(self._explain(c, R, keys, offs, cell_f))
        return volumes

    @staticmethod
    def _explain(c: int, R, keys, offs, f=None) -> str:
        a, b = int(offs[c]), int(offs[c + 1])
        rows = np.flatnonzero(~np.isfinite(R[a:b]).all(axis=1))
        if rows.size:
            return f"cell {c}, row {rows[0]}: non-finite value in R: {R[a + rows[0]].tolist()}"
        if f is not None:
            rows = np.flatnonzero(~np.isfinite(f[a:b]))
            if rows.size:
                return f"cell {c}, row {rows[0]}: non-finite offset f: {f[a + rows[0]]}"
        if b - a > MAX_ROWS:
            return f"cell {c}, row {MAX_ROWS}: the cell has {b - a} rows; at most {MAX_ROWS} are supported"
        k = keys[a:b]
        for i in range(len(k)):
            j = np.flatnonzero(k[:i] == k[i])
            if j.size:
                return f"cell {c}, row {i}: contact key {k[i]} repeats row {j[0]}"
        return f"cell {c}: invalid input"

    @property
    def counters(self) -> dict:
        """Exact updates by cause (new_cell, contact_change, threshold, unbounded_reference,
        every_step; exact = their sum), approximate evaluations, unbounded cell-steps, steps."""
        return dict(self._t.counters())

    @property
    def update_errors(self) -> UpdateErrors:
        """Exact vs approximate volume at every threshold update so far."""
        return UpdateErrors(*self._t.records())

    def clear_update_errors(self) -> None:
        """Forget the update records (the tracked state is kept)."""
        self._t.clear_records()

    def __len__(self) -> int:
        return int(self._t.size())

    def __contains__(self, cell_id) -> bool:
        return bool(self._t.contains(as_int64(cell_id, "cell_id")))

    @property
    def cell_ids(self) -> np.ndarray:
        """Ids of the tracked cells."""
        return np.asarray(self._t.cell_ids())

    def remove(self, cell_ids) -> int:
        """Forget cells by id (an integer or integers; unknown ids are ignored); returns the
        number removed."""
        ids = as_int64_array(cell_ids, "cell_ids")
        if ids.ndim > 1:
            raise ValueError(f"cell_ids must be an integer or a 1-D array of them, got shape {ids.shape}")
        return int(self._t.remove(np.ascontiguousarray(ids.reshape(-1))))

    def export_cell(self, cell_id) -> np.ndarray:
        """One cell's reference state as a float64 array (empty if the id is unknown):
        [n, V0, status, vertex radius, threshold, keys (int64 bits) x n, (R0, G0) x n]; an
        untied cell appends (f0, G^f0) x n (and holds G^R0 in place of G0)."""
        return np.asarray(self._t.export_cell(as_int64(cell_id, "cell_id")))

    def import_cell(self, cell_id, state) -> None:
        """Install a state made by :meth:`export_cell` for cell ``cell_id``.

        Raises ValueError (and changes nothing) unless the state is one an exact update could
        have made: its size, status, volume, rows, keys and threshold are all checked."""
        cid = as_int64(cell_id, "cell_id")
        state = as_real_array(state, "state")
        if state.ndim != 1:
            raise ValueError(f"cell {cid}: not a valid exported cell state: a 1-D array is needed, got shape "
                             f"{state.shape}")
        why = self._t.import_cell(cid, state)
        if why:
            raise ValueError(f"cell {cid}: not a valid exported cell state: {why}")

    def save(self) -> np.ndarray:
        """The whole tracker (parameters, counters, every cell's state) as a float64 array."""
        return np.asarray(self._t.save())

    def restore(self, saved) -> None:
        """Replace everything by a :meth:`save` result.

        Raises ValueError, and changes nothing, unless the whole save is valid: parameters,
        counters and every cell's state (as :meth:`import_cell` checks it), no id twice."""
        saved = as_real_array(saved, "saved")
        if saved.ndim != 1:
            raise ValueError(f"not a valid saved tracker: a 1-D array is needed, got shape {saved.shape}")
        mode, engine, rule = _saved_parameters(saved)
        why = self._t.restore(saved)
        if why:
            raise ValueError(why)
        self.mode, self.engine = mode, engine
        self._set_parameters(float(saved[2]), float(saved[3]), rule, float(saved[7]) if saved[1] >= 3 else DEFAULT_TOL)
