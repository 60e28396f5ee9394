"""Which outputs of ``fix voronoi/track`` the compaction study reads, by name: the indices
of its global vector and per-atom array live here and nowhere else (the deck gets its
thermo and dump columns from :data:`THERMO_COLUMNS` and :data:`DUMP_COLUMNS`)."""
from __future__ import annotations

#: Global vector entries (f_vt[k]) the study reports.
GLOBAL = {
    "exact_updates": 1, "new_cell": 2, "contact_change": 3, "threshold": 4,
    "open_reference": 5, "mode_exact": 6, "approx_evals": 7, "open_cells": 8,
    "max_eps_delta": 10, "mean_eps_delta": 11, "untied": 14,
    "check_max_eps_v": 17, "check_mean_eps_v": 18, "check_cell_steps": 19,
    "check_compact_max_eps_v": 20, "check_compact_mean_eps_v": 21,
    "check_compact_cell_steps": 22,
}

#: Per-atom columns (f_vt[k]) the study dumps.
PER_ATOM = {"volume": 1, "status": 2, "solid_fraction": 4}

#: Status code of a bounded cell (per-atom column "status").
BOUNDED = 0


def global_key(name: str) -> str:
    """The thermo column of global entry ``name``, e.g. 'threshold' -> 'f_vt[4]'."""
    return f"f_vt[{GLOBAL[name]}]"


def per_atom_key(name: str) -> str:
    """The dump column of per-atom entry ``name``, e.g. 'status' -> 'f_vt[2]'."""
    return f"f_vt[{PER_ATOM[name]}]"


#: The fix's entries in the thermo output of the tracked modes (after the deck's own columns).
THERMO_COLUMNS = " ".join(global_key(n) for n in GLOBAL)
#: The fix's columns in the dump of the tracked modes (after id x y z radius).
DUMP_COLUMNS = " ".join(per_atom_key(n) for n in PER_ATOM)
