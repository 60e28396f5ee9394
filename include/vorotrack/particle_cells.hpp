// vorotrack — per-particle cells from positions and radii, threaded: every particle's
// true Voronoi / power cell (cutoff mode, cell_search.hpp) or its contact cell (contact
// mode: a row per touching neighbour and per wall), with faces, the chain rule from the
// cell gradient to dV_i/dx_j and dV_i/da_j (SPEC E43, E44, E44a, E47, E48) and, for a
// tracker, each cell's rows and keys.
//
// The stage, one concept per header: domain.hpp (box, walls, input checks),
// neighbor_grid.hpp (our neighbour source, every periodic image), particle_rows.hpp (the
// one row policy, shared with the LAMMPS fix), cell_search.hpp (rows by distance-ordered
// clipping).  This header runs them over all particles.
//
// Coordinates of a cell are centred on its particle i.  A neighbour is a pair (j, image):
// particle j shifted by the lattice vector H * image, so every periodic image within the
// search radius is a distinct neighbour (a small box can hold several images of the same
// j, and images of i itself).
//
// Completeness (cutoff mode): a cell is certified when no neighbour beyond the ones
// examined can cut it (cell_search.hpp); otherwise it is reported incomplete with the
// search radius it needs, or with `grow` the radius is enlarged and the particle done again.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <thread>
#include <vector>

#include "cell.hpp"
#include "cell_search.hpp"
#include "domain.hpp"
#include "engine.hpp"
#include "neighbor_grid.hpp"
#include "particle_rows.hpp"

namespace vorotrack {

enum class NeighborMode : int { contact = 0, cutoff = 1 };

// Growing the search radius of an incomplete cell stops once its search examined this many
// candidates (no cell of a sane system needs them; a safeguard against runaway radii).
inline constexpr int64_t grow_candidate_limit = 64 * static_cast<int64_t>(max_rows);
// With `grow`, a search that the candidates within its radius R do not stop goes on in
// shells up to this many times R (our grid serves any radius) before the cell is done again
// with a larger radius and box: most cells that need more than R cost one search.
inline constexpr double grow_extension_per_radius = 2.0;
// Cutoff mode's grid bins are this many mean particle spacings wide (or half the cutoff if
// less): a query's cost goes mostly into each bin row and run it visits, not into the
// points it tests, so a few points per bin are cheaper than one (measured with bins of
// 0.5 .. 3 spacings, queries of 2.5 spacings).
inline constexpr double grid_bin_spacings = 1.5;
// Particles per work item of the thread pool: small enough to balance two threads, large
// enough that taking an item (one atomic add) costs nothing.
inline constexpr int64_t particles_per_chunk = 64;

// Per-particle results.
struct ParticleCellSummary {
    double volume = 0.0;
    Status status = Status::empty;
    int n_faces = 0;
    int n_rows = 0;                   // rows of the final cell (neighbours + walls)
    int64_t n_candidates = 0;         // neighbours the search examined
    bool complete = false;            // the true cell (cutoff mode), always true in contact mode
    double max_vertex_distance = 0.0;
    double needed_radius = 0.0;       // D_need of the final cell (inf if unbounded)
    double search_radius = 0.0;       // the search radius finally used
    ParticleError error = ParticleError::none;
    int64_t partner = -1;             // the other particle of a coincident pair
};

struct ParticleCellOptions {
    NeighborMode mode = NeighborMode::cutoff;
    double cutoff = 0.0;          // cutoff mode: the (initial) search radius
    bool radical = true;          // radical planes from the radii, else bisectors
    bool grow = false;            // enlarge the search radius of incomplete cells
    int initial_neighbors = 12;   // about this many candidates in the search's first shell (cutoff mode)
    int max_grow_rounds = 40;
    Engine engine = Engine::automatic;
    bool want_faces = false;
    bool want_derivatives = false;
    bool want_rows = false;       // each cell's rows and keys (what a tracker needs)
};

// Stacked per-particle results of a batch: per-particle arrays sized m (the particles
// computed), faces and derivative entries in CSR order (particle by particle).
struct ParticleCellsResult {
    std::vector<ParticleCellSummary> cells;
    // Faces (want_faces): face_offsets[c] .. face_offsets[c+1]-1 belong to cell c.
    std::vector<int64_t> face_offsets;
    std::vector<int64_t> face_neighbor;  // particle j, or a wall id (< 0)
    std::vector<int32_t> face_image;     // 3 per face
    std::vector<double> face_area;
    std::vector<double> face_normal;     // 3 per face, unit, outward
    std::vector<double> face_centroid;   // 3 per face, absolute (x_i + c_k)
    // Derivatives (want_derivatives): entries of cell c sorted by j, including j = i.
    std::vector<int64_t> deriv_offsets;
    std::vector<int64_t> deriv_j;
    std::vector<double> deriv_dx;  // 3 per entry: dV_i / dx_j
    std::vector<double> deriv_da;  // dV_i / da_j
    // Rows (want_rows): the rows of cell c's final cell (the virtual cube excluded), in the
    // order the engine saw them, with their keys (particle_rows.hpp: neighbor_key, wall ids).
    std::vector<int64_t> row_offsets;
    std::vector<double> row_R;      // 3 per row
    std::vector<double> row_f;
    std::vector<int8_t> row_tied;
    std::vector<int64_t> row_key;
};

namespace detail {

// Per-thread scratch.
struct ParticleScratch {
    CellSearch search;
    std::vector<Neighbor> cands;  // contact mode
    std::vector<WallCandidate> walls;
    double area[max_rows];
    double centroid[3 * max_rows];
    double gradient_R[3 * max_rows];
    double gradient_f[max_rows];
    struct Entry {
        int64_t j;
        double dx[3];
        double da;
    };
    std::vector<Entry> entries;
};

struct ParticleChunkOut {
    std::vector<int64_t> face_count, deriv_count, row_count;
    std::vector<int64_t> face_neighbor, deriv_j, row_key;
    std::vector<int32_t> face_image;
    std::vector<int8_t> row_tied;
    std::vector<double> face_area, face_normal, face_centroid, deriv_dx, deriv_da, row_R, row_f;
};

}  // namespace detail

// The cells of particles `which[0..m)` (all n particles when which is null).  `x` must be
// prepared (prepare_particles: checked and wrapped).
class ParticleCellBuilder {
public:
    ParticleCellBuilder(const double* x, const double* radius, int64_t n, const ParticleDomain& dom,
                        const ParticleCellOptions& opt)
        : x_(x), radius_(radius), n_(n), opt_(opt), grid_(x, n, dom, bin_width(x, radius, n, dom, opt), radius) {
        // Every wall behind one interface: the box's faces, then the user's walls.
        walls_ = box_face_walls(dom);
        walls_.insert(walls_.end(), dom.walls.begin(), dom.walls.end());
        a_max_ = 0.0;
        for (int64_t i = 0; i < n; ++i) a_max_ = std::max(a_max_, radius[i]);
        all_open_ = !dom.any_periodic();
        // The system's extent: the diagonal of the points' bounding box.
        double lo[3], hi[3];
        bounding_box(x, n, lo, hi);
        diagonal_ = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                              (hi[2] - lo[2]) * (hi[2] - lo[2]));
        extent_ = diagonal_ + 2.0 * a_max_ + opt.cutoff;
        spacing_ = grid_.spacing();
    }

    // Compute one particle into scratch; returns its summary.  Appends faces, derivative
    // entries and rows to `out` when asked for.
    ParticleCellSummary compute(int64_t i, detail::ParticleScratch& sc, detail::ParticleChunkOut* out) const {
        ParticleCellSummary sum;
        const double* xi = x_ + 3 * i;
        const double a_i = radius_[i];
        collect_walls(xi, sc.walls);
        CellSearchParams p;
        p.x_i = xi;
        p.a_i = a_i;
        p.a_max = a_max_;
        p.radical = opt_.radical;
        p.extent = extent_;
        p.coincident_scale = spacing_;
        p.engine = opt_.engine;
        CellOutputs co;
        const bool moments = opt_.want_faces || opt_.want_derivatives;
        if (moments) {
            co.face_areas = sc.area;
            co.face_centroids = sc.centroid;
            co.gradient_R = sc.gradient_R;
            co.gradient_f = sc.gradient_f;
        }
        CellSearchResult r;
        if (opt_.mode == NeighborMode::contact) {
            sc.cands.clear();
            const double search = a_i + a_max_;
            grid_.query(i, search, sc.cands);
            size_t keep = 0;
            for (size_t q = 0; q < sc.cands.size(); ++q) {
                const double s = a_i + radius_[sc.cands[q].j];
                if (sc.cands[q].dist2 <= s * s) sc.cands[keep++] = sc.cands[q];  // overlap >= 0
            }
            sc.cands.resize(keep);
            NeighborGrid::sort_by_distance(sc.cands.data(), sc.cands.data() + sc.cands.size());
            p.radius = search;
            r = sc.search.run_all(p, radius_, sc.cands, sc.walls, co);
        } else {
            double radius = opt_.cutoff;
            for (int round = 0;; ++round) {
                p.radius = radius;
                p.everything = all_open_ && radius >= diagonal_;
                p.first_shell = std::min(radius, first_shell());
                p.extend_to = opt_.grow ? grow_extension_per_radius * radius : 0.0;
                auto fetch = [&](double inner, double outer, std::vector<Neighbor>& into) {
                    grid_.query(i, outer, into, inner);
                };
                r = sc.search.run(p, nullptr, fetch, sc.walls, co);  // the grid fills a_j
                if (r.error != ParticleError::none) break;
                // Growing stops at a candidate count no cell could use (a safeguard; in an
                // open system the radius stops growing anyway once every particle is a candidate).
                const bool flooded = !all_open_ && r.n_candidates > grow_candidate_limit;
                if (r.complete || !opt_.grow || round >= opt_.max_grow_rounds || p.everything || flooded) break;
                // At most double per round: the cell of the few candidates found so far can be
                // far larger than the true one, and so can its needed radius.
                radius = std::max(radius, r.search_radius);
                radius = std::isfinite(r.needed_radius)
                             ? std::min(std::max(r.needed_radius * (1.0 + search_security_margin), radius * 1.25),
                                        2.0 * radius)
                             : 2.0 * radius;
            }
        }
        sum.search_radius = std::max(p.radius, r.search_radius);
        sum.volume = r.cell.volume;
        sum.status = r.cell.status;
        sum.n_faces = r.cell.n_faces;
        sum.n_rows = r.n_rows;
        sum.n_candidates = r.n_candidates;
        sum.complete = r.complete;
        sum.max_vertex_distance = r.cell.max_vertex_distance;
        sum.needed_radius = r.needed_radius;
        sum.error = r.error;
        sum.partner = r.partner;
        if (r.error != ParticleError::none) return nothing(sum, out);
        finish(i, sc, r.cell, out);
        return sum;
    }

    // All particles (or the `which` subset) on `threads` threads, in chunks.  They are
    // computed in the order of the grid's bins (neighbouring particles one after another,
    // for the caches) and the results stored in input order; each cell is computed alone,
    // so nothing depends on the order or the thread count.
    void run(const int64_t* which, int64_t m, int threads, ParticleCellsResult& res) const {
        if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
        std::vector<int64_t> order(static_cast<size_t>(m));
        for (int64_t q = 0; q < m; ++q) order[static_cast<size_t>(q)] = q;
        std::stable_sort(order.begin(), order.end(), [&](int64_t p, int64_t q) {
            return grid_.rank(which ? which[p] : p) < grid_.rank(which ? which[q] : q);
        });
        const int64_t chunk = particles_per_chunk;
        const int64_t n_chunks = (m + chunk - 1) / chunk;
        res.cells.assign(static_cast<size_t>(m), ParticleCellSummary{});
        const bool extra = opt_.want_faces || opt_.want_derivatives || opt_.want_rows;
        std::vector<detail::ParticleChunkOut> outs(extra ? static_cast<size_t>(n_chunks) : 0);
        std::atomic<int64_t> next{0};
        auto worker = [&]() {
            detail::ParticleScratch sc;
            for (;;) {
                const int64_t c = next.fetch_add(1);
                if (c >= n_chunks) break;
                detail::ParticleChunkOut* o = extra ? &outs[static_cast<size_t>(c)] : nullptr;
                const int64_t begin = c * chunk, end = std::min(m, begin + chunk);
                for (int64_t p = begin; p < end; ++p) {
                    const int64_t q = order[static_cast<size_t>(p)];
                    const int64_t i = which ? which[q] : q;
                    res.cells[static_cast<size_t>(q)] = compute(i, sc, o);
                }
            }
        };
        const int64_t nthreads = std::max<int64_t>(1, std::min<int64_t>(threads, n_chunks));
        std::vector<std::thread> pool;
        for (int64_t t = 1; t < nthreads; ++t) pool.emplace_back(worker);
        worker();
        for (auto& t : pool) t.join();
        if (!extra) return;
        // Each cell's chunk, then every CSR family (faces, derivative entries, rows) in input order.
        std::vector<int64_t> chunk_of(static_cast<size_t>(m)), slot(static_cast<size_t>(m));
        for (int64_t c = 0; c < n_chunks; ++c)
            for (int64_t k = 0; k < static_cast<int64_t>(outs[static_cast<size_t>(c)].face_count.size()); ++k) {
                const size_t q = static_cast<size_t>(order[static_cast<size_t>(c * chunk + k)]);
                chunk_of[q] = c;
                slot[q] = k;
            }
        using Out = detail::ParticleChunkOut;
        std::vector<int64_t> at;
        place(outs, chunk_of, slot, &Out::face_count, res.face_offsets, at);
        scatter(outs, chunk_of, at, res.face_offsets, &Out::face_neighbor, 1, res.face_neighbor);
        scatter(outs, chunk_of, at, res.face_offsets, &Out::face_image, 3, res.face_image);
        scatter(outs, chunk_of, at, res.face_offsets, &Out::face_area, 1, res.face_area);
        scatter(outs, chunk_of, at, res.face_offsets, &Out::face_normal, 3, res.face_normal);
        scatter(outs, chunk_of, at, res.face_offsets, &Out::face_centroid, 3, res.face_centroid);
        place(outs, chunk_of, slot, &Out::deriv_count, res.deriv_offsets, at);
        scatter(outs, chunk_of, at, res.deriv_offsets, &Out::deriv_j, 1, res.deriv_j);
        scatter(outs, chunk_of, at, res.deriv_offsets, &Out::deriv_dx, 3, res.deriv_dx);
        scatter(outs, chunk_of, at, res.deriv_offsets, &Out::deriv_da, 1, res.deriv_da);
        place(outs, chunk_of, slot, &Out::row_count, res.row_offsets, at);
        scatter(outs, chunk_of, at, res.row_offsets, &Out::row_R, 3, res.row_R);
        scatter(outs, chunk_of, at, res.row_offsets, &Out::row_f, 1, res.row_f);
        scatter(outs, chunk_of, at, res.row_offsets, &Out::row_tied, 1, res.row_tied);
        scatter(outs, chunk_of, at, res.row_offsets, &Out::row_key, 1, res.row_key);
    }

    double max_radius() const noexcept { return a_max_; }

private:
    // An error: no faces, no derivatives, no rows (the counts keep the CSR aligned).
    static ParticleCellSummary nothing(ParticleCellSummary sum, detail::ParticleChunkOut* out) {
        if (out) {
            out->face_count.push_back(0);
            out->deriv_count.push_back(0);
            out->row_count.push_back(0);
        }
        return sum;
    }

    // Offsets of one CSR family in input order (from the per-cell counts of the chunks),
    // and `at`: where cell q's items start inside its chunk.
    static void place(const std::vector<detail::ParticleChunkOut>& outs, const std::vector<int64_t>& chunk_of,
                      const std::vector<int64_t>& slot, std::vector<int64_t> detail::ParticleChunkOut::*count,
                      std::vector<int64_t>& offsets, std::vector<int64_t>& at) {
        const size_t m = chunk_of.size();
        std::vector<std::vector<int64_t>> starts(outs.size());
        for (size_t c = 0; c < outs.size(); ++c) {
            const std::vector<int64_t>& n = outs[c].*count;
            starts[c].assign(n.size() + 1, 0);
            for (size_t k = 0; k < n.size(); ++k) starts[c][k + 1] = starts[c][k] + n[k];
        }
        offsets.assign(m + 1, 0);
        at.assign(m, 0);
        for (size_t q = 0; q < m; ++q) {
            const std::vector<int64_t>& st = starts[static_cast<size_t>(chunk_of[q])];
            const size_t k = static_cast<size_t>(slot[q]);
            at[q] = st[k];
            offsets[q + 1] = offsets[q] + st[k + 1] - st[k];
        }
    }

    // One field (`width` values per item) of a CSR family, gathered in input order.
    template <class T>
    static void scatter(const std::vector<detail::ParticleChunkOut>& outs, const std::vector<int64_t>& chunk_of,
                        const std::vector<int64_t>& at, const std::vector<int64_t>& offsets,
                        std::vector<T> detail::ParticleChunkOut::*field, size_t width, std::vector<T>& dst) {
        dst.resize(width * static_cast<size_t>(offsets.back()));
        for (size_t q = 0; q + 1 < offsets.size(); ++q) {
            const std::vector<T>& src = outs[static_cast<size_t>(chunk_of[q])].*field;
            const size_t n = width * static_cast<size_t>(offsets[q + 1] - offsets[q]);
            std::copy_n(src.begin() + static_cast<std::ptrdiff_t>(width * static_cast<size_t>(at[q])), n,
                        dst.begin() + static_cast<std::ptrdiff_t>(width * static_cast<size_t>(offsets[q])));
        }
    }

    // Bins grid_bin_spacings particle spacings wide (cutoff mode: the search works in shells
    // of a few spacings), or a radius wide (contact mode: the search radius is a diameter).
    static double bin_width(const double* x, const double* radius, int64_t n, const ParticleDomain& dom,
                            const ParticleCellOptions& opt) {
        if (opt.mode == NeighborMode::cutoff) {
            double volume = dom.has_box ? dom.volume() : 0.0;
            if (!dom.has_box) {
                double lo[3], hi[3];
                bounding_box(x, n, lo, hi);
                volume = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
            }
            const double s = std::cbrt(volume / static_cast<double>(n > 0 ? n : 1));
            return s > 0.0 && std::isfinite(s) ? std::min(grid_bin_spacings * s, 0.5 * opt.cutoff) : 0.5 * opt.cutoff;
        }
        double a = 0.0;
        for (int64_t i = 0; i < n; ++i) a = std::max(a, radius[i]);
        return a;
    }

    // The first shell of the search: a ball that holds about initial_neighbors particles.
    double first_shell() const noexcept {
        const double k = static_cast<double>(std::max(1, opt_.initial_neighbors));
        return spacing_ * std::cbrt(3.0 * k / (4.0 * 3.141592653589793));
    }

    void collect_walls(const double* xi, std::vector<WallCandidate>& walls) const {
        walls.clear();
        for (const Wall& w : walls_) {
            const WallContact c = wall_contact(w, xi);
            WallCandidate wc;
            wc.gap = std::max(0.0, c.gap);
            for (int l = 0; l < 3; ++l) wc.normal[l] = c.normal[l];
            wc.wall = &w;
            walls.push_back(wc);
        }
        std::stable_sort(walls.begin(), walls.end(),
                         [](const WallCandidate& a, const WallCandidate& b) { return a.gap < b.gap; });
    }

    // Faces and the chain rule (SPEC E43, E44, E44a, E47, E48) for the final cell.
    void finish(int64_t i, detail::ParticleScratch& sc, const CellSummary& cs, detail::ParticleChunkOut* out) const {
        if (!out) return;
        const int n = sc.search.n_rows();
        const double* R = sc.search.R();
        const double* F = sc.search.f();
        const RowSource* src = sc.search.sources();
        const double* xi = x_ + 3 * i;
        const double a_i = radius_[i];
        const bool bounded = cs.status == Status::bounded;
        // The per-row outputs: the scratch below, or the search's own (heap path).
        const CellOutputs& o = sc.search.outputs();
        int64_t faces = 0;
        if (opt_.want_faces && bounded) {
            for (int k = 0; k < n; ++k) {
                if (!(o.face_areas[k] > 0.0)) continue;
                const RowSource& s = src[k];
                out->face_neighbor.push_back(s.neighbor);
                for (int l = 0; l < 3; ++l) {
                    out->face_image.push_back(s.image[l]);
                    out->face_normal.push_back(s.normal[l]);
                    out->face_centroid.push_back(xi[l] + o.face_centroids[3 * k + l]);
                }
                out->face_area.push_back(o.face_areas[k]);
                ++faces;
            }
        }
        out->face_count.push_back(faces);
        int64_t entries = 0;
        if (opt_.want_derivatives && bounded) {
            auto& E = sc.entries;
            E.clear();
            detail::ParticleScratch::Entry self{i, {0.0, 0.0, 0.0}, 0.0};
            for (int k = 0; k < n; ++k) {
                if (!(o.face_areas[k] > 0.0)) continue;
                const RowSource& s = src[k];
                // The row's Jacobian from the same input that built it (particle_rows.hpp).
                const Row row{{R[3 * k], R[3 * k + 1], R[3 * k + 2]}, F[k], s.tied};
                RowJacobian J;
                if (s.origin == RowOrigin::neighbor)
                    neighbor_row_jacobian(s.d, a_i, s.a_j, opt_.radical, row, J);  // SPEC (E43), (E47), (E48)
                else
                    wall_row_jacobian(*s.wall, xi, a_i, row, J);  // SPEC (E44), (E44a)
                const RowDerivative g = chain_rule(J, o.gradient_R + 3 * k, o.gradient_f[k]);
                if (s.origin == RowOrigin::neighbor) {
                    // dV_i/dx_j = dV/dd; dV_i/dx_i gets -dV/dd.
                    E.push_back(detail::ParticleScratch::Entry{s.neighbor, {g.dv[0], g.dv[1], g.dv[2]}, g.daj});
                    for (int l = 0; l < 3; ++l) self.dx[l] -= g.dv[l];
                } else {
                    for (int l = 0; l < 3; ++l) self.dx[l] += g.dv[l];
                }
                self.da += g.dai;
            }
            E.push_back(self);
            std::sort(E.begin(), E.end(), [](const auto& a, const auto& b) { return a.j < b.j; });
            // Merge the images of the same particle (they all move with it); an image of i
            // itself adds +g and -g to the same entry, which cancel.
            size_t w = 0;
            for (size_t r = 0; r < E.size(); ++r) {
                if (w > 0 && E[w - 1].j == E[r].j) {
                    for (int l = 0; l < 3; ++l) E[w - 1].dx[l] += E[r].dx[l];
                    E[w - 1].da += E[r].da;
                } else {
                    E[w++] = E[r];
                }
            }
            E.resize(w);
            for (const auto& e : E) {
                out->deriv_j.push_back(e.j);
                for (int l = 0; l < 3; ++l) out->deriv_dx.push_back(e.dx[l]);
                out->deriv_da.push_back(e.da);
            }
            entries = static_cast<int64_t>(E.size());
        }
        out->deriv_count.push_back(entries);
        int64_t rows = 0;
        if (opt_.want_rows) {
            for (int k = 0; k < n; ++k) {
                const RowSource& s = src[k];
                int64_t key = s.neighbor;  // a wall's id
                if (s.origin == RowOrigin::neighbor && !neighbor_key(s.neighbor, s.image, key))
                    key = std::numeric_limits<int64_t>::min();  // no key: the image is out of the key's range
                for (int l = 0; l < 3; ++l) out->row_R.push_back(R[3 * k + l]);
                out->row_f.push_back(F[k]);
                out->row_tied.push_back(s.tied ? 1 : 0);
                out->row_key.push_back(key);
                ++rows;
            }
        }
        out->row_count.push_back(rows);
    }

    const double* x_;
    const double* radius_;
    int64_t n_;
    ParticleCellOptions opt_;
    NeighborGrid grid_;
    std::vector<Wall> walls_;
    double a_max_ = 0.0;
    double diagonal_ = 0.0;
    double extent_ = 0.0;
    double spacing_ = 1.0;
    bool all_open_ = false;
};

// One call: check, wrap, build the grid, compute the cells of `which[0..m)` (all n when
// which is null).  `wrapped` (n x 3) receives the wrapped positions.  On an input error the
// result is empty and the check says which particle.
inline ParticleCheck compute_particle_cells(const double* x, const double* radius, int64_t n,
                                            const ParticleDomain& dom, const ParticleCellOptions& opt,
                                            const int64_t* which, int64_t m, int threads, double* wrapped,
                                            ParticleCellsResult& res) {
    ParticleCheck check = prepare_particles(x, radius, n, dom, wrapped);
    if (check.error != ParticleError::none) return check;
    ParticleCellBuilder builder(wrapped, radius, n, dom, opt);
    builder.run(which, which ? m : n, threads, res);
    return check;
}

}  // namespace vorotrack
