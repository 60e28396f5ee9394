// Cross-check of the clipping engine (clip.hpp) against the Lasserre reference engine, and
// of both against an independent wide-precision reference where Lasserre's tolerance rules
// are not the question.
//
//   g++ -std=c++17 -O2 -Wall -Wextra -Werror -Iinclude tests/cpp/test_clip.cpp -o test_clip
//   ./test_clip            # returns non-zero on any failure; ./test_clip quick: fewer cells
//
// Random cells (several seeds, n = 4..64 and 96, 128; isotropic and jittered spherical-
// Fibonacci directions, |r| ~ U[0.45, 0.5]; tied and general f, origin outside): clip and
// Lasserre agree to 1e-12 in V and 1e-10 in G, same status.  Degenerate cells (duplicated
// faces, planes touching along an edge or at a vertex, the three lattice cells, random
// mixtures of lattice rows, all in random frames; slabs, half-spaces, few rows, empty and
// flat cells, the origin outside): same status, same faces, V exact.  Lattices and
// mixtures jittered by 1e-14 .. 1e-6: V within 1e-8 of the exact value.  Structural
// invariants of every polytope the engine builds.  A small timing table (print only).
#include <vorotrack/clip.hpp>
#include <vorotrack/convex_cell.hpp>
#include <vorotrack/lasserre.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "test_random.hpp"

namespace vt = vorotrack;

namespace {

// Random numbers and rotations: test_random.hpp (this program's streams: salt 12345).
struct Rng : vorotrack_test::Rng {
    explicit Rng(std::uint64_t seed) : vorotrack_test::Rng(seed, 12345) {}
};
using vorotrack_test::Rot;
using vorotrack_test::random_rotation;

// A cell: rows R (n x 3) and optional general offsets f.
struct Cell {
    std::vector<double> R, f;
    bool general = false;
    int n() const { return static_cast<int>(R.size() / 3); }
    void add(double a, double b, double c) { R.push_back(a), R.push_back(b), R.push_back(c); }
    void add_f(double a, double b, double c, double fk) { add(a, b, c), f.push_back(fk), general = true; }
    const double* fptr() const { return general ? f.data() : nullptr; }
};

void isotropic(Rng& rng, int n, Cell& c) {
    c = Cell();
    for (int k = 0; k < n; ++k) {
        double u[3];
        rng.unit(u);
        const double r = rng.uniform(0.45, 0.5);
        c.add(r * u[0], r * u[1], r * u[2]);
    }
}

// Jittered spherical Fibonacci directions in a random frame: well spread, every plane a face.
void fibonacci(Rng& rng, int n, Cell& c) {
    c = Cell();
    const Rot rot = random_rotation(rng);
    const double golden = 3.883222077450933;  // pi (3 - sqrt 5)
    const double jitter = 0.25 / std::sqrt(static_cast<double>(n));
    for (int k = 0; k < n; ++k) {
        const double zk = 1.0 - (2.0 * k + 1.0) / n, rho = std::sqrt(1.0 - zk * zk);
        double u[3] = {rho * std::cos(golden * k), rho * std::sin(golden * k), zk};
        for (double& ul : u) ul += jitter * rng.uniform(-1.0, 1.0);
        const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        double v[3];
        rot.apply(u, v);
        const double r = rng.uniform(0.45, 0.5) / un;
        c.add(r * v[0], r * v[1], r * v[2]);
    }
}

// Turn a tied cell into a general-f one: translate the cell by t (origin outside when t is
// large), and optionally perturb the offsets.
void make_general(Rng& rng, Cell& c, double shift, double noise) {
    double t[3];
    rng.unit(t);
    for (double& tl : t) tl *= shift;
    c.f.resize(c.n());
    for (int k = 0; k < c.n(); ++k) {
        const double* r = &c.R[3 * k];
        c.f[k] = r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[0] * t[0] + r[1] * t[1] + r[2] * t[2] +
                 noise * rng.uniform(-1.0, 1.0);
        // Arbitrary positive row scaling: f is no longer |r|^2.
        const double s = rng.uniform(0.5, 2.0);
        c.R[3 * k] *= s, c.R[3 * k + 1] *= s, c.R[3 * k + 2] *= s, c.f[k] *= s;
    }
    c.general = true;
}

void rotate(const Rot& rot, Cell& c) {
    for (int k = 0; k < c.n(); ++k) {
        double a[3] = {c.R[3 * k], c.R[3 * k + 1], c.R[3 * k + 2]}, b[3];
        rot.apply(a, b);
        c.R[3 * k] = b[0], c.R[3 * k + 1] = b[1], c.R[3 * k + 2] = b[2];
    }
}

void shuffle(Rng& rng, Cell& c) {
    for (int k = c.n() - 1; k > 0; --k) {
        const int j = static_cast<int>(rng.next() % static_cast<std::uint64_t>(k + 1));
        for (int l = 0; l < 3; ++l) std::swap(c.R[3 * k + l], c.R[3 * j + l]);
        if (c.general) std::swap(c.f[k], c.f[j]);
    }
}

void jitter(Rng& rng, Cell& c, double eps) {
    for (double& v : c.R) v += eps * rng.uniform(-1.0, 1.0);
    if (c.general)
        for (double& v : c.f) v += eps * rng.uniform(-1.0, 1.0);
}

Cell cube() {
    Cell c;
    for (int l = 0; l < 3; ++l)
        for (int s = -1; s <= 1; s += 2) {
            double r[3] = {0, 0, 0};
            r[l] = 0.5 * s;
            c.add(r[0], r[1], r[2]);
        }
    return c;
}

Cell simple_cubic_26() {
    Cell c;
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j)
            for (int k = -1; k <= 1; ++k)
                if (i || j || k) c.add(0.5 * i, 0.5 * j, 0.5 * k);
    return c;
}

Cell fcc_12() {
    Cell c;
    for (int a = 0; a < 3; ++a)
        for (int sa = -1; sa <= 1; sa += 2)
            for (int sb = -1; sb <= 1; sb += 2) {
                double r[3] = {0, 0, 0};
                r[a] = 0.5 * sa, r[(a + 1) % 3] = 0.5 * sb;
                c.add(r[0], r[1], r[2]);
            }
    return c;
}

Cell bcc_14() {
    Cell c;
    for (int i = -1; i <= 1; i += 2)
        for (int j = -1; j <= 1; j += 2)
            for (int k = -1; k <= 1; k += 2) c.add(0.5 * i, 0.5 * j, 0.5 * k);
    for (int l = 0; l < 3; ++l)
        for (int s = -1; s <= 1; s += 2) {
            double r[3] = {0, 0, 0};
            r[l] = s;
            c.add(r[0], r[1], r[2]);
        }
    return c;
}

// ---------------------------------------------------------------- independent reference
// Brute-force vertex enumeration in extended precision (binary128 where the compiler has
// it): every feasible meeting point of three rows is a vertex, each face is the polygon of
// the vertices on its row, sorted by angle.  No square roots are needed in the wide type:
// the pyramid height f_k / |r_k| times A_k is f_k (r_k . area vector) / |r_k|^2.  Meant for
// generic (jittered) cells, where every vertex lies on exactly three rows.
#ifdef __SIZEOF_FLOAT128__
using Wide = __float128;
#else
using Wide = long double;
#endif

struct Reference {
    bool bounded = false;
    double volume = 0.0;
    std::vector<double> area;
};

Reference reference_cell(const Cell& c) {
    const int n = c.n();
    std::vector<Wide> r(3 * n), f(n);
    for (int k = 0; k < n; ++k) {
        for (int l = 0; l < 3; ++l) r[3 * k + l] = c.R[3 * k + l];
        const Wide* rk = &r[3 * k];
        f[k] = c.general ? Wide(c.f[k]) : rk[0] * rk[0] + rk[1] * rk[1] + rk[2] * rk[2];
    }
    auto cross = [](const Wide* a, const Wide* b, Wide* o) {
        o[0] = a[1] * b[2] - a[2] * b[1], o[1] = a[2] * b[0] - a[0] * b[2], o[2] = a[0] * b[1] - a[1] * b[0];
    };
    struct Vertex { Wide x[3]; int k[3]; };
    std::vector<Vertex> verts;
    for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j)
            for (int k = j + 1; k < n; ++k) {
                Wide jk[3], ki[3], ij[3];
                cross(&r[3 * j], &r[3 * k], jk), cross(&r[3 * k], &r[3 * i], ki), cross(&r[3 * i], &r[3 * j], ij);
                const Wide det = r[3 * i] * jk[0] + r[3 * i + 1] * jk[1] + r[3 * i + 2] * jk[2];
                if (!(det > Wide(1e-60) || det < Wide(-1e-60))) continue;  // ~ 0 only if exactly dependent
                Vertex v;
                for (int l = 0; l < 3; ++l) v.x[l] = (f[i] * jk[l] + f[j] * ki[l] + f[k] * ij[l]) / det;
                bool feasible = true;
                for (int m = 0; m < n && feasible; ++m) {
                    if (m == i || m == j || m == k) continue;
                    const Wide dm = r[3 * m] * v.x[0] + r[3 * m + 1] * v.x[1] + r[3 * m + 2] * v.x[2] - f[m];
                    feasible = dm <= Wide(1e-26);  // exact degeneracies: rounding of the wide type
                }
                if (!feasible) continue;
                v.k[0] = i, v.k[1] = j, v.k[2] = k;
                verts.push_back(v);
            }
    Reference ref;
    ref.area.assign(n, 0.0);
    if (verts.size() < 4) return ref;
    Wide volume3 = 0;  // 3 V
    for (int m = 0; m < n; ++m) {
        std::vector<const Wide*> pts;
        for (const Vertex& v : verts)
            if (v.k[0] == m || v.k[1] == m || v.k[2] == m) pts.push_back(v.x);
        if (pts.size() < 3) continue;
        Wide cen[3] = {0, 0, 0};
        for (const Wide* q : pts)
            for (int l = 0; l < 3; ++l) cen[l] += q[l] / Wide(static_cast<double>(pts.size()));
        const Wide* rm = &r[3 * m];
        Wide u[3];
        for (int l = 0; l < 3; ++l) u[l] = pts[0][l] - cen[l];
        // Sort by angle about the centroid, counter-clockwise seen from outside.
        auto half = [&](const Wide* q) {
            Wide a[3], cr[3];
            for (int l = 0; l < 3; ++l) a[l] = q[l] - cen[l];
            cross(u, a, cr);
            const Wide s = rm[0] * cr[0] + rm[1] * cr[1] + rm[2] * cr[2];
            const Wide d = u[0] * a[0] + u[1] * a[1] + u[2] * a[2];
            return s < 0 || (s == 0 && d < 0);
        };
        std::sort(pts.begin(), pts.end(), [&](const Wide* p1, const Wide* p2) {
            const bool h1 = half(p1), h2 = half(p2);
            if (h1 != h2) return h2;
            Wide a[3], b[3], cr[3];
            for (int l = 0; l < 3; ++l) a[l] = p1[l] - cen[l], b[l] = p2[l] - cen[l];
            cross(a, b, cr);
            return rm[0] * cr[0] + rm[1] * cr[1] + rm[2] * cr[2] > 0;
        });
        Wide av[3] = {0, 0, 0};
        for (std::size_t t = 0; t < pts.size(); ++t) {
            const Wide* a = pts[t];
            const Wide* b = pts[(t + 1) % pts.size()];
            Wide da[3], db[3], cr[3];
            for (int l = 0; l < 3; ++l) da[l] = a[l] - cen[l], db[l] = b[l] - cen[l];
            cross(da, db, cr);
            for (int l = 0; l < 3; ++l) av[l] += cr[l] / 2;
        }
        const Wide rn2 = rm[0] * rm[0] + rm[1] * rm[1] + rm[2] * rm[2];
        const Wide ra = rm[0] * av[0] + rm[1] * av[1] + rm[2] * av[2];  // |r_m| A_m
        volume3 += f[m] * ra / rn2;
        const long double a2 = static_cast<long double>(av[0] * av[0] + av[1] * av[1] + av[2] * av[2]);
        ref.area[m] = static_cast<double>(std::sqrt(a2));
    }
    ref.bounded = true;
    ref.volume = static_cast<double>(volume3 / 3);
    return ref;
}

// ---------------------------------------------------------------- comparison
struct Result {
    vt::CellSummary s;
    std::vector<double> A, C, G, GR, Gf;
};

template <class Engine>
Result run(Engine engine, const Cell& c) {
    Result r;
    const int n = c.n();
    r.A.assign(n, 0), r.C.assign(3 * n, 0), r.G.assign(3 * n, 0), r.GR.assign(3 * n, 0), r.Gf.assign(n, 0);
    vt::CellOutputs o;
    o.face_areas = r.A.data(), o.face_centroids = r.C.data(), o.gradient = r.G.data();
    o.gradient_R = r.GR.data(), o.gradient_f = r.Gf.data();
    r.s = engine(c.R.data(), c.fptr(), n, o);
    return r;
}

int g_failures = 0;

// The filtered engine (convex_cell.hpp) builds the same polytope as clip where it settles
// a cell (its own box, and cell vertices next to the box solved from their planes, so the
// rounding differs) and hands every other cell to clip, so all its outputs must equal
// clip's to rounding: every cell this program gives to clip is checked (all outputs, and
// the volume-only path).  Same status and face count; V to fast_volume_rtol relative; per-row
// outputs to fast_row_rtol of the cell's largest entry (clip against Lasserre on the degenerate
// mixtures: both engines round differently on rows ~1e-6 from a vertex).
constexpr double fast_volume_rtol = 1e-12, fast_row_rtol = 1e-9;
long g_fast_checked = 0, g_fast_bad = 0;
double g_fast_dv = 0.0, g_fast_drow = 0.0;

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
// Largest |a - b| over the largest |b| (0 when both are all zero); NaN must match NaN.
double row_diff(const std::vector<double>& a, const std::vector<double>& b) {
    if (a.size() != b.size()) return std::numeric_limits<double>::infinity();
    double scale = 0.0, d = 0.0;
    for (size_t i = 0; i < a.size(); ++i) {
        if (std::isnan(a[i]) || std::isnan(b[i])) {
            if (!(std::isnan(a[i]) && std::isnan(b[i]))) return std::numeric_limits<double>::infinity();
            continue;
        }
        scale = std::max(scale, std::fabs(b[i]));
        d = std::max(d, std::fabs(a[i] - b[i]));
    }
    return d == 0.0 ? 0.0 : d / scale;
}
double volume_diff(double a, double b) {
    if (same_bits(a, b) || a == b) return 0.0;
    return std::fabs(a - b) / std::fabs(b);
}

Result run_clip(const Cell& c) {
    Result a = run(vt::clip_cell, c);
    const Result f = run(vt::convex_cell_cell, c);
    const vt::CellSummary v = vt::convex_cell_cell(c.R.data(), c.fptr(), c.n());
    const vt::CellSummary w = vt::clip_cell(c.R.data(), c.fptr(), c.n());
    ++g_fast_checked;
    const double dv = std::max({volume_diff(f.s.volume, a.s.volume), volume_diff(v.volume, w.volume),
                                volume_diff(f.s.max_vertex_distance, a.s.max_vertex_distance)});
    const double drow = std::max({row_diff(f.A, a.A), row_diff(f.C, a.C), row_diff(f.G, a.G), row_diff(f.GR, a.GR),
                                  row_diff(f.Gf, a.Gf)});
    g_fast_dv = std::max(g_fast_dv, dv);
    g_fast_drow = std::max(g_fast_drow, drow);
    const bool same = f.s.status == a.s.status && f.s.n_faces == a.s.n_faces && v.status == w.status &&
                      v.n_faces == w.n_faces && dv <= fast_volume_rtol && drow <= fast_row_rtol;
    if (!same) {
        ++g_fast_bad;
        ++g_failures;
        if (g_fast_bad <= 12) {
            const Result l = run(vt::lasserre_cell, c);
            std::printf("    FAIL fast engine differs from clip, n=%d: %s V=%.17g vs %s V=%.17g (dV %.2e, rows %.2e)\n"
                        "      A %.2e C %.2e G %.2e GR %.2e Gf %.2e; vs lasserre: fast G %.2e C %.2e, clip G %.2e C %.2e\n",
                        c.n(), vt::status_name(f.s.status), f.s.volume, vt::status_name(a.s.status), a.s.volume, dv,
                        drow, row_diff(f.A, a.A), row_diff(f.C, a.C), row_diff(f.G, a.G), row_diff(f.GR, a.GR),
                        row_diff(f.Gf, a.Gf), row_diff(f.G, l.G), row_diff(f.C, l.C), row_diff(a.G, l.G), row_diff(a.C, l.C));
        }
    }
    return a;
}
Result run_lasserre(const Cell& c) { return run(vt::lasserre_cell, c); }

struct Stats {
    const char* name;
    bool check_faces = true;
    long cells = 0, failures = 0, fallbacks = 0;
    double max_vol = 0.0, max_grad = 0.0, max_area = 0.0;
    long by_status[3] = {0, 0, 0};
    void print() const {
        std::printf("  %-34s cells %6ld (bounded %5ld, unbounded %5ld, empty %5ld)  "
                    "max rel dV %.2e  max rel dG %.2e  max dA %.2e  fallbacks %ld  %s\n",
                    name, cells, by_status[0], by_status[1], by_status[2], max_vol, max_grad, max_area, fallbacks,
                    failures ? "FAIL" : "ok");
    }
};

// Structural invariants of the polytope built by the clipping engine (no fallback case).
long g_structure_checked = 0, g_structure_bad = 0, g_fallbacks = 0, g_retries = 0;

bool check_structure(const Cell& c) {  // false: build() gave the cell to Lasserre
    vt::NormalisedCell cell;
    int bad = -1;
    if (vt::normalise_cell(c.R.data(), c.fptr(), c.n(), cell, bad) != vt::Status::bounded) return true;
    static vt::detail::ClipPolytope poly;
    static vt::FaceSums sums;
    const bool tight = poly.build(cell, vt::detail::clip_box) && poly.face_sums<true>(cell, sums);
    if (!tight && !(poly.build(cell, vt::detail::clip_box_retry) && poly.face_sums<true>(cell, sums))) {
        ++g_fallbacks;
        return false;
    }
    if (!tight) ++g_retries;
    ++g_structure_checked;
    bool ok = true;
    for (int v = 0; v < poly.used && ok; ++v) {
        if (!poly.alive(v)) continue;
        for (int i = 0; i < 3; ++i) {
            const int w = poly.adj[v][i];
            if (w < 0 || w >= poly.used || !poly.alive(w)) { ok = false; break; }
            // w must point back at v through the slot of the plane that v does not have.
            int back = -1;
            for (int j = 0; j < 3; ++j)
                if (poly.adj[w][j] == v) back = j;
            if (back < 0) { ok = false; break; }
            const int q1 = poly.plane[v][(i + 1) % 3], q2 = poly.plane[v][(i + 2) % 3];
            int shared = 0;
            for (int j = 0; j < 3; ++j) shared += poly.plane[w][j] == q1 || poly.plane[w][j] == q2;
            if (shared != 2 || poly.plane[w][back] == q1 || poly.plane[w][back] == q2) ok = false;
        }
        // Each vertex lies on its three planes (within rounding).
        for (int i = 0; i < 3 && ok; ++i) {
            const int p = poly.plane[v][i];
            if (p >= cell.n_active) continue;
            const double* nr = cell.normal[p];
            const double dist = nr[0] * poly.x[v] + nr[1] * poly.y[v] + nr[2] * poly.z[v] - cell.offset[p];
            if (std::fabs(dist) > 1e-7) ok = false;
        }
    }
    if (!ok) ++g_structure_bad;
    return true;
}

// Compare clip with lasserre on one cell.  vol_tol: relative volume; grad_tol: gradient
// (and dV/df, centroid moments via dV/dR) relative to max |G|; area_tol: absolute area,
// relative to max area.
void compare(const Cell& c, Stats& st, double vol_tol, double grad_tol, const char* what,
             double expected_volume = -1.0) {
    const Result a = run_clip(c), b = run_lasserre(c);
    ++st.cells;
    if (!check_structure(c)) ++st.fallbacks;
    const int si = static_cast<int>(b.s.status);
    if (si >= 0 && si < 3) ++st.by_status[si];
    bool ok = a.s.status == b.s.status;
    double dv = 0.0, dg = 0.0, da = 0.0;
    if (ok && a.s.status == vt::Status::bounded) {
        dv = std::fabs(a.s.volume - b.s.volume) / std::fabs(b.s.volume);
        double gmax = 0.0, amax = 0.0;
        for (int i = 0; i < 3 * c.n(); ++i) gmax = std::max({gmax, std::fabs(b.G[i]), std::fabs(b.GR[i])});
        for (int k = 0; k < c.n(); ++k) gmax = std::max(gmax, std::fabs(b.Gf[k])), amax = std::max(amax, b.A[k]);
        for (int i = 0; i < 3 * c.n(); ++i)
            dg = std::max({dg, std::fabs(a.G[i] - b.G[i]) / gmax, std::fabs(a.GR[i] - b.GR[i]) / gmax});
        for (int k = 0; k < c.n(); ++k) {
            dg = std::max(dg, std::fabs(a.Gf[k] - b.Gf[k]) / gmax);
            da = std::max(da, std::fabs(a.A[k] - b.A[k]) / amax);
        }
        if (!(dv <= vol_tol) || !(dg <= grad_tol) || !(da <= grad_tol)) ok = false;
        // Largest vertex distance (computed with the moments).
        if (!(std::fabs(a.s.max_vertex_distance - b.s.max_vertex_distance) <=
              grad_tol * b.s.max_vertex_distance))
            ok = false;
        // Same face count (degenerate rows: both give exactly zero area), except near the
        // snapping threshold where the two engines may resolve different slivers.
        if (st.check_faces && a.s.n_faces != b.s.n_faces) ok = false;
        // The volume-and-areas path (no moments) and the volume-only path agree with it.
        std::vector<double> A2(c.n());
        vt::CellOutputs o2;
        o2.face_areas = A2.data();
        const vt::CellSummary s2 = vt::clip_cell(c.R.data(), c.fptr(), c.n(), o2);
        const vt::CellSummary s3 = vt::clip_cell(c.R.data(), c.fptr(), c.n());
        if (s2.status != a.s.status || s3.status != a.s.status || s2.volume != a.s.volume ||
            s3.volume != a.s.volume || s3.n_faces != a.s.n_faces)
            ok = false;
        for (int k = 0; k < c.n(); ++k)
            if (A2[k] != a.A[k]) ok = false;
        if (expected_volume > 0.0) {
            const double de = std::fabs(a.s.volume - expected_volume) / expected_volume;
            if (!(de <= 1e-8)) ok = false;
        }
    } else if (ok && a.s.status == vt::Status::unbounded) {
        ok = std::isinf(a.s.volume);
    } else if (ok && a.s.status == vt::Status::empty) {
        ok = a.s.volume == 0.0;
    }
    st.max_vol = std::max(st.max_vol, dv);
    st.max_grad = std::max(st.max_grad, dg);
    st.max_area = std::max(st.max_area, da);
    if (!ok) {
        ++st.failures;
        ++g_failures;
        if (st.failures <= 5)
            std::printf("    FAIL %s [%s] n=%d: clip %s V=%.17g, lasserre %s V=%.17g (expected %.17g) "
                        "dV %.2e dG %.2e dA %.2e\n",
                        st.name, what, c.n(), vt::status_name(a.s.status), a.s.volume,
                        vt::status_name(b.s.status), b.s.volume, expected_volume, dv, dg, da);
        if (std::getenv("VT_VERBOSE") && st.failures <= 2)
            for (int k = 0; k < c.n(); ++k)
                std::printf("      row %2d r=(%.17g, %.17g, %.17g) f=%.17g  A clip %.6e lasserre %.6e\n", k,
                            c.R[3 * k], c.R[3 * k + 1], c.R[3 * k + 2], c.general ? c.f[k] : -1.0, a.A[k], b.A[k]);
    }
}

// Expect a status (and, for bounded, a volume) from both engines.
void expect(const Cell& c, Stats& st, vt::Status status, double volume, const char* what,
            double vol_tol = 1e-8) {
    const Result a = run_clip(c), b = run_lasserre(c);
    ++st.cells;
    if (!check_structure(c)) ++st.fallbacks;
    const int si = static_cast<int>(b.s.status);
    if (si >= 0 && si < 3) ++st.by_status[si];
    bool ok = a.s.status == status && b.s.status == status;
    double dv = 0.0;
    if (ok && status == vt::Status::bounded) {
        dv = std::fabs(a.s.volume - volume) / volume;
        ok = dv <= vol_tol && std::fabs(b.s.volume - volume) / volume <= vol_tol;
    }
    st.max_vol = std::max(st.max_vol, dv);
    if (!ok) {
        ++st.failures;
        ++g_failures;
        std::printf("    FAIL %s [%s]: clip %s V=%.17g, lasserre %s V=%.17g, expected %s V=%.17g\n", st.name,
                    what, vt::status_name(a.s.status), a.s.volume, vt::status_name(b.s.status), b.s.volume,
                    vt::status_name(status), volume);
    }
}

// ---------------------------------------------------------------- timing
double seconds_per_cell(vt::CellSummary (*engine)(const double*, const double*, int, const vt::CellOutputs&),
                        const std::vector<Cell>& cells, bool faces, int repeats) {
    std::vector<double> A(vt::max_rows), G(3 * vt::max_rows);
    vt::CellOutputs o;
    if (faces) o.face_areas = A.data(), o.gradient = G.data();
    double best = 1e300, sink = 0.0;
    for (int r = 0; r < repeats; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        for (const Cell& c : cells) sink += engine(c.R.data(), nullptr, c.n(), o).volume;
        const auto t1 = std::chrono::steady_clock::now();
        best = std::min(best, std::chrono::duration<double>(t1 - t0).count() / cells.size());
    }
    if (sink == 12345.678) std::printf("%g\n", sink);  // keep the work
    return best;
}

}  // namespace

int main(int argc, char**) {
    const bool quick = argc > 1;  // any argument: fewer random cells (sanitizer runs)
    const int per_n = quick ? 40 : 200;
    std::printf("test_clip: clip engine vs Lasserre\n");

    // ---------------- random generic cells
    {
        Stats iso{"random isotropic, tied f"}, fib{"random Fibonacci, tied f"};
        Stats gen{"random general f"}, out{"random, origin outside"};
        for (std::uint64_t seed = 1; seed <= 4; ++seed) {
            Rng rng(seed);
            for (int n = 4; n <= 64; ++n) {
                const int count = n <= 20 ? per_n : per_n / 4;
                for (int t = 0; t < count; ++t) {
                    Cell c;
                    isotropic(rng, n, c);
                    compare(c, iso, 1e-12, 1e-10, "iso");
                    fibonacci(rng, n, c);
                    compare(c, fib, 1e-12, 1e-10, "fib");
                    if (t % 4 == 0) {
                        fibonacci(rng, n, c);
                        make_general(rng, c, 0.2, 0.05);
                        compare(c, gen, 1e-12, 1e-10, "general");
                        fibonacci(rng, n, c);
                        make_general(rng, c, rng.uniform(0.6, 3.0), 0.0);
                        compare(c, out, 1e-12, 1e-10, "outside");
                    }
                }
            }
            // Up to the capacity, max_rows = 128 rows.
            for (int n : {96, 128}) {
                for (int t = 0; t < (quick ? 2 : 10); ++t) {
                    Cell c;
                    isotropic(rng, n, c);
                    compare(c, iso, 1e-12, 1e-10, "iso");
                    fibonacci(rng, n, c);
                    compare(c, fib, 1e-12, 1e-10, "fib");
                }
            }
        }
        iso.print(), fib.print(), gen.print(), out.print();
    }

    // ---------------- exact degenerate cells, straight and rotated
    {
        Stats st{"degenerate, exact"};
        Rng rng(99);
        const double s2 = std::sqrt(2.0) / 2.0;
        for (int rep = 0; rep < (quick ? 20 : 200); ++rep) {
            const bool rotated = rep > 0;
            const Rot rot = random_rotation(rng);
            auto prep = [&](Cell c, bool shuf) {
                if (shuf) shuffle(rng, c);
                if (rotated) rotate(rot, c);
                return c;
            };
            const bool shuf = rep > 1;
            Cell c = prep(cube(), shuf);
            compare(c, st, 1e-12, 1e-9, "cube", 1.0);
            // Duplicated face, the duplicate before and after the original.
            {
                Cell d = cube();
                d.add(0.5, 0, 0);
                compare(prep(d, shuf), st, 1e-12, 1e-9, "cube+dup", 1.0);
                Cell e;
                e.add(0, 0, 0.5);
                for (double v : cube().R) e.R.push_back(v);
                compare(prep(e, false), st, 1e-12, 1e-9, "dup+cube", 1.0);
                Cell t = cube();  // the same face three times
                t.add(0, 0.5, 0), t.add(0, 0.5, 0);
                compare(prep(t, shuf), st, 1e-12, 1e-9, "cube+2dup", 1.0);
            }
            // Planes touching along an edge and at a vertex; a redundant plane (SPEC §3.3).
            {
                Cell d = cube();
                d.add(0.5, 0.5, 0);
                compare(prep(d, shuf), st, 1e-12, 1e-9, "cube+edge", 1.0);
                Cell e;
                e.add(0.5, 0.5, 0);
                for (double v : cube().R) e.R.push_back(v);
                compare(prep(e, false), st, 1e-12, 1e-9, "edge+cube", 1.0);
                Cell f = cube();
                f.add(0.5, 0.5, 0.5);
                compare(prep(f, shuf), st, 1e-12, 1e-9, "cube+vertex", 1.0);
                Cell g;
                g.add(-0.5, 0.5, -0.5);
                for (double v : cube().R) g.R.push_back(v);
                compare(prep(g, false), st, 1e-12, 1e-9, "vertex+cube", 1.0);
                Cell h = cube();
                h.add(1.5, 0, 1.5);
                compare(prep(h, shuf), st, 1e-12, 1e-9, "cube+redundant", 1.0);
            }
            compare(prep(simple_cubic_26(), shuf), st, 1e-12, 1e-9, "sc26", 1.0);
            compare(prep(fcc_12(), shuf), st, 1e-12, 1e-9, "fcc12", 2.0);
            compare(prep(bcc_14(), shuf), st, 1e-12, 1e-9, "bcc14", 4.0);
            // The lattice areas themselves.
            if (rep < 3) {
                const Result a = run_clip(prep(fcc_12(), false));
                for (double ak : a.A)
                    if (std::fabs(ak - s2) > 1e-12) ++st.failures, ++g_failures;
                const Result b = run_clip(prep(simple_cubic_26(), false));
                int faces = 0;
                for (double ak : b.A) faces += ak != 0.0;
                if (faces != 6 || b.s.n_faces != 6) {
                    ++st.failures, ++g_failures;
                    std::printf("    FAIL sc26 faces %d n_faces %d\n", faces, b.s.n_faces);
                }
            }
        }
        st.print();
    }

    // ---------------- random mixtures of lattice rows: many exact coincidences
    // Rows drawn from the lattice vectors of all three cells, some duplicated, in a random
    // frame: planes through common vertices and edges in every combination.
    {
        Stats st{"degenerate, random lattice mixtures"};
        Rng rng(4242);
        Cell pool = simple_cubic_26();
        for (const Cell& extra : {fcc_12(), bcc_14()}) pool.R.insert(pool.R.end(), extra.R.begin(), extra.R.end());
        const int pool_n = pool.n();
        for (int rep = 0; rep < (quick ? 100 : 2000); ++rep) {
            Cell c;
            const int n = 6 + static_cast<int>(rng.next() % 30);
            for (int k = 0; k < n; ++k) {
                const int j = static_cast<int>(rng.next() % static_cast<std::uint64_t>(pool_n));
                c.add(pool.R[3 * j], pool.R[3 * j + 1], pool.R[3 * j + 2]);
            }
            if (rep % 2) rotate(random_rotation(rng), c);
            compare(c, st, 1e-12, 1e-9, "mixture");
        }
        st.print();
        // The same with general offsets from a few values: empty, flat and unbounded cells,
        // the origin inside, on the boundary or outside, antiparallel coincident rows.
        Stats sg{"degenerate, general-f mixtures"};
        const double scales[] = {-0.5, 0.0, 0.5, 1.0, 1.0, 1.0};
        for (int rep = 0; rep < (quick ? 100 : 2000); ++rep) {
            Cell c;
            const int n = 4 + static_cast<int>(rng.next() % 24);
            for (int k = 0; k < n; ++k) {
                const int j = static_cast<int>(rng.next() % static_cast<std::uint64_t>(pool_n));
                const double* r = &pool.R[3 * j];
                const double sc = scales[rng.next() % 6];
                c.add_f(r[0], r[1], r[2], sc * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
            }
            if (rep % 2) rotate(random_rotation(rng), c);
            compare(c, sg, 1e-12, 1e-9, "general mixture");
        }
        sg.print();
        // Jittered mixtures: against the wide-precision reference, since near these
        // degeneracies Lasserre itself can be off by several per cent (reported below).
        const double jitters[] = {1e-14, 1e-12, 1e-10, 1e-9, 1e-8, 1e-7};
        for (double e : jitters) {
            int cells = 0, bounded = 0, status_bad = 0, clip_bad = 0, huge = 0;
            double huge_dv = 0.0;
            double clip_dv = 0.0, lasserre_dv = 0.0, clip_da = 0.0, lasserre_da = 0.0;
            for (int rep = 0; rep < (quick ? 10 : 200); ++rep) {
                Cell c;
                const int n = 6 + static_cast<int>(rng.next() % 20);
                for (int k = 0; k < n; ++k) {
                    const int j = static_cast<int>(rng.next() % static_cast<std::uint64_t>(pool_n));
                    c.add(pool.R[3 * j], pool.R[3 * j + 1], pool.R[3 * j + 2]);
                }
                rotate(random_rotation(rng), c);
                jitter(rng, c, e);
                const Result a = run_clip(c), b = run_lasserre(c);
                ++cells;
                if (a.s.status != b.s.status) ++status_bad;
                if (a.s.status != vt::Status::bounded || b.s.status != vt::Status::bounded) continue;
                ++bounded;
                const Reference ref = reference_cell(c);
                if (ref.volume > 1e3) {
                    // Needles ~ 1 / angle long from rows within ~1e-9 of parallel: a 1e-9
                    // change of a row changes V by O(1), both engines snap such rows
                    // (`tolerance`), and clip hands them to Lasserre (beyond its boxes).
                    ++huge;
                    huge_dv = std::max(huge_dv, std::fabs(a.s.volume - ref.volume) / ref.volume);
                    continue;
                }
                double amax = 0.0, dac = 0.0, dal = 0.0;
                for (int k = 0; k < c.n(); ++k) amax = std::max(amax, ref.area[k]);
                for (int k = 0; k < c.n(); ++k) {
                    dac = std::max(dac, std::fabs(a.A[k] - ref.area[k]) / amax);
                    dal = std::max(dal, std::fabs(b.A[k] - ref.area[k]) / amax);
                }
                const double dvc = std::fabs(a.s.volume - ref.volume) / ref.volume;
                const double dvl = std::fabs(b.s.volume - ref.volume) / ref.volume;
                clip_dv = std::max(clip_dv, dvc), lasserre_dv = std::max(lasserre_dv, dvl);
                clip_da = std::max(clip_da, dac), lasserre_da = std::max(lasserre_da, dal);
                if (!(dvc <= 1e-8)) ++clip_bad;
            }
            const bool ok = status_bad == 0 && clip_bad == 0;
            if (!ok) g_failures += status_bad + clip_bad;
            std::printf("  mixtures, jitter %.0e: %3d cells (%3d bounded), status mismatches %d;  vs exact: "
                        "max rel dV clip %.2e lasserre %.2e, max dA/maxA clip %.2e lasserre %.2e  %s\n",
                        e, cells, bounded, status_bad, clip_dv, lasserre_dv, clip_da, lasserre_da,
                        ok ? "ok" : "FAIL");
            if (huge)
                std::printf("  %-34s %d needle cells (V > 1e3) not checked: max rel dV vs exact %.2e\n", "",
                            huge, huge_dv);
        }
    }

    // ---------------- lattices with jitter
    // Clip vs Lasserre on every cell; both vs the wide-precision reference on a subset.
    // Jitter below `tolerance` is snapped by both engines (identical degenerate rules);
    // near it, the two snap or resolve slightly different slivers, so gradients are only
    // compared loosely there (the volume stays within 1e-8 of the exact one).
    {
        {  // the reference itself, on the exact lattices
            const Reference a = reference_cell(simple_cubic_26()), b = reference_cell(fcc_12()),
                            c = reference_cell(bcc_14());
            if (std::fabs(a.volume - 1.0) > 1e-15 || std::fabs(b.volume - 2.0) > 1e-15 ||
                std::fabs(c.volume - 4.0) > 1e-15) {
                ++g_failures;
                std::printf("    FAIL reference: V = %.17g %.17g %.17g\n", a.volume, b.volume, c.volume);
            }
        }
        const double eps[] = {1e-12, 1e-10, 1e-9, 1e-8, 1e-6};
        static char names[5][64];
        for (int which = 0; which < 5; ++which) {
            const double e = eps[which];
            std::snprintf(names[which], 64, "lattices, jitter %.0e", e);
            Stats st{names[which]};
            st.check_faces = false;
            Rng rng(static_cast<std::uint64_t>(1000 + which));
            double ref_clip = 0.0, ref_lasserre = 0.0, area_clip = 0.0, area_lasserre = 0.0;
            int ref_cells = 0;
            for (int rep = 0; rep < (quick ? 20 : 300); ++rep) {
                const Rot rot = random_rotation(rng);
                Cell cells[4] = {simple_cubic_26(), fcc_12(), bcc_14(), cube()};
                // cube + a plane touching an edge, one touching a vertex, a duplicate face
                cells[3].add(0.5, 0.5, 0), cells[3].add(0.5, 0.5, 0.5), cells[3].add(0, 0, 0.5);
                for (int i = 0; i < 4; ++i) {
                    Cell c = cells[i];
                    shuffle(rng, c);
                    rotate(rot, c);
                    jitter(rng, c, e);
                    compare(c, st, 2e-8, 1e-5, "lattice");
                    if (rep % (quick ? 5 : 10) != 0) continue;
                    const Reference ref = reference_cell(c);
                    const Result a = run_clip(c), b = run_lasserre(c);
                    if (!ref.bounded || a.s.status != vt::Status::bounded) {
                        ++st.failures, ++g_failures;
                        continue;
                    }
                    ++ref_cells;
                    const double dvc = std::fabs(a.s.volume - ref.volume) / ref.volume;
                    const double dvl = std::fabs(b.s.volume - ref.volume) / ref.volume;
                    ref_clip = std::max(ref_clip, dvc), ref_lasserre = std::max(ref_lasserre, dvl);
                    double amax = 0.0, dac = 0.0, dal = 0.0;
                    for (int k = 0; k < c.n(); ++k) amax = std::max(amax, ref.area[k]);
                    for (int k = 0; k < c.n(); ++k) {
                        dac = std::max(dac, std::fabs(a.A[k] - ref.area[k]) / amax);
                        dal = std::max(dal, std::fabs(b.A[k] - ref.area[k]) / amax);
                    }
                    area_clip = std::max(area_clip, dac), area_lasserre = std::max(area_lasserre, dal);
                    if (!(dvc <= 1e-8)) {
                        ++st.failures, ++g_failures;
                        std::printf("    FAIL %s: clip V=%.17g, exact %.17g\n", st.name, a.s.volume, ref.volume);
                    }
                }
            }
            st.print();
            std::printf("  %-34s vs exact (%d cells): max rel dV clip %.2e lasserre %.2e, "
                        "max dA/maxA clip %.2e lasserre %.2e\n",
                        "", ref_cells, ref_clip, ref_lasserre, area_clip, area_lasserre);
        }
    }

    // ---------------- unbounded, empty, flat, origin outside
    {
        Stats st{"special (unbounded/empty/outside)"};
        Rng rng(7);
        for (int rep = 0; rep < (quick ? 10 : 100); ++rep) {
            const bool rotated = rep > 0;
            const Rot rot = random_rotation(rng);
            auto prep = [&](Cell c) {
                if (rotated) rotate(rot, c);
                return c;
            };
            Cell slab;
            slab.add(0.5, 0, 0), slab.add(-0.5, 0, 0);
            expect(prep(slab), st, vt::Status::unbounded, 0, "slab");
            Cell half;
            half.add(0, 0, 0.7);
            expect(prep(half), st, vt::Status::unbounded, 0, "half-space");
            Cell three;
            three.add(0.5, 0, 0), three.add(0, 0.5, 0), three.add(0, 0, 0.5);
            expect(prep(three), st, vt::Status::unbounded, 0, "octant");
            Cell prism;  // infinite triangular prism along z
            prism.add(0.5, 0, 0), prism.add(-0.25, 0.4, 0), prism.add(-0.25, -0.4, 0);
            expect(prep(prism), st, vt::Status::unbounded, 0, "prism");
            Cell open_box = cube();  // cube without its top
            open_box.R.resize(15);
            expect(prep(open_box), st, vt::Status::unbounded, 0, "open box");
            Cell tube = cube();  // square tube: no z rows
            tube.R.resize(12);
            expect(prep(tube), st, vt::Status::unbounded, 0, "tube");
            Cell big;  // bounded but far larger than the initial box: must still be right
            big.add(1, 0, 0), big.add(-1, 0, 0), big.add(0, 1, 0), big.add(0, -1, 0);
            big.add(0.02, 0, 0.05), big.add(0, 0, -0.0004);
            compare(prep(big), st, 1e-12, 1e-9, "big");
            // Empty with general f: x <= -1 and -x <= -1, and a three-plane empty set.
            Cell empty;
            empty.add_f(1, 0, 0, -1), empty.add_f(-1, 0, 0, -1);
            for (int k = 0; k < 6; ++k) empty.add_f(cube().R[3 * k], cube().R[3 * k + 1], cube().R[3 * k + 2], 2.0);
            expect(prep(empty), st, vt::Status::empty, 0, "empty pair");
            Cell wedge;  // x >= |y| and x <= -1
            wedge.add_f(1, 0, 0, -1), wedge.add_f(-1, 1, 0, 0), wedge.add_f(-1, -1, 0, 0);
            wedge.add_f(0, 0, 1, 1), wedge.add_f(0, 0, -1, 1);
            expect(prep(wedge), st, vt::Status::empty, 0, "empty wedge");
            // Flat: x <= 0 and -x <= 0 within a box.
            Cell flat;
            flat.add_f(1, 0, 0, 0), flat.add_f(-1, 0, 0, 0);
            for (int k = 2; k < 6; ++k) flat.add_f(cube().R[3 * k], cube().R[3 * k + 1], cube().R[3 * k + 2], 0.25);
            expect(prep(flat), st, vt::Status::empty, 0, "flat");
            // Unit cube with the origin outside, on a face, at a vertex.
            const double shifts[3][3] = {{2.0, 0.5, 0.5}, {0.0, 0.5, 0.5}, {0.0, 0.0, 0.0}};
            for (const auto& sh : shifts) {
                Cell oc;
                for (int l = 0; l < 3; ++l) {
                    double r[3] = {0, 0, 0};
                    r[l] = 1;
                    oc.add_f(r[0], r[1], r[2], sh[l] + 1.0);  // x_l <= sh_l + 1
                    r[l] = -1;
                    oc.add_f(r[0], r[1], r[2], -sh[l]);       // x_l >= sh_l
                }
                expect(prep(oc), st, vt::Status::bounded, 1.0, "cube, origin outside");
                compare(prep(oc), st, 1e-12, 1e-9, "cube, origin outside");
            }
            // A long thin wedge far from the origin, from nearly parallel rows:
            // 1 - 1e-6 x <= z <= 0.5 + 1e-6 x, x <= 1e6, |y| <= 1: V = 1125000.  Lasserre is
            // ill-conditioned here (~1e-5); only the status and the exact volume are checked.
            Cell far;
            far.add_f(-1e-6, 0, 1, 0.5), far.add_f(-1e-6, 0, -1, -1.0);
            far.add_f(1, 0, 0, 1e6), far.add_f(0, 1, 0, 1), far.add_f(0, -1, 0, 1);
            expect(prep(far), st, vt::Status::bounded, 1125000.0, "far wedge", 1e-4);
        }
        st.print();
    }

    // ---------------- the normalisation's edges: rows of any length, the double range,
    // cells far from the origin, thin slabs (clip = Lasserre, and the known volume)
    {
        Stats st{"edges (short/far rows, range, far, thin)"};
        Rng rng(11);
        const int reps = quick ? 20 : 200;
        for (int rep = 0; rep < reps; ++rep) {
            Cell c;
            fibonacci(rng, 8 + rep % 12, c);
            const double V = run_lasserre(c).s.volume;
            // A tied row 2^-5 .. 2^-1000 of the cell's size, in a random direction.
            double u[3];
            rng.unit(u);
            Cell s = c;
            const double t = std::ldexp(0.5, -5 - static_cast<int>(rng.next() % 996));
            s.add(t * u[0], t * u[1], t * u[2]);
            compare(s, st, 1e-12, 1e-9, "short row");
            // A far redundant row, 2^30 .. 2^1000 of the cell.
            Cell far = c;
            const double D = std::ldexp(1.0, 30 + static_cast<int>(rng.next() % 971));
            far.add(D * u[0], D * u[1], D * u[2]);
            compare(far, st, 1e-12, 1e-9, "far row", V);
            // Scaled by 2^k, |k| <= 330: V exactly 2^3k V.
            const int k = static_cast<int>(rng.next() % 661) - 330;
            Cell scaled = c;
            for (double& x : scaled.R) x = std::ldexp(x, k);
            compare(scaled, st, 1e-12, 1e-9, "scaled");
            // ... bit for bit, each engine against itself.
            if (run_clip(scaled).s.volume != std::ldexp(run_clip(c).s.volume, 3 * k) ||
                run_lasserre(scaled).s.volume != std::ldexp(V, 3 * k)) {
                ++st.failures, ++g_failures;
                std::printf("    FAIL %s: 2^%d scaling not exact\n", st.name, k);
            }
            // Translated by 1e3 .. 1e10 of its size (general f): V to the input's resolution.
            Cell moved = c;
            const double dist = std::pow(10.0, rng.uniform(3.0, 10.0));
            make_general(rng, moved, dist, 0.0);
            const Result a = run_clip(moved), b = run_lasserre(moved);
            const double resolution = 100 * std::ldexp(1.0, -53) * dist / 0.45;
            if (a.s.status != vt::Status::bounded || b.s.status != vt::Status::bounded ||
                !(std::fabs(a.s.volume - V) <= resolution * V + 1e-12 * V) ||
                !(std::fabs(b.s.volume - V) <= resolution * V + 1e-12 * V)) {
                ++st.failures, ++g_failures;
                std::printf("    FAIL %s: moved by %.3g: clip %s %.17g, lasserre %s %.17g, V %.17g\n", st.name, dist,
                            vt::status_name(a.s.status), a.s.volume, vt::status_name(b.s.status), b.s.volume, V);
            }
            // A rotated tied slab of aspect 10 .. 1e12: V = 8 w.
            const double w = std::pow(10.0, -rng.uniform(1.0, 12.0));
            const Rot q = random_rotation(rng);
            Cell slab;
            for (int axis = 0; axis < 3; ++axis)
                for (int sign = 1; sign >= -1; sign -= 2) {
                    const double len = axis == 0 ? w : 1.0;
                    slab.add(q.m[0][axis] * sign * len, q.m[1][axis] * sign * len, q.m[2][axis] * sign * len);
                }
            expect(slab, st, vt::Status::bounded, 8.0 * w, "thin slab", 1e-14);
        }
        st.print();
    }

    std::printf("  structure: %ld polytopes checked, %ld bad; %ld cells rebuilt in the large box, "
                "%ld sent to Lasserre\n",
                g_structure_checked, g_structure_bad, g_retries, g_fallbacks);
    if (g_structure_bad) ++g_failures;
    std::printf("  fast engine (convex_cell.hpp) against clip on %ld cells: max rel dV %.2e, max per-row %.2e, "
                "%ld differ: %s\n",
                g_fast_checked, g_fast_dv, g_fast_drow, g_fast_bad, g_fast_bad ? "FAIL" : "ok");

    // ---------------- timing (print only)
    {
        std::printf("  timing per cell (us), Fibonacci cells, tied f:\n");
        std::printf("  %4s %14s %14s %14s %14s\n", "n", "clip vol", "clip vol+grad", "lasserre vol", "lasserre v+g");
        Rng rng(2024);
        const int sizes[] = {6, 10, 14, 20, 30};
        for (int n : sizes) {
            std::vector<Cell> cells(quick ? 100 : 2000);
            for (Cell& c : cells) fibonacci(rng, n, c);
            const int rep = quick ? 1 : 5;
            const double cv = seconds_per_cell(vt::clip_cell, cells, false, rep);
            const double cg = seconds_per_cell(vt::clip_cell, cells, true, rep);
            std::vector<Cell> few(cells.begin(), cells.begin() + (quick ? 20 : 200));
            const double lv = seconds_per_cell(vt::lasserre_cell, few, false, rep);
            const double lg = seconds_per_cell(vt::lasserre_cell, few, true, rep);
            std::printf("  %4d %14.3f %14.3f %14.3f %14.3f\n", n, cv * 1e6, cg * 1e6, lv * 1e6, lg * 1e6);
        }
    }

    std::printf("test_clip: %s (%d failures)\n", g_failures ? "FAILED" : "passed", g_failures);
    return g_failures ? 1 : 0;
}
