// vorotrack — the Chebyshev centre of a polyhedron {x : n_k . x <= h_k} (unit normals): the
// centre x of the largest ball inside it, and its radius rho.  A point as deep inside as
// the cell allows, from which every plane is at least rho away: normalise_cell moves a
// general-f cell whose origin is outside it there, so that its length scale becomes its
// own size (thin or far cells included) rather than its distance from the origin.
//
// The linear program  max rho  s.t.  n_k . x + rho <= h_k  is solved through its dual,
//     min sum_k h_k y_k   s.t.   sum_k y_k (n_k, 1) = (0, 0, 0, 1),  y >= 0,
// which has only four equality rows: a revised simplex method with a 4 x 4 basis,
// factorised afresh at every step (stable; the cells are small), Bland's rule against
// cycling (the right-hand side is highly degenerate), two phases.  The centre is the
// dual's simplex multiplier (x, rho).  Only the rare general-f cells with the origin
// outside take this path.
#pragma once

#include <cmath>
#include <utility>

#include "tolerance.hpp"

namespace vorotrack {
namespace detail {

enum class CentreOutcome {
    found,      // x, rho set (rho <= 0: the polyhedron has no interior)
    unbounded,  // arbitrarily large balls fit: 0 is not in the hull of the normals
    failed,     // singular basis or no progress: use another point
};

// PB = LU of a 4 x 4 matrix (partial pivoting, LAPACK-style row swaps).
struct Lu4 {
    double a[4][4];
    int swap[4];

    bool factor(const double B[4][4]) noexcept {
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) a[i][j] = B[i][j];
        for (int k = 0; k < 4; ++k) {
            int p = k;
            for (int i = k + 1; i < 4; ++i)
                if (std::fabs(a[i][k]) > std::fabs(a[p][k])) p = i;
            if (!(std::fabs(a[p][k]) > 0.0)) return false;
            swap[k] = p;
            if (p != k)
                for (int j = 0; j < 4; ++j) std::swap(a[k][j], a[p][j]);
            for (int i = k + 1; i < 4; ++i) {
                a[i][k] /= a[k][k];
                for (int j = k + 1; j < 4; ++j) a[i][j] -= a[i][k] * a[k][j];
            }
        }
        return true;
    }
    // B x = r, in place.
    void solve(double r[4]) const noexcept {
        for (int k = 0; k < 4; ++k) std::swap(r[k], r[swap[k]]);
        for (int i = 1; i < 4; ++i)
            for (int j = 0; j < i; ++j) r[i] -= a[i][j] * r[j];
        for (int i = 3; i >= 0; --i) {
            for (int j = i + 1; j < 4; ++j) r[i] -= a[i][j] * r[j];
            r[i] /= a[i][i];
        }
    }
    // B^T x = r, in place: U^T y = r, L^T v = y, x = P^T v.
    void solve_transposed(double r[4]) const noexcept {
        for (int i = 0; i < 4; ++i) {
            for (int j = 0; j < i; ++j) r[i] -= a[j][i] * r[j];
            r[i] /= a[i][i];
        }
        for (int i = 3; i >= 0; --i)
            for (int j = i + 1; j < 4; ++j) r[i] -= a[j][i] * r[j];
        for (int k = 3; k >= 0; --k) std::swap(r[k], r[swap[k]]);
    }
};

// normal: m unit normals, h: m offsets of size ~1 (normalised).  Columns 0..m-1 are the
// rows (n_k, 1) with cost h_k; m..m+3 the artificial unit columns of phase 1.
inline CentreOutcome chebyshev_centre(const double (*normal)[3], const double* h, int m, double x[3],
                                      double& rho) noexcept {
    constexpr double cost_tolerance = chebyshev_cost_tolerance;  // tolerance.hpp, with why
    constexpr double pivot_tolerance = chebyshev_pivot_tolerance;
    constexpr double phase1_residual = chebyshev_phase1_residual;
    const int max_steps = chebyshev_steps_per_row * m + chebyshev_steps_base;
    int basis[4] = {m, m + 1, m + 2, m + 3};
    auto column = [&](int j, double a[4]) {
        if (j < m) {
            a[0] = normal[j][0], a[1] = normal[j][1], a[2] = normal[j][2], a[3] = 1.0;
        } else {
            a[0] = a[1] = a[2] = a[3] = 0.0;
            a[j - m] = 1.0;
        }
    };
    int phase = 1;
    bool optimal = false;
    double pi[4];
    for (int step = 0; step < max_steps; ++step) {
        auto cost = [&](int j) { return phase == 1 ? (j >= m ? 1.0 : 0.0) : (j >= m ? 0.0 : h[j]); };
        double B[4][4];
        for (int i = 0; i < 4; ++i) {
            double a[4];
            column(basis[i], a);
            for (int r = 0; r < 4; ++r) B[r][i] = a[r];
        }
        Lu4 lu;
        if (!lu.factor(B)) return CentreOutcome::failed;
        double beta[4] = {0.0, 0.0, 0.0, 1.0};
        lu.solve(beta);
        for (int i = 0; i < 4; ++i) pi[i] = cost(basis[i]);
        lu.solve_transposed(pi);
        // Bland: the lowest-index improving column (artificials never re-enter).
        int q = -1;
        for (int j = 0; j < m && q < 0; ++j) {
            if (basis[0] == j || basis[1] == j || basis[2] == j || basis[3] == j) continue;
            double a[4];
            column(j, a);
            const double reduced = cost(j) - (pi[0] * a[0] + pi[1] * a[1] + pi[2] * a[2] + pi[3] * a[3]);
            if (reduced < -cost_tolerance * (1.0 + std::fabs(cost(j)))) q = j;
        }
        if (q < 0) {
            if (phase == 2) {
                optimal = true;
                break;
            }
            double left = 0.0;
            for (int i = 0; i < 4; ++i)
                if (basis[i] >= m) left += std::fabs(beta[i]);
            if (left > phase1_residual) return CentreOutcome::unbounded;
            phase = 2;
            continue;
        }
        double w[4];
        column(q, w);
        lu.solve(w);
        // Ratio test; an artificial still basic in phase 2 sits at zero and must stay there,
        // so it leaves first whenever the entering column touches its row.
        int leave = -1;
        double best = 0.0;
        for (int i = 0; i < 4; ++i) {
            double ratio;
            if (phase == 2 && basis[i] >= m && std::fabs(w[i]) > pivot_tolerance) {
                ratio = 0.0;
            } else if (w[i] > pivot_tolerance) {
                ratio = std::fmax(beta[i], 0.0) / w[i];
            } else {
                continue;
            }
            if (leave < 0 || ratio < best || (ratio == best && basis[i] < basis[leave])) leave = i, best = ratio;
        }
        if (leave < 0) return CentreOutcome::failed;  // dual unbounded: the polyhedron is empty
        basis[leave] = q;
    }
    if (!optimal) return CentreOutcome::failed;
    x[0] = pi[0], x[1] = pi[1], x[2] = pi[2];
    rho = pi[3];
    return std::isfinite(rho) && std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2])
               ? CentreOutcome::found
               : CentreOutcome::failed;
}

}  // namespace detail
}  // namespace vorotrack
