// The filtered engine (convex_cell.hpp) on its own: its incremental interface, and that it
// settles the generic cells by itself (test_clip checks every output against clip's, bit
// for bit, on all of its cells, and clip against Lasserre and exact references).
//
//   g++ -std=c++17 -O2 -Wall -Wextra -Werror -Iinclude tests/cpp/test_convex_cell.cpp -o test_convex_cell
#include <vorotrack/clip.hpp>
#include <vorotrack/convex_cell.hpp>
#include <vorotrack/lasserre.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "test_random.hpp"

namespace vt = vorotrack;
using Cell = vt::detail::ConvexCell;

namespace {

int g_failures = 0;

void check(bool ok, const char* what) {
    if (!ok) {
        ++g_failures;
        std::printf("  FAIL %s\n", what);
    }
}

struct Rng : vorotrack_test::Rng {
    explicit Rng(std::uint64_t seed) : vorotrack_test::Rng(seed, 777) {}
};

// n jittered spherical-Fibonacci directions (every plane nearly a face), |r| ~ U[0.45, 0.5].
std::vector<double> fibonacci(Rng& rng, int n) {
    const auto rot = vorotrack_test::random_rotation(rng);
    std::vector<double> R;
    for (int k = 0; k < n; ++k) {
        const double z = 1.0 - (2.0 * k + 1.0) / n, r = std::sqrt(1.0 - z * z), phi = 2.399963229728653 * k;
        double d[3] = {r * std::cos(phi) + 0.15 / std::sqrt(n) * rng.normal(),
                       r * std::sin(phi) + 0.15 / std::sqrt(n) * rng.normal(), z + 0.15 / std::sqrt(n) * rng.normal()};
        double e[3];
        for (int i = 0; i < 3; ++i) e[i] = rot.m[i][0] * d[0] + rot.m[i][1] * d[1] + rot.m[i][2] * d[2];
        const double len = rng.uniform(0.45, 0.5) / std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        for (double x : e) R.push_back(x * len);
    }
    return R;
}

// Cuts after which the engine's running farthest-vertex maximum differed from a scan of
// every vertex (max_vertex_norm2), and how many cuts were checked.
long g_farthest_checked = 0, g_farthest_differ = 0;

void check_farthest(const Cell& c) {
    ++g_farthest_checked;
    g_farthest_differ += c.farthest_vertex_norm2() != c.max_vertex_norm2();
}

// Clip a normalised cell's rows in the given order, ids = row indices; the running
// farthest-vertex maximum checked after every plane.
bool build(Cell& c, const vt::NormalisedCell& cell, const std::vector<int>& order) {
    c.start_box(vt::detail::clip_box);
    check_farthest(c);
    for (int a : order) {
        if (c.clip(cell.normal[a][0], cell.normal[a][1], cell.normal[a][2], cell.offset[a], a) == Cell::unsettled)
            return false;
        check_farthest(c);
    }
    return true;
}


// ConvexSession against ClipSession, plane by plane on the same sequence (as a cell search
// feeds them): the same answers and kept rows, the farthest vertex and the box test to
// rounding, and the same status, faces, V and per-row outputs at the end.
struct SessionCheck {
    long cells = 0, closed = 0, handed_over = 0, mismatches = 0;  // handed_over: of the closed cells
    double max_dv = 0.0, max_drow = 0.0, max_dfar = 0.0;
};

double rel(double a, double b) { return a == b ? 0.0 : std::fabs(a - b) / std::max(std::fabs(a), std::fabs(b)); }

void check_session(const std::vector<double>& R, double half_width, SessionCheck& st) {
    static vt::ClipSession ref;
    static vt::ConvexSession ses;
    ref.start(half_width);
    ses.start(half_width);
    bool same = true;
    const int n = static_cast<int>(R.size() / 3);
    for (int k = 0; k < n; ++k) {
        const double* r = R.data() + 3 * k;
        const double f = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        same &= ref.clip(r, f) == ses.clip(r, f);
        same &= ref.touches_box() == ses.touches_box() && ref.n_rows() == ses.n_rows() && ref.failed() == ses.failed();
        const double df = rel(ref.farthest_vertex(), ses.farthest_vertex());
        st.max_dfar = std::max(st.max_dfar, df);
        same &= df <= 1e-12;
    }
    for (int k = 0; k < 3 * ref.n_rows() && same; ++k) same &= ref.rows()[k] == ses.rows()[k];
    const int m = ref.n_rows();
    const bool closed = !ref.touches_box();  // an open cell goes to clip_cell in both sessions
    std::vector<double> A[2], C[2], G[2];
    vt::CellSummary s[2];
    for (int e = 0; e < 2; ++e) {
        A[e].assign(m, 0.0), C[e].assign(3 * m, 0.0), G[e].assign(3 * m, 0.0);
        vt::CellOutputs o;
        o.face_areas = A[e].data(), o.face_centroids = C[e].data(), o.gradient = G[e].data();
        s[e] = e == 0 ? ref.finish(o) : ses.finish(o);
    }
    st.handed_over += closed && ses.handed_over();
    st.closed += closed;
    ++st.cells;
    same &= s[0].status == s[1].status && s[0].n_faces == s[1].n_faces;
    if (std::isfinite(s[0].volume)) {
        const double dv = std::max(rel(s[0].volume, s[1].volume), rel(s[0].max_vertex_distance, s[1].max_vertex_distance));
        st.max_dv = std::max(st.max_dv, dv);
        same &= dv <= 1e-12;
        for (const auto* x : {A, C, G}) {
            double scale = 0.0, d = 0.0;
            for (size_t i = 0; i < x[0].size(); ++i) scale = std::max(scale, std::fabs(x[0][i])), d = std::max(d, std::fabs(x[0][i] - x[1][i]));
            const double dr = d == 0.0 ? 0.0 : d / scale;
            st.max_drow = std::max(st.max_drow, dr);
            same &= dr <= 1e-9;
        }
    } else {
        same &= std::isinf(s[0].volume) == std::isinf(s[1].volume) && std::isnan(s[0].volume) == std::isnan(s[1].volume);
    }
    if (!same && ++st.mismatches <= 5)
        std::printf("    FAIL session differs from ClipSession, n=%d: %s V=%.17g vs %s V=%.17g\n", n,
                    vt::status_name(s[1].status), s[1].volume, vt::status_name(s[0].status), s[0].volume);
}

// n isotropic directions (some cells long, some open within the box), |r| ~ U[0.45, 0.5].
std::vector<double> isotropic(Rng& rng, int n) {
    std::vector<double> R;
    for (int k = 0; k < n; ++k) {
        double d[3] = {rng.normal(), rng.normal(), rng.normal()};
        const double len = rng.uniform(0.45, 0.5) / std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        for (double x : d) R.push_back(x * len);
    }
    return R;
}

// Rows sorted by length, as a cell search adds them (nearest first).
std::vector<double> by_distance(std::vector<double> R) {
    const size_t n = R.size() / 3;
    std::vector<size_t> order(n);
    for (size_t k = 0; k < n; ++k) order[k] = k;
    auto len2 = [&](size_t k) { return R[3 * k] * R[3 * k] + R[3 * k + 1] * R[3 * k + 1] + R[3 * k + 2] * R[3 * k + 2]; };
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return len2(a) < len2(b); });
    std::vector<double> out;
    for (size_t k : order) out.insert(out.end(), R.begin() + 3 * k, R.begin() + 3 * k + 3);
    return out;
}
}  // namespace

int main() {
    std::printf("test_convex_cell: the filtered engine's incremental interface\n");
    static Cell c;  // ~30 KB: static, as a caller would keep one per thread
    static vt::FaceSums sums, ref;
    const double no_shift[3] = {0.0, 0.0, 0.0};

    // The unit cube |x_i| <= 1/2 (normalised: offsets 1 after scaling by 1/2 -> use raw).
    {
        c.start_box(vt::detail::clip_box);
        const double n[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        for (int k = 0; k < 6; ++k) check(c.clip(n[k][0], n[k][1], n[k][2], 0.5, k) == Cell::cut, "cube: every face cuts");
        check(c.vertex_count() == 8, "cube: 8 vertices");
        check(std::fabs(c.max_vertex_norm2() - 0.75) < 1e-15, "cube: farthest vertex at sqrt(3)/2");
        check(c.farthest_vertex_norm2() == c.max_vertex_norm2(), "cube: running farthest vertex = scan");
        // A plane beyond the cell misses it and changes nothing.
        check(c.clip(0.6, 0.0, 0.8, 2.0, 6) == Cell::missed, "cube: far plane missed");
        // A plane through a vertex, or a duplicated face: in the band, left to clip's rules.
        const double s3 = 1.0 / std::sqrt(3.0);
        check(c.clip(s3, s3, s3, 1.5 * s3, 7) == Cell::unsettled, "cube: plane through a vertex is unsettled");
        c.start_box(vt::detail::clip_box);
        for (int k = 0; k < 6; ++k) c.clip(n[k][0], n[k][1], n[k][2], 0.5, k);
        check(c.clip(1, 0, 0, 0.5, 6) == Cell::unsettled, "cube: duplicated face is unsettled");
        c.start_box(vt::detail::clip_box);
        for (int k = 0; k < 6; ++k) c.clip(n[k][0], n[k][1], n[k][2], 0.5, k);
        check(c.finish<true>(sums, 6, no_shift), "cube: finish");
        check(std::fabs(sums.volume - 1.0) < 1e-15, "cube: V = 1");
        for (int k = 0; k < 6; ++k) {
            check(std::fabs(sums.area[k] - 1.0) < 1e-15, "cube: A = 1");
            for (int l = 0; l < 3; ++l)  // first moment = A * centroid = n / 2
                check(std::fabs(sums.moment[k][l] - 0.5 * n[k][l]) < 1e-15, "cube: face moments");
        }
        // Not closed: a box face is left, so finish hands the cell over.
        c.start_box(vt::detail::clip_box);
        for (int k = 0; k < 5; ++k) c.clip(n[k][0], n[k][1], n[k][2], 0.5, k);
        check(!c.finish<true>(sums, 6, no_shift) && c.reached_box(), "open cell: finish refuses, box reached");
    }

    // The tetrahedron start: the regular tetrahedron with inradius h has volume 8 sqrt(3) h^3
    // (closed form), faces of area 6 sqrt(3) h^2 with centroids h n; then cut by a fifth
    // plane, equal to the same cuts from the box.  Four normals in a half-space (no bounded
    // tetrahedron) or nearly dependent are refused.
    {
        const double s3 = 1.0 / std::sqrt(3.0), h = 0.7;
        const double n[4][3] = {{s3, s3, s3}, {s3, -s3, -s3}, {-s3, s3, -s3}, {-s3, -s3, s3}};
        const double hs[4] = {h, h, h, h};
        const int ids[4] = {2, 0, 3, 1};
        check(c.start_tetrahedron(n, hs, ids) && c.vertex_count() == 4 && !c.touches_box(), "tetrahedron: started");
        // Every vertex at 3 h from the centre (closed form: circumradius = 3 inradius).
        check(std::fabs(c.farthest_vertex_norm2() - 9.0 * h * h) < 1e-14 &&
                  c.farthest_vertex_norm2() == c.max_vertex_norm2(),
              "tetrahedron: farthest vertex at 3 h");
        check(c.finish<true>(sums, 4, no_shift), "tetrahedron: finish");
        check(std::fabs(sums.volume - 8.0 * std::sqrt(3.0) * h * h * h) < 1e-14, "tetrahedron: V = 8 sqrt(3) h^3");
        for (int j = 0; j < 4; ++j) {
            check(std::fabs(sums.area[ids[j]] - 6.0 * std::sqrt(3.0) * h * h) < 1e-14, "tetrahedron: face areas");
            for (int l = 0; l < 3; ++l)
                check(std::fabs(sums.moment[ids[j]][l] - sums.area[ids[j]] * h * n[j][l]) < 1e-14, "tetrahedron: face moments");
        }
        // Then the same tetrahedron turned to a generic frame (a symmetric one puts box
        // vertices on its planes: unsettled in the box), cut by a fifth plane: the same as
        // those five cuts from the box.
        double m[4][3];
        const double ca = std::cos(0.7), sa = std::sin(0.7), w = 1.0 / std::sqrt(14.0);
        const double ax[3] = {1 * w, 2 * w, 3 * w};  // Rodrigues: about (1, 2, 3) by 0.7
        for (int j = 0; j < 4; ++j) {
            const double* v = n[j];
            const double d = ax[0] * v[0] + ax[1] * v[1] + ax[2] * v[2];
            const double x[3] = {ax[1] * v[2] - ax[2] * v[1], ax[2] * v[0] - ax[0] * v[2], ax[0] * v[1] - ax[1] * v[0]};
            for (int l = 0; l < 3; ++l) m[j][l] = v[l] * ca + x[l] * sa + ax[l] * d * (1.0 - ca);
        }
        const double cut[3] = {0.6, 0.0, 0.8};
        check(c.start_tetrahedron(m, hs, ids) && c.clip(cut[0], cut[1], cut[2], 0.3, 4) == Cell::cut &&
                  c.finish<true>(sums, 5, no_shift),
              "tetrahedron: cut by a fifth plane");
        check_farthest(c);
        c.start_box(vt::detail::clip_box);
        bool cuts = true;
        for (int j = 0; j < 4; ++j) cuts &= c.clip(m[j][0], m[j][1], m[j][2], h, ids[j]) == Cell::cut;
        cuts &= c.clip(cut[0], cut[1], cut[2], 0.3, 4) == Cell::cut;
        check(cuts && c.finish<true>(ref, 5, no_shift), "tetrahedron: the same cuts from the box");
        double dv = std::fabs(sums.volume - ref.volume), da = 0.0;
        for (int k = 0; k < 5; ++k) {
            da = std::max(da, std::fabs(sums.area[k] - ref.area[k]));
            for (int l = 0; l < 3; ++l) da = std::max(da, std::fabs(sums.moment[k][l] - ref.moment[k][l]));
        }
        check(dv < 1e-14 && da < 1e-14, "tetrahedron start = box start");
        const double half[4][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {s3, s3, s3}};
        check(!c.start_tetrahedron(half, hs, ids), "tetrahedron: normals in a half-space refused");
        const double flat[4][3] = {{1, 0, 0}, {0, 1, 0}, {-s3, -s3, 1e-6}, {0, 0, -1}};
        check(!c.start_tetrahedron(flat, hs, ids), "tetrahedron: nearly dependent normals refused");
    }

    // A long cell (vertices out to |v| = 20, beyond the tight box): settled in the large
    // box, as clip does, with Lasserre's volume.
    {
        std::vector<double> R = {10, 0, 0, -10, 0, 0, 0, 0.5, 0, 0, -0.5, 0, 0, 0, 0.5, 0, 0, -0.5,
                                 6, 0.3, 0.1, -6, 0.1, -0.3};
        vt::NormalisedCell cell;
        int bad = -1;
        check(vt::normalise_cell(R.data(), nullptr, 8, cell, bad) == vt::Status::bounded, "long cell: normalised");
        check(vt::detail::convex_cell_settle<true>(cell, sums) == vt::detail::Settled::yes, "long cell: settled in the large box");
        check(vt::lasserre_face_sums<true>(cell, ref) == vt::Status::bounded &&
                  std::fabs(sums.volume - ref.volume) <= 1e-13 * ref.volume,
              "long cell: Lasserre's volume");
    }

    // Random cells: planes in random order (as a cell search adds them, by caller ids);
    // the generic ones are settled by this engine alone, with Lasserre's faces.
    {
        Rng rng(5);
        long cells = 0, settled = 0;
        double max_dv = 0.0, max_da = 0.0, max_dm = 0.0, max_dr = 0.0;
        for (int n = 6; n <= 40; ++n) {
            for (int t = 0; t < 60; ++t) {
                const std::vector<double> R = fibonacci(rng, n);
                vt::NormalisedCell cell;
                int bad = -1;
                if (vt::normalise_cell(R.data(), nullptr, n, cell, bad) != vt::Status::bounded) continue;
                std::vector<int> order(cell.n_active);
                for (int a = 0; a < cell.n_active; ++a) order[a] = a;
                for (int a = cell.n_active - 1; a > 0; --a) std::swap(order[a], order[rng.next() % (a + 1)]);
                ++cells;
                if (!build(c, cell, order) || !c.finish<true>(sums, cell.n_active, cell.shift)) continue;
                ++settled;
                const double r2 = c.max_vertex_norm2();
                if (vt::lasserre_face_sums<true>(cell, ref) != vt::Status::bounded) {
                    check(false, "random: Lasserre bounded");
                    continue;
                }
                max_dv = std::max(max_dv, std::fabs(sums.volume - ref.volume) / ref.volume);
                double amax = 0.0;
                for (int a = 0; a < cell.n_active; ++a) amax = std::max(amax, ref.area[a]);
                for (int a = 0; a < cell.n_active; ++a) {
                    max_da = std::max(max_da, std::fabs(sums.area[a] - ref.area[a]) / amax);
                    for (int l = 0; l < 3; ++l) max_dm = std::max(max_dm, std::fabs(sums.moment[a][l] - ref.moment[a][l]) / amax);
                }
                max_dr = std::max({max_dr, std::fabs(r2 - sums.max_vertex_norm2) / r2,
                                   std::fabs(r2 - ref.max_vertex_norm2) / r2});
            }
        }
        std::printf("  random Fibonacci cells n = 6..40, planes in random order: %ld cells, %ld settled here; "
                    "vs Lasserre max rel dV %.2e, dA %.2e, d(moment) %.2e, d(max |v|^2) %.2e\n",
                    cells, settled, max_dv, max_da, max_dm, max_dr);
        // The fast path must carry the generic cells (an engine that always handed over
        // would pass test_clip's equality checks trivially).
        check(settled >= cells - cells / 100, "random: at least 99% of generic cells settled without clip");
        check(max_dv <= 1e-12 && max_da <= 1e-11 && max_dm <= 1e-11 && max_dr <= 1e-12, "random: same as Lasserre");
        std::printf("  running farthest-vertex maximum against a scan of every vertex: %ld planes, %ld differ\n",
                    g_farthest_checked, g_farthest_differ);
        check(g_farthest_checked > 10000 && g_farthest_differ == 0, "random: running farthest vertex = scan after every plane");
    }

    // Lattice cells: exactly degenerate vertices (four or more planes through a point)
    // are in the band: unsettled, so clip's rules decide them.
    {
        const double h = 1.0;
        const double s = 1.0 / std::sqrt(2.0);
        std::vector<std::vector<double>> fcc;  // rhombic dodecahedron: 4-valent vertices
        for (int i = 0; i < 3; ++i)
            for (int a : {-1, 1})
                for (int b : {-1, 1}) {
                    std::vector<double> n(3, 0.0);
                    n[i] = a * s, n[(i + 1) % 3] = b * s;
                    fcc.push_back(n);
                }
        c.start_box(vt::detail::clip_box);
        bool unsettled = false;
        for (int k = 0; k < 12; ++k) unsettled |= c.clip(fcc[k][0], fcc[k][1], fcc[k][2], h, k) == Cell::unsettled;
        check(unsettled, "fcc: degenerate vertices are unsettled");
    }

    // The session against ClipSession on the same plane sequences.
    {
        Rng rng(11);
        SessionCheck random_st, degenerate_st;
        for (int n = 4; n <= 40; n += 2)
            for (int t = 0; t < 30; ++t) {
                std::vector<double> R = t % 2 ? fibonacci(rng, n) : isotropic(rng, n);
                // far planes that miss the cell, mixed in
                for (int k = 0; k < 3; ++k) {
                    const double z[3] = {rng.normal(), rng.normal(), rng.normal()};
                    const double len = 3.0 / std::sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2]);
                    for (double x : z) R.push_back(x * len);
                }
                check_session(t % 3 ? by_distance(R) : R, t % 4 == 0 ? 1.0 : 4.0, random_st);
            }
        // Degenerate: the cube with a duplicated face, a plane through an edge and one
        // through a vertex; SC (26 neighbours) and FCC lattice cells, plain and rotated.
        const std::vector<double> cube = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
        std::vector<std::vector<double>> cases;
        {
            auto c = cube;
            c.insert(c.end(), {1, 0, 0});
            cases.push_back(c);
            c = cube;
            c.insert(c.end(), {1, 1, 0});
            cases.push_back(c);
            c = cube;
            c.insert(c.end(), {0.6667, 0.6667, 0.6667});
            cases.push_back(c);
            std::vector<double> sc, fcc;
            for (int i = -1; i <= 1; ++i)
                for (int j = -1; j <= 1; ++j)
                    for (int k = -1; k <= 1; ++k) {
                        if (i == 0 && j == 0 && k == 0) continue;
                        sc.insert(sc.end(), {double(i), double(j), double(k)});
                        if ((i + j + k) % 2 == 0 && std::abs(i) + std::abs(j) + std::abs(k) == 2)
                            fcc.insert(fcc.end(), {double(i), double(j), double(k)});
                    }
            cases.push_back(sc);
            cases.push_back(fcc);
        }
        for (const auto& c : cases)
            for (int rot = 0; rot < 4; ++rot) {
                std::vector<double> R = c;
                if (rot) {
                    const auto q = vorotrack_test::random_rotation(rng);
                    for (size_t k = 0; k < R.size(); k += 3) {
                        const double d[3] = {R[k], R[k + 1], R[k + 2]};
                        for (int i = 0; i < 3; ++i) R[k + i] = q.m[i][0] * d[0] + q.m[i][1] * d[1] + q.m[i][2] * d[2];
                    }
                }
                for (double& x : R) x *= 0.5;
                check_session(rot % 2 ? by_distance(R) : R, 4.0, degenerate_st);
            }
        for (const auto* st : {&random_st, &degenerate_st})
            std::printf("  session vs ClipSession (%s): %ld cells, %ld closed in the box, %ld of them handed over; "
                        "max rel dV %.2e, per-row %.2e, farthest vertex %.2e; %ld differ\n",
                        st == &random_st ? "random" : "degenerate", st->cells, st->closed, st->handed_over, st->max_dv,
                        st->max_drow, st->max_dfar, st->mismatches);
        check(random_st.mismatches == 0 && degenerate_st.mismatches == 0, "session: same as ClipSession");
        check(random_st.handed_over * 20 <= random_st.closed, "session: at least 95% of closed random cells on the fast engine");
        check(degenerate_st.handed_over > 0, "session: degenerate cells handed to ClipSession");
    }

    std::printf("test_convex_cell: %s (%d failures)\n", g_failures ? "FAILED" : "passed", g_failures);
    return g_failures ? 1 : 0;
}
