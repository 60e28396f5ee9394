// Tests of the exact core (include/vorotrack): known lattice cells (also rotated), the
// degenerate cases of SPEC §3 and §8, a finite-difference gradient check, the batch API,
// the capacity and non-finite statuses, the no-allocation guarantee, and the tracker
// (both update rules, save/restore, cell states).
//
//   test_core            # every group
//   test_core GROUP      # one group: known_cells degenerate gradient batch limits no_allocation tracker range
//
// Exit status 0 iff every check passed.  Expected values come from geometry.
#include <vorotrack/vorotrack.hpp>

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <utility>
#include <vector>

#include "test_groups.hpp"
#include "test_random.hpp"

namespace vt = vorotrack;

// ---------------------------------------------------------------- allocation counter
// Replaces the global operator new so that the no_allocation group can count heap
// allocations made inside the core.
static std::atomic<long> g_allocations{0};

__attribute__((noinline)) void* operator new(std::size_t size) {
    g_allocations.fetch_add(1, std::memory_order_relaxed);
    if (void* p = std::malloc(size ? size : 1)) return p;
    throw std::bad_alloc();
}
__attribute__((noinline)) void* operator new[](std::size_t size) { return operator new(size); }
// All out of line: inlined, GCC pairs the malloc'd block with `new` and warns
// (-Wmismatched-new-delete) about the free.
__attribute__((noinline)) void operator delete(void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete[](void* p) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete(void* p, std::size_t) noexcept { std::free(p); }
__attribute__((noinline)) void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

// ---------------------------------------------------------------- cells
struct Cell {
    std::vector<double> R;  // n x 3
    int n() const { return static_cast<int>(R.size() / 3); }
    void add(double x, double y, double z) { R.push_back(x), R.push_back(y), R.push_back(z); }
    void append(const Cell& other) { R.insert(R.end(), other.R.begin(), other.R.end()); }
    const double* row(int k) const { return R.data() + 3 * k; }
};

Cell cube() {
    Cell c;
    for (int a = 0; a < 3; ++a)
        for (int s = 1; s >= -1; s -= 2) {
            double r[3] = {0, 0, 0};
            r[a] = 0.5 * s;
            c.add(r[0], r[1], r[2]);
        }
    return c;
}

Cell fcc() {  // 12 x (+-1, +-1, 0)/2 and permutations: V = 2, A = sqrt(2)/2, G = r
    Cell c;
    for (int a = 0; a < 3; ++a)
        for (int sa = -1; sa <= 1; sa += 2)
            for (int sb = -1; sb <= 1; sb += 2) {
                double r[3] = {0, 0, 0};
                r[a] = 0.5 * sa;
                r[(a + 1) % 3] = 0.5 * sb;
                c.add(r[0], r[1], r[2]);
            }
    return c;
}

Cell second_shell() {  // +-e_i
    Cell c;
    for (int a = 0; a < 3; ++a)
        for (int s = 1; s >= -1; s -= 2) {
            double r[3] = {0, 0, 0};
            r[a] = s;
            c.add(r[0], r[1], r[2]);
        }
    return c;
}

Cell bcc() {  // 8 hexagons (3 sqrt(3)/4) then 6 squares (1/2): V = 4
    Cell c;
    for (int sx = -1; sx <= 1; sx += 2)
        for (int sy = -1; sy <= 1; sy += 2)
            for (int sz = -1; sz <= 1; sz += 2) c.add(0.5 * sx, 0.5 * sy, 0.5 * sz);
    c.append(second_shell());
    return c;
}

Cell sc26(std::vector<int>* kind = nullptr) {  // all 26 neighbours of a simple cubic lattice
    Cell c;
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j)
            for (int k = -1; k <= 1; ++k) {
                const int nz = (i != 0) + (j != 0) + (k != 0);
                if (nz == 0) continue;
                c.add(0.5 * i, 0.5 * j, 0.5 * k);
                if (kind) kind->push_back(nz);
            }
    return c;
}

// ---------------------------------------------------------------- random numbers, rotations
// test_random.hpp (this program's streams: salt 1).
struct Rng : vorotrack_test::Rng {
    explicit Rng(std::uint64_t seed) : vorotrack_test::Rng(seed, 1) {}
};
using vorotrack_test::Rot;
using vorotrack_test::random_rotation;

Cell rotated(const Cell& c, const Rot& q) {
    Cell out;
    for (int k = 0; k < c.n(); ++k) {
        const double* r = c.row(k);
        out.add(q.m[0][0] * r[0] + q.m[0][1] * r[1] + q.m[0][2] * r[2],
                q.m[1][0] * r[0] + q.m[1][1] * r[1] + q.m[1][2] * r[2],
                q.m[2][0] * r[0] + q.m[2][1] * r[1] + q.m[2][2] * r[2]);
    }
    return out;
}

// n >= 4 directions with |r| in [0.5, 1.5], bounded by construction: the first four are a
// randomly rotated regular tetrahedron's vertices, each moved by less than 0.15 (their
// convex hull contains the ball of radius 1/3 about the origin, so it still contains the
// origin), the others uniformly random.  Rows in random order.
Cell random_bounded_cell(Rng& rng, int n) {
    const double tet[4][3] = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
    const Rot q = random_rotation(rng);
    std::vector<double> dirs;
    for (int k = 0; k < n; ++k) {
        double v[3], s = 0;
        if (k < 4) {
            for (int l = 0; l < 3; ++l)
                v[l] = (q.m[l][0] * tet[k][0] + q.m[l][1] * tet[k][1] + q.m[l][2] * tet[k][2]) / std::sqrt(3.0) +
                       0.085 * rng.uniform(-1, 1);
        } else {
            for (double& x : v) x = rng.normal();
        }
        for (double x : v) s += x * x;
        const double len = rng.uniform(0.5, 1.5) / std::sqrt(s);
        for (double x : v) dirs.push_back(x * len);
    }
    for (int k = n - 1; k > 0; --k) {  // shuffle the rows
        const int j = static_cast<int>(rng.next() % static_cast<std::uint64_t>(k + 1));
        for (int l = 0; l < 3; ++l) std::swap(dirs[3 * k + l], dirs[3 * j + l]);
    }
    Cell c;
    c.R = dirs;
    return c;
}

// ---------------------------------------------------------------- running the core
struct Result {
    vt::CellSummary s;
    std::vector<double> A, C, G, GR, Gf;
};

Result run(const Cell& c, const double* f = nullptr, vt::Engine engine = vt::Engine::automatic) {
    Result r;
    const int n = c.n();
    r.A.assign(n, -1.0), r.Gf.assign(n, -1.0);
    r.C.assign(3 * n, -1.0), r.G.assign(3 * n, -1.0), r.GR.assign(3 * n, -1.0);
    vt::CellOutputs o;
    o.face_areas = r.A.data(), o.face_centroids = r.C.data(), o.gradient = r.G.data();
    o.gradient_R = r.GR.data(), o.gradient_f = r.Gf.data();
    r.s = vt::compute_cell(engine, c.R.data(), f, n, o);
    return r;
}

double volume(const Cell& c, const double* f = nullptr) {
    return vt::compute_cell(vt::Engine::automatic, c.R.data(), f, c.n()).volume;
}

bool all_nan(const std::vector<double>& v) {
    for (double x : v)
        if (!std::isnan(x)) return false;
    return true;
}

bool all_finite(const Result& r) {
    for (const std::vector<double>* v : {&r.A, &r.C, &r.G, &r.GR, &r.Gf})
        for (double x : *v)
            if (!std::isfinite(x)) return false;
    return true;
}

// ---------------------------------------------------------------- known cells
void test_known_cells() {
    Rng rng(1);
    const double s2 = std::sqrt(2.0) / 2.0, hex = 3.0 * std::sqrt(3.0) / 4.0;
    for (int rep = 0; rep < 25; ++rep) {
        const Rot q = random_rotation(rng);
        auto frame = [&](const Cell& c) { return rep == 0 ? c : rotated(c, q); };
        for (vt::Engine e : {vt::Engine::automatic, vt::Engine::lasserre}) {
            {   // unit cube: V = 1, A = 1, c = r, G = r_hat = 2 r
                const Cell c = frame(cube());
                const Result r = run(c, nullptr, e);
                CHECK(r.s.status == vt::Status::bounded);
                CHECK(r.s.n_faces == 6);
                CHECK_NEAR(r.s.volume, 1.0, 1e-14);
                for (int k = 0; k < 6; ++k) {
                    CHECK_NEAR(r.A[k], 1.0, 1e-14);
                    CHECK_NEAR(r.Gf[k], 2.0, 1e-14);
                    for (int l = 0; l < 3; ++l) {
                        CHECK_NEAR(r.G[3 * k + l], 2.0 * c.R[3 * k + l], 1e-14);
                        CHECK_NEAR(r.C[3 * k + l], c.R[3 * k + l], 1e-14);
                    }
                }
            }
            {   // FCC rhombic dodecahedron: V = 2, A = sqrt(2)/2, G = r
                const Cell c = frame(fcc());
                const Result r = run(c, nullptr, e);
                CHECK(r.s.status == vt::Status::bounded);
                CHECK(r.s.n_faces == 12);
                CHECK_NEAR(r.s.volume, 2.0, 2e-14);
                for (int k = 0; k < 12; ++k) {
                    CHECK_NEAR(r.A[k], s2, 1e-14);
                    for (int l = 0; l < 3; ++l) CHECK_NEAR(r.G[3 * k + l], c.R[3 * k + l], 1e-14);
                }
            }
            {   // BCC truncated octahedron: V = 4, hexagons 3 sqrt(3)/4, squares 1/2
                const Cell c = frame(bcc());
                const Result r = run(c, nullptr, e);
                CHECK(r.s.status == vt::Status::bounded);
                CHECK(r.s.n_faces == 14);
                CHECK_NEAR(r.s.volume, 4.0, 4e-14);
                for (int k = 0; k < 14; ++k) {
                    const bool hexagon = k < 8;
                    CHECK_NEAR(r.A[k], hexagon ? hex : 0.5, 1e-14);
                    const double g = hexagon ? 1.5 : 0.5;  // A / |r|
                    for (int l = 0; l < 3; ++l) CHECK_NEAR(r.G[3 * k + l], g * c.R[3 * k + l], 1e-14);
                }
            }
            {   // simple cubic with 26 neighbours: V = 1, only the 6 cube faces
                std::vector<int> kind;
                const Cell c = frame(sc26(&kind));
                const Result r = run(c, nullptr, e);
                CHECK(r.s.status == vt::Status::bounded);
                CHECK(r.s.n_faces == 6);
                CHECK_NEAR(r.s.volume, 1.0, 1e-12);
                for (int k = 0; k < c.n(); ++k) {
                    CHECK_NEAR(r.A[k], kind[k] == 1 ? 1.0 : 0.0, 1e-12);
                    for (int l = 0; l < 3; ++l)
                        CHECK_NEAR(r.G[3 * k + l], kind[k] == 1 ? 2.0 * c.R[3 * k + l] : 0.0, 1e-12);
                }
                CHECK(all_finite(r));
            }
            {   // FCC plus the second shell touching its 4-fold vertices
                Cell c0 = fcc();
                c0.append(second_shell());
                const Cell c = frame(c0);
                const Result r = run(c, nullptr, e);
                CHECK(r.s.n_faces == 12);
                CHECK_NEAR(r.s.volume, 2.0, 1e-12);
            }
        }
    }
}

// ---------------------------------------------------------------- SPEC §3 / §8 cases
void check_cube_plus_inert(const Cell& c, std::vector<int> inert, double tol = 1e-13) {
    const Result r = run(c);
    CHECK(r.s.status == vt::Status::bounded);
    CHECK(r.s.n_faces == 6);
    CHECK_NEAR(r.s.volume, 1.0, tol);
    CHECK_NEAR(volume(c), 1.0, tol);
    CHECK(all_finite(r));
    for (int k = 0; k < c.n(); ++k) {
        bool is_inert = false;
        for (int i : inert) is_inert = is_inert || i == k;
        CHECK_NEAR(r.A[k], is_inert ? 0.0 : 1.0, tol);
        for (int l = 0; l < 3; ++l)
            CHECK_NEAR(r.G[3 * k + l], is_inert ? 0.0 : 2.0 * c.R[3 * k + l], tol);
    }
}

void check_unbounded(const Cell& c, const double* f = nullptr) {
    const Result r = run(c, f);
    CHECK(r.s.status == vt::Status::unbounded);
    CHECK(r.s.volume == std::numeric_limits<double>::infinity());
    CHECK(r.s.n_faces == 0);
    CHECK(all_nan(r.G) && all_nan(r.GR) && all_nan(r.Gf) && all_nan(r.A));
}

void check_empty(const Cell& c, const double* f) {
    const Result r = run(c, f);
    CHECK(r.s.status == vt::Status::empty);
    CHECK(r.s.volume == 0.0);
    CHECK(r.s.n_faces == 0);
    for (const std::vector<double>* v : {&r.A, &r.C, &r.G, &r.GR, &r.Gf})
        for (double x : *v) CHECK(x == 0.0);
}

void test_degenerate() {
    Rng rng(2);
    for (int rep = 0; rep < 20; ++rep) {
        const Rot q = random_rotation(rng);
        auto frame = [&](const Cell& c) { return rep == 0 ? c : rotated(c, q); };
        {   // cube + x + z <= 3: antiparallel infeasible pair on that plane (paper: V = 0)
            Cell c = cube();
            c.add(1.5, 0, 1.5);
            check_cube_plus_inert(frame(c), {6});
        }
        {   // planes touching along an edge (paper: V = 1.0833)
            Cell c = cube();
            c.add(0.5, 0.5, 0.0);
            check_cube_plus_inert(frame(c), {6});
            Cell d;
            d.add(0.0, -0.5, 0.5);
            d.append(cube());
            check_cube_plus_inert(frame(d), {0});
        }
        {   // duplicated face (paper: 4/3 or NaN): the lower index owns it
            Cell c = cube();
            c.add(0.0, 0.5, 0.0);   // duplicate of row 2
            check_cube_plus_inert(frame(c), {6});
            Cell d;
            d.add(0.0, 0.0, -0.5);  // row 0; its duplicate is row 6 (cube row 5)
            d.append(cube());
            check_cube_plus_inert(frame(d), {6});
        }
        {   // redundant parallel plane, zero rows (tied f: ignored)
            Cell c = cube();
            c.add(1.0, 0.0, 0.0);
            c.add(0.0, 0.0, 0.0);
            check_cube_plus_inert(frame(c), {6, 7});
        }
        {   // exactly degenerate lattice cell in a random frame: within 1e-8
            const Cell c = frame(sc26());
            CHECK_NEAR(volume(c), 1.0, 1e-8);
            Cell d = bcc();
            Cell third = fcc();  // BCC 3rd shell (+-2,+-2,0)/2: redundant
            for (double& x : third.R) x *= 2.0;
            d.append(third);
            CHECK_NEAR(volume(frame(d)), 4.0, 1e-8 * 4);
        }
        {   // slab and half-space: unbounded (paper: V = 0)
            Cell slab;
            slab.add(0.5, 0, 0), slab.add(-0.5, 0, 0);
            check_unbounded(frame(slab));
            Cell half;
            half.add(0, 0, 0.3);
            check_unbounded(frame(half));
            Cell open_box = cube();
            open_box.R.resize(15);
            check_unbounded(frame(open_box));
        }
    }
    check_unbounded(Cell{});  // n = 0: P = R^3
    Cell three;
    three.add(1, 0, 0), three.add(0, 1, 0), three.add(0, 0, 1);
    check_unbounded(three);
    Cell zeros;
    zeros.add(0, 0, 0), zeros.add(0, 0, 0);
    check_unbounded(zeros);

    {   // empty P with general f: x <= -2 and x >= -1/2
        const Cell c = cube();
        double f[6] = {-1.0, 0.25, 0.25, 0.25, 0.25, 0.25};
        check_empty(c, f);
        Cell z = cube();
        z.add(0, 0, 0);  // zero row with f < 0: 0 <= -1
        double g[7] = {0.25, 0.25, 0.25, 0.25, 0.25, 0.25, -1.0};
        check_empty(z, g);
    }
    {   // origin on a face and outside: the box x0 <= x <= x0 + 2, |y|, |z| <= 1/2, V = 2
        Cell box;
        box.add(1, 0, 0), box.add(-1, 0, 0), box.add(0, 1, 0), box.add(0, -1, 0), box.add(0, 0, 1), box.add(0, 0, -1);
        for (double x0 : {0.0, 1.0, -4.0}) {
            const double f[6] = {x0 + 2.0, -x0, 0.5, 0.5, 0.5, 0.5};
            const Result r = run(box, f);
            CHECK(r.s.status == vt::Status::bounded);
            CHECK_NEAR(r.s.volume, 2.0, 1e-14);
            const double area[6] = {1, 1, 2, 2, 2, 2};
            for (int k = 0; k < 6; ++k) {
                CHECK_NEAR(r.A[k], area[k], 1e-14);
                CHECK_NEAR(r.Gf[k], area[k], 1e-14);  // A / |r|, |r| = 1
            }
            CHECK_NEAR(r.C[0], x0 + 2.0, 1e-13);
            CHECK_NEAR(r.C[3], x0, 1e-13);
            CHECK_NEAR(r.C[6], x0 + 1.0, 1e-13);
        }
    }
}

// ---------------------------------------------------------------- finite differences
void test_gradient() {
    Rng rng(3);
    double worst_tied = 0.0, worst_R = 0.0, worst_f = 0.0;
    for (int t = 0; t < 60; ++t) {
        const int n = 6 + t % 20;
        Cell c = random_bounded_cell(rng, n);
        const Result r = run(c);
        CHECK(r.s.status == vt::Status::bounded);
        double gmax = 0.0;
        for (double g : r.G) gmax = std::fmax(gmax, std::fabs(g));
        const double h = 1e-6;
        for (int i = 0; i < 3 * n; ++i) {  // tied f: f moves with R
            const double x = c.R[i];
            c.R[i] = x + h;
            const double vp = volume(c);
            c.R[i] = x - h;
            const double vm = volume(c);
            c.R[i] = x;
            worst_tied = std::fmax(worst_tied, std::fabs((vp - vm) / (2 * h) - r.G[i]) / gmax);
        }
        // general f: f_k = 1.2 |r_k|^2, origin shifted by s (f += R s) on odd cells
        std::vector<double> f(n);
        const double s[3] = {t % 2 ? 0.3 : 0.0, t % 2 ? -0.2 : 0.0, 0.1};
        for (int k = 0; k < n; ++k) {
            const double* rk = c.row(k);
            f[k] = 1.2 * (rk[0] * rk[0] + rk[1] * rk[1] + rk[2] * rk[2]) + rk[0] * s[0] + rk[1] * s[1] + rk[2] * s[2];
        }
        const Result g = run(c, f.data());
        CHECK(g.s.status == vt::Status::bounded);
        double gRmax = 0.0, gfmax = 0.0;
        for (double v : g.GR) gRmax = std::fmax(gRmax, std::fabs(v));
        for (double v : g.Gf) gfmax = std::fmax(gfmax, std::fabs(v));
        for (int i = 0; i < 3 * n; ++i) {
            const double x = c.R[i];
            c.R[i] = x + h;
            const double vp = volume(c, f.data());
            c.R[i] = x - h;
            const double vm = volume(c, f.data());
            c.R[i] = x;
            worst_R = std::fmax(worst_R, std::fabs((vp - vm) / (2 * h) - g.GR[i]) / gRmax);
        }
        for (int k = 0; k < n; ++k) {
            const double x = f[k];
            f[k] = x + h;
            const double vp = volume(c, f.data());
            f[k] = x - h;
            const double vm = volume(c, f.data());
            f[k] = x;
            worst_f = std::fmax(worst_f, std::fabs((vp - vm) / (2 * h) - g.Gf[k]) / gfmax);
            // SPEC (E21): G = G^R + 2 diag(G^f) R
            for (int l = 0; l < 3; ++l)
                CHECK_NEAR(g.G[3 * k + l], g.GR[3 * k + l] + 2 * g.Gf[k] * c.R[3 * k + l], 1e-13 * gRmax);
        }
        // SPEC (E30), (E31): G:R = 3V, sum_k r_k x G_k = 0
        double euler = 0.0, torque[3] = {0, 0, 0};
        for (int k = 0; k < n; ++k) {
            const double* rk = c.row(k);
            const double* gk = r.G.data() + 3 * k;
            euler += rk[0] * gk[0] + rk[1] * gk[1] + rk[2] * gk[2];
            torque[0] += rk[1] * gk[2] - rk[2] * gk[1];
            torque[1] += rk[2] * gk[0] - rk[0] * gk[2];
            torque[2] += rk[0] * gk[1] - rk[1] * gk[0];
        }
        CHECK_NEAR(euler, 3 * r.s.volume, 1e-12 * r.s.volume);
        for (double tq : torque) CHECK_NEAR(tq, 0.0, 1e-12 * n * gmax);
    }
    std::printf("gradient vs central differences (h = 1e-6), relative to max|G|: tied %.3g, dV/dR %.3g, dV/df %.3g\n",
                worst_tied, worst_R, worst_f);
    CHECK(worst_tied <= 1e-6);
    CHECK(worst_R <= 1e-6);
    CHECK(worst_f <= 1e-6);
}

// ---------------------------------------------------------------- batch API
struct Batch {
    std::vector<double> R, f;
    std::vector<int64_t> offsets{0};
    void add(const Cell& c, const double* fc = nullptr) {
        R.insert(R.end(), c.R.begin(), c.R.end());
        for (int k = 0; k < c.n(); ++k) {
            const double* r = c.row(k);
            f.push_back(fc ? fc[k] : r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        }
        offsets.push_back(offsets.back() + c.n());
    }
    int64_t cells() const { return static_cast<int64_t>(offsets.size()) - 1; }
    int64_t rows() const { return offsets.back(); }
};

struct BatchResult {
    std::vector<double> volumes, A, C, G, GR, Gf;
    std::vector<int32_t> status, n_faces, bad_row;
};

BatchResult run_batch(const Batch& b, bool tied, int threads) {
    BatchResult r;
    const int64_t m = b.cells(), N = b.rows();
    r.volumes.assign(m, -1), r.status.assign(m, -1), r.n_faces.assign(m, -1), r.bad_row.assign(m, -2);
    r.A.assign(N, -1), r.Gf.assign(N, -1), r.C.assign(3 * N, -1), r.G.assign(3 * N, -1), r.GR.assign(3 * N, -1);
    vt::BatchOutputs o;
    o.volumes = r.volumes.data(), o.status = r.status.data(), o.n_faces = r.n_faces.data();
    o.bad_row = r.bad_row.data();
    o.rows.face_areas = r.A.data(), o.rows.face_centroids = r.C.data(), o.rows.gradient = r.G.data();
    o.rows.gradient_R = r.GR.data(), o.rows.gradient_f = r.Gf.data();
    vt::compute_cells(vt::Engine::automatic, b.R.data(), tied ? nullptr : b.f.data(), b.offsets.data(), m, o, threads);
    return r;
}

template <class T>
bool bitwise_equal(const std::vector<T>& a, const std::vector<T>& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

bool bitwise_equal(const BatchResult& a, const BatchResult& b) {
    return bitwise_equal(a.volumes, b.volumes) && bitwise_equal(a.A, b.A) && bitwise_equal(a.C, b.C) &&
           bitwise_equal(a.G, b.G) && bitwise_equal(a.GR, b.GR) && bitwise_equal(a.Gf, b.Gf) &&
           bitwise_equal(a.status, b.status) && bitwise_equal(a.n_faces, b.n_faces) &&
           bitwise_equal(a.bad_row, b.bad_row);
}

void test_batch() {
    Rng rng(4);
    Batch b;
    std::vector<Cell> cells;
    for (int t = 0; t < 40; ++t) cells.push_back(random_bounded_cell(rng, 4 + t % 27));
    cells.insert(cells.begin() + 3, cube());
    cells.insert(cells.begin() + 7, fcc());
    cells.insert(cells.begin() + 11, Cell{});  // no rows: unbounded
    Cell slab;
    slab.add(0.5, 0, 0), slab.add(-0.5, 0, 0);
    cells.insert(cells.begin() + 13, slab);
    for (const Cell& c : cells) b.add(c);

    const BatchResult r1 = run_batch(b, true, 1), r2 = run_batch(b, true, 2), r0 = run_batch(b, true, 0),
                      r5 = run_batch(b, true, 5);
    CHECK(bitwise_equal(r1, r2));
    CHECK(bitwise_equal(r1, r0));
    CHECK(bitwise_equal(r1, r5));
    const BatchResult g1 = run_batch(b, false, 1), g2 = run_batch(b, false, 2);
    CHECK(bitwise_equal(g1, g2));
    for (int64_t c = 0; c < b.cells(); ++c) {
        const Result s = run(cells[c]);
        CHECK(std::memcmp(&s.s.volume, &r1.volumes[c], sizeof(double)) == 0);
        CHECK(r1.status[c] == static_cast<int32_t>(s.s.status));
        CHECK(r1.n_faces[c] == s.s.n_faces);
        CHECK(r1.bad_row[c] == -1);
        const int64_t first = b.offsets[c];
        for (int k = 0; k < cells[c].n(); ++k) {
            CHECK(std::memcmp(&s.A[k], &r1.A[first + k], sizeof(double)) == 0);
            CHECK(std::memcmp(&s.G[3 * k], &r1.G[3 * (first + k)], 3 * sizeof(double)) == 0);
        }
        // general f equal to |r|^2 gives the tied cell (up to rounding of f)
        if (s.s.status == vt::Status::bounded) CHECK_NEAR(g1.volumes[c], s.s.volume, 1e-13 * s.s.volume);
    }
    CHECK(r1.status[3] == static_cast<int32_t>(vt::Status::bounded) && std::fabs(r1.volumes[3] - 1.0) < 1e-14);
    CHECK(r1.status[7] == static_cast<int32_t>(vt::Status::bounded) && std::fabs(r1.volumes[7] - 2.0) < 1e-14);
    CHECK(r1.status[11] == static_cast<int32_t>(vt::Status::unbounded) && std::isinf(r1.volumes[11]));
    CHECK(r1.status[13] == static_cast<int32_t>(vt::Status::unbounded) && std::isinf(r1.volumes[13]));

    // Bad cells inside a batch: too many rows, a non-finite row; the others unaffected.
    Batch bad;
    bad.add(cube());
    Cell big;
    for (int k = 0; k < vt::max_rows + 3; ++k) big.add(1.0 + k, 0.5, -0.25);
    bad.add(big);
    Cell nan_cell = fcc();
    nan_cell.R[3 * 7 + 1] = std::numeric_limits<double>::quiet_NaN();
    bad.add(nan_cell);
    Cell inf_f = bcc();
    std::vector<double> finf(14, 1.0);
    finf[9] = std::numeric_limits<double>::infinity();
    bad.add(inf_f, finf.data());
    bad.add(bcc());
    for (int threads : {1, 2}) {
        const BatchResult t = run_batch(bad, true, threads);
        CHECK(t.status[0] == static_cast<int32_t>(vt::Status::bounded) && std::fabs(t.volumes[0] - 1.0) < 1e-14);
        CHECK(t.status[1] == static_cast<int32_t>(vt::Status::too_many_rows));
        CHECK(t.bad_row[1] == vt::max_rows);
        CHECK(t.status[2] == static_cast<int32_t>(vt::Status::non_finite));
        CHECK(t.bad_row[2] == 7);
        CHECK(std::isnan(t.volumes[1]) && std::isnan(t.volumes[2]));
        CHECK(t.status[3] == static_cast<int32_t>(vt::Status::bounded));  // tied: f ignored
        CHECK(t.status[4] == static_cast<int32_t>(vt::Status::bounded) && std::fabs(t.volumes[4] - 4.0) < 1e-13);
        const BatchResult u = run_batch(bad, false, threads);
        CHECK(u.status[3] == static_cast<int32_t>(vt::Status::non_finite));
        CHECK(u.bad_row[3] == 9);
        CHECK(u.status[4] == static_cast<int32_t>(vt::Status::bounded) && std::fabs(u.volumes[4] - 4.0) < 1e-13);
    }
}

// ---------------------------------------------------------------- capacity, non-finite input
void test_limits() {
    CHECK(vt::max_rows >= 64);
    // Exactly max_rows rows: computed (the cube plus redundant planes beyond its circumradius).
    Cell full = cube();
    Rng rng(5);
    while (full.n() < vt::max_rows) {
        double v[3], s = 0;
        for (double& x : v) x = rng.normal(), s += x * x;
        const double len = rng.uniform(1.0, 3.0) / std::sqrt(s);
        full.add(v[0] * len, v[1] * len, v[2] * len);
    }
    const Result r = run(full);
    CHECK(r.s.status == vt::Status::bounded);
    CHECK(r.s.n_faces == 6);
    CHECK_NEAR(r.s.volume, 1.0, 1e-13);

    // One row more: too_many_rows, bad_row = max_rows, nothing computed (NaN, not garbage).
    Cell over = full;
    over.add(0.0, 0.0, 5.0);
    const Result o = run(over);
    CHECK(o.s.status == vt::Status::too_many_rows);
    CHECK(o.s.bad_row == vt::max_rows);
    CHECK(std::isnan(o.s.volume));
    CHECK(std::strcmp(vt::status_name(o.s.status), "too_many_rows") == 0);
    const vt::CellSummary ov = vt::lasserre_cell(over.R.data(), nullptr, over.n());
    CHECK(ov.status == vt::Status::too_many_rows && ov.bad_row == vt::max_rows);

    // Non-finite values: non_finite, the first offending row named.
    for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                       -std::numeric_limits<double>::infinity()}) {
        for (int row : {0, 4, 11}) {
            Cell c = fcc();
            c.R[3 * row + 2] = bad;
            if (row == 4) c.R[3 * 9] = bad;  // a later bad row is not the one named
            const Result n = run(c);
            CHECK(n.s.status == vt::Status::non_finite);
            CHECK(n.s.bad_row == row);
            CHECK(std::isnan(n.s.volume));
            CHECK(all_nan(n.G));
        }
        const Cell c = fcc();
        std::vector<double> f(12, 0.5);
        f[6] = bad;
        const Result n = run(c, f.data());
        CHECK(n.s.status == vt::Status::non_finite);
        CHECK(n.s.bad_row == 6);
    }
    CHECK(std::strcmp(vt::status_name(vt::Status::bounded), "bounded") == 0);
    CHECK(std::strcmp(vt::status_name(vt::Status::unbounded), "unbounded") == 0);
    CHECK(std::strcmp(vt::status_name(vt::Status::empty), "empty") == 0);
    CHECK(std::strcmp(vt::status_name(vt::Status::non_finite), "non_finite") == 0);
    CHECK(vt::is_zero(0.5 * vt::tolerance) && !vt::is_zero(2.0 * vt::tolerance));
    CHECK(vt::tolerance > 1e-12 && vt::tolerance < 1e-7);

    // Partial outputs: only what was asked for is written; the volume does not depend on it.
    const Cell b = bcc();
    double G[14 * 3];
    vt::CellOutputs only_g;
    only_g.gradient = G;
    const vt::CellSummary sg = vt::compute_cell(vt::Engine::automatic, b.R.data(), nullptr, 14, only_g);
    const Result full_b = run(b);
    CHECK_NEAR(sg.volume, full_b.s.volume, 1e-15);
    CHECK(sg.n_faces == 14);
    for (int i = 0; i < 42; ++i) CHECK(G[i] == full_b.G[i]);
    CHECK_NEAR(volume(b), 4.0, 1e-13);
}

// ---------------------------------------------------------------- range and normalisation
// Zero rows (only exactly zero ones are dropped), the double range (power-of-two scaling,
// the underflow and overflow statuses), far general-f cells and thin slabs, against closed
// forms; the Chebyshev centre and least-squares point directly.
constexpr vt::Engine all_engines[] = {vt::Engine::lasserre, vt::Engine::clip, vt::Engine::automatic};

bool close_rel(double a, double b, double rel) { return std::fabs(a - b) <= rel * std::fabs(b); }

void test_range() {
    // A tied row of any length is the plane r_hat . x <= |r|: the cube cut at x = t.
    for (int k = 2; k <= 1070; k += 17) {
        const double t = std::ldexp(1.0, -k);
        Cell c = cube();
        c.add(t, 0, 0);
        for (vt::Engine e : all_engines) {
            const Result r = run(c, nullptr, e);
            CHECK(r.s.status == vt::Status::bounded);
            CHECK_NEAR(r.s.volume, 0.5 + t, 2e-16);
            CHECK_NEAR(r.A[6], 1.0, 1e-15);  // the short row owns the face, the cube's +x row none
            CHECK(r.A[0] == 0.0);
        }
    }
    // A far row (tied: a plane at |r| along it), in any direction, changes nothing.
    {
        Rng rng(41);
        for (int k = 20; k <= 1000; k += 7) {
            double u[3];
            rng.unit(u);
            const double D = std::ldexp(1.0, k);
            Cell c = cube();
            c.add(D * u[0], D * u[1], D * u[2]);
            for (vt::Engine e : all_engines) {
                const Result r = run(c, nullptr, e);
                CHECK(r.s.status == vt::Status::bounded);
                CHECK_NEAR(r.s.volume, 1.0, 4e-16);
                CHECK(r.A[6] == 0.0);
            }
        }
    }
    // Exactly zero rows with general f: 0 <= f_k, infeasible only if f_k < 0, however small.
    {
        Cell c = cube();
        c.add(0, 0, 0);
        double f[7] = {0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.0};  // tied, but for the zero row
        for (vt::Engine e : all_engines) CHECK_NEAR(run(c, f, e).s.volume, 1.0, 4e-16);
        f[6] = -std::numeric_limits<double>::denorm_min();
        for (vt::Engine e : all_engines) CHECK(run(c, f, e).s.status == vt::Status::empty);
    }
    // The cube scaled by 2^k: V = 2^3k exactly while representable, G_k = 2^2k r_hat_k;
    // beyond the normal range an explicit underflow / overflow status, never "unbounded".
    for (int k = -1070; k <= 1020; k += 3) {
        Cell c = cube();
        for (double& x : c.R) x = std::ldexp(x, k);
        for (vt::Engine e : all_engines) {
            const Result r = run(c, nullptr, e);
            const int e3 = 3 * k;
            if (e3 >= -1022 && e3 <= 1023) {
                CHECK(r.s.status == vt::Status::bounded);
                CHECK_NEAR(r.s.volume / std::ldexp(1.0, e3), 1.0, 4e-16);
            } else {
                CHECK(r.s.status == (e3 < 0 ? vt::Status::underflow : vt::Status::overflow));
                CHECK(e3 < 0 ? r.s.volume < std::numeric_limits<double>::min() : std::isinf(r.s.volume));
            }
            if (2 * k >= -1022 && 2 * k <= 1023) {
                CHECK_NEAR(r.G[0] / std::ldexp(1.0, 2 * k), 1.0, 4e-16);
                CHECK_NEAR(r.G[3] / std::ldexp(1.0, 2 * k), -1.0, 4e-16);
                CHECK_NEAR(r.A[2] / std::ldexp(1.0, 2 * k), 1.0, 4e-16);
            }
            CHECK_NEAR(r.C[0] / std::ldexp(1.0, k), 0.5, 4e-16);
        }
    }
    // Decimal scales of the reproducers: 1e-170 (V = 1e-510), 1e154 (1e462), 1e110 (G = 1e220).
    for (vt::Engine e : all_engines) {
        Cell c = cube();
        for (double& x : c.R) x *= 1e-170;
        CHECK(run(c, nullptr, e).s.status == vt::Status::underflow);
        c = cube();
        for (double& x : c.R) x *= 1e154;
        const Result big = run(c, nullptr, e);
        CHECK(big.s.status == vt::Status::overflow && std::isinf(big.s.volume));
        c = cube();
        for (double& x : c.R) x *= 1e110;
        const Result r = run(c, nullptr, e);
        CHECK(r.s.status == vt::Status::overflow);
        CHECK(close_rel(r.G[0], 1e220, 1e-15) && close_rel(r.G[5 * 3 + 2], -1e220, 1e-15));
        CHECK(close_rel(r.A[0], 1e220, 1e-15));
        c = cube();
        for (double& x : c.R) x *= 1e100;
        const Result ok = run(c, nullptr, e);
        CHECK(ok.s.status == vt::Status::bounded && close_rel(ok.s.volume, 1e300, 1e-15));
    }
    // The far cube, exactly representable: x in [X - 1/2, X + 1/2], |y|, |z| <= 1/2, V = 1.
    for (double X : {3e9, 1e10, 1e12, 1e15, 4e15}) {
        Cell c = cube();
        for (double& x : c.R) x *= 2.0;  // unit normals
        const double f[6] = {X + 0.5, -(X - 0.5), 0.5, 0.5, 0.5, 0.5};
        for (vt::Engine e : all_engines) {
            const Result r = run(c, f, e);
            CHECK(r.s.status == vt::Status::bounded);
            CHECK_NEAR(r.s.volume, 1.0, 1e-14);
            CHECK(close_rel(r.C[0], X + 0.5, 1e-15) && close_rel(r.C[3], X - 0.5, 1e-15));
            CHECK_NEAR(r.Gf[0], 1.0, 1e-14);
        }
    }
    // Rotated thin slabs, tied and general f (origin outside), aspect 1e3 .. 1e12:
    // V = 8 w to the rounding of the rotation, not u * aspect.
    {
        Rng rng(43);
        for (double aspect = 1e3; aspect <= 1.01e12; aspect *= 10.0) {
            const double w = 1.0 / aspect;
            const Rot q = random_rotation(rng);
            Cell tied, unit;
            for (int a = 0; a < 3; ++a)
                for (int s = 1; s >= -1; s -= 2) {
                    double r[3] = {q.m[0][a] * s, q.m[1][a] * s, q.m[2][a] * s};
                    unit.add(r[0], r[1], r[2]);
                    const double len = a == 0 ? w : 1.0;
                    tied.add(r[0] * len, r[1] * len, r[2] * len);
                }
            const double shift = 0.3;  // the slab at n . x in [shift - w, shift + w]: origin outside
            const double f[6] = {shift + w, w - shift, 1.0, 1.0, 1.0, 1.0};
            const double exact_f = 4.0 * ((shift + w) + (w - shift));  // its width, exactly as given
            for (vt::Engine e : all_engines) {
                const Result rt = run(tied, nullptr, e);
                CHECK(rt.s.status == vt::Status::bounded);
                CHECK(close_rel(rt.s.volume, 8.0 * w, 1e-14));
                const Result rf = run(unit, f, e);
                CHECK(rf.s.status == vt::Status::bounded);
                CHECK(close_rel(rf.s.volume, exact_f, 1e-14));
            }
        }
    }
    // The Chebyshev centre of a translated box: its centre, the half of its thinnest side.
    {
        const double normal[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        const double t[3] = {0.3, -0.7, 0.2}, half[3] = {0.25, 0.5, 0.125};
        double h[6];
        for (int a = 0; a < 3; ++a) h[2 * a] = t[a] + half[a], h[2 * a + 1] = half[a] - t[a];
        double x[3], rho = -1.0;
        CHECK(vt::detail::chebyshev_centre(normal, h, 6, x, rho) == vt::detail::CentreOutcome::found);
        CHECK_NEAR(rho, 0.125, 1e-15);
        CHECK_NEAR(x[2], 0.2, 1e-15);
        CHECK(x[0] >= t[0] - 0.125 - 1e-15 && x[0] <= t[0] + 0.125 + 1e-15);  // any x-slice of width 1/4
        // An octant: balls of any size fit.
        const double octant[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
        CHECK(vt::detail::chebyshev_centre(octant, h, 3, x, rho) == vt::detail::CentreOutcome::unbounded);
        // An empty box (x >= 0.3 and x <= 0.2): rho < 0.
        const double he[6] = {0.2, -0.3, 1, 1, 1, 1};
        CHECK(vt::detail::chebyshev_centre(normal, he, 6, x, rho) == vt::detail::CentreOutcome::found);
        CHECK_NEAR(rho, -0.05, 1e-15);
    }
    // The least-squares point of a translated box (the fallback) is its centre.
    {
        Cell c = cube();
        for (double& x : c.R) x *= 2.0;
        const double f[6] = {5.5, -4.5, 0.5, 0.5, -1.5, 2.5};  // centre (5, 0, -2)
        vt::NormalisedCell cell;
        int bad = -1;
        CHECK(vt::normalise_cell(c.R.data(), nullptr, 6, cell, bad) == vt::Status::bounded);
        for (int a = 0; a < 6; ++a) cell.offset[a] = f[cell.index[a]];
        double t[3];
        vt::least_squares_point(cell, t);
        CHECK_NEAR(t[0], 5.0, 1e-10);  // up to the ridge, 1e-12 relative
        CHECK_NEAR(t[1], 0.0, 1e-10);
        CHECK_NEAR(t[2], -2.0, 1e-10);
    }
}

// ---------------------------------------------------------------- no heap allocation
void test_no_allocation() {
    Rng rng(6);
    const Cell cells[] = {cube(), fcc(), sc26(), random_bounded_cell(rng, 60)};
    std::vector<double> A(vt::max_rows), C(3 * vt::max_rows), G(3 * vt::max_rows), GR(3 * vt::max_rows),
        Gf(vt::max_rows), f(vt::max_rows, 1.0);
    vt::CellOutputs o;
    o.face_areas = A.data(), o.face_centroids = C.data(), o.gradient = G.data();
    o.gradient_R = GR.data(), o.gradient_f = Gf.data();
    Batch b;
    for (const Cell& c : cells) b.add(c);
    double vols[4];
    vt::BatchOutputs bo;
    bo.volumes = vols;
    const long before = g_allocations.load();
    double sink = 0.0;
    for (const Cell& c : cells) {
        sink += vt::compute_cell(vt::Engine::automatic, c.R.data(), nullptr, c.n(), o).volume;
        sink += vt::compute_cell(vt::Engine::lasserre, c.R.data(), f.data(), c.n(), o).volume;
        sink += vt::lasserre_cell(c.R.data(), nullptr, c.n()).volume;
    }
    vt::compute_cells(vt::Engine::automatic, b.R.data(), nullptr, b.offsets.data(), b.cells(), bo, 1);
    const long after = g_allocations.load();
    CHECK(after == before);
    CHECK(std::isfinite(sink));
    // The counter itself works.
    std::vector<int>* probe = new std::vector<int>(3);
    CHECK(g_allocations.load() > after);
    delete probe;
}

// ---------------------------------------------------------------- tracker (both rules)
// The cube [-1, 1]^3 compressed uniformly, R = lambda R_cube, V = 8 lambda^3 (geometry).
void test_tracker() {
    const double cube[18] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
    const int64_t keys[6] = {10, 11, 12, 13, 14, 15};
    const int64_t offsets[2] = {0, 6};
    for (vt::UpdateRule rule : {vt::UpdateRule::paper, vt::UpdateRule::tolerance}) {
        const double tol = 1e-6;
        vt::VolumeTracker t(1e-3, 1.0, vt::TrackMode::approx, vt::Engine::automatic, rule, tol);
        CHECK(t.rule() == rule);
        vt::VolumeTracker copy;
        double R[18], V = 0.0, thr = 0.0, worst = 0.0;
        int32_t ev = 0;
        vt::StepOutputs out;
        out.volumes = &V;
        out.evaluations = &ev;
        out.update_threshold = &thr;
        for (int s = 0; s <= 400; ++s) {
            const double lambda = 1.0 - 0.05 * s / 400.0;
            for (int i = 0; i < 18; ++i) R[i] = lambda * cube[i];
            if (s == 200) {  // the saved tracker continues exactly like the original
                const std::vector<double> saved = t.save();
                CHECK(copy.restore(saved.data(), static_cast<int64_t>(saved.size())));
                CHECK(copy.rule() == rule && copy.tol() == tol);
            }
            t.step(R, keys, offsets, 1, nullptr, nullptr, out);
            const double exact = 8.0 * lambda * lambda * lambda;
            worst = std::max(worst, std::fabs(V - exact) / exact);
            CHECK(thr > 0.0);
            if (s >= 200) {
                double V2 = 0.0, thr2 = 0.0;
                vt::StepOutputs out2;
                out2.volumes = &V2;
                out2.update_threshold = &thr2;
                copy.step(R, keys, offsets, 1, nullptr, nullptr, out2);
                CHECK(V2 == V && thr2 == thr);
            }
        }
        CHECK(t.counters().threshold > 0);
        if (rule == vt::UpdateRule::tolerance) CHECK(worst <= 3 * tol);
        else CHECK(thr == 1e-3);
        // a cell's state: the current layout round-trips, the old one converts, bad sizes fail
        const std::vector<double> state = t.export_cell(0);
        CHECK(static_cast<int>(state.size()) == vt::VolumeTracker::state_size(6));
        vt::VolumeTracker u(1e-3, 1.0, vt::TrackMode::approx, vt::Engine::automatic, rule, tol);
        CHECK(u.import_cell(7, state.data(), static_cast<int64_t>(state.size())));
        CHECK(u.export_cell(7) == state);
        CHECK(!u.import_cell(8, state.data(), static_cast<int64_t>(state.size()) - 1));
        std::vector<double> old(state.begin(), state.begin() + 4);
        old.insert(old.end(), state.begin() + 5, state.end());
        const std::vector<double> upgraded =
            vt::VolumeTracker::state_from_format2(old.data(), static_cast<int64_t>(old.size()));
        CHECK(upgraded.size() == state.size() && upgraded[4] == -1.0);
        CHECK(vt::VolumeTracker::state_from_format2(state.data(), static_cast<int64_t>(state.size())).empty());
        CHECK(u.import_cell(9, upgraded.data(), static_cast<int64_t>(upgraded.size())));
    }
}

using vorotrack_test::Group;

const Group groups[] = {
    {"known_cells", test_known_cells}, {"degenerate", test_degenerate}, {"gradient", test_gradient},
    {"batch", test_batch},             {"limits", test_limits},         {"no_allocation", test_no_allocation},
    {"tracker", test_tracker},         {"range", test_range},
};

}  // namespace

int main(int argc, char** argv) {
    return vorotrack_test::run_groups(groups, static_cast<int>(sizeof groups / sizeof groups[0]), argc, argv);
}
