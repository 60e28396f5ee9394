// vorotrack — the cell-pressure term: an energy of a particle's cell volume that resists
// compaction beyond a critical local solid fraction (docs/pressure.md).  One formula for
// the LAMMPS fix (fix voronoi/track ... pressure K phi_c) and the Python function
// vorotrack.cell_pressure.
//
// A cell of volume V around a particle of solid volume V_s = 4/3 pi a^3 has the local
// solid fraction phi = V_s / V and, below the critical volume V_c = V_s / phi_c,
//
//     E(V) = K [ V_s ln(V_c / V) - phi_c (V_c - V) ],     p = -dE/dV = K (phi - phi_c),
//
// and E = p = 0 for V >= V_c.  E and p are continuous at V_c (both vanish there), E is
// convex in V and grows without bound as V -> 0.  The force on particle k is
// F_k = sum_i p_i dV_i/dx_k (particle_rows.hpp gives dV/dx through the row Jacobians).
#pragma once

#include <cmath>

namespace vorotrack {

struct CellPressure {
    double pressure;  // p = K (phi - phi_c) for V < V_c, else 0
    double energy;    // E >= 0
};

// The pressure and energy of one cell of volume V (finite, > 0) around a solid volume
// V_s >= 0, stiffness K and critical solid fraction phi_c (> 0).  Written in
// u = 1 - V / V_c so that E = K V_s [-log1p(-u) - u] keeps its accuracy near V_c, where
// the two terms of the defining formula cancel.
inline CellPressure cell_pressure(double V, double V_s, double K, double phi_c) noexcept {
    const double V_c = V_s / phi_c;
    if (!(V < V_c) || !(V > 0.0)) return {0.0, 0.0};
    const double u = 1.0 - V / V_c;
    return {K * (V_s / V - phi_c), K * V_s * (-std::log1p(-u) - u)};
}

// The solid volume 4/3 pi a^3 of a sphere of radius a.
inline double sphere_volume(double a) noexcept { return (4.0 * M_PI / 3.0) * a * a * a; }

}  // namespace vorotrack
