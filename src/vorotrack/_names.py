"""The core's names and codes, read from the C++ core (src/vorotrack/_names_bind.cpp
exports them from the enums' name functions), never copied: statuses, engines, tracker
evaluations, modes and rules, neighbour modes, particle input errors, the ids of the box
faces, and the tolerances of include/vorotrack/tolerance.hpp."""
from __future__ import annotations

from . import _core


def _codes(table) -> dict:
    """name -> code, in code order."""
    return {name: code for name, code in table}


def _names_by_code(table) -> tuple:
    """The names of an enum numbered 0, 1, ..., n-1, indexed by code."""
    by_code = {code: name for name, code in table}
    if sorted(by_code) != list(range(len(by_code))):
        raise ImportError(f"vorotrack._core: codes {sorted(by_code)} are not 0..n-1 (a mismatched build)")
    return tuple(by_code[k] for k in range(len(by_code)))


#: Status names, indexed by the core's status code (cell.hpp, Status).
STATUS_NAMES: tuple = _names_by_code(_core.STATUS)
#: The exact engines (engine.hpp, Engine); "auto" picks the fastest one exact for the input.
ENGINES: dict = _codes(_core.ENGINE)
#: Tracker evaluation code -> name (tracker.hpp, Evaluation): the non-negative codes, then -1.
EVALUATIONS: dict = {code: name for name, code in sorted(_core.EVALUATION, key=lambda nc: (nc[1] < 0, nc[1]))}
#: Tracker modes and update rules (tracker.hpp, TrackMode and UpdateRule).
TRACK_MODES: dict = _codes(_core.TRACK_MODE)
UPDATE_RULES: dict = _codes(_core.UPDATE_RULE)
#: Neighbour modes of per-particle cells (particle_cells.hpp, NeighborMode).
NEIGHBOR_MODES: dict = _codes(_core.NEIGHBOR_MODE)
#: Particle input errors, indexed by code (domain.hpp, ParticleError).
PARTICLE_ERRORS: tuple = _names_by_code(_core.PARTICLE_ERROR)
#: Ids of the faces of a non-periodic box axis (domain.hpp, box_face_id; voro++'s numbering).
BOX_FACE_IDS: dict = dict(_core.BOX_FACE_IDS)
#: The user's walls are numbered on from the box faces: walls[k] has id FIRST_WALL_ID - k.
FIRST_WALL_ID: int = int(_core.FIRST_WALL_ID)
#: Every tolerance and numerical constant of the core, by its name in tolerance.hpp.
TOLERANCES: dict = dict(_core.TOLERANCES)
