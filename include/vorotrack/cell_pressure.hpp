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

// E / (K V_s) = -ln(1 - u) - u of u = 1 - V / V_c in (0, 1), to a few ulp: near V_c (u up
// to energy_series_max_u) by the series -ln(1 - u) = 2 atanh(t), t = u / (2 - u), whose
// first term less u is u^2 / (2 - u) without cancellation and whose rest converges as t^2
// <= 1/49 (energy_series_terms terms reach 1e-17 relative there); beyond, -ln(V / V_c) - u
// loses nothing (the result is >= 0.037) and std::log costs half of std::log1p.
inline constexpr double energy_series_max_u = 0.25;
inline constexpr int energy_series_terms = 9;

inline double pressure_energy_factor(double u, double w) noexcept {
    if (u > energy_series_max_u) return -std::log(w) - u;
    const double t = u / (2.0 - u), q = t * t;
    double sum = 1.0 / (2 * energy_series_terms + 1);  // sum_{k=1..terms} q^(k-1) / (2k + 1), Horner
    for (int k = energy_series_terms - 1; k >= 1; --k) sum = 1.0 / (2 * k + 1) + q * sum;
    return u * u / (2.0 - u) + 2.0 * t * q * sum;
}

// The pressure and energy of one cell of volume V (finite, > 0) around a solid volume
// V_s >= 0, stiffness K and critical solid fraction phi_c (> 0).  Written in
// u = 1 - V / V_c so that E = K V_s [-ln(1 - u) - u] keeps its accuracy near V_c, where
// the two terms of the defining formula cancel (pressure_energy_factor).
inline CellPressure cell_pressure(double V, double V_s, double K, double phi_c) noexcept {
    const double V_c = V_s / phi_c;
    if (!(V < V_c) || !(V > 0.0)) return {0.0, 0.0};
    const double w = V / V_c;
    const double u = 1.0 - w;
    return {K * (V_s / V - phi_c), K * V_s * pressure_energy_factor(u, w)};
}

// The solid volume 4/3 pi a^3 of a sphere of radius a.
inline double sphere_volume(double a) noexcept { return (4.0 * M_PI / 3.0) * a * a * a; }

}  // namespace vorotrack
