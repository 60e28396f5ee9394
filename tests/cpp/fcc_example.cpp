// A DEM code's use of vorotrack: the Voronoi cell of a particle in a face-centred cubic
// packing from its 12 neighbours, its exact volume and gradient, and the linear volume
// update of SPEC (E33)/(E43) after a small neighbour displacement.
//
//   c++ -std=c++17 -I include tests/cpp/fcc_example.cpp -pthread && ./a.out
//
// Of vorotrack it includes only the public header.  Exit status 0 iff V = 2 and
// G_k = r_k (the rhombic dodecahedron, SPEC §4.7).
#include <vorotrack/vorotrack.hpp>

#include <cmath>
#include <cstdio>

int main() {
    // Particle i and its 12 FCC neighbours (cubic lattice constant 2, neighbour
    // distance sqrt(2)), somewhere in the simulation box.
    const double xi[3] = {3.25, -1.5, 0.75};
    double xj[12][3];
    int k = 0;
    for (int a = 0; a < 3; ++a)
        for (int sa = -1; sa <= 1; sa += 2)
            for (int sb = -1; sb <= 1; sb += 2) {
                double d[3] = {0.0, 0.0, 0.0};
                d[a] = sa;
                d[(a + 1) % 3] = sb;
                for (int l = 0; l < 3; ++l) xj[k][l] = xi[l] + d[l];
                ++k;
            }

    // Rows r_k = (x_j - x_i) / 2: the bisector planes (SPEC §1), tied f.
    double R[12 * 3];
    for (int n = 0; n < 12; ++n)
        for (int l = 0; l < 3; ++l) R[3 * n + l] = 0.5 * (xj[n][l] - xi[l]);

    double areas[12], gradient[12 * 3];
    vorotrack::CellOutputs out;
    out.face_areas = areas;
    out.gradient = gradient;
    const vorotrack::CellSummary cell =
        vorotrack::compute_cell(vorotrack::Engine::automatic, R, nullptr, 12, out);

    std::printf("FCC cell: status %s, %d faces, volume %.15f (exact 2)\n",
                vorotrack::status_name(cell.status), cell.n_faces, cell.volume);
    bool ok = cell.status == vorotrack::Status::bounded && cell.n_faces == 12 &&
              std::fabs(cell.volume - 2.0) <= 1e-12;
    double worst = 0.0;
    for (int n = 0; n < 12; ++n) {
        ok = ok && std::fabs(areas[n] - std::sqrt(0.5)) <= 1e-12;
        for (int l = 0; l < 3; ++l) worst = std::fmax(worst, std::fabs(gradient[3 * n + l] - R[3 * n + l]));
    }
    ok = ok && worst <= 1e-12;
    std::printf("max |G_k - r_k| = %.3g\n", worst);

    // Neighbour 0 moves by dx: dV ~ 1/2 G_0 . dx (SPEC E43); compare with the exact volume.
    const double dx[3] = {1e-3, -2e-3, 0.5e-3};
    double approx = cell.volume;
    for (int l = 0; l < 3; ++l) {
        approx += 0.5 * gradient[l] * dx[l];
        R[l] += 0.5 * dx[l];
    }
    const double exact = vorotrack::compute_cell(vorotrack::Engine::automatic, R, nullptr, 12).volume;
    std::printf("after moving neighbour 0: exact %.12f, linear %.12f\n", exact, approx);
    ok = ok && std::fabs(exact - approx) <= 1e-5 && exact != cell.volume;

    std::printf("%s\n", ok ? "OK" : "FAILED");
    return ok ? 0 : 1;
}
