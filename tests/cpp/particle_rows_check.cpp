// The row policy (particle_rows.hpp): every row kind's Jacobians against central finite
// differences, the tie rule at its boundaries, equal radii giving exactly the bisector,
// the radical offset without cancellation (against long double), walls through the
// centre, coincident centres, keys, and ParticleCells' rows equal to the rows the API
// gives for the same (d, a_i, a_j, wall) input.
#include <vorotrack/vorotrack.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "test_random.hpp"

#include "check.hpp"

using namespace vorotrack;
using vorotrack_test::Rng;


// Relative agreement of an analytic derivative with a central difference: the difference's
// error is ~ h^2 (truncation) + u / h (rounding) relative to the row's size.
constexpr double fd_step = 1e-6;
constexpr double fd_tolerance = 1e-6;

static bool close(double a, double b, double scale) { return std::fabs(a - b) <= fd_tolerance * scale; }

// Row as a 4-vector (r, f).
static void as4(const Row& row, double v[4]) {
    for (int l = 0; l < 3; ++l) v[l] = row.r[l];
    v[3] = row.f;
}

// Central differences of a row function F(v) -> Row along v's three components and the two
// radii, compared with the Jacobian.  The tie decision must not change within the step.
template <class RowFn>
static void check_jacobian(const char* what, RowFn&& F, const double v[3], double a_i, double a_j,
                           const RowJacobian& J, double scale) {
    Row base{{0, 0, 0}, 0, true};
    F(v, a_i, a_j, base);
    const double fscale = scale * scale;
    auto compare = [&](const Row& p, const Row& m, double h, const double* dr, double df, const char* part) {
        check(p.tied == base.tied && m.tied == base.tied, "tie decision stable under the step");
        double vp[4], vm[4];
        as4(p, vp);
        as4(m, vm);
        for (int k = 0; k < 3; ++k) {
            const double fd = (vp[k] - vm[k]) / (2 * h);
            if (!close(fd, dr[k], 1.0)) {
                std::printf("  %s %s dr[%d]: analytic %.12g fd %.12g\n", what, part, k, dr[k], fd);
                check(false, "row Jacobian dr", fd - dr[k]);
            }
        }
        const double fd = (vp[3] - vm[3]) / (2 * h);
        if (!close(fd, df, fscale / scale)) {
            std::printf("  %s %s df: analytic %.12g fd %.12g\n", what, part, df, fd);
            check(false, "row Jacobian df", fd - df);
        }
    };
    const double h = fd_step * scale;
    for (int l = 0; l < 3; ++l) {
        double vp[3] = {v[0], v[1], v[2]}, vm[3] = {v[0], v[1], v[2]};
        vp[l] += h;
        vm[l] -= h;
        Row p{{0, 0, 0}, 0, true}, m{{0, 0, 0}, 0, true};
        F(vp, a_i, a_j, p);
        F(vm, a_i, a_j, m);
        const double dr[3] = {J.dr_dv[l], J.dr_dv[3 + l], J.dr_dv[6 + l]};
        compare(p, m, h, dr, J.df_dv[l], "d/dv");
    }
    if (a_i > 0.0) {
        Row p{{0, 0, 0}, 0, true}, m{{0, 0, 0}, 0, true};
        F(v, a_i + h, a_j, p);
        F(v, a_i - h, a_j, m);
        compare(p, m, h, J.dr_dai, J.df_dai, "d/da_i");
    }
    if (a_j > 0.0) {
        Row p{{0, 0, 0}, 0, true}, m{{0, 0, 0}, 0, true};
        F(v, a_i, a_j + h, p);
        F(v, a_i, a_j - h, m);
        compare(p, m, h, J.dr_daj, J.df_daj, "d/da_j");
    }
}

static void neighbour_jacobians() {
    Rng rng(12, 0x70775);
    int tied = 0, untied = 0;
    for (int t = 0; t < 400; ++t) {
        const bool radical = t % 4 != 0;
        double d[3];
        rng.unit(d);
        const double len = rng.uniform(0.5, 3.0);
        for (double& c : d) c *= len;
        double a_i = rng.uniform(0.1, 1.5), a_j = rng.uniform(0.1, 1.5);
        if (t % 5 == 1) a_j = std::sqrt(a_i * a_i + len * len * 1.2);   // lambda < 0: untied
        if (t % 5 == 2) a_j = std::sqrt(a_i * a_i + len * len * 0.999); // lambda ~ 5e-4: untied
        if (t % 5 == 3) a_i = std::sqrt(a_j * a_j + len * len * 3000.0); // lambda ~ 1500: untied
        Row row{{0, 0, 0}, 0, true};
        check(neighbor_row(d, a_i, a_j, radical, row) == RowStatus::ok, "neighbour row ok");
        RowJacobian J;
        neighbor_row_jacobian(d, a_i, a_j, radical, row, J);
        auto F = [&](const double* v, double ai, double aj, Row& r) { neighbor_row(v, ai, aj, radical, r); };
        const double scale = std::fmax(std::fabs(row.r[0]) + std::fabs(row.r[1]) + std::fabs(row.r[2]), len);
        check_jacobian("neighbour", F, d, radical ? a_i : 0.0, radical ? a_j : 0.0, J, scale);
        (row.tied ? tied : untied)++;
        if (row.tied) {
            // tied_neighbor_gradient (J not formed) against chain_rule_tied through J
            double G[3], fast[3];
            rng.unit(G);
            tied_neighbor_gradient(d, a_i, a_j, radical, G, fast);
            const RowDerivative g = chain_rule_tied(J, G);
            const double size = std::fabs(g.dv[0]) + std::fabs(g.dv[1]) + std::fabs(g.dv[2]) +
                                row_lambda(d, a_i, a_j, radical);
            for (int l = 0; l < 3; ++l)
                check(std::fabs(fast[l] - g.dv[l]) <= 1e-14 * size, "tied_neighbor_gradient = J^T G",
                      fast[l] - g.dv[l]);
        }
        // The tie rule: tied exactly inside the window.
        const double lambda = row_lambda(d, a_i, a_j, radical);
        check(row.tied == (lambda >= row_tie_min && lambda <= row_tie_max), "tie rule", lambda);
        if (!radical) check(row.tied && row.r[0] == 0.5 * d[0], "bisector rows are d / 2, tied");
    }
    check(tied > 100 && untied > 100, "both row forms exercised", tied);
}

static void wall_jacobians() {
    Rng rng(13, 0x70775);
    int tied = 0, untied = 0;
    for (int t = 0; t < 300; ++t) {
        const double a_i = t % 7 == 0 ? 0.0 : rng.uniform(0.2, 1.0);
        double x[3] = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
        Wall w;
        if (t % 2 == 0) {
            double n[3];
            rng.unit(n);
            // gap: normal, or zero (the wall through the centre: untied, and so are its
            // neighbours within row_tie_min * a_i on both sides, so the differences stay untied)
            const double gap = t % 6 == 0 && a_i > 0.0 ? 0.0 : rng.uniform(0.05, 1.0);
            w = Wall::plane(n, n[0] * x[0] + n[1] * x[1] + n[2] * x[2] + gap, -7);
        } else {
            double ax[3], p[3] = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
            rng.unit(ax);
            double v[3] = {x[0] - p[0], x[1] - p[1], x[2] - p[2]};
            const double along = v[0] * ax[0] + v[1] * ax[1] + v[2] * ax[2];
            for (int l = 0; l < 3; ++l) v[l] -= along * ax[l];
            const double rho = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            const double gap = t % 6 == 1 && a_i > 0.0 ? 0.5 * row_tie_min * a_i : rng.uniform(0.05, 1.0);
            w = Wall::cylinder(p, ax, rho + gap, -8);
        }
        Row row{{0, 0, 0}, 0, true};
        check(wall_row(w, x, a_i, row) == RowStatus::ok, "wall row ok");
        check(row.tied == (wall_contact(w, x).gap > 0.0 && wall_contact(w, x).gap >= row_tie_min * a_i),
              "wall tie rule");
        RowJacobian J;
        wall_row_jacobian(w, x, a_i, row, J);
        auto F = [&](const double* v, double ai, double, Row& r) { wall_row(w, v, ai, r); };
        // a_i's step must not cross the tie boundary for the untied rows: keep it off when a_i = 0.
        check_jacobian(w.kind == WallKind::plane ? "plane wall" : "cylinder wall", F, x, a_i, 0.0, J, 1.0);
        (row.tied ? tied : untied)++;
        // Tied walls are the foot of the perpendicular: |r| = gap.
        const WallContact c = wall_contact(w, x);
        if (row.tied)
            check(std::fabs(std::sqrt(row.f) - c.gap) <= 1e-14, "tied wall row at the gap", c.gap);
    }
    check(tied > 100 && untied > 20, "both wall row forms exercised", untied);
}

// Equal radii give exactly the bisector, for any size of the radii.
static void equal_radii() {
    Rng rng(14, 0x70775);
    for (int t = 0; t < 200; ++t) {
        double d[3];
        rng.unit(d);
        const double a = std::pow(10.0, rng.uniform(-3.0, 12.0));
        Row rad{{0, 0, 0}, 0, true}, bis{{0, 0, 0}, 0, true};
        neighbor_row(d, a, a, true, rad);
        neighbor_row(d, a, a, false, bis);
        check(std::memcmp(&rad.r, &bis.r, sizeof rad.r) == 0 && rad.f == bis.f && rad.tied && bis.tied,
              "equal radii: bitwise the bisector", a);
    }
}

// lambda - 1/2 = (a_i - a_j)(a_i + a_j) / (2 |d|^2): no cancellation for large, nearly equal radii.
static void radical_offset_accuracy() {
    Rng rng(15, 0x70775);
    double worst = 0.0;
    for (int t = 0; t < 500; ++t) {
        double d[3];
        rng.unit(d);
        const double len = rng.uniform(0.5, 2.0);
        for (double& c : d) c *= len;
        const double a_i = std::pow(10.0, rng.uniform(0.0, 7.0));
        const double a_j = a_i * (1.0 + rng.uniform(-1e-6, 1e-6));
        const long double dd = (long double)d[0] * d[0] + (long double)d[1] * d[1] + (long double)d[2] * d[2];
        const long double ref = 0.5L * ((long double)a_i - a_j) * ((long double)a_i + a_j) / dd;
        const double got = row_lambda(d, a_i, a_j, true) - 0.5;
        // An error in lambda - 1/2 shifts the plane by |d| (error): compare with |d| / 2 too.
        const double err = std::fabs((long double)got - ref) / (std::fabs((double)ref) + 0.5);
        worst = std::fmax(worst, err);
    }
    check(worst <= 1e-15, "radical offset without cancellation", worst);
}

static void degenerate_inputs() {
    const double zero[3] = {0, 0, 0};
    Row row{{9, 9, 9}, 9, true};
    check(neighbor_row(zero, 1.0, 1.0, true, row) == RowStatus::coincident, "coincident centres: a status");
    check(row.r[0] == 9 && row.f == 9, "coincident centres: row untouched");
    // A centre on a plane wall: the untied row through the centre, R = a_i n, f = 0.
    const double n[3] = {0, 0, 1}, x[3] = {0.3, 0.4, 2.0};
    const Wall w = Wall::plane(n, 2.0, -5);
    check(wall_row(w, x, 0.5, row) == RowStatus::ok && !row.tied && row.r[2] == 0.5 && row.f == 0.0,
          "wall through the centre: untied R = a_i n, f = 0", row.f);
    check(wall_row(w, x, 0.0, row) == RowStatus::ok && !row.tied && row.r[2] == 1.0 && row.f == 0.0,
          "wall through a point particle: R = n, f = 0", row.f);
    const double beyond[3] = {0.3, 0.4, 2.5};
    check(wall_row(w, beyond, 0.5, row) == RowStatus::outside && !row.tied && row.f < 0.0, "outside the wall");
    const double p[3] = {0, 0, 0}, ax[3] = {0, 0, 1}, on[3] = {0, 0, 3};
    check(wall_row(Wall::cylinder(p, ax, 1.0, -9), on, 0.5, row) == RowStatus::on_axis, "on the cylinder axis");
}

static void keys() {
    int bad = 0;
    for (int64_t id : {int64_t(0), int64_t(1), int64_t(123456789), (int64_t(1) << 32) - 1})
        for (int a = -4; a <= 4; ++a)
            for (int b = -4; b <= 4; ++b)
                for (int c = -4; c <= 4; c += 2) {
                    const int32_t im[3] = {a, b, c};
                    int64_t key = -1, back = -1;
                    int32_t out[3] = {9, 9, 9};
                    if (!neighbor_key(id, im, key) || key < 0) ++bad;
                    decode_neighbor_key(key, back, out);
                    if (back != id || out[0] != a || out[1] != b || out[2] != c) ++bad;
                    if ((a | b | c) == 0 && key != id) ++bad;
                }
    check(bad == 0, "neighbour keys round-trip", bad);
    const int32_t far[3] = {5, 0, 0};
    int64_t key = 7;
    check(!neighbor_key(3, far, key) && key == 7, "image out of the key's range refused");
    check(!neighbor_key(int64_t(1) << 32, far, key), "id out of the key's range refused");
    check(wall_key(0, 0) == -1 && wall_key(1, 3) < 0 && wall_key(1, 3) != wall_key(0, 3), "wall keys negative, distinct");
    for (int w : {0, 1, 7, 999})
        for (int sub : {0, 2, (1 << wall_key_sub_bits) - 1}) {
            int w2 = -1, sub2 = -1;
            decode_wall_key(wall_key(w, sub), w2, sub2);
            check(w2 == w && sub2 == sub, "decode_wall_key inverts wall_key", w);
        }
}

// ParticleCells' rows are the rows the API gives for the same input: a triclinic periodic
// box (several images), polydisperse radii, a plane wall and a cylinder; both modes.
static void cells_use_the_policy() {
    Rng rng(16, 0x70775);
    const int n = 60;
    std::vector<double> x(3 * n), a(n);
    ParticleDomain dom;
    dom.has_box = true;
    const double H[9] = {3.0, 0.4, -0.3, 0.0, 2.8, 0.5, 0.0, 0.0, 3.2};
    for (int k = 0; k < 9; ++k) dom.H[k] = H[k];
    dom.periodic[0] = dom.periodic[1] = true;
    dom.periodic[2] = false;
    const double up[3] = {0.0, 0.0, 1.0};
    const double axis_point[3] = {1.5, 1.4, 0.0};
    dom.walls.push_back(Wall::plane(up, 2.9, -7));
    dom.walls.push_back(Wall::cylinder(axis_point, up, 40.0, -8));
    for (int i = 0; i < n; ++i) {
        const double s[3] = {rng.uniform(), rng.uniform(), rng.uniform(0.0, 0.9)};
        for (int r = 0; r < 3; ++r) x[3 * i + r] = H[3 * r] * s[0] + H[3 * r + 1] * s[1] + H[3 * r + 2] * s[2];
        a[i] = rng.uniform(0.1, 0.4);
    }
    x[2] = 2.9;  // particle 0 on the plane wall: its row passes through the centre
    std::vector<Wall> walls;
    walls.push_back(Wall::plane(up, 2.9, -7));
    const double cp[3] = {1.5, 1.4, 0.0};
    walls.push_back(Wall::cylinder(cp, up, 40.0, -8));
    // The faces of the non-periodic axis 2 (row 2 of H^-1 is (0, 0, 1 / lz)): z = 0 and z = lz.
    const double down[3] = {0.0, 0.0, -1.0};
    walls.push_back(Wall::plane(down, 0.0, box_face_id(2, false)));
    walls.push_back(Wall::plane(up, H[8], box_face_id(2, true)));
    for (int radical = 0; radical < 2; ++radical)
        for (int mode = 0; mode < 2; ++mode) {
            ParticleCellOptions opt;
            opt.mode = mode ? NeighborMode::cutoff : NeighborMode::contact;
            opt.cutoff = 2.0;
            opt.grow = true;
            opt.radical = radical == 1;
            opt.want_rows = true;
            std::vector<double> wrapped(3 * n);
            ParticleCellsResult res;
            const ParticleCheck c = compute_particle_cells(x.data(), a.data(), n, dom, opt, nullptr, 0, 2,
                                                           wrapped.data(), res);
            check(c.error == ParticleError::none, "input accepted", static_cast<double>(c.error));
            int compared = 0, mismatched = 0, wall_rows = 0, untied = 0;
            for (int i = 0; i < n; ++i) {
                const double* xi = &wrapped[3 * i];
                for (int64_t q = res.row_offsets[i]; q < res.row_offsets[i + 1]; ++q) {
                    const int64_t key = res.row_key[q];
                    Row want{{0, 0, 0}, 0, true};
                    if (key >= 0) {
                        int64_t j;
                        int32_t im[3];
                        decode_neighbor_key(key, j, im);
                        const double* xj = &wrapped[3 * j];
                        const double shift[3] = {H[0] * im[0] + H[1] * im[1] + H[2] * im[2], H[4] * im[1] + H[5] * im[2],
                                                 H[8] * im[2]};
                        const double d[3] = {xj[0] + shift[0] - xi[0], xj[1] + shift[1] - xi[1],
                                             xj[2] + shift[2] - xi[2]};
                        neighbor_row(d, a[i], a[j], opt.radical, want);
                    } else {
                        const Wall* w = nullptr;
                        for (const Wall& cand : walls)
                            if (cand.id == key) w = &cand;
                        check(w != nullptr, "a known wall key", static_cast<double>(key));
                        if (!w) continue;
                        wall_row(*w, xi, a[i], want);
                        ++wall_rows;
                    }
                    const double* R = &res.row_R[3 * q];
                    const bool same = R[0] == want.r[0] && R[1] == want.r[1] && R[2] == want.r[2] &&
                                      res.row_f[q] == want.f && (res.row_tied[q] != 0) == want.tied;
                    mismatched += !same;
                    untied += !want.tied;
                    ++compared;
                }
            }
            check(mismatched == 0, "ParticleCells rows identical to the policy's", mismatched);
            check(compared > 5 * n && wall_rows > 0 && untied > 0, "rows compared (walls, untied)", compared);
        }
}

int main() {
    neighbour_jacobians();
    wall_jacobians();
    equal_radii();
    radical_offset_accuracy();
    degenerate_inputs();
    keys();
    cells_use_the_policy();
    if (failures) {
        std::printf("%d failure(s)\n", failures);
        return 1;
    }
    std::printf("OK\n");
    return 0;
}
