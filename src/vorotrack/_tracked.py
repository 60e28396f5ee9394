"""Tracked particles: positions (and radii, ids, a box, walls) step after step to tracked
cell volumes with the outputs of the LAMMPS fix voronoi/track: status, evaluation codes,
counters, thresholds.

The data path is the fix's, in the C++ core (include/vorotrack/tracked_particles.hpp):
particles -> rows (the one row policy, particle_rows.hpp) -> cell (tracked, in untied form
when it has an untied row, or invalid) -> tracker (tracker.hpp, SPEC §5) -> outputs.  This module validates the input and
names what is wrong.  See docs/tracking.md.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._cells import _engine_code
from ._particles import _box, _positions, _radii, domain_arrays, input_error, Box
from ._tracker import EVALUATIONS, MODES, UpdateErrors, _choice, rule_parameters
from ._validate import MAX_ROWS, as_int64, as_int64_array, as_real, as_real_array

__all__ = ["TrackedParticles", "TrackedStep", "CELL_STATUS", "TRACKED_EVALUATIONS", "TRACKED_COUNTERS"]

#: Status codes of a tracked cell (the fix's status column).
CELL_STATUS = {-1: "not_in_group", 0: "bounded", 1: "unbounded", 2: "empty", 3: "too_many_rows", 4: "invalid",
               5: "incomplete", 6: "underflow", 7: "overflow"}
#: Evaluation codes of a tracked cell: the tracker's, plus -2 (not computed).  A cell with an
#: untied row is tracked like the others (in its untied form, SPEC E21).
TRACKED_EVALUATIONS = {**EVALUATIONS, -2: "not_computed"}
#: Names of the counters, in the order of the fix's global vector (f_ID[1] ... f_ID[29]).
TRACKED_COUNTERS = tuple(_core.TRACKED_GLOBAL_NAMES)
_NEIGHBORS = {"contact": 0, "cutoff": 1}
_OPEN_VOLUME = {"zero": 0, "inf": 1, "nan": 2}
_ID_LIMIT = 1 << 32  # neighbour keys hold ids below 2^32 (particle_rows.hpp)
_COUNT_NAMES = {"exact_updates", "new_cell", "contact_change", "threshold_updates", "open_reference", "mode_exact",
                "approximate", "open_cells", "open_cell_steps", "incomplete_cells", "invalid_cell_steps", "untied",
                "cells", "steps", "check_cell_steps", "check_compact_cell_steps", "coincident_cells", "selections",
                "pressure_cells", "no_pressure_cells", "candidate_faces"}
_SAVE_MARKER = 7305868.0
_OPTIONS = ("neighbors", "cutoff", "radical", "r0", "unbounded", "faces", "check", "pressure", "pressure")


@dataclass(frozen=True)
class TrackedStep:
    """One step's cells, in the order of the particles passed to :meth:`TrackedParticles.step`.

    Attributes (all of shape (N,))
    ----------
    ids : int64
        The particle ids.
    volume : float
        Cell volume (length^3): tracked (V0 + G0 : (R - R0)) or exact; an open cell gives 0,
        inf or NaN (``unbounded`` option); NaN for an invalid cell.
    status : int32
        :data:`CELL_STATUS` codes (0 bounded, 1 unbounded, 2 empty, 4 invalid, 5 incomplete, ...).
    rows : int32
        Rows of the cell (particles + walls).
    solid_fraction : float
        (4/3) pi a^3 / V (0 for open or empty cells).
    face_area_particles, face_area_walls : float
        Face area (length^2) shared with particles and on walls, at the cell's last exact update.
    evaluation : int32
        :data:`TRACKED_EVALUATIONS` codes: 0 approximate, 1..5 exact (new cell, contact
        change, threshold, open reference, mode exact), -1 invalid.
    vertex_radius : float
        Largest vertex distance from the centre (length) at the last exact update (inf if open).
    wall_rows : int32
        Rows from walls.
    threshold : float
        The cell's update threshold after the step (length): epsilon r0 on max |R - R0| (paper
        rule) or Delta on ||R - R0||_F (tolerance rule); 0 when not tracked (mode exact).
    pressure, pressure_energy : float
        The cell-pressure term (``pressure=(K, phi_c)``): p_i = K (phi_i - phi_c) and E_i of a
        bounded cell (0 when phi_i <= phi_c); 0 for other cells and without the option.
    positions : float, shape (N, 3)
        The positions wrapped into the box along periodic axes.
    """

    ids: np.ndarray
    volume: np.ndarray
    status: np.ndarray
    rows: np.ndarray
    solid_fraction: np.ndarray
    face_area_particles: np.ndarray
    face_area_walls: np.ndarray
    evaluation: np.ndarray
    vertex_radius: np.ndarray
    wall_rows: np.ndarray
    threshold: np.ndarray
    pressure: np.ndarray
    pressure_energy: np.ndarray
    positions: np.ndarray

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def status_names(self) -> np.ndarray:
        """The status codes as names."""
        return np.vectorize(CELL_STATUS.get, otypes=[object])(self.status).astype(str)


def _ids(ids, n: int) -> np.ndarray:
    if ids is None:
        return np.arange(n, dtype=np.int64)
    arr = as_int64_array(ids, "ids")
    if arr.shape != (n,):
        raise ValueError(f"ids must have shape ({n},) (one per particle), got {arr.shape}")
    bad = np.flatnonzero((arr < 0) | (arr >= _ID_LIMIT))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"particle {i}: id {int(arr[i])} is outside 0 .. 2^32 - 1 (the range of neighbour keys)")
    order = np.argsort(arr, kind="stable")
    same = np.flatnonzero(arr[order][1:] == arr[order][:-1])
    if same.size:
        a, b = int(order[same[0]]), int(order[same[0] + 1])
        raise ValueError(f"ids must be unique: particles {a} and {b} both have id {int(arr[a])}")
    return np.ascontiguousarray(arr)


class TrackedParticles:
    """Tracked cell volumes of particles, step after step, as fix voronoi/track computes them.

    Each step takes the particles' positions, radii and ids (their order may change between
    steps), the box (it may change every step) and the walls (they may move), builds every
    cell's rows by the core's row policy (bisectors, or radical planes for unequal radii;
    tangent planes of the walls), and tracks the volumes (SPEC §5): a cell is updated
    exactly when it is new, when its contacts changed, or when its rows moved past the
    rule's threshold; otherwise its volume is V0 + G0 : (R - R0).  Cells with an untied row
    (a centre within 1e-3 radii of a wall, or a radical plane beyond the centre) are
    tracked in their untied form R x <= f: V0 + G^R0 : (R - R0) + G^f0 . (f - f0) (SPEC E21).  A particle's cell is identified by its id.

    Parameters (keyword only)
    ----------
    neighbors : {"contact", "cutoff"}
        "contact" (default): rows from the neighbours in contact (overlap a_i + a_j - |d| >= 0)
        and the walls closer than a_i, the paper's cells (they may be open).  "cutoff": rows
        searched among every neighbour closer than ``cutoff`` and every wall closer than the
        security radius: only the planes that cut the true cell are rows (tracked cells also
        keep the candidates whose planes come within a margin of the cell, see
        docs/tracking.md); a cell the candidates leave open is "unbounded" (status 1); a
        bounded cell whose vertices reach beyond the security radius is "incomplete" (status 5).
    cutoff : float
        D (length), required with neighbors="cutoff".
    radical : bool
        Radical planes from the radii (default); False: bisectors.
    walls : sequence of PlaneWall / CylinderWall
        The walls (wall k has id -7 - k); :meth:`step` may pass them again, moved, each step.
        The faces of a non-periodic box axis are walls too (ids -1 .. -6).
    rule : {"paper", "tolerance"}, epsilon, tol
        The update rule: paper (max |R - R0| > epsilon r0, epsilon default 1e-3) or tolerance
        (a per-cell threshold on ||R - R0||_F keeping |eps_V| near tol); see
        :class:`VolumeTracker`.
    mode : {"approx", "exact"}
        "approx" tracks; "exact" computes every cell exactly every step.
    r0 : float or None
        The threshold's length scale (length); None (default): each particle's radius.
    unbounded : {"zero", "inf", "nan"}
        The volume an open cell reports (default 0, as the fix).
    faces : bool
        Face areas at exact updates (default True).
    check : int
        Every ``check`` steps (by step number), measure |eps_V| of the tracked volumes against
        exact ones (counters check_*); 0 (default): off.
    pressure : (K, phi_c) or None
        The cell-pressure term (vorotrack.cell_pressure's formula, the fix's keyword
        ``pressure K phi_c``): per-cell p and E of the bounded cells and the counters
        pressure_energy_sum, pressure_cells (p > 0), no_pressure_cells (not bounded); K > 0
        finite, 0 < phi_c <= 1.  None (default): off (the columns are 0).  No forces.
    engine : str
        Exact engine (see ``vorotrack.ENGINES``).

    Raises
    ------
    ValueError
        For an unknown option or a bad value, naming it.
    """

    def __init__(self, *, neighbors: str = "contact", cutoff: float | None = None, radical: bool = True,
                 walls: Sequence = (), rule: str = "paper", epsilon: float | None = None, tol: float | None = None,
                 mode: str = "approx", r0: float | None = None, unbounded: str = "zero", faces: bool = True,
                 check: int = 0, pressure: Sequence[float] | None = None, engine: str = "auto", **unknown):
        if unknown:
            name = sorted(unknown)[0]
            raise ValueError(f"TrackedParticles: unknown option {name!r} (options: neighbors, cutoff, radical, walls, "
                             "rule, epsilon, tol, mode, r0, unbounded, faces, check, pressure, engine)")
        neighbor_code = _choice(neighbors, _NEIGHBORS, "neighbors")
        if neighbors == "contact":
            if cutoff is not None:
                raise ValueError("cutoff applies to neighbors='cutoff' only (contact mode finds the contacts)")
            cut = 0.0
        else:
            if cutoff is None:
                raise ValueError("neighbors='cutoff' needs cutoff, the neighbour distance D")
            cut = as_real(cutoff, "cutoff")
            if not (math.isfinite(cut) and cut > 0):
                raise ValueError(f"cutoff must be a finite distance > 0, got {cutoff!r}")
        rule_code, eps, tol_value = rule_parameters(rule, epsilon, tol)
        mode_code = _choice(mode, MODES, "mode")
        r0_value = 0.0
        if r0 is not None:
            r0_value = as_real(r0, "r0")
            if not (math.isfinite(r0_value) and r0_value > 0):
                raise ValueError(f"r0 must be a positive finite length or None (each particle's radius), got {r0!r}")
        open_code = _choice(unbounded, _OPEN_VOLUME, "unbounded")
        if not isinstance(radical, (bool, np.bool_)):
            raise ValueError(f"radical must be True or False, got {radical!r}")
        if not isinstance(faces, (bool, np.bool_)):
            raise ValueError(f"faces must be True or False, got {faces!r}")
        every = as_int64(check, "check")
        if every < 0:
            raise ValueError(f"check must be >= 0 (steps between checks, 0: off), got {check!r}")
        K = phi_c = 0.0
        if pressure is not None:
            try:
                K, phi_c = (as_real(v, "pressure") for v in pressure)
            except (TypeError, ValueError):
                raise ValueError(f"pressure must be (K, phi_c) or None, got {pressure!r}") from None
            if not (math.isfinite(K) and K > 0):
                raise ValueError(f"pressure: K must be finite and > 0, got {K!r}")
            if not (phi_c > 0 and phi_c <= 1):
                raise ValueError(f"pressure: phi_c must be > 0 and <= 1 (a critical solid fraction), got {phi_c!r}")
        self.pressure = None if pressure is None else (K, phi_c)
        self.walls = tuple(walls)
        domain_arrays(None, self.walls)  # checks the walls now
        self.neighbors, self.cutoff, self.radical = neighbors, (cut if neighbors == "cutoff" else None), bool(radical)
        self.rule, self.mode, self.engine = rule, mode, engine
        self.epsilon = eps if rule == "paper" else None
        self.tol = tol_value if rule == "tolerance" else None
        self.r0, self.unbounded, self.faces, self.check = r0, unbounded, bool(faces), every
        self._fingerprint = np.array([neighbor_code, cut, float(radical), r0_value, open_code, float(faces), every,
                                      K, phi_c], dtype=np.float64)
        self._t = _core.TrackedParticles(eps, rule_code, tol_value, mode_code, _engine_code(engine),
                                         neighbors == "cutoff", cut, bool(radical), r0_value, open_code, bool(faces),
                                         every, pressure is not None, K, phi_c)
        self._warned = set()

    def step(self, positions: ArrayLike, radii: float | ArrayLike, ids: ArrayLike | None = None, *,
             box: Box | float | ArrayLike | None = None, walls: Sequence | None = None,
             step: int | None = None) -> TrackedStep:
        """Track one step.

        Parameters
        ----------
        positions : array_like, shape (N, 3)
            Particle centres (length); wrapped into the box along periodic axes.
        radii : float or array_like, shape (N,)
            Radii (length), >= 0.
        ids : array_like of int, shape (N,), optional
            Unique particle ids in 0 .. 2^32 - 1 (default 0 .. N-1): a cell is tracked by its
            particle's id, so the order may change between steps.  Particles absent from a
            step are forgotten (a particle that comes back is a new cell).
        box : Box, float or 3 floats, optional
            The box at this step (None: an open system).
        walls : sequence of PlaneWall / CylinderWall, optional
            The walls at this step (default: the constructor's); wall k keeps id -7 - k.
        step : int, optional
            The step number (>= 0, increasing; default: the last one + 1).  It labels the
            update records and sets the check steps.

        Returns
        -------
        TrackedStep

        Raises
        ------
        ValueError
            Naming the particle or argument: a wrong shape, a non-finite position, a bad
            radius, ids not unique or out of range, a particle outside the box or a wall,
            a cell of more than MAX_ROWS rows.  Nothing is tracked then.
        """
        x = _positions(positions)
        n = len(x)
        a = _radii(radii, n)
        pid = _ids(ids, n)
        bx = _box(box)
        wl = self.walls if walls is None else tuple(walls)
        if walls is not None and self.walls and len(wl) != len(self.walls):
            raise ValueError(f"walls: {len(wl)} walls given, the tracker was made with {len(self.walls)} (a wall's "
                             "id is its position in the list)")
        label = int(self._t.last_step()) + 1
        if step is not None:
            label = as_int64(step, "step")
            if label < 0:
                raise ValueError(f"step must be >= 0, got {label}")
        res = self._t.step(x, a, pid, *domain_arrays(bx, wl), label)
        if res["error"] != 0:
            raise ValueError(input_error(res, x, bx, wl))
        if res["no_key"] >= 0:
            i = int(res["no_key"])
            raise ValueError(f"particle {i} (id {int(pid[i])}): a neighbour lies more than 4 periodic images away "
                             "(the box is too small for the cutoff)")
        if res["too_many_rows"] >= 0:
            i = int(res["too_many_rows"])
            raise ValueError(f"particle {i} (id {int(pid[i])}): its cell has {int(res['rows_of_too_many'])} rows, "
                             f"more than {MAX_ROWS} (use a smaller cutoff)")
        out = TrackedStep(pid, *(np.asarray(res[k]) for k in (
            "volume", "status", "rows", "solid_fraction", "face_area_particles", "face_area_walls", "evaluation",
            "vertex_radius", "wall_rows", "threshold", "pressure", "pressure_energy", "wrapped")))
        self._warn(out)
        return out

    def _warn(self, out: TrackedStep) -> None:
        """Warn once per kind, as the fix does: incomplete cells, coincident neighbours."""
        for code, kind, text in ((5, "incomplete", "are not complete within the security radius of the cutoff "
                                  "(status 5): increase the cutoff"),
                                 (4, "invalid", "are invalid (a neighbour at the centre): volume NaN")):
            hit = np.flatnonzero(out.status == code)
            if hit.size and kind not in self._warned:
                self._warned.add(kind)
                warnings.warn(f"{hit.size} cell(s) {text} (first: id {int(out.ids[hit[0]])})", RuntimeWarning,
                              stacklevel=3)

    @property
    def counters(self) -> dict:
        """The fix's global vector as a dict (names in :data:`TRACKED_COUNTERS`): exact updates by
        cause, approximate evaluations, open and incomplete cells, |eps_Delta| of the threshold
        updates, invalid cell-steps, cell-steps of cells with an untied row, cells, steps, the check's |eps_V|,
        cutoff-mode row selections, this object's own time in :meth:`step` (seconds, in the
        fix's slot fix_time), and the cell-pressure term's energy and cell counts."""
        v = np.asarray(self._t.global_vector())
        return {name: (int(x) if name in _COUNT_NAMES else float(x)) for name, x in zip(TRACKED_COUNTERS, v)}

    @property
    def update_errors(self) -> UpdateErrors:
        """Exact and approximate volume of the threshold updates of the last step (SPEC E35)."""
        return UpdateErrors(*self._t.records())

    @property
    def tracked_ids(self) -> np.ndarray:
        """Ids of the cells the tracker holds a reference state for."""
        return np.sort(np.asarray(self._t.tracked_ids()))

    def save(self) -> np.ndarray:
        """The whole state (options, counters, every cell's reference state) as a float64 array."""
        return np.concatenate([[_SAVE_MARKER], self._fingerprint, np.asarray(self._t.save())])

    def restore(self, saved: ArrayLike) -> None:
        """Replace the state by a :meth:`save` of a TrackedParticles with the same options; the
        steps that follow continue exactly as after the save.  ValueError (nothing changed)
        naming the first option that differs, or what is wrong with the save."""
        data = as_real_array(saved, "saved")
        k = len(self._fingerprint)
        if data.ndim != 1 or len(data) < 1 + k or data[0] != _SAVE_MARKER:
            raise ValueError("not a saved TrackedParticles state (a 1-D array from TrackedParticles.save())")
        for name, mine, theirs in zip(_OPTIONS, self._fingerprint, data[1:1 + k]):
            if not (mine == theirs):
                raise ValueError(f"the saved state was made with another {name!r} option")
        why = self._t.restore(np.ascontiguousarray(data[1 + k:]))
        if why:
            raise ValueError(why)

    def __repr__(self) -> str:
        cut = f", cutoff={self.cutoff}" if self.cutoff is not None else ""
        return (f"TrackedParticles(neighbors={self.neighbors!r}{cut}, mode={self.mode!r}, rule={self.rule!r}, "
                f"walls={len(self.walls)})")
