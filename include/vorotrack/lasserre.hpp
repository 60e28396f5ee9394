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

enum class FaceOutcome { ok, skip, unbounded, empty };

// SPEC (E7)-(E9) with the 3-D dependence rules of SPEC §3.2.
inline FaceOutcome project_face(const NormalisedCell& cell, int k, int gamma, ProjectedFace& face) noexcept {
    const double* nk = cell.normal[k];
    const double hk = cell.offset[k];
    const int m0 = gamma == 0 ? 1 : 0, m1 = gamma == 2 ? 1 : 2;  // SPEC (E9a)
    face.count = 0;
    for (int j = 0; j < cell.n_active; ++j) {
        if (j == k) continue;
        const double* nj = cell.normal[j];
        const double cx = nj[1] * nk[2] - nj[2] * nk[1];
        const double cy = nj[2] * nk[0] - nj[0] * nk[2];
        const double cz = nj[0] * nk[1] - nj[1] * nk[0];
        if (cx * cx + cy * cy + cz * cz <= tolerance * tolerance) {
            // s_j = 0: rows j and k dependent (SPEC §3.2); decided on the unit normals so
            // that faces j and k reach the same verdict.
            const bool parallel = nj[0] * nk[0] + nj[1] * nk[1] + nj[2] * nk[2] > 0.0;
            const double gap = parallel ? cell.offset[j] - hk : cell.offset[j] + hk;
            if (is_zero(gap)) {
                if (!parallel) return FaceOutcome::empty;  // P lies in plane k: V = 0
                if (j < k) return FaceOutcome::skip;       // duplicate: lowest index owns it
                continue;
            }
            if (gap > 0.0) continue;                         // row j holds on all of plane k
            return parallel ? FaceOutcome::skip              // plane k is the redundant one
                            : FaceOutcome::empty;            // disjoint half-spaces: P empty
        }
        const double p = nj[gamma] / nk[gamma];
        const int c = face.count++;
        face.row[c] = j;
        face.s[c][0] = nj[m0] - p * nk[m0];
        face.s[c][1] = nj[m1] - p * nk[m1];
        face.g[c] = cell.offset[j] - p * hk;
        face.s_norm[c] = std::sqrt(face.s[c][0] * face.s[c][0] + face.s[c][1] * face.s[c][1]);
        face.g_unit[c] = face.g[c] / face.s_norm[c];
    }
    // SPEC §3.5 rule 2: a face with no constraint left is a whole plane.
    return face.count == 0 ? FaceOutcome::unbounded : FaceOutcome::ok;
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
        if (outcome == detail::FaceOutcome::empty) return Status::empty;
        if (outcome == detail::FaceOutcome::unbounded) return Status::unbounded;

        double area_proj = 0.0;          // A'_k   SPEC (E13)
        double I[3] = {0.0, 0.0, 0.0};   // I_kl   SPEC (E25)
        bool collapsed = false;
        for (int j = 0; j < face.count && !collapsed; ++j) {
            const double sj0 = face.s[j][0], sj1 = face.s[j][1];
            const int b = std::fabs(sj1) > std::fabs(sj0) ? 1 : 0;  // SPEC (E11)
            const int a = 1 - b;
            const double sja = face.s[j][a], sjb = face.s[j][b], gj = face.g[j];
            double u_plus = std::numeric_limits<double>::infinity();
            double u_minus = -std::numeric_limits<double>::infinity();
            bool edge_empty = false;
            for (int i = 0; i < face.count; ++i) {
                if (i == j) continue;
                const double sia = face.s[i][a], sib = face.s[i][b];
                // t_i * s_jb (SPEC E14), formed without dividing by s_jb.
                const double cross = sia * sjb - sib * sja;
                if (std::fabs(cross) <= tolerance * face.s_norm[i] * face.s_norm[j]) {
                    // t_i = 0: lines i and j (anti)parallel in the face (SPEC §3.3).
                    const bool parallel = sia * sja + sib * sjb > 0.0;
                    const double gap = parallel ? face.g_unit[i] - face.g_unit[j]
                                                : face.g_unit[i] + face.g_unit[j];
                    if (is_zero(gap)) {
                        if (!parallel) { collapsed = true; break; }  // face is a segment
                        if (i < j) { edge_empty = true; break; }     // coincident: lowest owns
                        continue;
                    }
                    if (gap > 0.0) continue;       // row i holds on all of line j
                    edge_empty = true;             // h_i < 0, either sign of q_i [added]
                    break;
                }
                // h_i / t_i  (SPEC E14, E15)
                const double u = (face.g[i] * sjb - sib * gj) / cross;
                if ((cross > 0.0) == (sjb > 0.0)) {
                    if (u < u_plus) u_plus = u;
                } else {
                    if (u > u_minus) u_minus = u;
                }
            }
            if (collapsed) break;
            if (edge_empty) continue;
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
        if (collapsed) continue;  // SPEC §3.3: zero-area face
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
