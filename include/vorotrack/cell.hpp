// vorotrack — a cell's input, its normalised form shared by the engines, and its results.
//
// A cell is P = {x : R x <= f} (SPEC E1): n rows r_k (row-major, n x 3) and offsets f_k,
// tied f_k = |r_k|^2 (SPEC E2) when f is null.  Engines work on a *normalised* copy
// (unit normals, offsets in units of the cell length scale) so that every zero test in
// tolerance.hpp is scale-free; `write_cell_outputs` maps their results back.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "tolerance.hpp"

namespace vorotrack {

// Fixed capacity: rows per cell.  All scratch is sized by it, so no engine allocates.
inline constexpr int max_rows = 128;

enum class Status : int {
    bounded = 0,        // finite volume
    unbounded = 1,      // P contains a ray: volume = +inf (SPEC §3.5)
    empty = 2,          // P has no interior (empty or flat): volume = 0 (SPEC §3.2)
    too_many_rows = 3,  // n > max_rows: nothing computed
    non_finite = 4,     // a row or offset is NaN/inf: nothing computed
};

inline const char* status_name(Status s) noexcept {
    switch (s) {
        case Status::bounded: return "bounded";
        case Status::unbounded: return "unbounded";
        case Status::empty: return "empty";
        case Status::too_many_rows: return "too_many_rows";
        case Status::non_finite: return "non_finite";
    }
    return "unknown";
}

// Per-row outputs, each optional (null = not wanted).  Shapes: n, n x 3, n x 3, n x 3, n.
struct CellOutputs {
    double* face_areas = nullptr;      // A_k
    double* face_centroids = nullptr;  // c_k (zeros where A_k = 0)
    double* gradient = nullptr;        // G = G^R + 2 diag(G^f) R, dV/dR for tied f (SPEC E20, E21)
    double* gradient_R = nullptr;      // dV/dR at fixed f (SPEC E21)
    double* gradient_f = nullptr;      // dV/df at fixed R (SPEC E21)

    bool wants_faces() const noexcept {
        return face_areas || face_centroids || gradient || gradient_R || gradient_f;
    }
    bool wants_moments() const noexcept { return face_centroids || gradient || gradient_R; }
};

struct CellSummary {
    double volume = 0.0;
    Status status = Status::empty;
    int n_faces = 0;     // rows with a face of non-zero area (0 unless bounded)
    int bad_row = -1;    // the offending row for non_finite / too_many_rows
    // Largest |v| over the cell's vertices (inf if unbounded, 0 if empty); computed with the
    // moments (only when `out` asks for centroids or gradients), else 0.  A cell built from
    // the neighbours closer than D is the true Voronoi cell when this is <= D/2.
    double max_vertex_distance = 0.0;
};

// The cell after removing zero rows and normalising: row a (active) is input row index[a],
// with unit normal normal[a] and offset offset[a] = (f - r.origin) / (|r| * length_scale),
// i.e. coordinates y = (x - origin) / length_scale.  The origin is 0 unless a general-f cell
// had to be moved to an interior point (see solve_cell).
struct NormalisedCell {
    int n_input = 0;
    int n_active = 0;
    double length_scale = 1.0;
    double origin[3] = {0.0, 0.0, 0.0};  // input units
    double shift[3] = {0.0, 0.0, 0.0};   // origin / length_scale: vertex v (normalised) is at v + shift
    int index[max_rows];
    int partner[max_rows];      // the kept antiparallel row of the same direction, or -1
    double normal[max_rows][3];
    double offset[max_rows];
    double row_norm[max_rows];  // |r_k| of the input row
};

// What an engine produces, in the normalised frame, per active row.
struct FaceSums {
    double volume = 0.0;
    double max_vertex_norm2 = 0.0;  // max |v|^2 over vertices (filled with the moments)
    double area[max_rows];        // A_a
    double moment[max_rows][3];   // integral of x over face a
};

// Divide the offsets by a length scale of the cell: the largest offset, but at most twice
// the smallest one when the origin is strictly inside (a far redundant row, e.g. a distant
// wall, must not shrink the cell in normalised units, where every test compares with
// `tolerance`).  A cone through the origin (all offsets 0) keeps its scale.
inline void rescale(NormalisedCell& cell) noexcept {
    double lo = std::numeric_limits<double>::infinity(), hi = 0.0;
    for (int a = 0; a < cell.n_active; ++a) {
        lo = std::min(lo, cell.offset[a]);
        hi = std::max(hi, std::fabs(cell.offset[a]));
    }
    double scale = lo > 0.0 ? std::min(hi, 2.0 * lo) : hi;
    if (!(scale > 0.0)) scale = 1.0;
    for (int a = 0; a < cell.n_active; ++a) cell.offset[a] /= scale;
    cell.length_scale *= scale;
    for (int l = 0; l < 3; ++l) cell.shift[l] = cell.origin[l] / cell.length_scale;
}

// SPEC §3.2 once per cell, shared by the engines: rows whose unit normals are parallel or
// antiparallel within `tolerance` (|n_a x n_b| <= tolerance) form a group, closed
// transitively so that the verdict cannot depend on the order of comparison.  Of each
// orientation in a group only the innermost row is kept (smallest offset, the lowest index
// on an exact tie: a duplicated plane belongs to the lower index); the others, redundant,
// are removed.  Two kept antiparallel rows leave a slab: empty if it has negative width,
// flat (V = 0) if its width is zero within `tolerance`, else each is the other's partner.
inline Status merge_dependent_rows(NormalisedCell& cell) noexcept {
    const int m = cell.n_active;
    int group[max_rows];
    for (int a = 0; a < m; ++a) group[a] = a;
    auto root = [&](int a) {
        while (group[a] != a) a = group[a] = group[group[a]];
        return a;
    };
    bool any = false;
    for (int a = 0; a < m; ++a) {
        const double* na = cell.normal[a];
        for (int b = a + 1; b < m; ++b) {
            const double* nb = cell.normal[b];
            const double dot = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2];
            if (std::fabs(dot) < 0.99) continue;  // cheap, and rarely taken (predictable): far from (anti)parallel
            const double cx = na[1] * nb[2] - na[2] * nb[1];
            const double cy = na[2] * nb[0] - na[0] * nb[2];
            const double cz = na[0] * nb[1] - na[1] * nb[0];
            if (cx * cx + cy * cy + cz * cz > tolerance * tolerance) continue;
            const int ra = root(a), rb = root(b);
            if (ra != rb) group[std::max(ra, rb)] = std::min(ra, rb);
            any = true;
        }
    }
    for (int a = 0; a < m; ++a) cell.partner[a] = -1;
    if (!any) return Status::bounded;
    // Innermost row of each orientation (relative to the group's root) per group.
    int best_same[max_rows], best_opposite[max_rows];
    for (int a = 0; a < m; ++a) best_same[a] = best_opposite[a] = -1;
    auto inner = [&](int a, int b) { return b < 0 || cell.offset[a] < cell.offset[b] || (cell.offset[a] == cell.offset[b] && a < b); };
    for (int a = 0; a < m; ++a) {
        const int g = root(a);
        const double* ng = cell.normal[g];
        const double* na = cell.normal[a];
        int& best = (na[0] * ng[0] + na[1] * ng[1] + na[2] * ng[2] > 0.0) ? best_same[g] : best_opposite[g];
        if (inner(a, best)) best = a;
    }
    for (int g = 0; g < m; ++g) {
        if (root(g) != g || best_opposite[g] < 0) continue;
        const double width = cell.offset[best_same[g]] + cell.offset[best_opposite[g]];
        if (!(width > tolerance)) return Status::empty;  // empty, or flat: P has no interior
        cell.partner[best_same[g]] = best_opposite[g];
        cell.partner[best_opposite[g]] = best_same[g];
    }
    // Keep the chosen rows, in input order.
    int kept = 0, new_index[max_rows];
    for (int a = 0; a < m; ++a) new_index[a] = -1;
    for (int a = 0; a < m; ++a) {
        const int g = root(a);
        if (a != best_same[g] && a != best_opposite[g]) continue;
        new_index[a] = kept++;
    }
    for (int a = 0; a < m; ++a) {
        const int b = new_index[a];
        if (b < 0) continue;
        const int p = cell.partner[a];
        cell.index[b] = cell.index[a];
        for (int l = 0; l < 3; ++l) cell.normal[b][l] = cell.normal[a][l];
        cell.offset[b] = cell.offset[a];
        cell.partner[b] = p < 0 ? -1 : new_index[p];
    }
    cell.n_active = kept;
    return Status::bounded;
}

// Validate and normalise.  Returns Status::bounded when the cell is ready for an engine;
// otherwise the final status (non_finite, too_many_rows, empty from an infeasible zero
// row, unbounded when no row is left: P = R^3).  SPEC §3.1.  merge_rows = false skips
// merge_dependent_rows (no partners): for an engine that detects such rows by itself.
inline Status normalise_cell(const double* R, const double* f, int n, NormalisedCell& cell,
                             int& bad_row, bool merge_rows = true) noexcept {
    bad_row = -1;
    cell.n_input = n;
    cell.n_active = 0;
    if (n > max_rows || n < 0) {
        bad_row = n > max_rows ? max_rows : 0;
        return Status::too_many_rows;
    }
    double max_norm = 0.0, max_abs_f = 0.0;
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        if (!std::isfinite(r[0]) || !std::isfinite(r[1]) || !std::isfinite(r[2]) ||
            (f && !std::isfinite(f[k]))) {
            bad_row = k;
            return Status::non_finite;
        }
        const double norm = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        cell.row_norm[k] = norm;
        if (norm > max_norm) max_norm = norm;
        if (f && std::fabs(f[k]) > max_abs_f) max_abs_f = std::fabs(f[k]);
    }
    double max_offset = 0.0;
    for (int k = 0; k < n; ++k) {
        const double norm = cell.row_norm[k];
        const double fk = f ? f[k] : norm * norm;
        // SPEC §3.1: a zero row reads 0 <= f_k.  Tied f: two coincident centres, ignored.
        if (norm == 0.0 || is_zero(norm, max_norm)) {
            if (f && fk < 0.0 && !is_zero(fk, max_abs_f)) return Status::empty;
            continue;
        }
        const int a = cell.n_active++;
        cell.index[a] = k;
        const double* r = R + 3 * k;
        for (int l = 0; l < 3; ++l) cell.normal[a][l] = r[l] / norm;
        cell.offset[a] = fk / norm;
        if (std::fabs(cell.offset[a]) > max_offset) max_offset = std::fabs(cell.offset[a]);
    }
    if (cell.n_active == 0) return Status::unbounded;  // no constraint left: P = R^3
    for (int l = 0; l < 3; ++l) cell.origin[l] = cell.shift[l] = 0.0;
    cell.length_scale = 1.0;
    (void)max_offset;
    rescale(cell);
    if (!merge_rows) {
        for (int a = 0; a < cell.n_active; ++a) cell.partner[a] = -1;
        return Status::bounded;
    }
    return merge_dependent_rows(cell);
}

// Is the (current) origin strictly inside every half-space?  Always true for tied f.
inline bool origin_strictly_inside(const NormalisedCell& cell) noexcept {
    for (int a = 0; a < cell.n_active; ++a)
        if (!(cell.offset[a] > tolerance)) return false;
    return true;
}

// Move the origin by t (normalised units) and renormalise the offsets.
inline void shift_origin(NormalisedCell& cell, const double t[3]) noexcept {
    for (int a = 0; a < cell.n_active; ++a) {
        const double* nk = cell.normal[a];
        cell.offset[a] -= nk[0] * t[0] + nk[1] * t[1] + nk[2] * t[2];
    }
    for (int l = 0; l < 3; ++l) cell.origin[l] += t[l] * cell.length_scale;
    rescale(cell);
}

// Map an engine's normalised face sums back to input units and fill the outputs.
// SPEC (E5) for the volume, (E20)-(E21) for the gradients.
inline CellSummary write_cell_outputs(const double* R, const NormalisedCell& cell,
                                      const FaceSums& sums, Status status,
                                      const CellOutputs& out) noexcept {
    CellSummary summary;
    summary.status = status;
    const int n = cell.n_input;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (status != Status::bounded) {
        // Unbounded: faces may be infinite, derivatives undefined.  Empty: all zero.
        const double fill = status == Status::empty ? 0.0 : nan;
        summary.max_vertex_distance = status == Status::unbounded ? std::numeric_limits<double>::infinity() : 0.0;
        summary.volume = status == Status::unbounded ? std::numeric_limits<double>::infinity()
                         : status == Status::empty   ? 0.0
                                                     : nan;
        for (int k = 0; k < n; ++k) {
            if (out.face_areas) out.face_areas[k] = fill;
            if (out.gradient_f) out.gradient_f[k] = fill;
            for (int l = 0; l < 3; ++l) {
                if (out.face_centroids) out.face_centroids[3 * k + l] = fill;
                if (out.gradient) out.gradient[3 * k + l] = fill;
                if (out.gradient_R) out.gradient_R[3 * k + l] = fill;
            }
        }
        return summary;
    }
    const double L = cell.length_scale;
    summary.volume = sums.volume * L * L * L;
    summary.max_vertex_distance = std::sqrt(sums.max_vertex_norm2) * L;
    if (!out.wants_faces()) {
        for (int a = 0; a < cell.n_active; ++a)
            if (is_face(sums.area[a])) ++summary.n_faces;
        return summary;
    }
    for (int k = 0; k < n; ++k) {
        if (out.face_areas) out.face_areas[k] = 0.0;
        if (out.gradient_f) out.gradient_f[k] = 0.0;
        for (int l = 0; l < 3; ++l) {
            if (out.face_centroids) out.face_centroids[3 * k + l] = 0.0;
            if (out.gradient) out.gradient[3 * k + l] = 0.0;
            if (out.gradient_R) out.gradient_R[3 * k + l] = 0.0;
        }
    }
    for (int a = 0; a < cell.n_active; ++a) {
        // Areas at the level of rounding noise (vertex or edge contact) are not faces.
        if (!is_face(sums.area[a])) continue;
        ++summary.n_faces;
        const int k = cell.index[a];
        const double area = sums.area[a] * L * L;
        const double norm = cell.row_norm[k];
        const double gf = area / norm;  // dV/df_k = A_k / |r_k|   SPEC (E21)
        if (out.face_areas) out.face_areas[k] = area;
        if (out.gradient_f) out.gradient_f[k] = gf;
        for (int l = 0; l < 3; ++l) {
            // First moment about the input origin: about the normalised origin, plus the
            // shift times the area.
            const double moment = sums.moment[a][l] * L * L * L + cell.origin[l] * area;
            const double gR = -moment / norm;  // SPEC (E21)
            if (out.face_centroids) out.face_centroids[3 * k + l] = moment / area;
            if (out.gradient_R) out.gradient_R[3 * k + l] = gR;
            if (out.gradient) out.gradient[3 * k + l] = gR + 2.0 * gf * R[3 * k + l];
        }
    }
    return summary;
}

// Run an engine, `face_sums(const NormalisedCell&, FaceSums&, bool with_moments) -> Status`,
// on the cell {x : R x <= f} and fill the outputs.  A general-f cell whose origin is not
// strictly inside is first moved to an interior point: with the origin far outside, the
// signed pyramids of (E5) cancel and the offsets lose the cell's scale.  The point is the
// area-weighted mean of the face centroids (a convex combination of boundary points, so
// inside P up to rounding), refined by at most `origin_passes` passes.
template <class FaceSumsFn>
CellSummary solve_cell(const double* R, const double* f, int n, const CellOutputs& out,
                       FaceSumsFn&& face_sums) noexcept {
    constexpr int origin_passes = 3;
    NormalisedCell cell;
    FaceSums sums;
    int bad_row = -1;
    Status status = normalise_cell(R, f, n, cell, bad_row);
    bool final_pass = status == Status::bounded;
    if (final_pass && f) {
        for (int pass = 0; pass < origin_passes && !origin_strictly_inside(cell); ++pass) {
            // "empty" here may only mean that the faces are small against the current
            // length scale (the origin is far away); any area at all gives a point.
            const Status trial = face_sums(cell, sums, true);
            double t[3] = {0.0, 0.0, 0.0}, total = 0.0;
            for (int a = 0; a < cell.n_active; ++a) {
                total += sums.area[a];
                for (int l = 0; l < 3; ++l) t[l] += sums.moment[a][l];
            }
            if (trial == Status::unbounded || !(total > 0.0)) {
                status = trial;
                final_pass = false;
                break;
            }
            for (int l = 0; l < 3; ++l) t[l] /= total;
            shift_origin(cell, t);
        }
    }
    if (final_pass) status = face_sums(cell, sums, out.wants_moments());
    CellSummary summary = write_cell_outputs(R, cell, sums, status, out);
    summary.bad_row = bad_row;
    return summary;
}

}  // namespace vorotrack
