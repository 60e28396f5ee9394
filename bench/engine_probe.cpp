// vorotrack bench — the exact engines' per-cell cost against voro++ on the same cells.
//
//   engine_probe time CELLS REPEATS      medians (thread CPU time) of every code, one run
//   engine_probe only CODE CELLS         one pass of one code (for valgrind --tool=callgrind;
//                                        CODE none gives the fixed cost to subtract)
//
// CELLS is the binary file of bench/run.py (int64 m, int64 offsets[m+1], double R[3N]).
// voro++ is used as its own loops and LAMMPS use it: one reused `voronoicell`, init() per
// cell.  Ours: V + G (face areas and the gradient) through compute_cell, as a DEM code
// calls it.  Also prints the largest volume difference to voro++ and between our engines.
#include <voro++/voro++.hh>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include <vorotrack/vorotrack.hpp>

#include "cell_file.hpp"

namespace vt = vorotrack;

namespace {

double thread_seconds() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}


// voro++'s box per cell: 4, or twice the cell's farthest vertex (from Lasserre, outside
// the timing) for the long cells of the iso family, so that no box face is left.
std::vector<double> voro_boxes(const Cells& cells) {
    std::vector<double> box(cells.m);
    std::vector<double> A(vt::max_rows), G(3 * vt::max_rows);
    vt::CellOutputs o;
    o.gradient = G.data();  // asks for the moments, which give max_vertex_distance
    for (int64_t c = 0; c < cells.m; ++c) {
        const vt::CellSummary s = vt::lasserre_cell(cells.cell(c), nullptr, cells.rows(c), o);
        box[c] = std::max(4.0, 2.0 * s.max_vertex_distance);
    }
    return box;
}

struct Codes {
    const Cells& cells;
    std::vector<double> volume, A, G, box;
    voro::voronoicell vcell;  // reused, as voro++'s containers and LAMMPS do
    explicit Codes(const Cells& c) : cells(c), volume(c.m), A(vt::max_rows), G(3 * vt::max_rows), box(voro_boxes(c)) {}

    void voro_volume() {
        for (int64_t c = 0; c < cells.m; ++c) {
            const double* R = cells.cell(c);
            const double b = box[c];
            vcell.init(-b, b, -b, b, -b, b);
            for (int k = 0; k < cells.rows(c); ++k) {
                const double* r = R + 3 * k;
                // voro++ cuts at p.x <= rsq / 2: r.x <= |r|^2 is the plane (r, 2|r|^2).
                vcell.plane(r[0], r[1], r[2], 2.0 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
            }
            volume[c] = vcell.volume();
        }
    }
    void ours(vt::Engine e, bool gradient) {
        vt::CellOutputs o;
        if (gradient) o.face_areas = A.data(), o.gradient = G.data();
        for (int64_t c = 0; c < cells.m; ++c) volume[c] = vt::compute_cell(e, cells.cell(c), nullptr, cells.rows(c), o).volume;
    }
    // Parts of the V + G path: normalisation alone, and normalisation + the fast engine.
    void parts(bool engine) {
        vt::NormalisedCell cell;
        vt::FaceSums sums;
        int bad = -1;
        for (int64_t c = 0; c < cells.m; ++c) {
            vt::normalise_cell(cells.cell(c), nullptr, cells.rows(c), cell, bad);
            volume[c] = engine ? (vt::convex_cell_face_sums<true>(cell, sums), sums.volume) : cell.offset[0];
        }
    }
    // name -> run once
    bool run(const std::string& code) {
        if (code == "none") return true;  // the fixed cost of `only` (reading, voro++ boxes)
        else if (code == "voro++") voro_volume();
        else if (code == "clip-V") ours(vt::Engine::clip, false);
        else if (code == "clip-VG") ours(vt::Engine::clip, true);
        else if (code == "fast-V") ours(vt::Engine::fast, false);
        else if (code == "fast-VG") ours(vt::Engine::fast, true);
        else if (code == "normalise") parts(false);
        else if (code == "norm+fast") parts(true);
        else if (code == "lasserre-VG") ours(vt::Engine::lasserre, true);
        else return false;
        return true;
    }
};

// How the fast engine settles the cells: by itself, or handing them to clip (a vertex in
// the band, nearly dependent planes, a sliver face, a cut that is not a disk) or to Lasserre
// (the cell reaches its box); tied f also sends the cells whose planes span 16x in distance
// to clip before the engine runs.  Outside the timing.
void print_handover(const Cells& cells) {
    long by[3] = {0, 0, 0}, span = 0;
    vt::NormalisedCell cell;
    vt::FaceSums sums;
    int bad = -1;
    for (int64_t c = 0; c < cells.m; ++c) {
        if (vt::normalise_cell(cells.cell(c), nullptr, cells.rows(c), cell, bad, false) != vt::Status::bounded) continue;
        double lo = cell.offset[0], hi = cell.offset[0];
        for (int a = 1; a < cell.n_active; ++a) lo = std::min(lo, cell.offset[a]), hi = std::max(hi, cell.offset[a]);
        if (!(2.0 * lo * vt::slab_alignment_aspect >= hi)) {
            ++span;
            continue;
        }
        ++by[static_cast<int>(vt::detail::convex_cell_settle<true>(cell, sums))];
    }
    std::printf("fast engine: %ld cells settled, %ld to clip, %ld to Lasserre, %ld to clip by the offset-span rule\n",
                by[0], by[1], by[2], span);
}

double max_rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
    double d = 0.0;
    for (size_t i = 0; i < a.size(); ++i) d = std::max(d, std::fabs(a[i] - b[i]) / std::fabs(b[i]));
    return d;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc == 4 && std::strcmp(argv[1], "only") == 0) {
        const Cells cells = read_cells(argv[3], "engine_probe");
        Codes codes(cells);
        if (!codes.run(argv[2])) return 2;
        double s = 0;
        for (double v : codes.volume) s += v;
        std::printf("%s sum V %.17g\n", argv[2], s);
        return 0;
    }
    if (argc != 4 || std::strcmp(argv[1], "time") != 0) {
        std::fprintf(stderr, "usage: engine_probe time CELLS REPEATS | engine_probe only CODE CELLS\n");
        return 2;
    }
    const Cells cells = read_cells(argv[2], "engine_probe");
    const int repeats = std::atoi(argv[3]);
    std::vector<std::string> names = {"voro++", "clip-V", "clip-VG", "fast-V", "fast-VG"};
    if (std::getenv("PROBE_PARTS")) names.push_back("normalise"), names.push_back("norm+fast");
    Codes codes(cells);
    std::vector<std::vector<double>> t(names.size());
    std::vector<std::vector<double>> vols(names.size());
    for (int r = 0; r < repeats; ++r)
        for (size_t i = 0; i < names.size(); ++i) {  // interleaved: the same load on every code
            const double t0 = thread_seconds();
            codes.run(names[i]);
            t[i].push_back((thread_seconds() - t0) / cells.m);
            vols[i] = codes.volume;
        }
    for (auto& x : t) std::sort(x.begin(), x.end());
    const double ref = t[0][repeats / 2];
    for (size_t i = 0; i < names.size(); ++i)
        std::printf("%-10s %8.3f us  %6.3fx voro++   (min %.3f max %.3f)\n", names[i].c_str(), t[i][repeats / 2] * 1e6,
                    t[i][repeats / 2] / ref, t[i].front() * 1e6, t[i].back() * 1e6);
    std::printf("max rel |V - V_voro++|: clip %.2e fast %.2e; fast vs clip %.2e\n", max_rel_diff(vols[2], vols[0]),
                max_rel_diff(vols[4], vols[0]), max_rel_diff(vols[4], vols[2]));
    // Cells where the fast engine and voro++ differ by more than 1e-12 relative (at most 10),
    // for an exact verdict by engine_probe.py.
    int listed = 0;
    for (int64_t c = 0; c < cells.m && listed < 10; ++c)
        if (std::fabs(vols[4][c] - vols[0][c]) > 1e-12 * std::fabs(vols[0][c]))
            std::printf("volume-diff %lld %.17g %.17g\n", static_cast<long long>(c), vols[4][c], vols[0][c]), ++listed;
    print_handover(cells);
    return 0;
}
