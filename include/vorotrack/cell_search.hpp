// vorotrack — the cell search: one particle's true Voronoi / power cell from candidate
// neighbours in order of distance, clipped one by one into an engine's polytope (the
// filtered engine's ConvexSession for Engine::automatic / fast, the clip engine's
// ClipSession, the reference path, for clip / lasserre: the same answers and kept rows),
// until the next candidate cannot reach the polytope's farthest vertex.
//
// Why it stops correctly: a neighbour at distance |d| has its plane at distance >=
// plane_distance_bound(|d|) = (|d|^2 + a_i^2 - a_max^2) / (2 |d|) from the centre (|d| / 2
// for bisectors, particle_rows.hpp), increasing with |d|; the polytope of the rows so far
// holds the final cell, and every plane farther than its farthest vertex rho misses it.
// So once plane_distance_bound(|d|) >= rho (1 + search_security_margin) for the next
// candidate, no later one can cut: the cell is complete.  Walls (few) join in order of
// their gap and stop the same way (gap >= rho (1 + margin)).  Only rows that cut reach the
// engine, so the row capacity (max_rows) limits faces, not candidates; and max_rows only
// sizes the fast path: a cell with more rows takes the heap path (heap_clip_cell, clip.hpp).
//
// Candidates come in shells of growing radius from a source (`fetch(inner, outer, out)`
// appends every neighbour with inner < |d| <= outer): the first shell is small, so a cell
// costs what its neighbourhood costs, not what the search radius R holds.  When no
// candidate within R triggers the stop, the cell is complete only if
// plane_distance_bound(R) >= rho (1 + margin) (or R holds every particle); otherwise it is
// reported incomplete with the radius it needs (needed_distance(rho)); a source that serves
// any radius (our grid) may let the shells go on beyond R (CellSearchParams::extend_to).
//
// Fallbacks, each to the reference path: a cut the clip engine cannot settle (a
// degenerate vertex, an empty or flat cell, more than max_rows rows) switches the search
// to collecting every remaining candidate and wall whose plane lies within the last good
// farthest vertex, and the cell of those rows is computed by compute_cell (clip, which
// hands what it cannot settle to Lasserre), or beyond max_rows rows by heap_clip_cell; so
// do cells whose centre lies on or outside a face (ClipSession::finish).  A polytope that still reaches the clipping box after every
// candidate is unbounded as far as the candidates tell (with every particle a candidate,
// the box grows up to `open_cell_limit` times the system's extent first).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "cell.hpp"
#include "clip.hpp"
#include "convex_cell.hpp"
#include "domain.hpp"
#include "engine.hpp"
#include "neighbor_grid.hpp"
#include "particle_rows.hpp"

namespace vorotrack {

// The relative margin of the stop test: a plane within this fraction of rho beyond the
// farthest vertex is still clipped (rounding of rho and of the plane's distance are ~1e-15).
inline constexpr double search_security_margin = 1e-9;
// The clipping box's half-width in units of the search radius: a cell reaching it is far
// beyond what the candidates can settle (its needed radius exceeds 4 R).
inline constexpr double search_box_per_radius = 4.0;
// Shells after the first grow by this factor (the first one is the caller's guess).
inline constexpr double search_shell_growth = 1.5;
// Beyond R (CellSearchParams::extend_to) by this one: a cell that needs a little more than R
// (the common case) fetches a thin shell, not 2.4 times R's candidates.
inline constexpr double search_extension_growth = 1.2;
// The first shell reaches this far beyond where the previous search stopped.
inline constexpr double search_shell_growth_after_stop = 1.1;
// An open cell (every particle a candidate) still reaching a box this many times the
// system's extent is unbounded.
inline constexpr double open_cell_limit = 1e6;

// A wall as the search sees it from the centre.
struct WallCandidate {
    double gap;        // distance of the tangent plane from the centre
    double normal[3];  // its outward unit normal
    const Wall* wall;
};

// What the chain rule and the outputs need to know about one row of a cell.
enum class RowOrigin : int { neighbor = 0, wall = 1 };

struct RowSource {
    RowOrigin origin;
    int64_t neighbor;  // particle j, or the wall's (negative) id
    int32_t image[3];
    double d[3];       // neighbour rows: x_j + H image - x_i
    double a_j;        // neighbour rows: radius of j
    double normal[3];  // unit outward normal of the face
    const Wall* wall;  // wall rows
    bool tied;
};

struct CellSearchParams {
    const double* x_i = nullptr;  // the centre (absolute), for walls
    double a_i = 0.0;
    double a_max = 0.0;           // the largest radius of any candidate
    bool radical = true;
    double radius = 0.0;          // R: candidates within it
    double extend_to = 0.0;       // a fetch that serves any radius: shells may go on beyond R up
                                  // to this (<= R: no further) when no candidate within R stops
                                  // the search; the cell then costs one search, not a restart
    double first_shell = 0.0;     // radius of the first shell (clamped to R)
    bool everything = false;      // the candidates within R are every particle (open system)
    double extent = 1.0;          // the system's size (open cells)
    double coincident_scale = 0.0;  // a length of the system (not of the radii, which may be
                                    // huge): centres closer than coincident_tolerance times it coincide
    Engine engine = Engine::automatic;
};

struct CellSearchResult {
    CellSummary cell;
    bool complete = false;
    double needed_radius = 0.0;   // needed_distance(rho): the search radius that settles the cell
    int n_rows = 0;               // rows that reached the engine
    int64_t n_candidates = 0;     // candidates fetched
    double search_radius = 0.0;   // the radius the fetched shells reached (R, or beyond with extend_to)
    ParticleError error = ParticleError::none;
    int64_t partner = -1;         // the other particle of a coincident pair
};

// Per-thread scratch and the rows of the last cell.
class CellSearch {
public:
    // The true cell (cutoff mode).  `radii[j]` is the radius of candidate j, or null when
    // the fetch fills Neighbor::a_j itself (our grid built with the radii, which spares a
    // read per candidate in input order); `walls` sorted by gap; `out` (indexed by row) as
    // compute_cell's.
    template <class Fetch>
    CellSearchResult run(const CellSearchParams& p, const double* radii, Fetch&& fetch,
                         const std::vector<WallCandidate>& walls, const CellOutputs& out) {
        double box = search_box_per_radius * p.radius;
        if (!(box > 0.0) || !std::isfinite(box)) box = search_box_per_radius * std::max(p.extent, 1.0);
        for (;;) {
            CellSearchResult res = attempt(p, radii, fetch, walls, out, box);
            if (res.error != ParticleError::none || res.cell.status != Status::unbounded || !p.everything ||
                box >= open_cell_limit * p.extent)
                return res;
            box *= 8.0;  // every particle is a candidate: the cell is unbounded or larger than the box
        }
    }

    // Every given neighbour and wall is a row (contact mode).
    CellSearchResult run_all(const CellSearchParams& p, const double* radii, const std::vector<Neighbor>& cands,
                             const std::vector<WallCandidate>& walls, const CellOutputs& out) {
        CellSearchResult res;
        n_ = 0;
        res.n_candidates = static_cast<int64_t>(cands.size());
        for (const Neighbor& nb : cands) {
            Row row{{0.0, 0.0, 0.0}, 0.0, true};
            if (!neighbor_candidate(p, radii[nb.j], nb, std::sqrt(nb.dist2), row, res)) return res;
            append_neighbor(nb, radii[nb.j], row);
        }
        for (const WallCandidate& w : walls) {
            Row row{{0.0, 0.0, 0.0}, 0.0, true};
            wall_row(*w.wall, p.x_i, p.a_i, row);
            append_wall(w, row);
        }
        double reach = 0.0;  // the heap path's box: beyond every plane
        for (int k = 0; k < n_; ++k)
            reach = std::max(reach, std::fabs(f_[k]) / std::sqrt(R_[3 * k] * R_[3 * k] + R_[3 * k + 1] * R_[3 * k + 1] +
                                                                 R_[3 * k + 2] * R_[3 * k + 2]));
        res.cell = compute_rows(p.engine, out, search_box_per_radius * std::max(reach, p.radius));
        res.n_rows = n_;
        res.complete = true;
        return res;
    }

    int n_rows() const noexcept { return n_; }
    const double* R() const noexcept { return R_.data(); }
    const double* f() const noexcept { return f_.data(); }
    const RowSource* sources() const noexcept { return src_.data(); }
    // The per-row outputs of the last cell: the caller's `out`, or the search's own buffers
    // when the cell had more rows than max_rows (the heap path).
    const CellOutputs& outputs() const noexcept { return outputs_; }

private:
    // The session by engine: the filtered engine's (ConvexSession) for automatic and fast,
    // the clip engine's (ClipSession, the reference path) for clip and Lasserre.  Both give
    // the same answers and kept rows (ConvexSession replays its rows into a ClipSession
    // whenever a decision is near rounding), so the cells are the same to rounding.
    template <class Fetch>
    CellSearchResult attempt(const CellSearchParams& p, const double* radii, Fetch& fetch,
                             const std::vector<WallCandidate>& walls, const CellOutputs& out, double box) {
        if (p.engine == Engine::clip || p.engine == Engine::lasserre)
            return attempt_with(clip_session_, p, radii, fetch, walls, out, box);
        return attempt_with(convex_session_, p, radii, fetch, walls, out, box);
    }

    template <class Session, class Fetch>
    CellSearchResult attempt_with(Session& session, const CellSearchParams& p, const double* radii, Fetch& fetch,
                                  const std::vector<WallCandidate>& walls, const CellOutputs& out, double box) {
        CellSearchResult res;
        n_ = 0;
        session.start(box);
        bool collecting = false;  // after a cut the engine could not settle (see the top)
        bool empty = false;       // a plane left out every vertex
        double rho = session.farthest_vertex();
        auto reach = [&]() { return rho * (1.0 + search_security_margin); };
        size_t next_wall = 0;
        // A row in: clipped, or (collecting) kept if its plane can reach the last good polytope.
        auto take = [&](const Row& row, auto&& append) {
            const double norm = row_norm(row.r);
            const double h = row.f / norm;
            if (h >= reach()) return true;  // misses every vertex
            if (!collecting) {
                const ClipSession::Clip c = session.clip(row.r, row.f, norm);  // ConvexSession::Clip is the same type
                if (c == ClipSession::Clip::missed) return true;
                if (c == ClipSession::Clip::cut) {
                    append();
                    rho = session.farthest_vertex();
                    return true;
                }
                if (c == ClipSession::Clip::empty) {
                    empty = true;
                    return true;
                }
                collecting = true;  // failed: rho stays the last good one
            }
            append();
            return true;
        };
        auto walls_up_to = [&](double limit) {
            for (; !empty && next_wall < walls.size() && walls[next_wall].gap <= limit; ++next_wall) {
                const WallCandidate& w = walls[next_wall];
                if (w.gap >= reach()) continue;
                Row row{{0.0, 0.0, 0.0}, 0.0, true};
                wall_row(*w.wall, p.x_i, p.a_i, row);
                if (!take(row, [&] { append_wall(w, row); })) return false;
            }
            return true;
        };
        const double R = p.radius;
        const double limit = std::max(R, p.extend_to);  // the last shell's outer radius at most
        // The first shell: the caller's guess, or a little beyond where the previous cell of
        // this scratch stopped (cells are searched neighbour after neighbour, and neighbours
        // need similar radii).  Shells only group the candidates: the order of the clips,
        // and so the cell, does not depend on them.
        double first = p.first_shell > 0.0 ? p.first_shell : R;
        if (last_reach_ > 0.0) first = std::max(first, search_shell_growth_after_stop * last_reach_);
        double inner = -1.0, outer = std::min(R, first);  // the first shell stays within R
        bool stopped = false;
        for (;;) {
            shell_.clear();
            fetch(inner, outer, shell_);
            if (radii)
                for (Neighbor& nb : shell_) nb.a_j = radii[nb.j];
            res.n_candidates += static_cast<int64_t>(shell_.size());
            // Sorted lazily: candidates go to buckets of |d|^2 (about 4 each), and a bucket is
            // sorted only when the search reaches it; the stop test on a bucket's lower edge
            // spares the rest.  The clips still come in global distance order.  Buckets hold
            // (|d|^2, index) keys, so that sorting moves 16 bytes, not the whole record.
            bucket_shell(std::max(inner, 0.0), outer);
            for (size_t b = 0; b + 1 < bucket_start_.size() && !stopped && !empty; ++b) {
                const double edge = std::sqrt(bucket_edge2_[b]);
                if (plane_distance_bound(edge, p.a_i, p.a_max, p.radical) >= reach()) {  // walls come after
                    stopped = true;
                    last_reach_ = edge;
                    break;
                }
                ShellKey* first_key = order_.data() + bucket_start_[b];
                ShellKey* last_key = order_.data() + bucket_start_[b + 1];
                std::sort(first_key, last_key, [this](const ShellKey& a, const ShellKey& c) {
                    if (a.dist2 != c.dist2) return a.dist2 < c.dist2;
                    return NeighborGrid::closer(shell_[a.index], shell_[c.index]);  // a tie: (j, image)
                });
                for (const ShellKey* it = first_key; it != last_key; ++it) {
                    const Neighbor& nb = shell_[it->index];
                    const double dist = std::sqrt(nb.dist2);
                    const double bound = plane_distance_bound(dist, p.a_i, p.a_max, p.radical);
                    if (!walls_up_to(bound)) return too_many_rows(res);
                    if (empty) break;
                    if (bound >= reach()) {
                        stopped = true;
                        last_reach_ = dist;
                        break;
                    }
                    Row row{{0.0, 0.0, 0.0}, 0.0, true};
                    if (!neighbor_candidate(p, nb.a_j, nb, dist, row, res)) return res;
                    if (!take(row, [&] { append_neighbor(nb, nb.a_j, row); })) return too_many_rows(res);
                    if (empty) break;
                }
            }
            if (empty) break;
            if (stopped || !(outer < limit)) break;
            inner = outer;
            outer = outer < R ? std::min(R, outer * search_shell_growth) : std::min(limit, outer * search_extension_growth);
        }
        res.search_radius = outer;
        if (!empty && !walls_up_to(std::numeric_limits<double>::infinity())) return too_many_rows(res);
        res.n_rows = n_;
        if (empty) {  // a superset of planes leaves it empty too
            res.cell = CellSummary{};
            res.cell.status = Status::empty;
            res.complete = true;
            return res;
        }
        if (!collecting && session.touches_box()) {
            // Unbounded as far as the candidates tell.
            res.cell.status = Status::unbounded;
            res.cell.volume = std::numeric_limits<double>::infinity();
            res.cell.max_vertex_distance = std::numeric_limits<double>::infinity();
            res.needed_radius = std::numeric_limits<double>::infinity();
            res.complete = p.everything;
            return res;
        }
        if (collecting || p.engine == Engine::lasserre) {
            // The reference on the collected rows (the heap path beyond max_rows); rho (for
            // completeness) from its vertices.
            CellOutputs o = out;
            if (!o.wants_moments()) o.face_centroids = centroid_.data();
            res.cell = compute_rows(collecting ? p.engine : Engine::lasserre, o, box);
        } else {
            outputs_ = out;
            res.cell = session.finish(out);
        }
        if (res.cell.status == Status::empty) {  // a superset of planes leaves it empty too
            res.complete = true;
            return res;
        }
        if (res.cell.status != Status::bounded) {
            res.needed_radius = std::numeric_limits<double>::infinity();
            res.complete = p.everything;
            return res;
        }
        const double rho_cell = res.cell.max_vertex_distance;
        res.needed_radius = needed_distance(rho_cell, p.a_i, p.a_max, p.radical);
        res.complete = stopped || p.everything ||
                       plane_distance_bound(outer, p.a_i, p.a_max, p.radical) >= rho_cell * (1.0 + search_security_margin);
        return res;
    }

    // The row of a candidate at distance `dist` (sqrt(nb.dist2)); false (with the error
    // recorded) for coincident centres, which the core's relative zero-row test would
    // silently drop.
    static bool neighbor_candidate(const CellSearchParams& p, double a_j, const Neighbor& nb, double dist, Row& row,
                                   CellSearchResult& res) {
        if (neighbor_row(nb.d, p.a_i, a_j, p.radical, row) != RowStatus::ok ||
            dist <= coincident_tolerance * p.coincident_scale) {
            res.error = ParticleError::coincident;
            res.partner = nb.j;
            res.cell.status = Status::empty;
            res.cell.volume = std::numeric_limits<double>::quiet_NaN();
            return false;
        }
        return true;
    }

    CellSearchResult& too_many_rows(CellSearchResult& res) const {
        res.error = ParticleError::too_many_rows;
        res.cell.status = Status::too_many_rows;
        res.cell.volume = std::numeric_limits<double>::quiet_NaN();
        res.n_rows = n_;
        return res;
    }

    void append_neighbor(const Neighbor& nb, double a_j, const Row& row) {
        reserve_row();
        RowSource& s = src_[n_];
        s.origin = RowOrigin::neighbor;
        s.neighbor = nb.j;
        const double inv = 1.0 / std::sqrt(nb.dist2);
        for (int l = 0; l < 3; ++l) {
            s.image[l] = nb.image[l];
            s.d[l] = nb.d[l];
            s.normal[l] = nb.d[l] * inv;
        }
        s.a_j = a_j;
        s.wall = nullptr;
        append(row, s);
    }

    void append_wall(const WallCandidate& w, const Row& row) {
        reserve_row();
        RowSource& s = src_[n_];
        s.origin = RowOrigin::wall;
        s.neighbor = w.wall->id;
        for (int l = 0; l < 3; ++l) {
            s.image[l] = 0;
            s.d[l] = 0.0;
            s.normal[l] = w.normal[l];
        }
        s.a_j = 0.0;
        s.wall = w.wall;
        append(row, s);
    }

    void append(const Row& row, RowSource& s) {
        s.tied = row.tied;
        for (int l = 0; l < 3; ++l) R_[3 * n_ + l] = row.r[l];
        f_[n_] = row.f;
        ++n_;
    }

    // Room for one more row (the heap path: beyond max_rows the storage grows).
    void reserve_row() {
        const size_t need = static_cast<size_t>(n_) + 1;
        if (need <= f_.size()) return;
        const size_t cap = 2 * f_.size();
        R_.resize(3 * cap);
        f_.resize(cap);
        centroid_.resize(3 * cap);
        src_.resize(cap);
    }

    // The cell of the collected rows: the engine within max_rows, the heap path beyond.
    CellSummary compute_rows(Engine engine, const CellOutputs& out, double box) {
        if (n_ <= max_rows) {
            outputs_ = out;
            return compute_cell(engine, R_.data(), f_.data(), n_, out);
        }
        const size_t n = static_cast<size_t>(n_);
        HeapCellOutputs& h = heap_out_;
        CellOutputs o;
        if (out.face_areas) o.face_areas = (h.area.resize(n), h.area.data());
        if (out.face_centroids) o.face_centroids = (h.centroid.resize(3 * n), h.centroid.data());
        if (out.gradient) o.gradient = (h.gradient.resize(3 * n), h.gradient.data());
        if (out.gradient_R) o.gradient_R = (h.gradient_R.resize(3 * n), h.gradient_R.data());
        if (out.gradient_f) o.gradient_f = (h.gradient_f.resize(n), h.gradient_f.data());
        outputs_ = o;
        return heap_clip_cell(R_.data(), f_.data(), n_, box, o);
    }

    // The candidates of shell_ in buckets of |d|^2: bucket b holds the keys order_[bucket_start_[b] ..
    // bucket_start_[b + 1]), all with |d|^2 >= bucket_edge2_[b].
    void bucket_shell(double inner, double outer) {
        const size_t n = shell_.size();
        const size_t k = std::max<size_t>(1, n / 4);
        const double lo = inner * inner, hi = outer * outer;
        const double scale = hi > lo ? static_cast<double>(k) / (hi - lo) : 0.0;
        bucket_of_.resize(n);
        bucket_start_.assign(k + 1, 0);
        for (size_t q = 0; q < n; ++q) {
            const double t = (shell_[q].dist2 - lo) * scale;
            const size_t b = t <= 0.0 ? 0 : std::min(k - 1, static_cast<size_t>(t));
            bucket_of_[q] = b;
            ++bucket_start_[b + 1];
        }
        for (size_t b = 0; b < k; ++b) bucket_start_[b + 1] += bucket_start_[b];
        order_.resize(n);
        fill_.assign(bucket_start_.begin(), bucket_start_.end() - 1);
        for (size_t q = 0; q < n; ++q) order_[fill_[bucket_of_[q]]++] = ShellKey{shell_[q].dist2, q};
        bucket_edge2_.resize(k);
        for (size_t b = 0; b < k; ++b) bucket_edge2_[b] = scale > 0.0 ? lo + static_cast<double>(b) / scale : lo;
    }

    // A candidate of shell_ as a bucket holds it: its |d|^2 and where it is.
    struct ShellKey {
        double dist2;
        size_t index;
    };

    ClipSession clip_session_;
    ConvexSession convex_session_;
    std::vector<Neighbor> shell_;
    std::vector<ShellKey> order_;
    std::vector<size_t> bucket_of_, bucket_start_, fill_;
    std::vector<double> bucket_edge2_;
    double last_reach_ = 0.0;  // where the previous search stopped
    int n_ = 0;
    // Rows of the cell (grown past max_rows only by a cell that takes the heap path; no
    // allocation per cell otherwise).
    std::vector<double> R_ = std::vector<double>(3 * max_rows), f_ = std::vector<double>(max_rows);
    std::vector<double> centroid_ = std::vector<double>(3 * max_rows);
    std::vector<RowSource> src_ = std::vector<RowSource>(max_rows);
    HeapCellOutputs heap_out_;
    CellOutputs outputs_;  // where the last cell's per-row outputs are
};

}  // namespace vorotrack
