// vorotrack — the domain of a particle system: walls behind one interface (plane,
// cylinder; the faces of a non-periodic box are plane walls), and their ids.
//
// A wall is seen from a particle centre x through `wall_contact`: the outward unit normal
// n of the wall's tangent plane at the point of the wall closest to x, and the gap
// (distance from x to that plane, negative outside).  The row policy (particle_rows.hpp)
// turns a contact into a row; nothing else needs to know the wall's shape.
#pragma once

#include <cmath>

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

}  // namespace vorotrack
