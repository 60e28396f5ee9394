// Per-particle cells, volumes only, one thread: compute_particle_cells as ParticleCells
// calls it by default (cutoff mode, 2.5 mean spacings + a_max for radical planes, grow).
// Compiled once per include tree by bench/particle_cells_ab.py, so that two versions of the
// headers run side by side on the same points.
//
//     particle_cells_ab POINTS OUT   (POINTS: n, L, repeats, radical flag, then n x (x, y, z, a),
//                                     bench/particles.py's voro++ file; OUT: n volumes, float64)
//
// Prints one line "time WALL CPU" per repeat (seconds; CPU = this thread's CPU time) and a
// line "rows CANDIDATES ROWS" (means per cell) after the last.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <ctime>
#include <vector>

#include <vorotrack/particle_cells.hpp>

namespace {

// The default cutoff of ParticleCells (src/vorotrack/_particles.py, DEFAULT_CUTOFF_SPACINGS).
constexpr double default_cutoff_spacings = 2.5;

double thread_cpu_seconds() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: %s POINTS OUT\n", argv[0]);
        return 2;
    }
    FILE* fh = std::fopen(argv[1], "rb");
    if (!fh) {
        std::fprintf(stderr, "cannot open points file %s\n", argv[1]);
        return 2;
    }
    int64_t n = 0;
    double L = 0.0;
    int32_t repeats = 0, radical = 0;
    if (std::fread(&n, sizeof n, 1, fh) != 1 || std::fread(&L, sizeof L, 1, fh) != 1 ||
        std::fread(&repeats, sizeof repeats, 1, fh) != 1 || std::fread(&radical, sizeof radical, 1, fh) != 1 ||
        n < 1 || repeats < 1) {
        std::fprintf(stderr, "points file %s: bad header\n", argv[1]);
        return 2;
    }
    std::vector<double> xa(static_cast<size_t>(4 * n));
    if (std::fread(xa.data(), sizeof(double), xa.size(), fh) != xa.size()) {
        std::fprintf(stderr, "points file %s: short\n", argv[1]);
        return 2;
    }
    std::fclose(fh);
    std::vector<double> x(static_cast<size_t>(3 * n)), a(static_cast<size_t>(n)), wrapped(x.size());
    double a_max = 0.0;
    for (int64_t i = 0; i < n; ++i) {
        for (int l = 0; l < 3; ++l) x[static_cast<size_t>(3 * i + l)] = xa[static_cast<size_t>(4 * i + l)];
        a[static_cast<size_t>(i)] = xa[static_cast<size_t>(4 * i + 3)];
        a_max = std::max(a_max, a[static_cast<size_t>(i)]);
    }

    const double lo[3] = {0.0, 0.0, 0.0}, H[9] = {L, 0.0, 0.0, 0.0, L, 0.0, 0.0, 0.0, L};
    const bool periodic[3] = {true, true, true};
    const vorotrack::ParticleDomain dom = vorotrack::box_domain(lo, H, periodic);
    vorotrack::ParticleCellOptions opt;
    opt.radical = radical != 0;
    opt.cutoff = default_cutoff_spacings * std::cbrt(L * L * L / static_cast<double>(n)) + (opt.radical ? a_max : 0.0);
    opt.grow = true;

    vorotrack::ParticleCellsResult res;
    for (int r = 0; r < repeats; ++r) {
        res = vorotrack::ParticleCellsResult{};
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = thread_cpu_seconds();
        const vorotrack::ParticleCheck check =
            vorotrack::compute_particle_cells(x.data(), a.data(), n, dom, opt, nullptr, 0, 1, wrapped.data(), res);
        const double cpu = thread_cpu_seconds() - c0;
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (check.error != vorotrack::ParticleError::none) {
            std::fprintf(stderr, "input error at particle %lld\n", static_cast<long long>(check.particle));
            return 1;
        }
        std::printf("time %.6f %.6f\n", wall, cpu);
    }
    double cands = 0.0, rows = 0.0;
    std::vector<double> vol(static_cast<size_t>(n));
    for (int64_t i = 0; i < n; ++i) {
        const vorotrack::ParticleCellSummary& s = res.cells[static_cast<size_t>(i)];
        if (!s.complete) {
            std::fprintf(stderr, "cell %lld incomplete\n", static_cast<long long>(i));
            return 1;
        }
        vol[static_cast<size_t>(i)] = s.volume;
        cands += static_cast<double>(s.n_candidates);
        rows += s.n_rows;
    }
    std::printf("rows %.3f %.3f\n", cands / static_cast<double>(n), rows / static_cast<double>(n));
    FILE* out = std::fopen(argv[2], "wb");
    if (!out || std::fwrite(vol.data(), sizeof(double), vol.size(), out) != vol.size()) {
        std::fprintf(stderr, "cannot write %s\n", argv[2]);
        return 1;
    }
    std::fclose(out);
    return 0;
}
