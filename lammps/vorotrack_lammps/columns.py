"""Names of the outputs of ``fix voronoi/track``: name -> LAMMPS index (1-based, ``f_ID[k]``).

The fix's own table is ``fix_voronoi_track_columns.h`` (with a one-line meaning per entry);
the tests check that these names, that header and README.md's tables agree.

>>> from vorotrack_lammps import PER_ATOM_COLUMNS, reference
>>> reference("vt", "volume")
'f_vt[1]'
"""

__all__ = ["PER_ATOM_COLUMNS", "GLOBAL_VECTOR", "WALL_REACTION_COMPONENTS", "reference",
           "wall_reaction_reference"]


def _indexed(*names):
    return {name: k + 1 for k, name in enumerate(names)}


#: The per-atom array, ``f_ID[k]`` in ``dump custom`` and ``compute reduce``.
PER_ATOM_COLUMNS = _indexed(
    "volume", "status", "rows", "solid_fraction", "face_area_particles", "face_area_walls",
    "evaluation", "vertex_radius", "wall_rows", "threshold", "pressure", "pressure_energy")

#: The global vector, ``f_ID[k]`` in ``thermo_style custom`` and variables.
GLOBAL_VECTOR = _indexed(
    "exact_updates", "new_cell", "contact_change", "threshold_updates", "open_reference", "mode_exact",
    "approximate", "open_cells", "open_cell_steps", "eps_delta_max", "eps_delta_mean",
    "incomplete_cells", "invalid_cell_steps", "untied", "cells", "steps",
    "check_max_eps_v", "check_mean_eps_v", "check_cell_steps",
    "check_compact_max_eps_v", "check_compact_mean_eps_v", "check_compact_cell_steps",
    "coincident_cells", "selections", "fix_time", "pressure_energy_sum", "pressure_cells",
    "no_pressure_cells", "candidate_faces")

#: Keyword pressure: after GLOBAL_VECTOR, the x, y, z components of the cells' reaction
#: force on each wall (regions, then wall fixes, in the order the fix was given them).
WALL_REACTION_COMPONENTS = 3


def wall_reaction_reference(fix_id: str, wall: int, component: int) -> str:
    """The LAMMPS reference ``f_<fix_id>[k]`` of component (0, 1, 2: x, y, z) of the
    cell-pressure reaction force on wall ``wall`` (0-based, in the fix's wall order)."""
    for value, what in ((wall, "wall"), (component, "component")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{what} must be an integer >= 0, got {value!r}")
    if component >= WALL_REACTION_COMPONENTS:
        raise ValueError(f"component must be 0, 1 or 2 (x, y, z), got {component}")
    return f"f_{fix_id}[{len(GLOBAL_VECTOR) + WALL_REACTION_COMPONENTS * wall + component + 1}]"


def reference(fix_id: str, name: str) -> str:
    """The LAMMPS reference ``f_<fix_id>[k]`` of the output called ``name`` (a per-atom
    column or a global-vector entry; the two tables share no name)."""
    if not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__}")
    for table in (PER_ATOM_COLUMNS, GLOBAL_VECTOR):
        if name in table:
            return f"f_{fix_id}[{table[name]}]"
    raise ValueError(f"name {name!r} is no output of fix voronoi/track; per-atom columns: "
                     f"{', '.join(PER_ATOM_COLUMNS)}; global vector: {', '.join(GLOBAL_VECTOR)}")
