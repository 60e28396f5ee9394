"""Per-particle cells from positions and radii: Voronoi cells (bisector planes) or power
(radical-plane, Laguerre) cells, in an open, periodic or partly periodic (triclinic) box,
with plane and cylinder walls; volumes, faces, solid fractions, a partition check, and the
derivatives dV_i/dx_j and dV_i/da_j (SPEC §7: E43, E44, E44a, E45-E48).

The neighbour search, the rows of each cell and the chain rule run in the C++ core
(include/vorotrack/particle_cells.hpp), over all particles in parallel with the GIL
released.  See docs/particles.md.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from . import _core
from ._cells import STATUS_NAMES, _engine_code, _threads, cell_volume
from ._names import BOX_FACE_IDS, FIRST_WALL_ID, NEIGHBOR_MODES, PARTICLE_ERRORS, TOLERANCES
from ._validate import as_real, as_real_array

__all__ = [
    "Box",
    "PlaneWall",
    "CylinderWall",
    "ParticleCells",
    "FaceTable",
    "PositionDerivatives",
    "PartitionCheck",
    "IncompleteCellsError",
    "BOX_FACE_IDS",
]

_AXES = "xyz"
# BOX_FACE_IDS (the core's): ids of the faces of a non-periodic box axis, voro++'s numbering
# of container walls; the user's walls follow, walls[k] with id FIRST_WALL_ID - k.

#: The default search radius of cutoff mode, in mean particle spacings: the first shell
#: of neighbours of a dense packing lies within ~1.5 spacings, so most cells are certified
#: complete at once and the rest grow their radius.
DEFAULT_CUTOFF_SPACINGS = 2.5
#: A cutoff that would give each particle more neighbours (images included) than this is
#: refused: it is far beyond any cell's needs (a cell holds at most MAX_ROWS planes) and
#: would only exhaust memory.
MAX_EXPECTED_NEIGHBORS = 2e4


class IncompleteCellsError(ValueError):
    """Raised (``on_incomplete="raise"``) when some cells cannot be certified complete
    within the cutoff; ``.particles`` lists them and ``.needed_radius`` what they need."""

    def __init__(self, message, particles, needed_radius):
        super().__init__(message)
        self.particles = particles
        self.needed_radius = needed_radius


def _vec3(v, name: str) -> np.ndarray:
    a = as_real_array(v, name)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return a


def periodic_flags(value, name: str = "periodic") -> tuple:
    """Periodicity per axis as 3 bools, from True/False (all axes), 3 bools, or a LAMMPS-style
    string of one letter per axis, p (periodic) or f (fixed), e.g. "ppf" (case and spaces
    ignored).  Anything else is a ValueError naming `name`; the CLI's --periodic uses this too."""
    if isinstance(value, (bool, np.bool_)):
        return (bool(value),) * 3
    if isinstance(value, str):
        letters = "".join(value.split()).lower()
        if len(letters) == 3 and set(letters) <= {"p", "f"}:
            return tuple(c == "p" for c in letters)
        raise ValueError(f"{name} takes three letters p (periodic) or f (fixed), one per axis, e.g. 'ppp' or "
                         f"'ppf'; got {value!r}")
    try:
        flags = tuple(value)
    except TypeError:
        flags = None
    if flags is None or len(flags) != 3 or not all(isinstance(v, (bool, np.bool_)) for v in flags):
        raise ValueError(f"{name} must be a bool, 3 bools or a string such as 'ppf' (p periodic, f fixed per "
                         f"axis), got {value!r}")
    return tuple(bool(v) for v in flags)


class Box:
    """A simulation box: orthorhombic or triclinic with LAMMPS's tilt factors.

    The box is {lo + H s : s in [0, 1)^3} with H's columns a = (lx, 0, 0),
    b = (xy, ly, 0), c = (xz, yz, lz).  Each axis is periodic or not; the faces of a
    non-periodic axis are walls (ids -1 .. -6, see ``BOX_FACE_IDS``).

    Parameters
    ----------
    lengths : float or 3 floats
        lx, ly, lz (length), all > 0.
    lo : 3 floats
        The corner xlo, ylo, zlo (default the origin).
    tilt : 3 floats
        xy, xz, yz (length), as in LAMMPS (default 0: orthorhombic).
    periodic : bool, 3 bools or str
        Periodicity per axis (default all periodic): True/False for all axes, one bool per
        axis, or a LAMMPS-style string with p (periodic) or f (fixed) per axis, e.g. "ppf".
    """

    def __init__(self, lengths: float | ArrayLike, *, lo: ArrayLike = (0.0, 0.0, 0.0),
                 tilt: ArrayLike = (0.0, 0.0, 0.0), periodic: bool | str | Sequence[bool] = True):
        L = as_real_array(lengths, "box lengths")
        if np.ndim(lengths) == 0:  # one length for the three axes
            L = np.full(3, L.item())
        if L.shape != (3,) or not np.all(np.isfinite(L)) or not np.all(L > 0):
            raise ValueError(f"box lengths must be 3 finite numbers > 0 (an empty box has none), got {lengths!r}")
        self.lengths = L
        self.lo = _vec3(lo, "box lo")
        self.tilt = _vec3(tilt, "box tilt (xy, xz, yz)")
        self.periodic = periodic_flags(periodic)

    def face_walls(self, every_axis: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """The box's faces as the core's plane walls (domain.hpp, box_face_walls): the faces
        of the non-periodic axes (``every_axis``: of all three), as rows (outward unit normal
        n, offset h) of the half-spaces n . x <= h, shape (k, 4), and their ids (see
        ``BOX_FACE_IDS``), shape (k,)."""
        periodic = np.zeros(3, dtype=bool) if every_axis else np.array(self.periodic, dtype=bool)
        return _core.box_face_walls(np.ascontiguousarray(self.lo, dtype=np.float64),
                                    np.ascontiguousarray(self.matrix.ravel(), dtype=np.float64), periodic)

    @classmethod
    def from_bounds(cls, lo, hi, *, tilt=(0.0, 0.0, 0.0), periodic=True) -> "Box":
        """The box with corner ``lo`` and lengths ``hi - lo`` (LAMMPS's xlo, xhi, ...)."""
        lo = _vec3(lo, "box lo")
        hi = _vec3(hi, "box hi")
        return cls(hi - lo, lo=lo, tilt=tilt, periodic=periodic)

    @property
    def matrix(self) -> np.ndarray:
        """H (3 x 3): columns are the lattice vectors a, b, c."""
        lx, ly, lz = self.lengths
        xy, xz, yz = self.tilt
        return np.array([[lx, xy, xz], [0.0, ly, yz], [0.0, 0.0, lz]])

    @property
    def hi(self) -> np.ndarray:
        return self.lo + self.lengths

    @property
    def volume(self) -> float:
        return float(np.prod(self.lengths))

    @property
    def triclinic(self) -> bool:
        return bool(np.any(self.tilt != 0.0))

    def fractional(self, x) -> np.ndarray:
        """Fractional coordinates s = H^-1 (x - lo)."""
        return np.linalg.solve(self.matrix, (np.asarray(x, dtype=np.float64) - self.lo).T).T

    def __repr__(self) -> str:
        p = "".join("p" if v else "f" for v in self.periodic)
        t = f", tilt={tuple(self.tilt.tolist())}" if self.triclinic else ""
        return f"Box(lengths={tuple(self.lengths.tolist())}, lo={tuple(self.lo.tolist())}{t}, periodic='{p}')"


@dataclass(frozen=True)
class PlaneWall:
    """A plane wall through ``point`` with outward ``normal`` (pointing out of the
    domain): particles must satisfy normal . (x - point) <= 0.  Its row is the plane
    itself, the foot of the perpendicular (SPEC E44)."""

    point: Sequence[float]
    normal: Sequence[float]

    def _spec(self):
        p = _vec3(self.point, "PlaneWall point")
        n = _vec3(self.normal, "PlaneWall normal")
        norm = float(np.linalg.norm(n))
        if not norm > 0:
            raise ValueError("PlaneWall normal must be non-zero")
        n = n / norm
        return n, float(n @ p)


@dataclass(frozen=True)
class CylinderWall:
    """A cylindrical wall of ``radius`` around the axis through ``point`` along
    ``direction``; particles inside.  Its row is the tangent plane at the particle's
    closest point on the cylinder (SPEC E44a; the cut voro++'s ``wall_cylinder`` makes)."""

    point: Sequence[float]
    direction: Sequence[float]
    radius: float

    def _spec(self):
        p = _vec3(self.point, "CylinderWall point")
        a = _vec3(self.direction, "CylinderWall direction")
        norm = float(np.linalg.norm(a))
        if not norm > 0:
            raise ValueError("CylinderWall direction must be non-zero")
        r = as_real(self.radius, "CylinderWall radius")
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"CylinderWall radius must be finite and > 0, got {self.radius!r}")
        return p, a / norm, r


@dataclass(frozen=True)
class FaceTable:
    """The faces of all cells, cell by cell (cell i owns rows offsets[i]:offsets[i+1]).

    Attributes
    ----------
    particle : ndarray of int64, shape (M,)
        The cell i the face belongs to.
    neighbor : ndarray of int64, shape (M,)
        The particle j across the face (>= 0), or a wall id (< 0): box faces -1 .. -6
        (``BOX_FACE_IDS``), then wall k of ``walls`` is -7 - k.
    image : ndarray of int32, shape (M, 3)
        The periodic image of j (j's position shifted by H @ image); zeros for walls.
    area : ndarray, shape (M,)
        Face area (length^2).
    normal : ndarray, shape (M, 3)
        Unit outward normal.
    centroid : ndarray, shape (M, 3)
        Face centroid, absolute (x_i + c_k, x_i the wrapped position; may lie outside the box).
    offsets : ndarray of int64, shape (N + 1,)
    """

    particle: np.ndarray
    neighbor: np.ndarray
    image: np.ndarray
    area: np.ndarray
    normal: np.ndarray
    centroid: np.ndarray
    offsets: np.ndarray

    def __len__(self) -> int:
        return len(self.area)

    @property
    def is_wall(self) -> np.ndarray:
        return self.neighbor < 0


@dataclass(frozen=True)
class CellRows:
    """The rows of every cell as the exact engine saw them, cell by cell (cell i owns rows
    offsets[i]:offsets[i+1]): what a tracker needs (``VolumeTracker.step`` takes rows and
    keys).  Built by the one row policy of the core (``particle_rows.hpp``), the same one
    the LAMMPS fix uses; in cutoff mode only the rows that cut the cell are kept.

    Attributes
    ----------
    R : ndarray, shape (K, 3)
        Row normals r_k, in coordinates centred on the particle.
    f : ndarray, shape (K,)
        Offsets: the half-space is r_k . x <= f_k.  Tied rows have f_k = |r_k|^2.
    tied : ndarray of bool, shape (K,)
        Tied rows (bisectors, radical planes with 1e-3 <= lambda <= 1e3, walls at a gap of at
        least 1e-3 radii); the others are untied (the centre on or outside the plane, or a
        badly scaled tied form).
    key : ndarray of int64, shape (K,)
        Neighbour j (>= 0) as j + ((code + 1) << 32) when shifted by a periodic image (code
        the image in base 9, components in [-4, 4]), j itself when not shifted; a wall's id (< 0).
    offsets : ndarray of int64, shape (N + 1,)
    """

    R: np.ndarray
    f: np.ndarray
    tied: np.ndarray
    key: np.ndarray
    offsets: np.ndarray

    def __len__(self) -> int:
        return len(self.f)

    def cell(self, i: int):
        """(R, f, tied, key) of cell i."""
        n = len(self.offsets) - 1
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"cell index must be an integer, got {type(i).__name__}")
        if not -n <= i < n:
            raise IndexError(f"cell index {i} out of range for {n} cells")
        i = int(i) % n
        s = slice(int(self.offsets[i]), int(self.offsets[i + 1]))
        return self.R[s], self.f[s], self.tied[s], self.key[s]


@dataclass(frozen=True)
class PositionDerivatives:
    """Sparse derivatives of the cell volumes: entry e says that V_i (i = i[e]) changes
    by dV_dx[e] . dx_j and dV_da[e] da_j when particle j = j[e] moves by dx_j or its
    radius changes by da_j.  Entries of cell i are rows offsets[i]:offsets[i+1], sorted
    by j, and include j = i (SPEC E43, E44, E44a, E47, E48).  Images of the same particle
    are summed (they move together).  Without walls, sum_j dV_dx = 0 for every i."""

    i: np.ndarray
    j: np.ndarray
    dV_dx: np.ndarray
    dV_da: np.ndarray
    offsets: np.ndarray

    def __len__(self) -> int:
        return len(self.i)

    def dense_dx(self, n: int | None = None) -> np.ndarray:
        """dV_i/dx_j as a dense (N, N, 3) array (small systems only)."""
        n = len(self.offsets) - 1 if n is None else n
        out = np.zeros((n, n, 3))
        np.add.at(out, (self.i, self.j), self.dV_dx)
        return out

    def dense_da(self, n: int | None = None) -> np.ndarray:
        """dV_i/da_j as a dense (N, N) array (small systems only)."""
        n = len(self.offsets) - 1 if n is None else n
        out = np.zeros((n, n))
        np.add.at(out, (self.i, self.j), self.dV_da)
        return out


@dataclass(frozen=True)
class PartitionCheck:
    """The volumes summed over all particles against the volume of the domain they tile."""

    domain_volume: float
    total_volume: float
    relative_error: float

    def __str__(self) -> str:
        return (f"sum of cell volumes {self.total_volume:.15g} vs domain {self.domain_volume:.15g} "
                f"(relative difference {self.relative_error:.2e})")


def _positions(positions) -> np.ndarray:
    x = as_real_array(positions, "positions")
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {x.shape}")
    if len(x) == 0:
        raise ValueError("no particles: positions is empty")
    bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"particle {i}: non-finite position {x[i].tolist()}")
    return x


def _radii(radii, n: int) -> np.ndarray:
    a = as_real_array(radii, "radii")
    if np.ndim(radii) == 0:  # one radius for every particle
        a = np.full(n, a.item())
    if a.shape != (n,):
        raise ValueError(f"radii must be one number or shape ({n},), got {a.shape}")
    bad = np.flatnonzero(~(np.isfinite(a) & (a >= 0)))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"particle {i}: radius must be finite and >= 0, got {a[i]!r}")
    return np.ascontiguousarray(a)


def _box(box) -> Box | None:
    if box is None or isinstance(box, Box):
        return box
    return Box(box)


def domain_arrays(box: Box | None, walls: Sequence) -> tuple:
    """The core's arguments for a box and walls: (has_box, lo, H, periodic, planes,
    plane_ids, cylinders, cylinder_ids); wall k has id FIRST_WALL_ID - k.  A wall that is neither a
    PlaneWall nor a CylinderWall is a ValueError naming it."""
    planes, plane_ids, cylinders, cylinder_ids = [], [], [], []
    for k, w in enumerate(walls):
        if isinstance(w, PlaneWall):
            nrm, off = w._spec()
            planes.append([*nrm, off])
            plane_ids.append(FIRST_WALL_ID - k)
        elif isinstance(w, CylinderWall):
            p, d, r = w._spec()
            cylinders.append([*p, *d, r])
            cylinder_ids.append(FIRST_WALL_ID - k)
        else:
            raise ValueError(f"walls[{k}] must be a PlaneWall or CylinderWall, got {type(w).__name__}")
    H = box.matrix if box is not None else np.eye(3)
    lo = box.lo if box is not None else np.zeros(3)
    periodic = np.array(box.periodic if box is not None else (False,) * 3, dtype=bool)
    return (box is not None, np.ascontiguousarray(lo, dtype=np.float64), np.ascontiguousarray(H.ravel()), periodic,
            np.ascontiguousarray(np.array(planes, dtype=np.float64).reshape(-1, 4)),
            np.array(plane_ids, dtype=np.int32),
            np.ascontiguousarray(np.array(cylinders, dtype=np.float64).reshape(-1, 7)),
            np.array(cylinder_ids, dtype=np.int32))


def _wall_label(walls, wall_id) -> str:
    k = FIRST_WALL_ID - int(wall_id)
    return f"walls[{k}] ({type(walls[k]).__name__})"


def input_error(res, x, box, walls) -> str:
    """The message of the core's input check (prepare_particles) in `res`."""
    code = PARTICLE_ERRORS[res["error"]]
    i = int(res["error_particle"])
    if code == "bad_box":
        return f"box: non-finite or empty box {box!r}"
    where = f"particle {i} at {x[i].tolist()}"
    if code == "outside_box":
        ax = int(res["error_axis"])
        s = float(box.fractional(x[i])[ax])
        return (f"{where} is outside the box along the non-periodic axis {_AXES[ax]} "
                f"(fractional coordinate {s:.17g} not in [0, 1])")
    if code == "outside_wall":
        return f"{where} is outside {_wall_label(walls, res['error_wall'])}"
    if code == "on_cylinder_axis":
        return (f"{where} lies on the axis of {_wall_label(walls, res['error_wall'])}: the tangent plane "
                "(its closest point on the cylinder) is undefined")
    if code == "non_finite_position":
        return f"particle {i}: non-finite position {x[i].tolist()}"
    if code == "bad_radius":
        return f"particle {i}: radius must be finite and >= 0"
    return f"{where}: {code}"


class ParticleCells:
    """Cells of particles from positions and radii: volumes, faces and derivatives.

    Parameters
    ----------
    positions : array_like, shape (N, 3)
        Particle centres (length).  Along periodic axes they are wrapped into the box.
    radii : float or array_like, shape (N,)
        Radii a_i >= 0 (length).  With ``radical=True`` unequal radii give power
        (radical-plane) cells, SPEC §7.2; equal radii give Voronoi cells either way.
    box : Box, float or 3 floats, optional
        The simulation box (a number or 3 numbers: a periodic orthorhombic box from the
        origin).  None: an open system (cells on the convex hull are unbounded unless walls
        close them).
    walls : sequence of PlaneWall / CylinderWall
        Walls; wall k has id -7 - k in the face table.
    neighbors : {"cutoff", "contact"}
        "cutoff": the true Voronoi / power cell, from every neighbour (and every periodic
        image) that can bound it; the search starts at ``cutoff`` and completeness is
        certified per cell by the security radius.  "contact": only the neighbours in
        contact (overlap a_i + a_j - |x_j - x_i| >= 0), the paper's cells; these may be
        unbounded.  Walls and box faces bound the cells in both modes.
    cutoff : float, optional
        Cutoff mode: the search radius (default: 2.5 times the mean spacing, plus the
        largest radius with radical planes).
    radical : bool
        Radical planes from the radii (default); False: bisectors (plain Voronoi, as
        freud and voro++'s ``container`` compute), radii then only enter the solid
        fraction and the contact test, and dV/da = 0.
    faces, derivatives : bool
        Whether to build the face table and the sparse derivatives (default both).
    rows : bool
        Whether to keep every cell's rows and keys (:class:`CellRows`, default False).
    on_incomplete : {"grow", "mark", "raise"}
        What to do with a cell that the particles within the search radius cannot certify:
        "grow" (default) enlarges that particle's search radius until it is certified;
        "mark" keeps it with status "incomplete" (its volume is then an upper bound) and
        warns; "raise" raises :class:`IncompleteCellsError`.
    engine : str
        Exact engine for the cells (see ``vorotrack.ENGINES``).
    threads : int, optional
        Worker threads (default all cores).  Results do not depend on it.
    initial_neighbors : int
        About this many candidates in the first shell of each cell's search (a tuning knob;
        later shells and the previous cell's reach extend it, the cells do not depend on it).

    Raises
    ------
    ValueError
        Bad input, naming the particle: non-finite positions, negative radii, a particle
        outside a non-periodic box, beyond a wall or on a cylinder's axis, an empty box,
        coincident particles, or a cell that needs more than MAX_ROWS planes.
    """

    def __init__(self, positions: ArrayLike, radii: float | ArrayLike = 0.0, *, box: Box | None = None,
                 walls: Sequence = (), neighbors: str = "cutoff",
                 cutoff: float | None = None, radical: bool = True, faces: bool = True, derivatives: bool = True,
                 rows: bool = False, on_incomplete: str = "grow", engine: str = "auto", threads: int | None = None,
                 initial_neighbors: int = 12):
        x = _positions(positions)
        n = len(x)
        a = _radii(radii, n)
        self.box = _box(box)
        if neighbors not in NEIGHBOR_MODES:
            raise ValueError(f"neighbors must be 'cutoff' or 'contact', got {neighbors!r}")
        if on_incomplete not in ("grow", "mark", "raise"):
            raise ValueError(f"on_incomplete must be 'grow', 'mark' or 'raise', got {on_incomplete!r}")
        if isinstance(initial_neighbors, bool) or not isinstance(initial_neighbors, (int, np.integer)) \
                or initial_neighbors < 1:
            raise ValueError(f"initial_neighbors must be a positive integer, got {initial_neighbors!r}")
        self.walls = tuple(walls)
        self.neighbors = neighbors
        self.radical = bool(radical)
        self.radii = a
        a_max = float(a.max())
        if neighbors == "contact":
            if cutoff is not None:
                raise ValueError("cutoff applies to neighbors='cutoff' only (contact mode finds the contacts)")
            cut = 0.0
        else:
            if cutoff is None:
                cut = self._default_cutoff(x, a_max)
            else:
                cut = as_real(cutoff, "cutoff")
                if not (math.isfinite(cut) and cut > 0):
                    raise ValueError(f"cutoff must be a finite distance > 0, got {cutoff!r}")
            self._check_cutoff_size(cut, n, x)
        self.cutoff = cut
        res = _core.particle_cells(
            x, a, *domain_arrays(self.box, self.walls),
            NEIGHBOR_MODES[neighbors], cut, self.radical, on_incomplete == "grow",
            int(initial_neighbors), _engine_code(engine), bool(faces), bool(derivatives), bool(rows), None,
            _threads(threads))
        if res["error"] != 0:
            raise ValueError(self._input_error(res, x))
        err = np.asarray(res["cell_error"])
        bad = np.flatnonzero(err != 0)
        if bad.size:
            i = int(bad[0])
            raise ValueError(self._cell_error(i, PARTICLE_ERRORS[err[i]], res, x))
        self.positions = np.asarray(res["wrapped"])
        self.volumes = np.asarray(res["volume"])
        self.n_faces = np.asarray(res["n_faces"]).astype(np.int64)
        self.n_rows = np.asarray(res["n_rows"]).astype(np.int64)
        self.n_candidates = np.asarray(res["n_candidates"]).astype(np.int64)
        self.complete = np.asarray(res["complete"]).astype(bool)
        self.max_vertex_distance = np.asarray(res["max_vertex_distance"])
        self.needed_radius = np.asarray(res["needed_radius"])
        self.search_radius = np.asarray(res["search_radius"])
        names = np.array(STATUS_NAMES, dtype=object)[np.asarray(res["status"])].astype("<U10")
        names[~self.complete] = "incomplete"
        self.status = names
        self.faces = None
        self.derivatives = None
        self.rows = None
        if rows:
            self.rows = CellRows(np.asarray(res["row_R"]).reshape(-1, 3), np.asarray(res["row_f"]),
                                 np.asarray(res["row_tied"]).astype(bool), np.asarray(res["row_key"]),
                                 np.asarray(res["row_offsets"]))
        if faces:
            fo = np.asarray(res["face_offsets"])
            self.faces = FaceTable(np.repeat(np.arange(n, dtype=np.int64), np.diff(fo)),
                                   np.asarray(res["face_neighbor"]), np.asarray(res["face_image"]).reshape(-1, 3),
                                   np.asarray(res["face_area"]), np.asarray(res["face_normal"]).reshape(-1, 3),
                                   np.asarray(res["face_centroid"]).reshape(-1, 3), fo)
        if derivatives:
            do = np.asarray(res["deriv_offsets"])
            self.derivatives = PositionDerivatives(np.repeat(np.arange(n, dtype=np.int64), np.diff(do)),
                                                   np.asarray(res["deriv_j"]),
                                                   np.asarray(res["deriv_dx"]).reshape(-1, 3),
                                                   np.asarray(res["deriv_da"]), do)
        incomplete = np.flatnonzero(~self.complete)
        if incomplete.size:
            msg = (f"{incomplete.size} of {n} cells are incomplete: the particles within the search radius "
                   f"cannot certify them (first: particle {int(incomplete[0])}, status "
                   f"{STATUS_NAMES[int(np.asarray(res['status'])[incomplete[0]])]}, needs neighbours up to "
                   f"{self.needed_radius[incomplete[0]]:.6g}, searched {self.search_radius[incomplete[0]]:.6g})")
            if neighbors == "cutoff" and on_incomplete == "raise":
                raise IncompleteCellsError(msg + "; use a larger cutoff or on_incomplete='grow'", incomplete,
                                           self.needed_radius[incomplete])
            warnings.warn(msg + "; their status is 'incomplete' and their volume an upper bound", RuntimeWarning,
                          stacklevel=2)

    # -- results -------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.volumes)

    @property
    def particle_volumes(self) -> np.ndarray:
        """4/3 pi a_i^3."""
        return 4.0 / 3.0 * math.pi * self.radii ** 3

    @property
    def solid_fraction(self) -> np.ndarray:
        """Local solid fraction: particle volume / cell volume (0 for unbounded cells; inf
        for an empty cell of a particle with a_i > 0, 0 if a_i = 0)."""
        vp = self.particle_volumes
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = vp / self.volumes
        phi = np.where(self.volumes == 0, np.where(vp > 0, np.inf, 0.0), phi)
        return np.where(np.isinf(self.volumes), 0.0, phi)

    @property
    def dV_da_self(self) -> np.ndarray:
        """dV_i/da_i for every particle (0 where the cell has no derivatives)."""
        self._need_derivatives()
        d = self.derivatives
        out = np.zeros(len(self))
        diag = d.i == d.j
        out[d.i[diag]] = d.dV_da[diag]
        return out

    @property
    def dV_dx_self(self) -> np.ndarray:
        """dV_i/dx_i, shape (N, 3)."""
        self._need_derivatives()
        d = self.derivatives
        out = np.zeros((len(self), 3))
        diag = d.i == d.j
        out[d.i[diag]] = d.dV_dx[diag]
        return out

    def _need_derivatives(self):
        if self.derivatives is None:
            raise ValueError("derivatives were not computed (ParticleCells(..., derivatives=True))")

    def wall_name(self, wall_id: int) -> str:
        """A readable name for a (negative) wall id."""
        for name, i in BOX_FACE_IDS.items():
            if i == wall_id:
                return f"box face {name}"
        k = FIRST_WALL_ID - int(wall_id)
        if 0 <= k < len(self.walls):
            return f"walls[{k}] ({type(self.walls[k]).__name__})"
        return f"wall {wall_id}"

    @property
    def partition(self) -> PartitionCheck | None:
        """Sum of the volumes against the domain volume, where the cells tile the domain;
        None otherwise (see :attr:`partition_note`)."""
        return self._partition()[0]

    @property
    def partition_note(self) -> str:
        """Why :attr:`partition` is None (or what the domain is)."""
        return self._partition()[1]

    def _partition(self):
        if getattr(self, "_partition_cache", None) is not None:
            return self._partition_cache
        self._partition_cache = self._compute_partition()
        return self._partition_cache

    def _compute_partition(self):
        if self.neighbors == "contact":
            return None, "contact cells do not tile the domain (rows from contacts only)"
        if not np.all(self.complete):
            return None, "some cells are incomplete"
        if np.any(self.status == "unbounded"):
            return None, "some cells are unbounded: the domain is not closed"
        if any(isinstance(w, CylinderWall) for w in self.walls):
            return None, ("cylinder walls: each cell stops at its own tangent plane, so the cells do not "
                          "tile the cylinder")
        planes = [w._spec() for w in self.walls]
        box = self.box
        total = float(np.sum(self.volumes))
        if not planes:
            if box is None:
                return None, "open system without walls"
            return PartitionCheck(box.volume, total, (total - box.volume) / box.volume), "the box"
        H = box.matrix if box is not None else None
        if box is not None:
            for a in range(3):
                if box.periodic[a]:
                    col = H[:, a]
                    for k, (n, _) in enumerate(planes):
                        if abs(n @ col) > TOLERANCES["tolerance"] * np.linalg.norm(col):  # a sine
                            return None, (f"wall {k} is not parallel to periodic axis {_AXES[a]}: the domain "
                                          "is not periodic")
        # The domain per periodic cell: the box (all six faces) cut by the plane walls, a
        # convex polytope; its volume from the core with untied rows about an interior point.
        o = self.positions.mean(axis=0)
        rows, offs = [], []
        for n, off in planes:
            rows.append(n)
            offs.append(off - n @ o)
        if box is not None:
            faces, _ = box.face_walls(every_axis=True)
            rows += list(faces[:, :3])
            offs += list(faces[:, 3] - faces[:, :3] @ o)
        vol = cell_volume(np.array(rows), np.array(offs))
        if not math.isfinite(vol) or vol <= 0:
            return None, "the walls do not enclose a finite volume"
        return PartitionCheck(vol, total, (total - vol) / vol), "box cut by the plane walls"

    # -- helpers -------------------------------------------------------------------------
    def _default_cutoff(self, x, a_max):
        box = self.box
        if box is not None:
            vol = box.volume
        else:
            ext = np.ptp(x, axis=0)
            ext = np.where(ext > 0, ext, max(float(ext.max()), 1.0))
            vol = float(np.prod(ext))
        spacing = (vol / len(x)) ** (1.0 / 3.0)
        return DEFAULT_CUTOFF_SPACINGS * spacing + (a_max if self.radical else 0.0)

    def _check_cutoff_size(self, cut, n, x):
        box = self.box
        if box is None:
            return
        expected = n / box.volume * 4.0 / 3.0 * math.pi * cut ** 3
        if expected > MAX_EXPECTED_NEIGHBORS:
            raise ValueError(f"cutoff {cut:g} is far too large for this box: about {expected:.3g} neighbours "
                             f"(images included) per particle; a cell uses at most {_core.MAX_ROWS} planes")

    def _input_error(self, res, x):
        return input_error(res, x, self.box, self.walls)

    def _cell_error(self, i, code, res, x):
        if code == "coincident":
            j = int(np.asarray(res["partner"])[i])
            what = "an image of itself" if j == i else f"particle {j} (or one of its periodic images)"
            return (f"particle {i} at {x[i].tolist()} coincides with {what}: coincident centres have no "
                    "separating plane (remove duplicates)")
        if code == "too_many_rows":
            return (f"particle {i}: its cell needs more than {_core.MAX_ROWS} planes (neighbours and walls); "
                    "the packing is too sparse around it for the cutoff, or the cutoff far too large")
        return f"particle {i}: {code}"

    def __repr__(self) -> str:
        return (f"ParticleCells(N={len(self)}, neighbors={self.neighbors!r}, radical={self.radical}, "
                f"box={self.box!r}, walls={len(self.walls)})")
