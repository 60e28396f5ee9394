// vorotrack — rows of a particle's cell from positions, radii and walls (SPEC §7), and the
// chain rule from dV/dR to derivatives with respect to positions and radii.
//
// Coordinates are centred on the particle i.  A neighbour j at d = x_j - x_i (minimum
// image already applied) bounds the cell by its bisector (equal radii) or its radical
// plane (power cells); a wall bounds it by the plane through the foot of the perpendicular.
#pragma once

#include <cmath>

namespace vorotrack {

// A cell row: normal r and offset f of r.x <= f; tied means f = |r|^2 (SPEC E2).
struct Row {
    double r[3];
    double f;
    bool tied;
};

// Bisector row of neighbour d: r = d / 2, tied (SPEC §1).
inline Row bisector_row(const double d[3]) noexcept {
    Row row{{0.5 * d[0], 0.5 * d[1], 0.5 * d[2]}, 0.0, true};
    row.f = row.r[0] * row.r[0] + row.r[1] * row.r[1] + row.r[2] * row.r[2];
    return row;
}

// Radical-plane row (SPEC E45, E46): d.x <= c = (|d|^2 + a_i^2 - a_j^2)/2.  When
// lambda = c/|d|^2 > 0 the row is r = lambda d, tied; otherwise the untied row (d, c)
// (the centre of i is not inside its power cell, SPEC §3.6).  |d| must be > 0.
inline Row radical_row(const double d[3], double a_i, double a_j) noexcept {
    const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    const double c = 0.5 * (dd + a_i * a_i - a_j * a_j);
    const double lambda = c / dd;
    if (lambda > 0.0) {
        Row row{{lambda * d[0], lambda * d[1], lambda * d[2]}, lambda * c, true};
        return row;
    }
    return Row{{d[0], d[1], d[2]}, c, false};
}

// Plane wall {x : n.x <= w} in absolute coordinates (n a unit normal pointing out of the
// domain), particle at x: r = (w - n.x) n, tied (SPEC E44).  The gap w - n.x must be > 0.
inline Row plane_wall_row(const double n[3], double w, const double x[3]) noexcept {
    const double gap = w - (n[0] * x[0] + n[1] * x[1] + n[2] * x[2]);
    Row row{{gap * n[0], gap * n[1], gap * n[2]}, gap * gap, true};
    return row;
}

// A wall given by the closest point p of its surface to the particle at x (what LAMMPS
// regions and fix wall/gran report): the tangent plane at p, r = p - x, tied.  For a plane
// this is plane_wall_row (SPEC E44), for a cylinder cylinder_wall_row (SPEC E44a).
inline Row contact_point_row(const double p[3], const double x[3]) noexcept {
    Row row{{p[0] - x[0], p[1] - x[1], p[2] - x[2]}, 0.0, true};
    row.f = row.r[0] * row.r[0] + row.r[1] * row.r[1] + row.r[2] * row.r[2];
    return row;
}

// Cylindrical wall of radius Rc around the axis through p with unit direction a, particle
// at x inside: the tangent plane at the closest point, r = (Rc - rho) n_hat, tied
// (SPEC E44a).  Returns false (row untouched) when x is on the axis (rho = 0: no unique
// closest point) or not inside.
inline bool cylinder_wall_row(const double p[3], const double a[3], double Rc, const double x[3],
                              Row& row) noexcept {
    double v[3] = {x[0] - p[0], x[1] - p[1], x[2] - p[2]};
    const double along = v[0] * a[0] + v[1] * a[1] + v[2] * a[2];
    for (int l = 0; l < 3; ++l) v[l] -= along * a[l];
    const double rho = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(rho > 0.0) || !(rho < Rc)) return false;
    const double gap = Rc - rho;
    for (int l = 0; l < 3; ++l) row.r[l] = gap * v[l] / rho;
    row.f = gap * gap;
    row.tied = true;
    return true;
}

// d r / d d for a radical row with lambda > 0 (SPEC E47): J = lambda I - (a_i^2 - a_j^2)/|d|^4 d d^T,
// symmetric, written row-major (3 x 3).  Equal radii: J = I/2 (SPEC E43).
inline void radical_jacobian(const double d[3], double a_i, double a_j, double J[9]) noexcept {
    const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    const double lambda = 0.5 * (1.0 + (a_i * a_i - a_j * a_j) / dd);
    const double s = (a_i * a_i - a_j * a_j) / (dd * dd);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) J[3 * r + c] = (r == c ? lambda : 0.0) - s * d[r] * d[c];
}

// d r / d x_i for a plane wall row: -n n^T (SPEC E44).
inline void plane_wall_jacobian(const double n[3], double J[9]) noexcept {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) J[3 * r + c] = -n[r] * n[c];
}

// d r / d x_i for a cylinder wall row (SPEC E44a):
// -n n^T + (Rc - rho)/rho (I - a a^T - n n^T).  Returns false on the axis.
inline bool cylinder_wall_jacobian(const double p[3], const double a[3], double Rc, const double x[3],
                                   double J[9]) noexcept {
    double v[3] = {x[0] - p[0], x[1] - p[1], x[2] - p[2]};
    const double along = v[0] * a[0] + v[1] * a[1] + v[2] * a[2];
    for (int l = 0; l < 3; ++l) v[l] -= along * a[l];
    const double rho = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (!(rho > 0.0)) return false;
    const double n[3] = {v[0] / rho, v[1] / rho, v[2] / rho};
    const double t = (Rc - rho) / rho;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            J[3 * r + c] = -n[r] * n[c] + t * ((r == c ? 1.0 : 0.0) - a[r] * a[c] - n[r] * n[c]);
    return true;
}

// y = J^T g for a row-major 3 x 3 J: the chain rule dV/dx = (dr/dx)^T dV/dr.
inline void apply_transpose(const double J[9], const double g[3], double y[3]) noexcept {
    for (int c = 0; c < 3; ++c) y[c] = J[c] * g[0] + J[3 + c] * g[1] + J[6 + c] * g[2];
}

}  // namespace vorotrack
