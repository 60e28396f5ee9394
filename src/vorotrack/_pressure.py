"""The cell-pressure term for snapshots: energies, pressures and forces of
E_i = K [V_s,i ln(V_c,i / V_i) - phi_c (V_c,i - V_i)] (V_i < V_c,i = V_s,i / phi_c) on the
cells of :class:`ParticleCells` (docs/pressure.md).  The formula is the C++ core's
(vorotrack/cell_pressure.hpp), the one the LAMMPS fix's keyword ``pressure K phi_c`` uses."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import _core
from ._particles import ParticleCells
from ._validate import as_real


@dataclass(frozen=True)
class CellPressure:
    """The cell-pressure term of every cell of a :class:`ParticleCells`.

    Attributes
    ----------
    pressure : ndarray, shape (N,)
        p_i = K (phi_i - phi_c) where phi_i > phi_c, else 0.
    energy : ndarray, shape (N,)
        E_i >= 0.
    forces : ndarray, shape (N, 3)
        F_k = sum_i p_i dV_i/dx_k = -dE/dx_k, E = sum_i E_i.
    carries_pressure : ndarray of bool, shape (N,)
        Whether the cell is bounded (status "bounded"); open, empty, incomplete and other
        cells carry no pressure.
    wall_reaction : ndarray, shape (3,)
        The force of the cells on all walls and non-periodic box faces together,
        -sum_k F_k (zero in a periodic box without walls).
    """

    pressure: np.ndarray
    energy: np.ndarray
    forces: np.ndarray
    carries_pressure: np.ndarray
    wall_reaction: np.ndarray

    @property
    def total_energy(self) -> float:
        """E = sum_i E_i."""
        return float(self.energy.sum())

    @property
    def no_pressure_cells(self) -> int:
        """How many cells carry no pressure because they are not bounded."""
        return int((~self.carries_pressure).sum())


def cell_pressure(cells: ParticleCells, K: float, phi_c: float) -> CellPressure:
    """The cell-pressure term of ``cells`` with stiffness ``K`` (> 0) and critical solid
    fraction ``phi_c`` (0 < phi_c <= 1): per-cell pressure and energy, and the forces on
    the particles through the cells' exact derivatives (``ParticleCells(...,
    derivatives=True)``, the default).

    Raises
    ------
    ValueError
        ``cells`` is not a ParticleCells with derivatives, or K or phi_c is out of range.
    """
    if not isinstance(cells, ParticleCells):
        raise ValueError(f"cells must be a ParticleCells, got {type(cells).__name__}")
    k = as_real(K, "K")
    if not (math.isfinite(k) and k > 0):
        raise ValueError(f"K must be finite and > 0, got {K!r}")
    phi = as_real(phi_c, "phi_c")
    if not (phi > 0 and phi <= 1):
        raise ValueError(f"phi_c must be > 0 and <= 1 (a critical solid fraction), got {phi_c!r}")
    if cells.derivatives is None:
        raise ValueError("cell_pressure needs the cells' derivatives: ParticleCells(..., derivatives=True)")
    n = len(cells)
    bounded = cells.status == "bounded"
    V = np.where(bounded, cells.volumes, 0.0).astype(np.float64)  # 0: no pressure
    Vs = np.ascontiguousarray(cells.particle_volumes, dtype=np.float64)
    p = np.empty(n)
    E = np.empty(n)
    _core.cell_pressure(np.ascontiguousarray(V), Vs, k, phi, p, E)
    d = cells.derivatives
    F = np.zeros((n, 3))
    np.add.at(F, d.j, p[d.i][:, None] * d.dV_dx)
    return CellPressure(pressure=p, energy=E, forces=F, carries_pressure=bounded,
                        wall_reaction=-F.sum(axis=0))
