// vorotrack — Lasserre's recursive projection (SPEC §2) with every special-case rule of
// SPEC §3, and the face moments of SPEC §4 for the gradient.  The reference engine:
// Theta(n^3) per cell, no adjacency, no allocation.
//
// It runs on a NormalisedCell (unit normals n_k, offsets h_k in units of the cell length
// scale), which leaves every formula of SPEC §2 unchanged (a row may be scaled by any
// positive factor) and makes the zero tests of tolerance.hpp scale-free.
#pragma once

#include <cmath>
#include <limits>

#include "cell.hpp"
#include "tolerance.hpp"

namespace vorotrack {
namespace detail {

// One face's projected polygon F'_k = {y : S y <= g} (SPEC E9).
struct ProjectedFace {
    int count = 0;
    int row[max_rows];         // active row j of each line
    double s[max_rows][2];     // s_j
    double g[max_rows];        // g_j
    double s_norm[max_rows];   // |s_j|
    double g_unit[max_rows];   // g_j / |s_j|: signed distance of line j from the origin
};

enum class FaceOutcome { ok, skip, unbounded };

// SPEC (E7)-(E9).  Dependent rows (SPEC §3.2) were merged once per cell by
// merge_dependent_rows, with the same cross-product test: no row left is parallel to row
// k, and its antiparallel partner, if any, holds on the whole of plane k.
inline FaceOutcome project_face(const NormalisedCell& cell, int k, int gamma, ProjectedFace& face) noexcept {
    const double* nk = cell.normal[k];
    const double hk = cell.offset[k];
    const int m0 = gamma == 0 ? 1 : 0, m1 = gamma == 2 ? 1 : 2;  // SPEC (E9a)
    face.count = 0;
    for (int j = 0; j < cell.n_active; ++j) {
        if (j == k || j == cell.partner[k]) continue;
        const double* nj = cell.normal[j];
        const double p = nj[gamma] / nk[gamma];
        const int c = face.count;
        face.row[c] = j;
        face.s[c][0] = nj[m0] - p * nk[m0];
        face.s[c][1] = nj[m1] - p * nk[m1];
        face.g[c] = cell.offset[j] - p * hk;
        face.s_norm[c] = std::sqrt(face.s[c][0] * face.s[c][0] + face.s[c][1] * face.s[c][1]);
        // |s_j| ~ |n_j x n_k| > tolerance after the merge; a zero here is impossible.
        if (!(face.s_norm[c] > 0.0)) continue;
        face.g_unit[c] = face.g[c] / face.s_norm[c];
        ++face.count;
    }
    // SPEC §3.5 rule 2: a face with no constraint left is a whole plane.
    return face.count == 0 ? FaceOutcome::unbounded : FaceOutcome::ok;
}

// SPEC §3.3 for one face, decided once per face rather than per edge: lines whose
// directions are (anti)parallel within `tolerance` (the sine of their angle) form groups,
// closed transitively, so that near-coincident lines cannot each leave the edge to the
// other.  Of each orientation in a group only the innermost line stays (smallest signed
// distance, the lowest index on an exact tie: coincident lines count once); the others
// hold on it and are dropped.  Two antiparallel lines left bound a strip: none (negative
// width) or a segment (zero width) means a face of zero area.  Returns false for such a face.
inline bool merge_parallel_lines(const ProjectedFace& face, bool live[], int partner[]) noexcept {
    const int m = face.count;
    int group[max_rows];
    for (int i = 0; i < m; ++i) {
        group[i] = i;
        live[i] = true;
        partner[i] = -1;
    }
    auto root = [&](int i) {
        while (group[i] != i) i = group[i] = group[group[i]];
        return i;
    };
    bool any = false;
    for (int i = 0; i < m; ++i)
        for (int j = i + 1; j < m; ++j) {
            const double cross = face.s[i][0] * face.s[j][1] - face.s[i][1] * face.s[j][0];
            if (std::fabs(cross) > tolerance * face.s_norm[i] * face.s_norm[j]) continue;
            const int ri = root(i), rj = root(j);
            if (ri != rj) group[std::max(ri, rj)] = std::min(ri, rj);
            any = true;
        }
    if (!any) return true;
    int best_same[max_rows], best_opposite[max_rows];
    for (int i = 0; i < m; ++i) best_same[i] = best_opposite[i] = -1;
    for (int i = 0; i < m; ++i) {
        const int g = root(i);
        const bool same = face.s[i][0] * face.s[g][0] + face.s[i][1] * face.s[g][1] > 0.0;
        int& best = same ? best_same[g] : best_opposite[g];
        if (best < 0 || face.g_unit[i] < face.g_unit[best] || (face.g_unit[i] == face.g_unit[best] && i < best))
            best = i;
    }
    for (int i = 0; i < m; ++i) {
        const int g = root(i);
        live[i] = i == best_same[g] || i == best_opposite[g];
    }
    for (int g = 0; g < m; ++g) {
        if (root(g) != g || best_opposite[g] < 0) continue;
        const int a = best_same[g], b = best_opposite[g];
        if (!(face.g_unit[a] + face.g_unit[b] > tolerance)) return false;  // empty strip or a segment
        partner[a] = b;
        partner[b] = a;
    }
    return true;
}

}  // namespace detail

// Face areas, first moments and volume of a normalised cell.  Returns bounded, unbounded
// or empty.  WithMoments = false skips the first moments (volume and areas only).
template <bool WithMoments>
Status lasserre_face_sums(const NormalisedCell& cell, FaceSums& sums) noexcept {
    detail::ProjectedFace face;
    sums.volume = 0.0;
    sums.max_vertex_norm2 = 0.0;
    bool any_face = false;
    for (int k = 0; k < cell.n_active; ++k) {
        sums.area[k] = 0.0;
        sums.moment[k][0] = sums.moment[k][1] = sums.moment[k][2] = 0.0;
    }
    for (int k = 0; k < cell.n_active; ++k) {
        const double* nk = cell.normal[k];
        // SPEC (E7): project along the largest component (first on ties).
        int gamma = 0;
        if (std::fabs(nk[1]) > std::fabs(nk[gamma])) gamma = 1;
        if (std::fabs(nk[2]) > std::fabs(nk[gamma])) gamma = 2;
        const int M[2] = {gamma == 0 ? 1 : 0, gamma == 2 ? 1 : 2};

        const detail::FaceOutcome outcome = detail::project_face(cell, k, gamma, face);
        if (outcome == detail::FaceOutcome::skip) continue;
        if (outcome == detail::FaceOutcome::unbounded) return Status::unbounded;
        bool live[max_rows];
        int line_partner[max_rows];
        if (!detail::merge_parallel_lines(face, live, line_partner)) continue;  // zero area

        double area_proj = 0.0;          // A'_k   SPEC (E13)
        double I[3] = {0.0, 0.0, 0.0};   // I_kl   SPEC (E25)
        for (int j = 0; j < face.count; ++j) {
            if (!live[j]) continue;
            const double sj0 = face.s[j][0], sj1 = face.s[j][1];
            const int b = std::fabs(sj1) > std::fabs(sj0) ? 1 : 0;  // SPEC (E11)
            const int a = 1 - b;
            const double sja = face.s[j][a], sjb = face.s[j][b], gj = face.g[j];
            double u_plus = std::numeric_limits<double>::infinity();
            double u_minus = -std::numeric_limits<double>::infinity();
            for (int i = 0; i < face.count; ++i) {
                // Lines merged away hold on line j; its partner holds on all of it.
                if (i == j || !live[i] || i == line_partner[j]) continue;
                const double sia = face.s[i][a], sib = face.s[i][b];
                // t_i * s_jb (SPEC E14), formed without dividing by s_jb; not zero after
                // merge_parallel_lines.
                const double cross = sia * sjb - sib * sja;
                // h_i / t_i  (SPEC E14, E15)
                const double u = (face.g[i] * sjb - sib * gj) / cross;
                if ((cross > 0.0) == (sjb > 0.0)) {
                    if (u < u_plus) u_plus = u;
                } else {
                    if (u > u_minus) u_minus = u;
                }
            }
            // SPEC §3.5 rule 1: a non-empty edge without both end points is a ray.
            if (u_plus == std::numeric_limits<double>::infinity() ||
                u_minus == -std::numeric_limits<double>::infinity())
                return Status::unbounded;
            const double length = u_plus - u_minus;  // L''_kj   SPEC (E16), §3.4
            if (!(length > 0.0)) continue;
            const double weight = gj / std::fabs(sjb);
            area_proj += 0.5 * weight * length;  // SPEC (E13)
            if constexpr (WithMoments) {
                const double U = 0.5 * (u_plus * u_plus - u_minus * u_minus);  // SPEC (E26)
                I[M[a]] += weight * U / 3.0;                                     // SPEC (E25)
                I[M[b]] += weight * ((gj * length - sja * U) / sjb) / 3.0;       // SPEC (E27)
                // The edge's end points in 3-D: x_alpha = z, x_beta from line j (E14),
                // x_gamma from plane k (E9b).
                for (const double z : {u_plus, u_minus}) {
                    double v[3];
                    v[M[a]] = z;
                    v[M[b]] = (gj - sja * z) / sjb;
                    v[gamma] = (cell.offset[k] - nk[M[0]] * v[M[0]] - nk[M[1]] * v[M[1]]) / nk[gamma];
                    for (int l = 0; l < 3; ++l) v[l] += cell.shift[l];  // about the input origin
                    const double r2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
                    if (r2 > sums.max_vertex_norm2) sums.max_vertex_norm2 = r2;
                }
            }
        }
        const double cos_gamma = std::fabs(nk[gamma]);
        const double area = area_proj / cos_gamma;  // SPEC (E6)
        sums.area[k] = area;
        sums.volume += cell.offset[k] * area / 3.0;  // SPEC (E5)
        if (is_face(area)) any_face = true;
        if constexpr (WithMoments) {
            // SPEC (E28): the moment along the projection axis from the other two.
            I[gamma] = (cell.offset[k] * area_proj - nk[M[0]] * I[M[0]] - nk[M[1]] * I[M[1]]) / nk[gamma];
            for (int l = 0; l < 3; ++l) sums.moment[k][l] = I[l] / cos_gamma;  // SPEC (E22)
        }
    }
    return any_face ? Status::bounded : Status::empty;
}

// Volume (and, if `out` asks for them, face areas, centroids and gradients) of the cell
// {x : R x <= f}; f = nullptr means tied f_k = |r_k|^2.  R is n x 3, row-major.
inline CellSummary lasserre_cell(const double* R, const double* f, int n,
                                 const CellOutputs& out = {}) noexcept {
    return solve_cell(R, f, n, out, [](const NormalisedCell& cell, FaceSums& sums, bool moments) {
        return moments ? lasserre_face_sums<true>(cell, sums) : lasserre_face_sums<false>(cell, sums);
    });
}

}  // namespace vorotrack
