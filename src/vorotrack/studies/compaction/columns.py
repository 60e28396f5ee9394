"""Which outputs of ``fix voronoi/track`` the compaction study reads, by name.  The
indices come from the fix's one table (``vorotrack_lammps.GLOBAL_VECTOR`` and
``PER_ATOM_COLUMNS``, the Python names of lammps/fix_voronoi_track_columns.h); the deck
gets its thermo and dump columns from :func:`thermo_columns` and :func:`dump_columns`.

The study keeps a few shorter names of its own in its results (``threshold`` for the
fix's ``threshold_updates``, ...): :data:`FIX_NAME` maps them."""
from __future__ import annotations

from ..._lammps import INSTALL_HINT, LammpsError

#: The global-vector entries the study reports, by the study's name -> the fix's name.
FIX_NAME = {
    "exact_updates": "exact_updates", "new_cell": "new_cell", "contact_change": "contact_change",
    "threshold": "threshold_updates", "open_reference": "open_reference", "mode_exact": "mode_exact",
    "approx_evals": "approximate", "open_cells": "open_cells", "max_eps_delta": "eps_delta_max",
    "mean_eps_delta": "eps_delta_mean", "untied": "untied",
    "check_max_eps_v": "check_max_eps_v", "check_mean_eps_v": "check_mean_eps_v",
    "check_cell_steps": "check_cell_steps", "check_compact_max_eps_v": "check_compact_max_eps_v",
    "check_compact_mean_eps_v": "check_compact_mean_eps_v", "check_compact_cell_steps": "check_compact_cell_steps",
    "fix_time": "fix_time",
}
#: The study's names of the global entries, in the order of the thermo output.
GLOBAL = tuple(FIX_NAME)
#: The per-atom columns the study dumps (the fix's names).
PER_ATOM = ("volume", "status", "solid_fraction")

#: Status code of a bounded cell (per-atom column "status").
BOUNDED = 0

#: The fix's reference in LAMMPS input: f_<FIX_ID>[k].
FIX_ID = "vt"


def _fix_tables():
    try:
        import vorotrack_lammps
    except ImportError:
        raise LammpsError(INSTALL_HINT) from None
    return vorotrack_lammps


def global_key(name: str) -> str:
    """The thermo column of the study's global entry ``name``, e.g. 'threshold' -> 'f_vt[4]'."""
    return _fix_tables().reference(FIX_ID, FIX_NAME[name])


def per_atom_key(name: str) -> str:
    """The dump column of per-atom entry ``name``, e.g. 'status' -> 'f_vt[2]'."""
    if name not in PER_ATOM:
        raise KeyError(name)
    return _fix_tables().reference(FIX_ID, name)


def thermo_columns() -> str:
    """The fix's entries in the thermo output of the tracked modes (after the deck's own columns)."""
    return " ".join(global_key(n) for n in GLOBAL)


def dump_columns() -> str:
    """The fix's columns in the dump of the tracked modes (after id x y z radius)."""
    return " ".join(per_atom_key(n) for n in PER_ATOM)
