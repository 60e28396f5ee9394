// vorotrack bench — per-cell times of our exact engine, voro++ and geogram on the *same*
// cells, thread-CPU time, medians of repeats; plus batch throughput on 1 and 2 threads (wall
// time) and the tracker's streaming step (one thread, thread-CPU time) against a plain read
// of the bytes it must touch.
//
// voro++ is timed the way its users run it — one reused `voronoicell` (or
// `voronoicell_neighbor`), `init()` per cell, as its own container loops and LAMMPS's
// `compute voronoi/atom` do — and, beside it, with a cell object constructed per cell (its
// constructor allocates), so that the cost of that mistake is visible.
//
// Input: a binary file written by bench/run.py: int64 m, int64 offsets[m+1], double R[N*3].
// Output (stdout, CSV):  time,code,what,n,cells,seconds_per_cell   (medians)
//                        volume-diff,cell,V_vorotrack,V_voro++     (cells differing > 1e-12 relative)
//                        volume-check,n,cells,max_relative_difference
//                        stream-ratio,n,cells,paper_step/floor,tolerance_step/floor,interleaved_read/floor
//                                      (medians of per-round ratios: the floor, both steps and the
//                                      same bytes read cell by cell, back to back each round)
#include <voro++/voro++.hh>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <vorotrack/vorotrack.hpp>

#include "cell_file.hpp"

#ifdef VOROTRACK_BENCH_GEOGRAM  // set by run.py when the geogram wheel (libgeogram.a) is installed
#include <geogram/basic/common.h>
#include <geogram/voronoi/convex_cell.h>
#endif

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


volatile double sink = 0.0;

// voro++ keeps p.x <= rsq/2, so r.x <= |r|^2 is the plane (r, 2|r|^2).
double voro_volume(voro::voronoicell& c, const double* R, int n, double box) {
    c.init(-box, box, -box, box, -box, box);
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        c.plane(r[0], r[1], r[2], 2.0 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
    }
    return c.volume();
}

// Scratch of the face outputs, reused across cells as a caller of voro++ would.
struct VoroFaces {
    std::vector<int> nb, fv;
    std::vector<double> areas, verts;
};

// voro++ with neighbour information: volume, face areas and face centroids (what the
// gradient needs), the centroids from the face vertex lists (voro++ has no face centroids).
double voro_faces(voro::voronoicell_neighbor& c, const double* R, int n, double box, VoroFaces& s,
                  double* centroids) {
    c.init(-box, box, -box, box, -box, box);
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        c.nplane(r[0], r[1], r[2], 2.0 * (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]), k);
    }
    const double V = c.volume();
    c.neighbors(s.nb);
    c.face_areas(s.areas);
    c.face_vertices(s.fv);
    c.vertices(s.verts);
    size_t p = 0;
    for (size_t f = 0; f < s.nb.size(); ++f) {
        const int cnt = s.fv[p];
        const int* id = &s.fv[p + 1];
        double cx = 0, cy = 0, cz = 0, wsum = 0;
        const double* a = &s.verts[3 * id[0]];
        for (int i = 1; i + 1 < cnt; ++i) {  // triangle fan: area-weighted centroids
            const double* b = &s.verts[3 * id[i]];
            const double* d = &s.verts[3 * id[i + 1]];
            const double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
            const double v[3] = {d[0] - a[0], d[1] - a[1], d[2] - a[2]};
            const double w[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
            const double t = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            cx += t * (a[0] + b[0] + d[0]);
            cy += t * (a[1] + b[1] + d[1]);
            cz += t * (a[2] + b[2] + d[2]);
            wsum += t;
        }
        const int k = s.nb[f];
        if (k >= 0 && k < n && wsum > 0) {
            centroids[3 * k] = cx / (3 * wsum);
            centroids[3 * k + 1] = cy / (3 * wsum);
            centroids[3 * k + 2] = cz / (3 * wsum);
        }
        p += static_cast<size_t>(cnt) + 1;
    }
    return V;
}

#ifdef VOROTRACK_BENCH_GEOGRAM
// geogram's VBW::ConvexCell (triangles of the dual): r.x <= |r|^2 is the plane
// (-r, |r|^2) >= 0.  The cell object is reused; init_with_box keeps its memory.
double geogram_volume(VBW::ConvexCell& c, const double* R, int n, double box) {
    c.init_with_box(-box, -box, -box, box, box, box);
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        c.clip_by_plane(VBW::make_vec4(-r[0], -r[1], -r[2], r[0] * r[0] + r[1] * r[1] + r[2] * r[2]),
                        static_cast<VBW::global_index_t>(k));
    }
    c.compute_geometry();
    return c.volume();
}

// Volume, face areas, and face centroids by walking each face's vertices (a triangle fan);
// the cell must be built WithVGlobal, so that a face names its row.
double geogram_faces(VBW::ConvexCell& c, const double* R, int n, double box, double* areas, double* centroids) {
    const double V = geogram_volume(c, R, n, box);
    for (VBW::index_t v = 1; v < c.nb_v(); ++v) {
        const VBW::global_index_t k = c.v_global_index(v);
        if (k >= static_cast<VBW::global_index_t>(n)) continue;  // a box plane
        areas[k] = c.facet_area(v);
        double first[3] = {0, 0, 0}, prev[3] = {0, 0, 0}, m[3] = {0, 0, 0}, wsum = 0;
        int seen = 0;
        c.for_each_Voronoi_vertex(v, [&](VBW::index_t t) {
            const VBW::vec3 p = c.triangle_point(static_cast<VBW::ushort>(t));
            const double q[3] = {p.x, p.y, p.z};
            if (seen == 0) std::copy(q, q + 3, first);
            if (seen >= 2) {  // the fan triangle (first, prev, q)
                const double u[3] = {prev[0] - first[0], prev[1] - first[1], prev[2] - first[2]};
                const double w[3] = {q[0] - first[0], q[1] - first[1], q[2] - first[2]};
                const double x[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
                const double a = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
                for (int i = 0; i < 3; ++i) m[i] += a * (first[i] + prev[i] + q[i]);
                wsum += a;
            }
            std::copy(q, q + 3, prev);
            ++seen;
        });
        for (int i = 0; i < 3; ++i) centroids[3 * k + i] = wsum > 0 ? m[i] / (3 * wsum) : 0.0;
    }
    return V;
}
#endif

// One timed code: what it computes for cell c (returns the volume).
struct Code {
    std::string code, what;
    std::function<double(int64_t)> cell;
};

// Every per-cell code on the same cells.  `boxes` and the output arrays outlive the codes.
std::vector<Code> per_cell_codes(const Cells& cells, const std::vector<double>& boxes, std::vector<double>& A,
                                 std::vector<double>& C, std::vector<double>& G) {
    using vorotrack::CellOutputs;
    auto ours = [&cells](int64_t c, const CellOutputs& o) {
        return vorotrack::compute_cell(vorotrack::Engine::automatic, cells.cell(c), nullptr, cells.rows(c), o).volume;
    };
    auto reused_cell = std::make_shared<voro::voronoicell>();
    auto reused_ncell = std::make_shared<voro::voronoicell_neighbor>();
    auto faces = std::make_shared<VoroFaces>();
    const int64_t* off = cells.offsets.data();
    std::vector<Code> codes{
        {"vorotrack", "volume", [=](int64_t c) { return ours(c, {}); }},
        {"vorotrack", "volume+faces", [=, &A, &C](int64_t c) {
             CellOutputs o;
             o.face_areas = A.data() + off[c];
             o.face_centroids = C.data() + 3 * off[c];
             return ours(c, o);
         }},
        {"vorotrack", "volume+gradient", [=, &G](int64_t c) {
             CellOutputs o;
             o.gradient = G.data() + 3 * off[c];
             return ours(c, o);
         }},
        {"voro++ reused", "volume", [=, &cells, &boxes](int64_t c) {
             return voro_volume(*reused_cell, cells.cell(c), cells.rows(c), boxes[c]);
         }},
        {"voro++ new per cell", "volume", [&cells, &boxes](int64_t c) {
             voro::voronoicell fresh;
             return voro_volume(fresh, cells.cell(c), cells.rows(c), boxes[c]);
         }},
        {"voro++ reused", "volume+faces", [=, &cells, &boxes, &C](int64_t c) {
             return voro_faces(*reused_ncell, cells.cell(c), cells.rows(c), boxes[c], *faces, C.data() + 3 * off[c]);
         }},
        {"voro++ new per cell", "volume+faces", [=, &cells, &boxes, &C](int64_t c) {
             voro::voronoicell_neighbor fresh;
             return voro_faces(fresh, cells.cell(c), cells.rows(c), boxes[c], *faces, C.data() + 3 * off[c]);
         }},
    };
#ifdef VOROTRACK_BENCH_GEOGRAM
    // geogram's default (exact predicates, filtered) and its plain-double path.
    for (const bool exact : {true, false}) {
        auto cell = std::make_shared<VBW::ConvexCell>(VBW::WithVGlobal);
        cell->use_exact_predicates(exact);
        const std::string name = exact ? "geogram" : "geogram plain doubles";
        codes.push_back({name, "volume", [=, &cells, &boxes](int64_t c) {
                             return geogram_volume(*cell, cells.cell(c), cells.rows(c), boxes[c]);
                         }});
        codes.push_back({name, "volume+faces", [=, &cells, &boxes, &A, &C](int64_t c) {
                             return geogram_faces(*cell, cells.cell(c), cells.rows(c), boxes[c], A.data() + off[c],
                                                  C.data() + 3 * off[c]);
                         }});
    }
#endif
    return codes;
}

const Code& find_code(const std::vector<Code>& codes, const std::string& code, const std::string& what) {
    for (const Code& k : codes)
        if (k.code == code && k.what == what) return k;
    std::fprintf(stderr, "cells_bench: unknown code %s / %s\n", code.c_str(), what.c_str());
    std::exit(2);
}

void emit(const std::string& code, const std::string& what, int n, int64_t cells, double seconds_per_cell) {
    std::printf("time,%s,%s,%d,%lld,%.6e\n", code.c_str(), what.c_str(), n, static_cast<long long>(cells), seconds_per_cell);
    std::fflush(stdout);
}

// voro++ starts from a box: per cell, a little beyond its farthest vertex (which a DEM code
// would know from the contact radius), so the box never cuts the cell.
std::vector<double> voro_boxes(const Cells& cells) {
    std::vector<double> boxes(static_cast<size_t>(cells.m)), G(3 * vorotrack::max_rows);
    for (int64_t c = 0; c < cells.m; ++c) {
        vorotrack::CellOutputs o;
        o.gradient = G.data();  // asks for the moments, which give the farthest vertex
        const auto s = vorotrack::compute_cell(vorotrack::Engine::automatic, cells.cell(c), nullptr, cells.rows(c), o);
        boxes[c] = 1.5 * s.max_vertex_distance + 1e-3;
    }
    return boxes;
}

// The C++ counterpart of the Python batch call: compute_cells on one thread, with the
// outputs cell_geometries allocates (all per-row outputs) and with the gradient alone.
void batch_one_thread(const Cells& cells, int n, int repeats, std::vector<double>& G) {
    const int64_t m = cells.m;
    std::vector<double> V(m), A(cells.R.size() / 3), C(cells.R.size()), GR(cells.R.size()), Gf(cells.R.size() / 3);
    std::vector<int32_t> status(m), n_faces(m), bad_row(m);
    vorotrack::BatchOutputs vg;
    vg.volumes = V.data();
    vg.status = status.data();
    vg.n_faces = n_faces.data();
    vg.bad_row = bad_row.data();
    vg.rows.gradient = G.data();
    vorotrack::BatchOutputs all = vg;
    all.rows.face_areas = A.data();
    all.rows.face_centroids = C.data();
    all.rows.gradient_R = GR.data();
    all.rows.gradient_f = Gf.data();
    for (const auto& [what, o] : {std::pair{"volume+gradient", vg}, std::pair{"all outputs", all}})
        emit("vorotrack compute_cells", what, n, m, median_time(repeats, [&] {
            vorotrack::compute_cells(vorotrack::Engine::automatic, cells.R.data(), nullptr, cells.offsets.data(), m, o, 1);
        }) / m);
}

void per_cell(const Cells& cells, int n, int repeats) {
    const int64_t m = cells.m;
    std::vector<double> G(cells.R.size()), A(cells.R.size() / 3), C(cells.R.size());
    const std::vector<double> boxes = voro_boxes(cells);
    const std::vector<Code> codes = per_cell_codes(cells, boxes, A, C, G);
    for (const Code& k : codes)
        emit(k.code, k.what, n, m, median_time(repeats, [&] {
            double s = 0;
            for (int64_t c = 0; c < m; ++c) s += k.cell(c);
            sink = s;
        }) / m);
    batch_one_thread(cells, n, repeats, G);
    // Agreement on these cells: the largest relative volume difference, and every cell
    // above 1e-12 (run.py settles those against an exact rational volume).
    const Code& ours = find_code(codes, "vorotrack", "volume");
    const Code& voro = find_code(codes, "voro++ reused", "volume");
    double worst = 0;
    int listed = 0;
    for (int64_t c = 0; c < m; ++c) {
        const double a = ours.cell(c), b = voro.cell(c);
        const double d = std::fabs(a - b) / b;
        worst = std::max(worst, d);
        if (d > 1e-12 && listed++ < 20) std::printf("volume-diff,%lld,%.17g,%.17g\n", static_cast<long long>(c), a, b);
    }
    std::printf("volume-check,%d,%lld,%.3e\n", n, static_cast<long long>(m), worst);
#ifdef VOROTRACK_BENCH_GEOGRAM
    // geogram's face outputs against ours, so that its timed face walk is known to be right:
    // areas relative to the cell's largest face; centroids relative to the cell's size, on
    // faces both codes see (a sliver under 1e-9 of the largest face may be a face to one
    // code and none, with centroid 0 by convention, to the other).
    std::vector<double> A2(A.size()), C2(C.size());
    double worst_area = 0, worst_centroid = 0;
    for (int64_t c = 0; c < m; ++c) {
        const int k = cells.rows(c);
        const int64_t o = cells.offsets[c];
        vorotrack::CellOutputs out;
        out.face_areas = A2.data() + o;
        out.face_centroids = C2.data() + 3 * o;
        vorotrack::compute_cell(vorotrack::Engine::automatic, cells.cell(c), nullptr, k, out);
        std::fill(A.begin() + o, A.begin() + o + k, 0.0);
        std::fill(C.begin() + 3 * o, C.begin() + 3 * (o + k), 0.0);
        find_code(codes, "geogram", "volume+faces").cell(c);
        const double top = *std::max_element(A2.begin() + o, A2.begin() + o + k);
        for (int64_t i = o; i < o + k; ++i) {
            worst_area = std::max(worst_area, std::fabs(A[i] - A2[i]) / top);
            if (std::min(A[i], A2[i]) <= 1e-9 * top) continue;
            for (int j = 0; j < 3; ++j)
                worst_centroid = std::max(worst_centroid, std::fabs(C[3 * i + j] - C2[3 * i + j]) / boxes[c]);
        }
    }
    std::printf("faces-check,%d,%lld,%.3e,%.3e\n", n, static_cast<long long>(m), worst_area, worst_centroid);
#endif
}

// One pass of one code over every cell, nothing else timed: for instruction counts
// (valgrind --tool=callgrind), against the pass of code "none" (setup only).
int count_pass(const Cells& cells, const std::string& code, const std::string& what) {
    std::vector<double> G(cells.R.size()), A(cells.R.size() / 3), C(cells.R.size());
    const std::vector<double> boxes = voro_boxes(cells);
    const std::vector<Code> codes = per_cell_codes(cells, boxes, A, C, G);
    if (code == "none") return 0;
    const Code& k = find_code(codes, code, what);
    double s = 0;
    for (int64_t c = 0; c < cells.m; ++c) s += k.cell(c);
    sink = s;
    return 0;
}

void batch(const Cells& cells, int n, int repeats) {
    const int64_t m = cells.m;
    std::vector<double> V(static_cast<size_t>(m)), G(cells.R.size());
    for (int threads : {1, 2}) {
        vorotrack::BatchOutputs o;
        o.volumes = V.data();
        o.rows.gradient = G.data();
        const double t = median_time(repeats, [&] {
            vorotrack::compute_cells(vorotrack::Engine::automatic, cells.R.data(), nullptr, cells.offsets.data(), m, o, threads);
        }, true);
        emit(threads == 1 ? "batch-1-thread" : "batch-2-threads", "volume+gradient", n, m, t / m);
    }
}

void stream(const Cells& cells, int n, int repeats) {
    const int64_t m = cells.m;
    const int64_t* off = cells.offsets.data();
    const double* R = cells.R.data();
    std::vector<int64_t> keys(static_cast<size_t>(off[m]));
    for (int64_t c = 0; c < m; ++c)
        for (int64_t k = off[c]; k < off[c + 1]; ++k) keys[k] = k - off[c];
    std::vector<double> V(static_cast<size_t>(m));
    vorotrack::StepOutputs out;
    out.volumes = V.data();
    vorotrack::VolumeTracker tracker(1e300, 1.0);  // never a threshold update
    tracker.step(R, keys.data(), off, m, nullptr, nullptr, out);
    // The same step under the tolerance rule (a Frobenius norm instead of a max; tol
    // large enough that no cell passes its threshold).
    vorotrack::VolumeTracker tol_tracker(1e-3, 1.0, vorotrack::TrackMode::approx, vorotrack::Engine::automatic,
                                         vorotrack::UpdateRule::tolerance, 0.5);
    tol_tracker.step(R, keys.data(), off, m, nullptr, nullptr, out);
    std::vector<double> R1(cells.R);
    for (double& v : R1) v += 1e-6;
    // The floor: read every byte the step touches (current rows and keys, stored
    // R0/G0, keys and V0) once, with independent accumulators, in the same layout.
    std::vector<double> ref(6 * static_cast<size_t>(off[m]), 1.0), V0(static_cast<size_t>(m), 1.0);
    std::vector<int64_t> keys0(keys);
    auto floor_pass = [&] {
        double a0 = 0, a1 = 0, a2 = 0, a3 = 0;
        int64_t k0 = 0, k1 = 0;
        const size_t nr = R1.size(), nf = ref.size(), nk = keys.size();
        for (size_t i = 0; i + 4 <= nr; i += 4) { a0 += R1[i]; a1 += R1[i + 1]; a2 += R1[i + 2]; a3 += R1[i + 3]; }
        for (size_t i = 0; i + 4 <= nf; i += 4) { a0 += ref[i]; a1 += ref[i + 1]; a2 += ref[i + 2]; a3 += ref[i + 3]; }
        for (size_t i = 0; i + 2 <= nk; i += 2) { k0 += keys[i] ^ keys0[i]; k1 += keys[i + 1] ^ keys0[i + 1]; }
        for (int64_t c = 0; c < m; ++c) { a0 += V0[c]; V[c] = a1; }
        sink = a0 + a1 + a2 + a3 + static_cast<double>(k0 + k1);
    };
    // The same bytes read cell by cell, as the step meets them (a cell's rows and keys, its
    // stored rows and keys, its V0): not a floor, a measure of what reading the four
    // streams together instead of one after another costs.
    auto interleaved_pass = [&] {
        double a0 = 0, a1 = 0, a2 = 0, a3 = 0;
        int64_t k0 = 0, k1 = 0;
        for (int64_t c = 0; c < m; ++c) {
            const int64_t b = off[c], e = off[c + 1];
            for (int64_t i = 3 * b; i + 3 <= 3 * e; i += 3) { a0 += R1[i]; a1 += R1[i + 1]; a2 += R1[i + 2]; }
            for (int64_t i = 6 * b; i + 6 <= 6 * e; i += 6) {
                a0 += ref[i]; a1 += ref[i + 1]; a2 += ref[i + 2]; a3 += ref[i + 3]; a0 += ref[i + 4]; a1 += ref[i + 5];
            }
            for (int64_t i = b; i < e; ++i) { k0 += keys[i] ^ keys0[i]; }
            a3 += V0[c];
            V[c] = a1;
            k1 += e - b;
        }
        sink = a0 + a1 + a2 + a3 + static_cast<double>(k0 + k1);
    };
    // Floor, paper-rule step and tolerance-rule step back to back in each round, so that
    // the load of a shared machine hits the three alike; the ratios are per round.
    std::vector<double> t_step, t_tol, t_floor, r_step, r_tol, r_interleaved;
    for (int r = 0; r < repeats; ++r) {
        t_floor.push_back(median_time(1, floor_pass));
        t_step.push_back(median_time(1, [&] { tracker.step(R1.data(), keys.data(), off, m, nullptr, nullptr, out); }));
        t_tol.push_back(median_time(1, [&] { tol_tracker.step(R1.data(), keys.data(), off, m, nullptr, nullptr, out); }));
        r_step.push_back(t_step.back() / t_floor.back());
        r_tol.push_back(t_tol.back() / t_floor.back());
        r_interleaved.push_back(median_time(1, interleaved_pass) / t_floor.back());
    }
    if (tracker.counters().approximate != repeats * m || tol_tracker.counters().approximate != repeats * m)
        std::fprintf(stderr, "warning: not every step was approximate\n");
    auto median = [](std::vector<double> v) {
        std::sort(v.begin(), v.end());
        return v[v.size() / 2];
    };
    emit("tracker-step", "approximate", n, m, median(t_step) / m);
    emit("tracker-step-tolerance", "approximate", n, m, median(t_tol) / m);
    emit("stream-floor", "read", n, m, median(t_floor) / m);
    std::printf("stream-ratio,%d,%lld,%.4f,%.4f,%.4f\n", n, static_cast<long long>(m), median(r_step), median(r_tol),
                median(r_interleaved));
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: cells_bench MODE FILE [repeats | CODE WHAT]\n"
                             "  MODE per-cell: vorotrack and voro++ (reused and new cell objects) on every cell, one thread\n"
                             "  MODE batch:    compute_cells on 1 and 2 threads (wall time)\n"
                             "  MODE stream:   tracker step (all approximate; paper and tolerance rule) vs a plain read\n"
                             "  MODE count:    one untimed pass of CODE WHAT (or CODE none) for instruction counts\n");
        return 2;
    }
#ifdef VOROTRACK_BENCH_GEOGRAM
    GEO::initialize();
#endif
    const std::string mode = argv[1];
    const Cells cells = read_cells(argv[2], "cells_bench");
    const int n = cells.m ? cells.rows(0) : 0;
    if (mode == "count") return count_pass(cells, argc > 3 ? argv[3] : "none", argc > 4 ? argv[4] : "");
    const int repeats = argc > 3 ? std::atoi(argv[3]) : 5;
    if (mode == "per-cell") per_cell(cells, n, repeats);
    else if (mode == "batch") batch(cells, n, repeats);
    else if (mode == "stream") stream(cells, n, repeats);
    else {
        std::fprintf(stderr, "cells_bench: unknown mode %s\n", mode.c_str());
        return 2;
    }
    return 0;
}
