// vorotrack bench — per-cell times of our exact engines and voro++ on the *same* cells,
// thread-CPU time, medians of repeats; plus batch throughput on 1 and 2 threads and the
// tracker's streaming step against a plain read of the bytes it must touch.
//
// Input: a binary file written by bench/run.py: int64 m, int64 offsets[m+1], double R[N*3].
// Output: CSV lines on stdout: code,what,n,cells,seconds_per_cell (medians).
#include <voro++/voro++.hh>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include <vorotrack/vorotrack.hpp>

namespace {

double thread_seconds() {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
double wall_seconds() {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

template <class Fn>
double median_time(int repeats, Fn&& fn, bool wall = false) {
    std::vector<double> t;
    for (int r = 0; r < repeats; ++r) {
        const double t0 = wall ? wall_seconds() : thread_seconds();
        fn();
        t.push_back((wall ? wall_seconds() : thread_seconds()) - t0);
    }
    std::sort(t.begin(), t.end());
    return t[t.size() / 2];
}

struct Cells {
    int64_t m = 0;
    std::vector<int64_t> offsets;
    std::vector<double> R;
};

Cells read_cells(const char* path) {
    Cells c;
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(&c.m), sizeof c.m);
    c.offsets.resize(static_cast<size_t>(c.m + 1));
    in.read(reinterpret_cast<char*>(c.offsets.data()), sizeof(int64_t) * (c.m + 1));
    c.R.resize(static_cast<size_t>(3 * c.offsets[c.m]));
    in.read(reinterpret_cast<char*>(c.R.data()), sizeof(double) * c.R.size());
    if (!in) {
        std::fprintf(stderr, "cells_bench: cannot read %s\n", path);
        std::exit(2);
    }
    return c;
}

volatile double sink = 0.0;

// voro++ keeps p.x <= rsq/2, so r.x <= |r|^2 is the plane (r, 2|r|^2).
double voro_volume(const double* R, int n, double box) {
    voro::voronoicell c;
    c.init(-box, box, -box, box, -box, box);
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        c.plane(r[0], r[1], r[2], 2.0 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
    }
    return c.volume();
}

// voro++ with neighbour information: volume, face areas and face centroids (what the
// gradient needs), the centroids from the face vertex lists.
double voro_faces(const double* R, int n, double box, std::vector<int>& nb, std::vector<double>& areas,
                  std::vector<int>& fv, std::vector<double>& verts, double* centroids) {
    voro::voronoicell_neighbor c;
    c.init(-box, box, -box, box, -box, box);
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        c.nplane(r[0], r[1], r[2], 2.0 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), k);
    }
    const double V = c.volume();
    c.neighbors(nb);
    c.face_areas(areas);
    c.face_vertices(fv);
    c.vertices(verts);
    size_t p = 0;
    for (size_t f = 0; f < nb.size(); ++f) {
        const int cnt = fv[p];
        const int* id = &fv[p + 1];
        double cx = 0, cy = 0, cz = 0, wsum = 0;
        const double* a = &verts[3 * id[0]];
        for (int i = 1; i + 1 < cnt; ++i) {  // triangle fan: area-weighted centroids
            const double* b = &verts[3 * id[i]];
            const double* d = &verts[3 * id[i + 1]];
            const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
            const double v[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
            const double w[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
            const double t = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            cx += t * (a[0] + b[0] + d[0]);
            cy += t * (a[1] + b[1] + d[1]);
            cz += t * (a[2] + b[2] + d[2]);
            wsum += t;
        }
        const int k = nb[f];
        if (k >= 0 && k < n && wsum > 0) {
            centroids[3 * k] = cx / (3 * wsum);
            centroids[3 * k + 1] = cy / (3 * wsum);
            centroids[3 * k + 2] = cz / (3 * wsum);
        }
        p += static_cast<size_t>(cnt) + 1;
    }
    return V;
}

void emit(const char* code, const char* what, int n, int64_t cells, double seconds_per_cell) {
    std::printf("%s,%s,%d,%lld,%.6e\n", code, what, n, static_cast<long long>(cells), seconds_per_cell);
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: cells_bench MODE FILE [repeats]\n"
                             "  MODE per-cell: engines and voro++ on every cell, single thread\n"
                             "  MODE batch:    compute_cells on 1 and 2 threads (wall time)\n"
                             "  MODE stream:   tracker step (all approximate; paper and tolerance rule) vs a plain read\n");
        return 2;
    }
    const std::string mode = argv[1];
    const Cells cells = read_cells(argv[2]);
    const int repeats = argc > 3 ? std::atoi(argv[3]) : 5;
    const int64_t m = cells.m;
    const int n = m ? static_cast<int>(cells.offsets[1] - cells.offsets[0]) : 0;
    const double* R = cells.R.data();
    const int64_t* off = cells.offsets.data();
    std::vector<double> G(cells.R.size()), A(cells.R.size() / 3), C(cells.R.size());

    if (mode == "per-cell") {
        using vorotrack::CellOutputs;
        CellOutputs full;
        full.gradient = G.data();
        struct Engine { const char* name; vorotrack::Engine e; };
        for (const Engine eng : {Engine{"lasserre", vorotrack::Engine::lasserre}, Engine{"clip", vorotrack::Engine::clip}}) {
            emit(eng.name, "volume", n, m, median_time(repeats, [&] {
                double s = 0;
                for (int64_t c = 0; c < m; ++c)
                    s += vorotrack::compute_cell(eng.e, R + 3 * off[c], nullptr, static_cast<int>(off[c + 1] - off[c])).volume;
                sink = s;
            }) / m);
            emit(eng.name, "volume+gradient", n, m, median_time(repeats, [&] {
                double s = 0;
                for (int64_t c = 0; c < m; ++c) {
                    CellOutputs o;
                    o.gradient = G.data() + 3 * off[c];
                    s += vorotrack::compute_cell(eng.e, R + 3 * off[c], nullptr, static_cast<int>(off[c + 1] - off[c]), o).volume;
                }
                sink = s;
            }) / m);
        }
        // voro++ starts from a box: per cell, a little beyond its farthest vertex (which a
        // DEM code would know from the contact radius), so the box never cuts the cell.
        std::vector<double> boxes(static_cast<size_t>(m));
        for (int64_t c = 0; c < m; ++c) {
            CellOutputs o;
            o.gradient = G.data() + 3 * off[c];
            const auto s = vorotrack::compute_cell(vorotrack::Engine::lasserre, R + 3 * off[c], nullptr,
                                                   static_cast<int>(off[c + 1] - off[c]), o);
            boxes[c] = 1.5 * s.max_vertex_distance + 1e-3;
        }
        emit("voro++", "volume", n, m, median_time(repeats, [&] {
            double s = 0;
            for (int64_t c = 0; c < m; ++c) s += voro_volume(R + 3 * off[c], static_cast<int>(off[c + 1] - off[c]), boxes[c]);
            sink = s;
        }) / m);
        std::vector<int> nb, fv;
        std::vector<double> areas, verts;
        emit("voro++", "volume+areas+centroids", n, m, median_time(repeats, [&] {
            double s = 0;
            for (int64_t c = 0; c < m; ++c)
                s += voro_faces(R + 3 * off[c], static_cast<int>(off[c + 1] - off[c]), boxes[c], nb, areas, fv, verts, C.data() + 3 * off[c]);
            sink = s;
        }) / m);
        // Agreement on these cells (printed, not asserted): max relative volume difference.
        double worst = 0;
        for (int64_t c = 0; c < m; ++c) {
            const int k = static_cast<int>(off[c + 1] - off[c]);
            const double a = vorotrack::compute_cell(vorotrack::Engine::clip, R + 3 * off[c], nullptr, k).volume;
            const double b = voro_volume(R + 3 * off[c], k, boxes[c]);
            worst = std::max(worst, std::fabs(a - b) / b);
        }
        std::fprintf(stderr, "n=%d: max |V_clip - V_voro++| / V = %.2e\n", n, worst);
    } else if (mode == "batch") {
        std::vector<double> V(static_cast<size_t>(m));
        for (int threads : {1, 2}) {
            vorotrack::BatchOutputs o;
            o.volumes = V.data();
            o.rows.gradient = G.data();
            const double t = median_time(repeats, [&] {
                vorotrack::compute_cells(vorotrack::Engine::automatic, R, nullptr, off, m, o, threads);
            }, true);
            emit(threads == 1 ? "batch-1-thread" : "batch-2-threads", "volume+gradient", n, m, t / m);
        }
    } else if (mode == "stream") {
        std::vector<int64_t> keys(static_cast<size_t>(off[m]));
        for (int64_t c = 0; c < m; ++c)
            for (int64_t k = off[c]; k < off[c + 1]; ++k) keys[k] = k - off[c];
        vorotrack::VolumeTracker tracker(1e300, 1.0);  // never a threshold update
        std::vector<double> V(static_cast<size_t>(m));
        vorotrack::StepOutputs out;
        out.volumes = V.data();
        tracker.step(R, keys.data(), off, m, nullptr, nullptr, out);
        std::vector<double> R1(cells.R);
        for (double& v : R1) v += 1e-6;
        const double t_step = median_time(repeats, [&] { tracker.step(R1.data(), keys.data(), off, m, nullptr, nullptr, out); }, true);
        if (tracker.counters().approximate != repeats * m) std::fprintf(stderr, "warning: not every step was approximate\n");
        emit("tracker-step", "approximate", n, m, t_step / m);
        // The same step under the tolerance rule (a Frobenius norm instead of a max; tol
        // large enough that no cell passes its threshold).
        vorotrack::VolumeTracker tol_tracker(1e-3, 1.0, vorotrack::TrackMode::approx, vorotrack::Engine::automatic,
                                             vorotrack::UpdateRule::tolerance, 0.5);
        tol_tracker.step(R, keys.data(), off, m, nullptr, nullptr, out);
        const double t_tol = median_time(repeats, [&] { tol_tracker.step(R1.data(), keys.data(), off, m, nullptr, nullptr, out); }, true);
        if (tol_tracker.counters().approximate != repeats * m) std::fprintf(stderr, "warning: not every step was approximate\n");
        emit("tracker-step-tolerance", "approximate", n, m, t_tol / m);
        // The floor: read every byte the step touches (current rows and keys, stored
        // R0/G0, keys and V0) once, with independent accumulators, in the same layout.
        std::vector<double> ref(6 * static_cast<size_t>(off[m]), 1.0), V0(static_cast<size_t>(m), 1.0);
        std::vector<int64_t> keys0(keys);
        const double t_floor = median_time(repeats, [&] {
            double a0 = 0, a1 = 0, a2 = 0, a3 = 0;
            int64_t k0 = 0, k1 = 0;
            const size_t nr = R1.size(), nf = ref.size(), nk = keys.size();
            for (size_t i = 0; i + 4 <= nr; i += 4) { a0 += R1[i]; a1 += R1[i + 1]; a2 += R1[i + 2]; a3 += R1[i + 3]; }
            for (size_t i = 0; i + 4 <= nf; i += 4) { a0 += ref[i]; a1 += ref[i + 1]; a2 += ref[i + 2]; a3 += ref[i + 3]; }
            for (size_t i = 0; i + 2 <= nk; i += 2) { k0 += keys[i] ^ keys0[i]; k1 += keys[i + 1] ^ keys0[i + 1]; }
            for (int64_t c = 0; c < m; ++c) { a0 += V0[c]; V[c] = a1; }
            sink = a0 + a1 + a2 + a3 + static_cast<double>(k0 + k1);
        }, true);
        emit("stream-floor", "read", n, m, t_floor / m);
    } else {
        std::fprintf(stderr, "cells_bench: unknown mode %s\n", mode.c_str());
        return 2;
    }
    return 0;
}
