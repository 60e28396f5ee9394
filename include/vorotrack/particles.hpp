// vorotrack — the row builders the LAMMPS fix called before the row policy of
// particle_rows.hpp existed, now thin names over it.  New code calls neighbor_row and
// wall_row directly; this header goes once the fix builds its rows from the stage.
#pragma once

#include "particle_rows.hpp"

namespace vorotrack {

// Bisector row of neighbour d: r = d / 2, tied (SPEC §1).  d != 0.
inline Row bisector_row(const double d[3]) noexcept {
    Row row{{0.0, 0.0, 0.0}, 0.0, true};
    neighbor_row(d, 0.0, 0.0, false, row);
    return row;
}

// Radical-plane row (SPEC E45, E46, E48) under the row policy's tie rule.  d != 0.
inline Row radical_row(const double d[3], double a_i, double a_j) noexcept {
    Row row{{0.0, 0.0, 0.0}, 0.0, true};
    neighbor_row(d, a_i, a_j, true, row);
    return row;
}

// The tangent plane at a wall's closest point p to the particle at x, tied: r = p - x.
// Zero when x lies on the wall; wall_row (an untied row through the centre) handles that.
inline Row contact_point_row(const double p[3], const double x[3]) noexcept {
    Row row{{p[0] - x[0], p[1] - x[1], p[2] - x[2]}, 0.0, true};
    row.f = row.r[0] * row.r[0] + row.r[1] * row.r[1] + row.r[2] * row.r[2];
    return row;
}

}  // namespace vorotrack
