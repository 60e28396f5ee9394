// The filtered engine (convex_cell.hpp) on its own: its incremental interface, and that it
// settles the generic cells by itself (test_clip checks every output against clip's, bit
// for bit, on all of its cells, and clip against Lasserre and exact references).
//
//   g++ -std=c++17 -O2 -Wall -Wextra -Werror -Iinclude tests/cpp/test_convex_cell.cpp -o test_convex_cell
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

// Clip a normalised cell's rows in the given order, ids = row indices.
bool build(Cell& c, const vt::NormalisedCell& cell, const std::vector<int>& order) {
    c.start_box(vt::detail::clip_box);
    for (int a : order)
        if (c.clip(cell.normal[a][0], cell.normal[a][1], cell.normal[a][2], cell.offset[a], a) == Cell::unsettled)
            return false;
    return true;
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

    std::printf("test_convex_cell: %s (%d failures)\n", g_failures ? "FAILED" : "passed", g_failures);
    return g_failures ? 1 : 0;
}
