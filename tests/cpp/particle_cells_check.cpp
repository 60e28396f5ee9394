// C++ check of particle_cells.hpp through the public header only, run by
// tests/test_particles.py under AddressSanitizer and UBSan: periodic, triclinic, open,
// walled and contact systems; the volumes must tile the domain, translation invariance
// must hold, and the results must not depend on the thread count.
//
//   g++ -std=c++17 -O1 -fsanitize=address,undefined -I include particle_cells_check.cpp -pthread
#include <vorotrack/vorotrack.hpp>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "check.hpp"

using namespace vorotrack;


static ParticleCellsResult run(const std::vector<double>& x, const std::vector<double>& a, const ParticleDomain& dom,
                               const ParticleCellOptions& opt, int threads) {
    std::vector<double> w(x.size());
    ParticleCellsResult res;
    const ParticleCheck c = compute_particle_cells(x.data(), a.data(), static_cast<int64_t>(a.size()), dom, opt,
                                                   nullptr, 0, threads, w.data(), res);
    check(c.error == ParticleError::none, "input accepted", static_cast<double>(c.error));
    return res;
}

static double total(const ParticleCellsResult& r) {
    double s = 0.0;
    for (const auto& c : r.cells) s += c.volume;
    return s;
}

int main() {
    std::mt19937_64 gen(42);
    std::uniform_real_distribution<double> U(0.0, 1.0);
    const int n = 300;
    std::vector<double> x(3 * n), a(n);
    for (int i = 0; i < n; ++i) a[i] = 0.15 + 0.2 * U(gen);

    // Periodic triclinic box, radical planes, derivatives.
    ParticleDomain tri;
    tri.has_box = true;
    const double H[9] = {6.0, 1.0, -0.5, 0.0, 5.0, 0.7, 0.0, 0.0, 5.5};
    for (int k = 0; k < 9; ++k) tri.H[k] = H[k];
    tri.periodic[0] = tri.periodic[1] = tri.periodic[2] = true;
    for (int i = 0; i < n; ++i) {
        const double s[3] = {U(gen), U(gen), U(gen)};
        for (int r = 0; r < 3; ++r) x[3 * i + r] = H[3 * r] * s[0] + H[3 * r + 1] * s[1] + H[3 * r + 2] * s[2];
    }
    ParticleCellOptions opt;
    opt.cutoff = 1.0;
    opt.grow = true;
    opt.want_faces = true;
    opt.want_derivatives = true;
    const ParticleCellsResult r1 = run(x, a, tri, opt, 1);
    const ParticleCellsResult r2 = run(x, a, tri, opt, 2);
    const double V = H[0] * H[4] * H[8];
    check(std::fabs(total(r1) / V - 1.0) < 1e-12, "triclinic partition", total(r1) / V - 1.0);
    bool same = r1.deriv_dx == r2.deriv_dx && r1.face_area == r2.face_area;
    for (size_t i = 0; i < r1.cells.size(); ++i) same = same && r1.cells[i].volume == r2.cells[i].volume;
    check(same, "thread count independence", 0.0);
    double worst = 0.0;
    for (int i = 0; i < n; ++i) {
        double s[3] = {0, 0, 0};
        for (int64_t e = r1.deriv_offsets[i]; e < r1.deriv_offsets[i + 1]; ++e)
            for (int l = 0; l < 3; ++l) s[l] += r1.deriv_dx[3 * e + l];
        for (int l = 0; l < 3; ++l) worst = std::max(worst, std::fabs(s[l]));
    }
    check(worst < 1e-12, "translation invariance", worst);

    // A closed box (no periodic axis) with a plane wall and a cylinder; open and contact.
    ParticleDomain box;
    box.has_box = true;
    box.H[0] = box.H[4] = box.H[8] = 6.0;
    for (int i = 0; i < n; ++i) {
        for (;;) {
            for (int l = 0; l < 3; ++l) x[3 * i + l] = 6.0 * U(gen);
            const double rho = std::hypot(x[3 * i] - 3.0, x[3 * i + 1] - 3.0);
            if (rho > 0.05 && rho < 2.9 && x[3 * i + 2] < 5.0) break;
        }
    }
    const ParticleCellsResult rb = run(x, a, box, opt, 2);
    check(std::fabs(total(rb) / 216.0 - 1.0) < 1e-12, "closed box partition", total(rb) / 216.0 - 1.0);
    const double up[3] = {0.0, 0.0, 1.0}, axis_point[3] = {3.0, 3.0, 0.0};
    box.walls.push_back(Wall::plane(up, 5.0, -7));
    box.walls.push_back(Wall::cylinder(axis_point, up, 2.9, -8));
    const ParticleCellsResult rw = run(x, a, box, opt, 2);
    bool finite = true;
    for (const auto& c : rw.cells) finite = finite && std::isfinite(c.volume) && c.volume > 0 && c.complete;
    check(finite, "walled cells finite and complete", 0.0);

    ParticleDomain open;
    const ParticleCellsResult ro = run(x, a, open, opt, 2);
    int unbounded = 0;
    for (const auto& c : ro.cells) unbounded += c.status == Status::unbounded;
    check(unbounded > 0 && unbounded < n, "open system: some hull cells unbounded", unbounded);

    ParticleCellOptions contact = opt;
    contact.mode = NeighborMode::contact;
    for (double& r : a) r *= 3.0;
    const ParticleCellsResult rc = run(x, a, box, contact, 2);
    check(rc.cells.size() == static_cast<size_t>(n), "contact cells", 0.0);

    std::printf("%s\n", failures ? "FAILED" : "OK");
    return failures ? 1 : 0;
}
