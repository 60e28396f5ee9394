// vorotrack — the one row policy: the rows of a particle's cell from its neighbours and
// walls, tied or untied by one rule, their Jacobians for the chain rule, and their keys.
// ParticleCells, the LAMMPS fix and the Python tracked particles all build rows here, so
// identical input gives identical rows.
//
// Coordinates are centred on the particle i (radius a_i).  A row is the half-space
// {x : r . x <= f}; its plane lies at signed distance h = f / |r| from the centre.
//
//   Row row;
//   RowStatus s = neighbor_row(d, a_i, a_j, radical, row);   // d = x_j + H image - x_i
//   RowStatus s = wall_row(wall, x_i, a_i, row);             // a Wall of domain.hpp
//   neighbor_row_jacobian(d, a_i, a_j, radical, row, J);     // dr/dd, df/dd, d/da_i, d/da_j
//   wall_row_jacobian(wall, x_i, a_i, row, J);               // dr/dx_i, df/dx_i, d/da_i
//   wall_row_jacobian_local(n, gap, dn, a_i, row, J);        // the same from n, gap, dn/dx_i
//   RowDerivative g = chain_rule(J, G_R, G_f);               // dV/d(d or x_i), dV/da_i, dV/da_j
//   tied_neighbor_gradient(d, a_i, a_j, radical, G, dv);     // dV/dd of a tied row, J not formed
//   int64_t key; neighbor_key(id_j, image, key);            // id + image code; walls: wall_key
//   plane_distance_bound(D, a_i, a_max, radical)              // the security test of a cutoff D
//
// Rows (SPEC §1, §7):
//   - neighbour, bisector (radical = false, or a_i == a_j): r = d / 2, tied;
//   - neighbour, radical: d . x <= c = (|d|^2 + a_i^2 - a_j^2) / 2 (SPEC E45), lambda = c / |d|^2;
//     tied r = lambda d, f = |r|^2 (SPEC E46), untied R = d, f = c (SPEC E48);
//   - wall: the tangent plane n . x <= gap at the point of the wall closest to x_i (SPEC E44,
//     E44a); tied r = gap n, f = gap^2, untied R = s n, f = s gap with s = a_i (1 for a
//     point particle).
//   Equal radii give exactly the bisector in both modes: lambda is formed as
//   1/2 + (a_i - a_j)(a_i + a_j) / (2 |d|^2), which is exactly 1/2 when a_i == a_j and has
//   no cancellation for large radii.
//
// The one tie rule: a row is tied when the distance h of its plane from the centre lies
// within [row_tie_min, row_tie_max] times the row's own length (|d| for a neighbour, so
// h / |d| = lambda; a_i for a wall, where only the lower bound applies), and untied
// otherwise.  Both forms are the same half-space, so either gives the exact cell; the tied
// form is the one the tracker follows (V ~ V0 + G0 : dR), the untied one is needed where
// the tied one is impossible (lambda <= 0: the centre outside its power cell; a wall
// through the centre, gap = 0: the row R = s n, f = 0 of SPEC §3.6 is kept, never dropped)
// and where it is badly scaled.  Why the window: the core drops rows shorter than 1e-9 of
// the cell's longest (its relative zero-row test).  A tied row is lambda |d| long, its
// untied form |d|; within the window every tied row stays within 1e3 of its neighbour's
// distance, so the rows of one cell (neighbours at comparable distances) stay within ~1e6
// of each other and none is mistaken for a zero row; outside it the untied form keeps the
// neighbour's own length.  When the core drops only exactly zero rows, both forms stay
// exact and the window only decides trackability, for pairs DEM does not produce: two
// touching spheres have lambda = a_i / (a_i + a_j), inside the window up to a size ratio of
// 999, and lambda > 1e3 needs centres closer than a_i / 44.  A wall's tied row is no
// longer than the cell's other rows (it reaches the engine only when it touches the
// particle or cuts its cell), so walls need only the lower bound: a centre within 1e-3
// a_i of the wall gets the untied row.
//
// Coincident centres (d = 0) and a centre on a cylinder's axis have no row: the functions
// return a status and leave the row untouched; never a silently dropped row.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "domain.hpp"

namespace vorotrack {

// A cell row: normal r and offset f of r . x <= f; tied means f = |r|^2 (SPEC E2).
struct Row {
    double r[3];
    double f;
    bool tied;
};

// The tie window (see the top of this file).
inline constexpr double row_tie_min = 1e-3;
inline constexpr double row_tie_max = 1e3;

// Centres closer than this fraction of the cell's length scale count as coincident: the
// core's relative zero-row test (1e-9 of the longest row) would drop the tiny row of such
// a pair.  Used by the cell stage, which knows the cell's scale; d = 0 exactly is always
// coincident (RowStatus::coincident).
inline constexpr double coincident_tolerance = 1e-8;

enum class RowStatus : int {
    ok = 0,
    coincident = 1,  // neighbour at d = 0: no plane
    on_axis = 2,     // centre on a cylinder wall's axis: no unique closest point
    outside = 3,     // centre outside the wall (gap < 0): the row is filled (untied)
};

// Partial derivatives of one row (r, f).  v is d for a neighbour row (dV_i/dx_j = dV/dd,
// dV_i/dx_i gets -dV/dd) and x_i for a wall row.  dr_dv is row-major: [3 k + l] = dr_k/dv_l.
struct RowJacobian {
    double dr_dv[9];
    double df_dv[3];
    double dr_dai[3];
    double df_dai;
    double dr_daj[3];  // zero for walls
    double df_daj;
};

// dV/dv, dV/da_i, dV/da_j of one row.
struct RowDerivative {
    double dv[3];
    double dai;
    double daj;
};

namespace detail {

inline double dot3(const double a[3], const double b[3]) noexcept { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

// (a_i^2 - a_j^2) / |d|^2 without cancellation or overflow: |d|^2 = s^2 |d / s|^2.
inline double radius_term(const double d[3], double a_i, double a_j) noexcept {
    const double s = std::fmax(std::fabs(d[0]), std::fmax(std::fabs(d[1]), std::fabs(d[2])));
    const double u[3] = {d[0] / s, d[1] / s, d[2] / s};
    return ((a_i - a_j) / s) * ((a_i + a_j) / s) / dot3(u, u);
}

inline void tie(Row& row, const double r[3]) noexcept {
    for (int l = 0; l < 3; ++l) row.r[l] = r[l];
    row.f = dot3(row.r, row.r);
    row.tied = true;
}

inline void zero_jacobian(RowJacobian& J) noexcept {
    for (double& v : J.dr_dv) v = 0.0;
    for (int l = 0; l < 3; ++l) J.df_dv[l] = J.dr_dai[l] = J.dr_daj[l] = 0.0;
    J.df_dai = J.df_daj = 0.0;
}

// The untied wall row's scale: the particle's radius (the cell's natural length), 1 for a
// point particle.  V does not depend on it (scaling a row leaves its half-space).
inline double wall_row_scale(double a_i) noexcept { return a_i > 0.0 ? a_i : 1.0; }

}  // namespace detail

// lambda = c / |d|^2 of a neighbour row (1/2 for bisectors), SPEC (E46).  d != 0.
inline double row_lambda(const double d[3], double a_i, double a_j, bool radical) noexcept {
    if (!radical || a_i == a_j) return 0.5;
    return 0.5 + 0.5 * detail::radius_term(d, a_i, a_j);
}

// The row of neighbour j at d = x_j + H image - x_i.
inline RowStatus neighbor_row(const double d[3], double a_i, double a_j, bool radical, Row& row) noexcept {
    if (d[0] == 0.0 && d[1] == 0.0 && d[2] == 0.0) return RowStatus::coincident;
    const double lambda = row_lambda(d, a_i, a_j, radical);
    if (lambda >= row_tie_min && lambda <= row_tie_max) {
        const double r[3] = {lambda * d[0], lambda * d[1], lambda * d[2]};  // SPEC (E46)
        detail::tie(row, r);
        return RowStatus::ok;
    }
    for (int l = 0; l < 3; ++l) row.r[l] = d[l];  // untied (d, c), SPEC (E48)
    row.f = lambda * detail::dot3(d, d);
    row.tied = false;
    return RowStatus::ok;
}

// The row of a wall for the particle at x_i (absolute coordinates) of radius a_i.
inline RowStatus wall_row(const Wall& w, const double x_i[3], double a_i, Row& row) noexcept {
    const WallContact c = wall_contact(w, x_i);
    if (c.on_axis) return RowStatus::on_axis;
    if (c.gap > 0.0 && c.gap >= row_tie_min * a_i) {
        const double r[3] = {c.gap * c.normal[0], c.gap * c.normal[1], c.gap * c.normal[2]};  // SPEC (E44, E44a)
        detail::tie(row, r);
        return RowStatus::ok;
    }
    const double s = detail::wall_row_scale(a_i);  // untied: through (or near) the centre, SPEC §3.6
    for (int l = 0; l < 3; ++l) row.r[l] = s * c.normal[l];
    row.f = s * c.gap;
    row.tied = false;
    return c.gap < 0.0 ? RowStatus::outside : RowStatus::ok;
}

// Jacobian of neighbor_row's row (the same d, a_i, a_j, radical).
inline void neighbor_row_jacobian(const double d[3], double a_i, double a_j, bool radical, const Row& row,
                                  RowJacobian& J) noexcept {
    detail::zero_jacobian(J);
    const double dd = detail::dot3(d, d);
    if (!row.tied) {  // R = d, f = c: SPEC (E48)
        for (int l = 0; l < 3; ++l) {
            J.dr_dv[4 * l] = 1.0;
            J.df_dv[l] = d[l];
        }
        J.df_dai = radical ? a_i : 0.0;
        J.df_daj = radical ? -a_j : 0.0;
        return;
    }
    // r = lambda d: dr/dd = lambda I - (a_i^2 - a_j^2) / |d|^4 d d^T, SPEC (E47); (E43) for bisectors.
    const double lambda = row_lambda(d, a_i, a_j, radical);
    const double s = radical ? detail::radius_term(d, a_i, a_j) / dd : 0.0;
    for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l) J.dr_dv[3 * k + l] = (k == l ? lambda : 0.0) - s * d[k] * d[l];
    // f = |r|^2: df = 2 r . dr.
    for (int l = 0; l < 3; ++l)
        J.df_dv[l] = 2.0 * (row.r[0] * J.dr_dv[l] + row.r[1] * J.dr_dv[3 + l] + row.r[2] * J.dr_dv[6 + l]);
    if (!radical) return;
    for (int l = 0; l < 3; ++l) {
        J.dr_dai[l] = a_i / dd * d[l];
        J.dr_daj[l] = -a_j / dd * d[l];
    }
    J.df_dai = 2.0 * detail::dot3(row.r, J.dr_dai);
    J.df_daj = 2.0 * detail::dot3(row.r, J.dr_daj);
}

// dV/dd of a tied neighbour row from its tied gradient G (what the tracker keeps, G0),
// without forming the Jacobian: dr/dd = lambda I - s d d^T (SPEC E47, s = (a_i^2 - a_j^2) /
// |d|^4; s = 0 and lambda = 1/2 for bisectors, E43) is symmetric, so
// (dr/dd)^T G = lambda G - s (d . G) d.  The same as chain_rule_tied(J, G).dv of
// neighbor_row_jacobian's J, to rounding (tests/cpp/particle_rows_check.cpp); for the
// force terms that need dV/dd of every row at every step.
inline void tied_neighbor_gradient(const double d[3], double a_i, double a_j, bool radical, const double G[3],
                                   double dv[3]) noexcept {
    const double lambda = row_lambda(d, a_i, a_j, radical);
    if (!radical || a_i == a_j) {
        for (int l = 0; l < 3; ++l) dv[l] = lambda * G[l];
        return;
    }
    const double s = detail::radius_term(d, a_i, a_j) / detail::dot3(d, d);
    const double dG = detail::dot3(d, G);
    for (int l = 0; l < 3; ++l) dv[l] = lambda * G[l] - s * dG * d[l];
}

// Jacobian of a wall row from the wall's local geometry at x_i: the outward unit normal n of
// the closest point, the gap (its distance) and dn/dx_i (row-major, [3 k + l] = dn_k/dx_l: 0
// for a plane); dgap/dx_i = -n for every smooth wall.  wall_row_jacobian and the LAMMPS
// fix's region walls (whose dn it gets from the region) both use this one formula.
inline void wall_row_jacobian_local(const double n[3], double gap, const double dn[9], double a_i,
                                    const Row& row, RowJacobian& J) noexcept {
    detail::zero_jacobian(J);
    if (row.tied) {  // r = gap n: SPEC (E44), (E44a); f = gap^2
        for (int k = 0; k < 3; ++k)
            for (int l = 0; l < 3; ++l) J.dr_dv[3 * k + l] = -n[k] * n[l] + gap * dn[3 * k + l];
        for (int l = 0; l < 3; ++l) J.df_dv[l] = -2.0 * gap * n[l];
        return;
    }
    const double s = detail::wall_row_scale(a_i);  // R = s n, f = s gap
    for (int k = 0; k < 9; ++k) J.dr_dv[k] = s * dn[k];
    for (int l = 0; l < 3; ++l) J.df_dv[l] = -s * n[l];
    if (a_i > 0.0) {
        for (int l = 0; l < 3; ++l) J.dr_dai[l] = n[l];
        J.df_dai = gap;
    }
}

// Jacobian of wall_row's row with respect to x_i (and a_i, through the untied scale).
inline void wall_row_jacobian(const Wall& w, const double x_i[3], double a_i, const Row& row,
                              RowJacobian& J) noexcept {
    const WallContact c = wall_contact(w, x_i);
    if (c.on_axis) {
        detail::zero_jacobian(J);
        return;
    }
    const double* n = c.normal;
    // dn/dx: 0 for a plane, (I - a a^T - n n^T) / rho for a cylinder.
    double dn[9];
    for (int k = 0; k < 3; ++k)
        for (int l = 0; l < 3; ++l)
            dn[3 * k + l] = w.kind == WallKind::plane
                                ? 0.0
                                : ((k == l ? 1.0 : 0.0) - w.axis[k] * w.axis[l] - n[k] * n[l]) / c.rho;
    wall_row_jacobian_local(n, c.gap, dn, a_i, row, J);
}

// The chain rule through one row: dV/dtheta = G^R . dr/dtheta + G^f df/dtheta, with G^R, G^f
// the partials at fixed f and fixed R (SPEC E21; CellOutputs::gradient_R, gradient_f).
inline RowDerivative chain_rule(const RowJacobian& J, const double G_R[3], double G_f) noexcept {
    RowDerivative g;
    for (int l = 0; l < 3; ++l)
        g.dv[l] = G_R[0] * J.dr_dv[l] + G_R[1] * J.dr_dv[3 + l] + G_R[2] * J.dr_dv[6 + l] + G_f * J.df_dv[l];
    g.dai = detail::dot3(G_R, J.dr_dai) + G_f * J.df_dai;
    g.daj = detail::dot3(G_R, J.dr_daj) + G_f * J.df_daj;
    return g;
}

// The same for a tied row from the tied gradient G = G^R + 2 G^f r alone (what the tracker
// keeps): the f terms are 2 r . dr, already inside G.
inline RowDerivative chain_rule_tied(const RowJacobian& J, const double G[3]) noexcept {
    RowDerivative g;
    for (int l = 0; l < 3; ++l) g.dv[l] = G[0] * J.dr_dv[l] + G[1] * J.dr_dv[3 + l] + G[2] * J.dr_dv[6 + l];
    g.dai = detail::dot3(G, J.dr_dai);
    g.daj = detail::dot3(G, J.dr_daj);
    return g;
}

// ---------------------------------------------------------------------------------------
// Keys: what identifies a row from one step to the next (the tracker matches rows by key).
// A neighbour is its id (0 <= id < 2^32) and, when shifted, its periodic image: key = id +
// ((code + 1) << 32), code the image in base 9 (each component in [-4, 4]).  Walls have
// negative keys: a wall's id (Wall::id), or wall_key(wall, sub) for a wall with several
// surfaces (a LAMMPS region).

inline constexpr int image_key_range = 4;

// false when id or an image component is out of range (key untouched).
inline bool neighbor_key(int64_t id, const int32_t image[3], int64_t& key) noexcept {
    if (id < 0 || id >= (int64_t(1) << 32)) return false;
    int64_t code = 0;
    bool shifted = false;
    for (int l = 0; l < 3; ++l) {
        if (image[l] < -image_key_range || image[l] > image_key_range) return false;
        shifted = shifted || image[l] != 0;
        code = code * (2 * image_key_range + 1) + (image[l] + image_key_range);
    }
    key = shifted ? id + ((code + 1) << 32) : id;
    return true;
}

// The inverse of neighbor_key (key >= 0).
inline void decode_neighbor_key(int64_t key, int64_t& id, int32_t image[3]) noexcept {
    id = key & ((int64_t(1) << 32) - 1);
    int64_t code = (key >> 32) - 1;
    for (int l = 2; l >= 0; --l) {
        image[l] = code < 0 ? 0 : static_cast<int32_t>(code % (2 * image_key_range + 1)) - image_key_range;
        if (code >= 0) code /= 2 * image_key_range + 1;
    }
}

inline constexpr int wall_key_sub_bits = 20;  // surfaces per wall: below 2^20

inline int64_t wall_key(int wall, int sub) noexcept {
    return -(1 + (static_cast<int64_t>(wall) << wall_key_sub_bits) + static_cast<int64_t>(sub));
}

// The inverse of wall_key (key < 0).
inline void decode_wall_key(int64_t key, int& wall, int& sub) noexcept {
    const int64_t code = -key - 1;
    wall = static_cast<int>(code >> wall_key_sub_bits);
    sub = static_cast<int>(code & ((int64_t(1) << wall_key_sub_bits) - 1));
}

// ---------------------------------------------------------------------------------------
// Security (cutoff searches): a neighbour at distance >= D has its plane at distance >=
// plane_distance_bound(D) from the centre (a_max the largest radius; the bound increases
// with D since a_i <= a_max), so it cannot cut a cell whose vertices lie within that
// distance; needed_distance(rho) is the D at which the bound reaches rho.

inline double plane_distance_bound(double D, double a_i, double a_max, bool radical) noexcept {
    if (!radical) return 0.5 * D;
    return (D * D + (a_i - a_max) * (a_i + a_max)) / (2.0 * D);  // (|d|^2 + a_i^2 - a_max^2) / (2|d|)
}

inline double needed_distance(double rho, double a_i, double a_max, bool radical) noexcept {
    if (!std::isfinite(rho)) return std::numeric_limits<double>::infinity();
    if (!radical) return 2.0 * rho;
    const double q = rho * rho + (a_max - a_i) * (a_max + a_i);
    return rho + std::sqrt(q > 0.0 ? q : 0.0);
}

}  // namespace vorotrack
