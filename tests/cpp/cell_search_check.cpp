// The cell search (cell_search.hpp) against the reference path: for every particle, the
// cell of *all* candidates within a radius, by the Lasserre engine, certified as the true
// cell by its own security test (plane_distance_bound(radius) >= its farthest vertex).
// Random, dense mono- and polydisperse, SC and FCC lattices exact and jittered (1e-13 ..
// 1e-7), a rotated open FCC cluster, small periodic boxes with several images, and a
// cutoff of 3 diameters (more candidates than the row capacity).
#include <vorotrack/vorotrack.hpp>

#include <cmath>
#include <cstdio>
#include <vector>

#include "test_random.hpp"

#include "check.hpp"

using namespace vorotrack;
using vorotrack_test::Rng;


struct System {
    std::vector<double> x, a;
    ParticleDomain dom;
};

struct Reference {
    std::vector<double> volume;
    int certified = 0;
};

// Brute force: every candidate within a radius is a row (and every wall), Lasserre computes
// the cell; the radius grows from `radius` until the cell is certified by its own security
// test, as long as the rows fit the engine.
static Reference brute_force(const System& s, const std::vector<double>& wrapped, bool radical, double radius) {
    const int64_t n = static_cast<int64_t>(s.a.size());
    NeighborGrid grid(wrapped.data(), n, s.dom, radius / 3.0);
    double a_max = 0.0;
    for (double v : s.a) a_max = std::fmax(a_max, v);
    Reference ref;
    ref.volume.assign(static_cast<size_t>(n), NAN);
    std::vector<Neighbor> cands;
    std::vector<double> R, f, centroid;
    for (int64_t i = 0; i < n; ++i) {
        for (double r = radius;; r *= 1.15) {
            cands.clear();
            grid.query(i, r, cands);
            R.clear();
            f.clear();
            for (const Neighbor& nb : cands) {
                Row row{{0, 0, 0}, 0, true};
                neighbor_row(nb.d, s.a[i], s.a[nb.j], radical, row);
                R.insert(R.end(), row.r, row.r + 3);
                f.push_back(row.f);
            }
            for (const Wall& w : box_face_walls(s.dom)) {
                Row row{{0, 0, 0}, 0, true};
                wall_row(w, &wrapped[3 * i], s.a[i], row);
                R.insert(R.end(), row.r, row.r + 3);
                f.push_back(row.f);
            }
            const int m = static_cast<int>(f.size());
            if (m > max_rows) break;
            centroid.assign(3 * static_cast<size_t>(m), 0.0);
            CellOutputs out;
            out.face_centroids = centroid.data();
            const CellSummary c = compute_cell(Engine::lasserre, R.data(), f.data(), m, out);
            if (c.status == Status::bounded &&
                plane_distance_bound(r, s.a[i], a_max, radical) >= c.max_vertex_distance * (1 + 1e-9)) {
                ref.volume[static_cast<size_t>(i)] = c.volume;
                ++ref.certified;
                break;
            }
        }
    }
    return ref;
}

static void compare(const char* name, const System& s, bool radical, double cutoff, double ref_radius, double tol) {
    const int64_t n = static_cast<int64_t>(s.a.size());
    std::vector<double> wrapped(3 * static_cast<size_t>(n));
    ParticleCellOptions opt;
    opt.cutoff = cutoff;
    opt.radical = radical;
    opt.grow = true;
    ParticleCellsResult res;
    const ParticleCheck c = compute_particle_cells(s.x.data(), s.a.data(), n, s.dom, opt, nullptr, 0, 2, wrapped.data(), res);
    check(c.error == ParticleError::none, "input accepted", static_cast<double>(c.error));
    if (c.error != ParticleError::none) return;
    const Reference ref = brute_force(s, wrapped, radical, ref_radius);
    double worst = 0.0, total = 0.0;
    int incomplete = 0;
    for (int64_t i = 0; i < n; ++i) {
        const ParticleCellSummary& cell = res.cells[static_cast<size_t>(i)];
        incomplete += !cell.complete;
        total += cell.volume;
        const double v = ref.volume[static_cast<size_t>(i)];
        if (std::isnan(v)) continue;
        const double e = std::fabs(cell.volume - v) / v;
        if (e > tol) std::printf("    particle %lld: %.17g, reference %.17g\n", static_cast<long long>(i), cell.volume, v);
        worst = std::fmax(worst, e);
    }
    std::printf("  %-34s certified %lld/%lld, max rel diff %.2e\n", name, static_cast<long long>(ref.certified),
                static_cast<long long>(n), worst);
    check(ref.certified >= n * 9 / 10, "most reference cells certified", ref.certified);
    check(incomplete == 0, "every cell complete", incomplete);
    check(worst <= tol, name, worst);
    if (s.dom.has_box && s.dom.any_periodic() && s.dom.periodic[0] && s.dom.periodic[1] && s.dom.periodic[2])
        // (the snapping of SPEC §3.8 moves volume by up to ~ tolerance where the jitter is below it)
        check(std::fabs(total / s.dom.volume() - 1) <= std::fmax(1e-12, tol), "the cells tile the periodic box",
              total / s.dom.volume() - 1);
}

static System periodic_cube(double L) {
    System s;
    s.dom.has_box = true;
    for (int k = 0; k < 9; ++k) s.dom.H[k] = k % 4 == 0 ? L : 0.0;
    s.dom.periodic[0] = s.dom.periodic[1] = s.dom.periodic[2] = true;
    return s;
}

// An FCC (or SC) lattice of m^3 cubic unit cells of edge 1, jittered by `jitter`.
static System lattice(int m, bool fcc, double jitter, Rng& rng) {
    System s = periodic_cube(m);
    const double base[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
    for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j)
            for (int k = 0; k < m; ++k)
                for (int b = 0; b < (fcc ? 4 : 1); ++b) {
                    const double p[3] = {i + base[b][0] + 0.25, j + base[b][1] + 0.25, k + base[b][2] + 0.25};
                    for (int l = 0; l < 3; ++l) s.x.push_back(p[l] + jitter * rng.uniform(-1, 1));
                    s.a.push_back(0.3);
                }
    return s;
}

int main() {
    Rng rng(31, 0xce11);
    {   // random periodic points, bisectors
        System s = periodic_cube(7.0);
        for (int i = 0; i < 343; ++i) {
            for (int l = 0; l < 3; ++l) s.x.push_back(rng.uniform(0, 7));
            s.a.push_back(0.0);
        }
        compare("random, bisector", s, false, 2.0, 1.5, 1e-11);
        compare("random, cutoff 3 (grow from small)", s, false, 0.7, 1.5, 1e-11);
    }
    {   // dense polydisperse (jittered FCC, radical planes), and the same monodisperse
        System s = lattice(4, true, 0.12, rng);
        for (double& a : s.a) a = rng.uniform(0.25, 0.4);
        compare("dense polydisperse, radical", s, true, 3.0, 0.8, 1e-11);
        for (double& a : s.a) a = 0.35;
        compare("dense monodisperse, radical = bisector", s, true, 3.0, 0.8, 1e-11);
    }
    for (double jitter : {0.0, 1e-13, 1e-10, 1e-7}) {
        char name[64];
        std::snprintf(name, sizeof name, "SC lattice, jitter %.0e", jitter);
        System sc = lattice(4, false, jitter, rng);
        compare(name, sc, false, 2.0, 2.6, 1e-9);
        std::snprintf(name, sizeof name, "FCC lattice, jitter %.0e", jitter);
        System fcc = lattice(3, true, jitter, rng);
        compare(name, fcc, false, 3.0, 1.6, 1e-9);
        if (jitter == 0.0) {
            // exact: the cube (1) and the rhombic dodecahedron (1/4)
            std::vector<double> w(sc.x.size());
            ParticleCellOptions opt;
            opt.cutoff = 2.0;
            opt.radical = false;
            ParticleCellsResult r;
            compute_particle_cells(sc.x.data(), sc.a.data(), static_cast<int64_t>(sc.a.size()), sc.dom, opt, nullptr, 0, 1,
                                   w.data(), r);
            double worst = 0;
            for (const auto& c : r.cells) worst = std::fmax(worst, std::fabs(c.volume - 1.0));
            check(worst <= 1e-13, "SC cells are unit cubes", worst);
            w.resize(fcc.x.size());
            compute_particle_cells(fcc.x.data(), fcc.a.data(), static_cast<int64_t>(fcc.a.size()), fcc.dom, opt, nullptr,
                                   0, 1, w.data(), r);
            worst = 0;
            for (const auto& c : r.cells) worst = std::fmax(worst, std::fabs(c.volume - 0.25) / 0.25);
            check(worst <= 1e-13, "FCC cells are rhombic dodecahedra of volume 1/4", worst);
        }
    }
    {   // a rotated open FCC cluster: the interior cells are rhombic dodecahedra
        const vorotrack_test::Rot rot = vorotrack_test::random_rotation(rng);
        System s;
        const int m = 4;
        const double base[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
        std::vector<int> interior;
        for (int i = 0; i < m; ++i)
            for (int j = 0; j < m; ++j)
                for (int k = 0; k < m; ++k)
                    for (int b = 0; b < 4; ++b) {
                        const double p[3] = {i + base[b][0] - 2.0, j + base[b][1] - 2.0, k + base[b][2] - 2.0};
                        double q[3];
                        rot.apply(p, q);
                        if (std::fabs(p[0]) < 1.01 && std::fabs(p[1]) < 1.01 && std::fabs(p[2]) < 1.01)
                            interior.push_back(static_cast<int>(s.a.size()));
                        for (int l = 0; l < 3; ++l) s.x.push_back(q[l]);
                        s.a.push_back(0.0);
                    }
        std::vector<double> w(s.x.size());
        ParticleCellOptions opt;
        opt.cutoff = 1.5;
        opt.radical = false;
        opt.grow = true;
        ParticleCellsResult r;
        compute_particle_cells(s.x.data(), s.a.data(), static_cast<int64_t>(s.a.size()), s.dom, opt, nullptr, 0, 2,
                               w.data(), r);
        double worst = 0;
        for (int i : interior) worst = std::fmax(worst, std::fabs(r.cells[static_cast<size_t>(i)].volume - 0.25) / 0.25);
        check(!interior.empty() && worst <= 1e-12, "rotated FCC cluster: interior rhombic dodecahedra", worst);
        int unbounded = 0;
        for (const auto& c : r.cells) unbounded += c.status == Status::unbounded;
        check(unbounded > 0 && unbounded < static_cast<int>(r.cells.size()), "hull cells of an open cluster unbounded",
              unbounded);
    }
    {   // small periodic boxes: several images of each particle (and of itself) are neighbours
        for (int n : {1, 2, 5}) {
            System s = periodic_cube(1.0);
            for (int i = 0; i < n; ++i) {
                for (int l = 0; l < 3; ++l) s.x.push_back(rng.uniform(0, 1));
                s.a.push_back(rng.uniform(0.05, 0.2));
            }
            char name[64];
            std::snprintf(name, sizeof name, "periodic box of %d particle(s)", n);
            compare(name, s, true, 2.5, 0.6, 1e-11);
        }
        System tri = periodic_cube(2.0);  // triclinic
        tri.dom.H[1] = 0.7;
        tri.dom.H[2] = -0.4;
        tri.dom.H[5] = 0.5;
        for (int i = 0; i < 6; ++i) {
            const double u[3] = {rng.uniform(), rng.uniform(), rng.uniform()};
            for (int r = 0; r < 3; ++r)
                tri.x.push_back(tri.dom.H[3 * r] * u[0] + tri.dom.H[3 * r + 1] * u[1] + tri.dom.H[3 * r + 2] * u[2]);
            tri.a.push_back(rng.uniform(0.1, 0.3));
        }
        compare("small triclinic periodic box", tri, true, 3.0, 1.0, 1e-11);
    }
    {   // walls: a box closed along z, random points
        System s = periodic_cube(5.0);
        s.dom.periodic[2] = false;
        for (int i = 0; i < 125; ++i) {
            for (int l = 0; l < 3; ++l) s.x.push_back(rng.uniform(0, 5));
            s.a.push_back(rng.uniform(0.1, 0.3));
        }
        s.x[2] = 0.0;  // a centre on a box face
        compare("box faces as walls, radical", s, true, 2.0, 1.2, 1e-11);
    }
    if (failures) {
        std::printf("%d failure(s)\n", failures);
        return 1;
    }
    std::printf("OK\n");
    return 0;
}
