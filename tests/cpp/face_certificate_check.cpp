// The certificates of cutoff mode's tracked rows (face_certificate.hpp), against the
// engines' cells (compute_cell), not against themselves:
//   * at the selection, a candidate's bound (C1) is the true max of u . x over the cell: the
//     plane at the bound leaves the volume unchanged, the plane 1e-6 inside cuts it;
//   * after the rows move (small and large random moves), whenever (C1) with R_max (C2) says
//     a plane cannot cut, adding it leaves the engine's volume unchanged, R_max bounds the
//     engine's farthest vertex and the axis box's support planes do not cut; the tests are
//     not vacuous (most small moves pass);
//   * export_cell / import_cell and save / restore_into give back the same certificates,
//     export_size / max_export_size are export_cell's lengths,
//     and damaged buffers are refused.
#include <vorotrack/face_certificate.hpp>
#include <vorotrack/vorotrack.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "check.hpp"

using namespace vorotrack;


// Volume and farthest vertex of tied rows R (n x 3) plus, if given, the plane u . x <= h.
struct Cell {
    double volume, rho;
    Status status;
};
static Cell engine_cell(const std::vector<double>& R, const double* u = nullptr, double h = 0.0) {
    std::vector<double> rows = R;
    if (u) rows.insert(rows.end(), {h * u[0], h * u[1], h * u[2]});
    const int n = static_cast<int>(rows.size() / 3);
    std::vector<double> grad(3 * static_cast<size_t>(n));
    CellOutputs out;
    out.gradient = grad.data();  // asks for the moments, so the farthest vertex is filled
    const CellSummary s = compute_cell(Engine::automatic, rows.data(), nullptr, n, out);
    return {s.volume, s.max_vertex_distance, s.status};
}

static void unit(std::mt19937_64& rng, double u[3]) {
    std::normal_distribution<double> g(0.0, 1.0);
    double len = 0.0;
    do {
        for (int l = 0; l < 3; ++l) u[l] = g(rng);
        len = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
    } while (len < 1e-3);
    for (int l = 0; l < 3; ++l) u[l] /= len;
}

// A random bounded cell: n tied rows at distances in [0.4, 0.6].
static std::vector<double> random_cell(std::mt19937_64& rng, int n) {
    std::uniform_real_distribution<double> dist(0.4, 0.6);
    for (;;) {
        std::vector<double> R;
        for (int k = 0; k < n; ++k) {
            double u[3];
            unit(rng, u);
            const double h = dist(rng);
            R.insert(R.end(), {h * u[0], h * u[1], h * u[2]});
        }
        if (engine_cell(R).status == Status::bounded) return R;
    }
}

struct Certified {
    CellCertificates cert;
    std::vector<double> u;  // candidate directions (3 per candidate)
    std::vector<double> top;  // the true max of u . x at the selection (the engine's)
};

static void test_random_cells() {
    std::mt19937_64 rng(20261218);
    int passed_small = 0, tried_small = 0, cut_checks = 0;
    for (int trial = 0; trial < 40; ++trial) {
        const int n = 8 + trial % 12;
        const std::vector<double> R = random_cell(rng, n);
        const Cell c0 = engine_cell(R);
        std::vector<double> nrm(3 * static_cast<size_t>(n)), h(static_cast<size_t>(n));
        tied_row_planes(R.data(), n, nrm.data(), h.data());
        CellVertices vertices;
        vertices.build(nrm.data(), h.data(), n);
        check(!vertices.empty(), "a bounded cell has vertices");
        CellCertificates cert;
        cert.rho0 = c0.rho;
        const double band = certificate_tolerance * c0.rho;
        for (int a = 0; a < 6; ++a) {
            double u[3];
            certificate_axis(a, u);
            vertices.certify(nrm.data(), h.data(), u, std::sqrt(3.0) * c0.rho, band, cert.axis[a]);
        }
        const double R0 = cert.radius_bound(nrm.data(), h.data());
        check(R0 >= c0.rho * (1.0 - 1e-12) && R0 <= std::sqrt(3.0) * c0.rho * (1.0 + 1e-12),
              "R_max at the selection lies between rho and sqrt(3) rho", R0 / c0.rho);
        // candidates: random directions; (C1) at the selection is the true max
        const int m = 12;
        std::vector<PlaneCertificate> pc(m);
        std::vector<double> us(3 * m), top(m);
        for (int j = 0; j < m; ++j) {
            unit(rng, &us[3 * static_cast<size_t>(j)]);
            top[static_cast<size_t>(j)] =
                vertices.certify(nrm.data(), h.data(), &us[3 * static_cast<size_t>(j)], R0, band, pc[static_cast<size_t>(j)]);
            const double* u = &us[3 * static_cast<size_t>(j)];
            const double t = top[static_cast<size_t>(j)];
            const Cell at = engine_cell(R, u, t + 1e-9 * c0.rho);
            const Cell inside = engine_cell(R, u, t - 1e-3 * c0.rho);
            check(std::fabs(at.volume - c0.volume) <= 1e-12 * c0.volume, "a plane at the bound does not cut",
                  (at.volume - c0.volume) / c0.volume);
            check(inside.volume < c0.volume * (1.0 - 1e-13), "a plane 1e-3 rho inside the bound cuts",
                  (inside.volume - c0.volume) / c0.volume);
        }
        // the rows move: small (1e-3 rho) and large (5e-2 rho) random moves
        for (double size : {1e-3, 5e-2}) {
            for (int rep = 0; rep < 5; ++rep) {
                std::vector<double> Rt = R;
                std::uniform_real_distribution<double> move(-size * c0.rho, size * c0.rho);
                for (double& x : Rt) x += move(rng);
                const Cell ct = engine_cell(Rt);
                if (ct.status != Status::bounded) continue;
                tied_row_planes(Rt.data(), n, nrm.data(), h.data());
                double box[6];
                const double Rt_max = cert.radius_bound(nrm.data(), h.data(), box);
                if (std::isfinite(Rt_max)) {
                    check(Rt_max >= ct.rho * (1.0 - 1e-12), "R_max bounds the moved cell's vertices", Rt_max / ct.rho);
                    for (int j = 0; j < m; ++j) {  // the box's support is beyond the cell
                        const double* u = &us[3 * static_cast<size_t>(j)];
                        const Cell with = engine_cell(Rt, u, box_support(box, u) + certificate_tolerance * c0.rho);
                        check(std::fabs(with.volume - ct.volume) <= 1e-12 * ct.volume,
                              "the box's support plane does not cut the moved cell", (with.volume - ct.volume) / ct.volume);
                    }
                }
                for (int j = 0; j < m; ++j) {
                    const double* u = &us[3 * static_cast<size_t>(j)];
                    // a plane 2 % of rho beyond where it touched the cell at the selection
                    const double hj = top[static_cast<size_t>(j)] + 0.02 * c0.rho;
                    const bool clears = std::isfinite(Rt_max) &&
                                        certified_bound(pc[static_cast<size_t>(j)], nrm.data(), h.data(), u, Rt_max) <=
                                            hj - certificate_tolerance * c0.rho;
                    if (size < 1e-2) {
                        ++tried_small;
                        passed_small += clears ? 1 : 0;
                    }
                    if (!clears) continue;
                    ++cut_checks;
                    const Cell with = engine_cell(Rt, u, hj);
                    check(std::fabs(with.volume - ct.volume) <= 1e-12 * ct.volume,
                          "a certified plane does not cut the moved cell", (with.volume - ct.volume) / ct.volume);
                }
            }
        }
    }
    check(passed_small > tried_small * 3 / 4, "most small moves keep the certificates", passed_small);
    check(cut_checks > 1000, "the certified planes were checked against the engine", cut_checks);
}

// Three nearly coplanar normals: a vertex far out whose position moves ~ 1/det faster than
// its rows.  The certificate follows it (the plane is found to cut once the vertex reaches it),
// and never passes a plane that cuts.
static void test_sharp_vertex() {
    // a square prism (rows -x, +-y, +-z at 1) closed along +x by a spike: three rows at 1
    // whose normals are tilted from the yz plane by t, meeting at an apex near x = 1 / t
    const double t = 0.02;
    std::vector<double> R = {-1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
    for (int k = 0; k < 3; ++k) {
        const double a = 2.0 * 3.141592653589793 * k / 3.0;
        double n[3] = {t, std::cos(a), std::sin(a)};
        const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        const double hk = 1.0;
        for (double& x : n) x /= len;
        R.insert(R.end(), {hk * n[0], hk * n[1], hk * n[2]});
    }
    const double u[3] = {1.0, 0.0, 0.0};
    const Cell c0 = engine_cell(R);
    check(c0.status == Status::bounded, "the spike cell is bounded");
    const int n = static_cast<int>(R.size() / 3);
    std::vector<double> nrm(3 * static_cast<size_t>(n)), h(static_cast<size_t>(n));
    tied_row_planes(R.data(), n, nrm.data(), h.data());
    CellVertices vertices;
    vertices.build(nrm.data(), h.data(), n);
    CellCertificates cert;
    cert.rho0 = c0.rho;
    for (int a = 0; a < 6; ++a) {
        double e[3];
        certificate_axis(a, e);
        vertices.certify(nrm.data(), h.data(), e, std::sqrt(3.0) * c0.rho, 0.0, cert.axis[a]);
    }
    const double R0 = cert.radius_bound(nrm.data(), h.data());
    PlaneCertificate p;
    const double apex = vertices.certify(nrm.data(), h.data(), u, R0, 0.0, p);
    // a candidate plane x <= apex + 0.1: clear by 0.1 of a cell ~ 50 long at the selection
    const double hj = apex + 0.1;
    // the spike's rows tilt by 1e-4 (a row motion far below the plane's clearance of 0.1):
    // the apex, at |r|^2 / r_x ~ 1 / t, moves by about 1e-4 / t^2 ~ 0.25, past the plane
    for (int k = 5; k < 8; ++k) R[3 * static_cast<size_t>(k)] -= 1e-4;
    tied_row_planes(R.data(), n, nrm.data(), h.data());
    const Cell ct = engine_cell(R);
    const Cell with = engine_cell(R, u, hj);
    check(with.volume < ct.volume * (1.0 - 1e-9), "the moved apex passes the plane (the case is real)");
    check(ct.rho - c0.rho > 100.0 * 1e-4, "the apex moved far more than its rows", ct.rho - c0.rho);
    const double Rt = cert.radius_bound(nrm.data(), h.data());
    const bool clears = std::isfinite(Rt) && certified_bound(p, nrm.data(), h.data(), u, Rt) <= hj;
    check(!clears, "the certificate does not pass the plane the apex crossed");
}

// Keys are stored as bit copies (a negative key's bits are a NaN): compared bit for bit.
static bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

static void test_round_trip() {
    std::mt19937_64 rng(7);
    const std::vector<double> R = random_cell(rng, 14);
    const int n = 14;
    std::vector<double> nrm(3 * n), h(n);
    tied_row_planes(R.data(), n, nrm.data(), h.data());
    CellVertices vertices;
    vertices.build(nrm.data(), h.data(), n);
    CellCertificates cert;
    cert.rho0 = engine_cell(R).rho;
    for (int k = 0; k < n; ++k) cert.keys.push_back(1000 + 3 * k);
    for (int a = 0; a < 6; ++a) {
        double e[3];
        certificate_axis(a, e);
        vertices.certify(nrm.data(), h.data(), e, 1.0, 0.0, cert.axis[a]);
    }
    for (int j = 0; j < 5; ++j) {
        double u[3];
        unit(rng, u);
        CandidateCertificate c;
        c.key = -7 + 2 * j;
        vertices.certify(nrm.data(), h.data(), u, 1.0, 0.0, c.cert);
        cert.cands.push_back(c);
    }
    CutoffCertificates store;
    store.put(42, cert);
    store.put(43, cert);
    const std::vector<double> e = store.export_cell(42);
    CutoffCertificates other;
    check(other.import_cell(5, e.data(), static_cast<int64_t>(e.size())), "import_cell takes export_cell");
    check(same_bits(other.export_cell(5), e), "import then export gives the same state");
    // export_size and max_export_size: export_cell's length without building it
    CellCertificates fewer = cert;
    fewer.cands.pop_back();
    store.put(44, fewer);
    check(store.export_size(42) == static_cast<int64_t>(e.size()) &&
              store.export_size(44) == static_cast<int64_t>(store.export_cell(44).size()) &&
              store.export_size(44) < store.export_size(42) && store.export_size(7) == 0,
          "export_size is export_cell's length (0 without certificates)");
    check(store.max_export_size() == static_cast<int64_t>(e.size()) && CutoffCertificates{}.max_export_size() == 0,
          "max_export_size is the longest export_cell");
    store.erase(44);
    const std::vector<double> s = store.save();
    CutoffCertificates back;
    check(CutoffCertificates::restore_into(back, s.data(), static_cast<int64_t>(s.size()), nullptr) ==
              static_cast<int64_t>(s.size()),
          "restore_into reads the whole save");
    check(same_bits(back.save(), s) && back.size() == 2, "save, restore, save gives the same values");
    // damaged states are refused, the store unchanged
    auto refused = [&](std::vector<double> bad, const char* what) {
        std::string why;
        CutoffCertificates t;
        check(!t.import_cell(1, bad.data(), static_cast<int64_t>(bad.size()), &why) && t.size() == 0 && !why.empty(),
              what);
    };
    std::vector<double> bad = e;
    bad[0] = 2.0;
    refused(bad, "too few rows");
    bad = e;
    bad[1] = -1.0;
    refused(bad, "negative rho0");
    bad = e;
    bad[2 + n] = static_cast<double>(n);  // an axis certificate's slot out of range
    refused(bad, "a slot out of range");
    bad = e;
    bad[2 + n + 3] = -0.5;  // a slot that is no row index
    refused(bad, "a slot that is no row index");
    bad = e;
    bad[2 + n + 1] = bad[2 + n];  // a basis with a row twice
    refused(bad, "a basis with a row twice");
    bad = e;
    bad.pop_back();
    refused(bad, "a truncated state");
    bad = e;
    std::memcpy(&bad[3], &bad[2], sizeof(double));  // a repeated key
    refused(bad, "a repeated key");
}

int main() {
    test_random_cells();
    test_sharp_vertex();
    test_round_trip();
    if (failures) {
        std::printf("%d failures\n", failures);
        return 1;
    }
    std::printf("face certificates: all checks passed\n");
    return 0;
}
