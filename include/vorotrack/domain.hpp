// vorotrack — the domain of a particle system: walls behind one interface (plane,
// cylinder; the faces of a non-periodic box are plane walls) and their ids, the box
// (periodic images, triclinic), and the input checks that wrap positions into it.
//
// A wall is seen from a particle centre x through `wall_contact`: the outward unit normal
// n of the wall's tangent plane at the point of the wall closest to x, and the gap
// (distance from x to that plane, negative outside).  The row policy (particle_rows.hpp)
// turns a contact into a row; nothing else needs to know the wall's shape.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace vorotrack {

enum class WallKind : int { plane = 0, cylinder = 1 };

// A plane wall {x : normal . x <= offset} (|normal| = 1, pointing out of the domain), or a
// cylinder of `radius` around the axis through `point` with unit direction `axis`,
// particles inside.  `id` (negative) names the wall in faces and keys.
struct Wall {
    WallKind kind = WallKind::plane;
    int id = -1;
    double normal[3] = {0.0, 0.0, 1.0};
    double offset = 0.0;
    double point[3] = {0.0, 0.0, 0.0};
    double axis[3] = {0.0, 0.0, 1.0};
    double radius = 0.0;

    static Wall plane(const double n[3], double offset, int id) noexcept {
        Wall w;
        w.kind = WallKind::plane;
        w.id = id;
        for (int l = 0; l < 3; ++l) w.normal[l] = n[l];
        w.offset = offset;
        return w;
    }
    // The tangent plane at a surface point p with outward unit normal n (e.g. the closest
    // point a LAMMPS region or wall fix reports): a plane wall through p.
    static Wall tangent_plane(const double p[3], const double n[3], int id) noexcept {
        return plane(n, n[0] * p[0] + n[1] * p[1] + n[2] * p[2], id);
    }
    static Wall cylinder(const double point[3], const double axis[3], double radius, int id) noexcept {
        Wall w;
        w.kind = WallKind::cylinder;
        w.id = id;
        for (int l = 0; l < 3; ++l) {
            w.point[l] = point[l];
            w.axis[l] = axis[l];
        }
        w.radius = radius;
        return w;
    }
};

// Box ids of the faces of a non-periodic axis, as voro++ numbers its container walls:
// -1 / -2 the lower / upper face of axis 0 (s_0 = 0 / 1), -3 / -4 axis 1, -5 / -6 axis 2.
inline int box_face_id(int axis, bool upper) noexcept { return -1 - 2 * axis - (upper ? 1 : 0); }

// A wall seen from a particle centre.
struct WallContact {
    double gap = 0.0;     // distance from the centre to the tangent plane (< 0: outside)
    double normal[3] = {0.0, 0.0, 0.0};  // outward unit normal of the tangent plane
    double rho = 0.0;     // cylinder: distance of the centre from the axis
    bool on_axis = false; // cylinder: centre on the axis, no unique closest point
};

inline WallContact wall_contact(const Wall& w, const double x[3]) noexcept {
    WallContact c;
    if (w.kind == WallKind::plane) {
        for (int l = 0; l < 3; ++l) c.normal[l] = w.normal[l];
        c.gap = w.offset - (w.normal[0] * x[0] + w.normal[1] * x[1] + w.normal[2] * x[2]);
        return c;
    }
    double v[3] = {x[0] - w.point[0], x[1] - w.point[1], x[2] - w.point[2]};
    const double along = v[0] * w.axis[0] + v[1] * w.axis[1] + v[2] * w.axis[2];
    for (int l = 0; l < 3; ++l) v[l] -= along * w.axis[l];
    c.rho = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    c.on_axis = !(c.rho > 0.0);
    for (int l = 0; l < 3; ++l) c.normal[l] = c.on_axis ? 0.0 : v[l] / c.rho;
    c.gap = w.radius - c.rho;  // SPEC (E44a): the tangent plane at the closest point
    return c;
}

// The axis-aligned bounding box of n points (all zero for n = 0).
inline void bounding_box(const double* x, int64_t n, double lo[3], double hi[3]) noexcept {
    for (int l = 0; l < 3; ++l) lo[l] = hi[l] = 0.0;
    for (int64_t i = 0; i < n; ++i)
        for (int l = 0; l < 3; ++l) {
            const double v = x[3 * i + l];
            if (i == 0 || v < lo[l]) lo[l] = v;
            if (i == 0 || v > hi[l]) hi[l] = v;
        }
}

// ---------------------------------------------------------------------------------------
// The box.

// x = lo + H s with H upper triangular, columns a = (lx, 0, 0), b = (xy, ly, 0),
// c = (xz, yz, lz) (LAMMPS's tilt factors); s in [0, 1)^3 inside the box.
struct ParticleDomain {
    bool has_box = false;
    double lo[3] = {0.0, 0.0, 0.0};
    double H[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};  // row-major
    bool periodic[3] = {false, false, false};
    std::vector<Wall> walls;  // the user's plane and cylinder walls (not the box's faces)

    bool any_periodic() const noexcept { return has_box && (periodic[0] || periodic[1] || periodic[2]); }
    double volume() const noexcept { return H[0] * H[4] * H[8]; }
};

// The domain of a box lo + H s (H row-major, upper triangular), periodic per axis, no walls.
inline ParticleDomain box_domain(const double lo[3], const double H[9], const bool periodic[3]) noexcept {
    ParticleDomain dom;
    dom.has_box = true;
    std::copy(lo, lo + 3, dom.lo);
    std::copy(H, H + 9, dom.H);
    std::copy(periodic, periodic + 3, dom.periodic);
    return dom;
}

inline void upper_triangular_inverse(const double H[9], double Hi[9]) noexcept {
    // H = [[a, b, c], [0, d, e], [0, 0, f]]
    const double a = H[0], b = H[1], c = H[2], d = H[4], e = H[5], f = H[8];
    Hi[0] = 1.0 / a;
    Hi[1] = -b / (a * d);
    Hi[2] = (b * e - c * d) / (a * d * f);
    Hi[3] = 0.0;
    Hi[4] = 1.0 / d;
    Hi[5] = -e / (d * f);
    Hi[6] = 0.0;
    Hi[7] = 0.0;
    Hi[8] = 1.0 / f;
}

// The face walls of the non-periodic axes of the box: for axis a the plane s_a = 0 (normal
// -g_a / |g_a|) and s_a = 1 (normal g_a / |g_a|), with g_a row a of H^-1.
inline std::vector<Wall> box_face_walls(const ParticleDomain& dom) {
    std::vector<Wall> out;
    if (!dom.has_box) return out;
    double Hi[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
    upper_triangular_inverse(dom.H, Hi);
    for (int a = 0; a < 3; ++a) {
        if (dom.periodic[a]) continue;
        const double g[3] = {Hi[3 * a], Hi[3 * a + 1], Hi[3 * a + 2]};
        const double gn = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        const double n[3] = {g[0] / gn, g[1] / gn, g[2] / gn};
        // Corner of the upper face: lo + column a of H.
        const double up[3] = {dom.lo[0] + dom.H[a], dom.lo[1] + dom.H[3 + a], dom.lo[2] + dom.H[6 + a]};
        const double down[3] = {-n[0], -n[1], -n[2]};
        out.push_back(Wall::plane(down, -(n[0] * dom.lo[0] + n[1] * dom.lo[1] + n[2] * dom.lo[2]), box_face_id(a, false)));
        out.push_back(Wall::plane(n, n[0] * up[0] + n[1] * up[1] + n[2] * up[2], box_face_id(a, true)));
    }
    return out;
}

// ---------------------------------------------------------------------------------------
// Input checks.

enum class ParticleError : int32_t {
    none = 0,
    non_finite_position = 1,
    bad_radius = 2,          // negative or non-finite
    outside_box = 3,         // a non-periodic axis: s outside [0, 1]
    outside_wall = 4,        // beyond a plane wall or outside a cylinder
    on_cylinder_axis = 5,    // no unique closest point on the cylinder
    coincident = 6,          // two centres (or a centre and an image of itself) coincide
    too_many_rows = 7,       // more than max_rows planes needed
    bad_box = 8,             // non-finite box, or a box without volume
};

inline const char* particle_error_name(ParticleError e) noexcept {
    switch (e) {
        case ParticleError::none: return "none";
        case ParticleError::non_finite_position: return "non_finite_position";
        case ParticleError::bad_radius: return "bad_radius";
        case ParticleError::outside_box: return "outside_box";
        case ParticleError::outside_wall: return "outside_wall";
        case ParticleError::on_cylinder_axis: return "on_cylinder_axis";
        case ParticleError::coincident: return "coincident";
        case ParticleError::too_many_rows: return "too_many_rows";
        case ParticleError::bad_box: return "bad_box";
    }
    return "unknown";
}

struct ParticleCheck {
    ParticleError error = ParticleError::none;
    int64_t particle = -1;  // the first offending particle
    int wall = 0;           // the wall's id for outside_wall / on_cylinder_axis
    int axis = -1;          // the box axis for outside_box
};

// Check the input and write the positions wrapped into the box along periodic axes
// (`wrapped`, n x 3).  Particles on a face of a non-periodic axis, on a plane wall or on
// a cylinder are inside (their cell has a face through its centre, SPEC §3.6).
inline ParticleCheck prepare_particles(const double* x, const double* radius, int64_t n,
                                       const ParticleDomain& dom, double* wrapped) noexcept {
    ParticleCheck check;
    auto fail = [&](ParticleError e, int64_t i) {
        check.error = e;
        check.particle = i;
        return check;
    };
    double Hi[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
    if (dom.has_box) {
        for (int k = 0; k < 9; ++k)
            if (!std::isfinite(dom.H[k])) return fail(ParticleError::bad_box, -1);
        for (int l = 0; l < 3; ++l)
            if (!std::isfinite(dom.lo[l])) return fail(ParticleError::bad_box, -1);
        if (!(dom.H[0] > 0.0 && dom.H[4] > 0.0 && dom.H[8] > 0.0) || dom.H[3] != 0.0 || dom.H[6] != 0.0 ||
            dom.H[7] != 0.0)
            return fail(ParticleError::bad_box, -1);
        upper_triangular_inverse(dom.H, Hi);
    }
    for (int64_t i = 0; i < n; ++i) {
        const double* xi = x + 3 * i;
        if (!std::isfinite(xi[0]) || !std::isfinite(xi[1]) || !std::isfinite(xi[2]))
            return fail(ParticleError::non_finite_position, i);
        if (!std::isfinite(radius[i]) || radius[i] < 0.0) return fail(ParticleError::bad_radius, i);
        double* w = wrapped + 3 * i;
        w[0] = xi[0];
        w[1] = xi[1];
        w[2] = xi[2];
        if (dom.has_box) {
            const double u[3] = {xi[0] - dom.lo[0], xi[1] - dom.lo[1], xi[2] - dom.lo[2]};
            double s[3];
            for (int a = 0; a < 3; ++a) s[a] = Hi[3 * a] * u[0] + Hi[3 * a + 1] * u[1] + Hi[3 * a + 2] * u[2];
            bool moved = false;
            for (int a = 0; a < 3; ++a) {
                if (dom.periodic[a]) {
                    if (s[a] < 0.0 || s[a] >= 1.0) {
                        s[a] -= std::floor(s[a]);
                        if (s[a] >= 1.0) s[a] = 0.0;
                        moved = true;
                    }
                } else if (s[a] < 0.0 || s[a] > 1.0) {
                    check.axis = a;
                    return fail(ParticleError::outside_box, i);
                }
            }
            if (moved)
                for (int r = 0; r < 3; ++r)
                    w[r] = dom.lo[r] + dom.H[3 * r] * s[0] + dom.H[3 * r + 1] * s[1] + dom.H[3 * r + 2] * s[2];
        }
        for (const Wall& wall : dom.walls) {
            const WallContact c = wall_contact(wall, w);
            if (c.on_axis || c.gap < 0.0) {
                check.wall = wall.id;
                return fail(c.on_axis ? ParticleError::on_cylinder_axis : ParticleError::outside_wall, i);
            }
        }
    }
    return check;
}

}  // namespace vorotrack
