// vorotrack — the filtered fast engine: a convex cell clipped plane by plane, with no
// decision taken near rounding.
//
// Same polytope as the clip engine (clip.hpp), built the same way — a box cut by each
// row in index order, vertices stored as counter-clockwise triangles of plane indices
// with their coordinates, new vertices on the cut edges, clip's slots — but only on the
// cells where no choice can depend on rounding.  Every cut first computes the signed
// distance of every vertex to the plane in one branch-free pass (coordinates in SoA, two
// vertices per SSE2 instruction) that also lists the vertices outside and notes any within
// `convex_cell_band` of the plane.  A plane that misses the cell costs only that pass.
// When a vertex lies in the band (touching, duplicated or nearly parallel planes, lattice
// cells: the cases clip.hpp and Lasserre settle by their rules), the cell is *unsettled*
// and goes to the clip engine unchanged, which hands its own hard cases to Lasserre.
// Outside the band the signs of all vertex distances are those of exact arithmetic
// (stored vertices carry <~1e-13 of rounding), so the removed region is a disk and clip
// takes the same decisions: the outputs equal clip's to rounding (tests/cpp/test_clip.cpp
// checks every cell of its suite).
//
// Unlike clip, every cell is built once.  A whole cell (convex_cell_settle) starts, when it
// can, from the tetrahedron of four of its rows whose normals are spread like a regular
// tetrahedron's (start_tetrahedron: four vertices solved from their planes), which skips
// the box's cuts (on small cells they create, and remove again, most of the vertices
// made) and cuts with the other rows; otherwise, and in ConvexSession, it starts from one large box
// (convex_cell_box).  While the polytope still has a vertex on the box, or beyond
// convex_cell_tetrahedron_reach after a tetrahedron start, new cell vertices are solved from
// their three planes, so far vertices' rounding never reaches the cell (clip instead builds
// in a tight box and again in a larger one for the cells that reach it).
//
// What makes it faster than clip.hpp: one build per cell, no near-plane slow paths on the
// common path, data-dependent selects kept branch-free (slots, pairing of the new face's
// vertices, the vertex formula), counters in locals, face sums in the cell's own arrays,
// and, for tied f, no O(n^2) pair test in the normalisation (merge_dependent_rows runs
// only for the cells handed to clip).  docs/engine.md has the measurements.
//
// Incremental use: ConvexSession below (ClipSession's interface), or directly
//     detail::ConvexCell c; c.start_box(convex_cell_box);
//     for each plane: if (c.clip(nx, ny, nz, h, id) == ConvexCell::unsettled) -> clip engine
//     c.farthest_vertex_norm2(), c.touches_box()   // a search's stop tests
//     c.finish<true>(sums, n_ids, shift)       // false -> clip engine (reached_box():
//                                              // the cell reaches the box)
// Planes are in normalised units (unit normals, offsets ~ 1, as NormalisedCell).  After
// `unsettled` the cell must be started again.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "cell.hpp"
#include "clip.hpp"
#include "lasserre.hpp"
#include "tolerance.hpp"

namespace vorotrack {

// A vertex closer than this to a cut plane (normalised units) makes the cell unsettled.
// It must exceed every rounding error of a stored vertex (~1e-15 in the tight box) by a
// wide margin, and it is clip's clip_near_tolerance, so that every cell on which clip
// would apply a rule of its own (snapping, SPEC §3.2 pairs, flat cuts, slivers) is left
// to clip.  Random cells meet it about once in 10^4 cuts.
inline constexpr double convex_cell_band = detail::clip_near_tolerance;

// The engine's one box, [-B, B]^3 in normalised units (every plane within 1 of the
// origin).  Vertices on the box carry rounding ~ u B (2e-13 here), far inside the band, so
// no decision depends on it; cell vertices next to the box are solved from their planes
// (ConvexCell::solve_vertex), so none of it reaches the result.  Large, so that long cells
// (iso directions: 70 % of the n = 6 cells reach 4, 5 % reach 64) are built once.
inline constexpr double convex_cell_box = 1024.0;

// A cell vertex next to the box is solved from its three planes when |det| of their
// normals exceeds this: the solve's rounding, ~ u / |det|, then stays below ~1e-13.  For a
// smaller |det| (nearly dependent planes: an edge nearly parallel to the cut, which would
// amplify the rounding of its endpoints by 1 / |det|, ~ u B for box-derived ones) the cell
// is unsettled and goes to clip, whose tight box keeps that rounding at ~ u.
inline constexpr double convex_cell_min_det = 1e-3;

// After a tetrahedron start (ConvexCell::start_tetrahedron), new vertices are solved from
// their three planes, as next to the box, while a vertex lies farther than this from the
// origin in some coordinate (normalised units, offsets ~ 1): interpolating along an edge
// would pass its far endpoint's rounding (~u |v|) to the new vertex.  Nearer, edges carry
// ~u times this (~4e-15, as in clip's tight box) and new vertices are interpolated.
inline constexpr double convex_cell_tetrahedron_reach = 16.0;

namespace detail {

inline constexpr int cc_box_planes = 6;
inline constexpr int cc_max_planes = max_rows + cc_box_planes;
inline constexpr int cc_max_vertices = 3 * cc_max_planes;  // Euler bound, as clip.hpp

// Corner v = ix + 2 iy + 4 iz (1 = + side) of the box lies on planes +-x, +-y, +-z (0..5),
// listed counter-clockwise seen from outside (det of the outward normals > 0: swap the y
// and z planes of corners with an even number of + signs); box_adjacency[v][i] is the
// corner across the edge opposite box_planes[v][i].  The same box as clip.hpp's.
inline constexpr int box_planes[8][3] = {{1, 5, 3}, {0, 3, 5}, {1, 2, 5}, {0, 5, 2},
                                         {1, 3, 4}, {0, 4, 3}, {1, 4, 2}, {0, 2, 4}};
inline constexpr int box_adjacency[8][3] = {{1, 4, 2}, {0, 3, 5}, {3, 0, 6}, {2, 7, 1},
                                            {5, 6, 0}, {4, 1, 7}, {7, 2, 4}, {6, 5, 3}};

class ConvexCell {
public:
    enum Outcome { missed = 0, cut = 1, unsettled = 2 };

    // The box [-B, B]^3 (planes 0..5: +x, -x, +y, -y, +z, -z); cell planes get indices
    // 6, 7, ... in clip order (their equations are stored for solve_vertex); a cell that
    // still has a box face at the end is handed over.
    void start_box(double half_width) noexcept {
        box_ = half_width;
        reach_ = std::numeric_limits<double>::infinity();  // the box's own rule (n_box_) decides
        n_far_ = 0;
        n_planes_ = cc_box_planes;
        used_ = 8;
        n_free_ = 0;
        cut_id_ = 0;
        n_box_ = 8;
        for (int p = 0; p < cc_box_planes; ++p) {  // +x, -x, +y, -y, +z, -z at distance B
            tag_[p] = 0;
            nx_[p] = p == 0 ? 1.0 : p == 1 ? -1.0 : 0.0;
            ny_[p] = p == 2 ? 1.0 : p == 3 ? -1.0 : 0.0;
            nz_[p] = p == 4 ? 1.0 : p == 5 ? -1.0 : 0.0;
            h_[p] = half_width;
        }
        for (int v = 0; v < 8; ++v) {
            x_[v] = (v & 1) ? half_width : -half_width;
            y_[v] = (v & 2) ? half_width : -half_width;
            z_[v] = (v & 4) ? half_width : -half_width;
            r2_[v] = norm2(x_[v], y_[v], z_[v]);
        }
        rho2_ = r2_[0];
        std::memcpy(plane_, box_planes, sizeof box_planes);
        std::memcpy(adj_, box_adjacency, sizeof box_adjacency);
    }

    // The tetrahedron of four planes (unit normals n[j], offsets h[j], caller's ids id[j]),
    // instead of the box and four cuts, when it is bounded and well conditioned: every
    // vertex (the point on three of the planes, Cramer's rule) solved with |det| above
    // convex_cell_min_det, inside the box, strictly inside the fourth plane by more than the
    // band.  Its vertices then carry the rounding of a solve (~u |v| / |det|, as the cell
    // vertices of the box build) and no box plane: the box's cuts, which create and remove
    // most of a small cell's vertices, are skipped.  While a vertex lies beyond
    // convex_cell_tetrahedron_reach, later cuts solve their new vertices (as while the box is
    // open).  false: the caller starts the box instead (nothing is kept).
    bool start_tetrahedron(const double (*n)[3], const double* h, const int* id) noexcept {
        box_ = convex_cell_box;
        reach_ = convex_cell_tetrahedron_reach;
        int n_far = 0;
        n_planes_ = cc_box_planes;
        for (int j = 0; j < 4; ++j) {
            const int p = cc_box_planes + j;
            nx_[p] = n[j][0], ny_[p] = n[j][1], nz_[p] = n[j][2], h_[p] = h[j], id_[p] = id[j], tag_[p] = 0;
        }
        for (int j = 0; j < 4; ++j) {  // vertex j: the planes other than j, counter-clockwise
            int a = cc_box_planes + (j + 1) % 4, b = cc_box_planes + (j + 2) % 4, c = cc_box_planes + (j + 3) % 4;
            double vx, vy, vz;
            const double det = solve_vertex(a, b, c, vx, vy, vz);
            if (!(std::fabs(det) > convex_cell_min_det)) return false;
            if (det < 0.0) std::swap(b, c);  // det of the outward normals > 0, as the box's corners
            const int pj = cc_box_planes + j;
            const double inside = nx_[pj] * vx + ny_[pj] * vy + nz_[pj] * vz - h_[pj];
            if (!(inside < -convex_cell_band) || !(std::fabs(vx) < box_ && std::fabs(vy) < box_ && std::fabs(vz) < box_))
                return false;
            x_[j] = vx, y_[j] = vy, z_[j] = vz;
            r2_[j] = norm2(vx, vy, vz);
            n_far += is_far(vx, vy, vz);
            plane_[j][0] = a, plane_[j][1] = b, plane_[j][2] = c;
            // The edge opposite plane k (on the other two planes) ends at vertex k.
            adj_[j][0] = a - cc_box_planes, adj_[j][1] = b - cc_box_planes, adj_[j][2] = c - cc_box_planes;
        }
        n_planes_ = cc_box_planes + 4;
        rho2_ = std::max(std::max(r2_[0], r2_[1]), std::max(r2_[2], r2_[3]));
        used_ = 4;
        n_free_ = 0;
        cut_id_ = 0;
        n_box_ = 0;
        n_far_ = n_far;
        return true;
    }

    // Cut by {x : n . x <= h} (|n| = 1), remembered as plane `id` for finish().
    Outcome clip(double nx, double ny, double nz, double h, int id) noexcept {
        const int p = n_planes_;
        if (p >= cc_max_planes) return unsettled;
        // One branch-free pass: distances, the vertices outside (listed), any within the
        // band.  Dead and padding slots hold NaN and fail both tests.
        const int n_removed = side_test(nx, ny, nz, h);
        if (n_removed < 0) return unsettled;
        if (n_removed == 0) return missed;
        nx_[p] = nx, ny_[p] = ny, nz_[p] = nz, h_[p] = h, id_[p] = id, tag_[p] = 0;
        n_planes_ = p + 1;
        if (n_removed == alive_count()) return unsettled;  // nothing left: empty
        // Every edge from a removed vertex to a kept one gets a new vertex, in the slot
        // free_[stack + n_free - 1 - e]: the free stack's top first, then fresh slots
        // (clip's order, so that both engines sum the faces in the same order).  The
        // counters live in locals: the int stores below could alias members.
        const int used = used_;
        int n_free = n_free_, n_new = 0;
        int* const slots = free_ + stack;
        for (int c = 0; c < n_removed; ++c) {
            const int v = removed_[c];
            const int* av = adj_[v];
            for (int i = 0; i < 3; ++i) {
                boundary_[n_new] = 4 * v + i;
                n_new += !(d_[av[i]] > 0.0);
            }
        }
        if (n_new > n_free + (cc_max_vertices - 2 - used)) return unsettled;  // storage (Euler: cannot happen)
        const int base = 2 * ++cut_id_;  // tags of older cuts are below base + 1
        int n_pairs = 0;
        const bool open = n_box_ > 0 || n_far_ > 0;
        int n_box = n_box_, n_far = n_far_;
        bool dependent = false;
        double new_r2 = 0.0;  // the largest |u|^2 of the new vertices
        for (int e = 0; e < n_new; ++e) {
            const int v = boundary_[e] >> 2, i = boundary_[e] & 3;
            const int w = adj_[v][i];
            const int u = new_slot(slots, n_free, used, e);
            // u is v with plane i replaced by p (same orientation).
            const int s1 = next_slot[i], s2 = next_slot[s1];
            const int q1 = plane_[v][s1], q2 = plane_[v][s2];
            // Along the edge (q1, q2) from w to v, as clip.  While the polytope still has a
            // vertex on the box (`open`: the first few cuts), its edges carry the box's
            // rounding (~u B), so a new cell vertex (no box plane) is solved from its three
            // planes instead (~u |u|, as in a box of the cell's own size); a vertex on the box
            // keeps the edge's rounding (it is cut away later, or the cell is handed over).
            // Both are computed and one is selected: `open` changes once per cell, the kind of
            // vertex at random.
            const bool cell_vertex = (q1 >= cc_box_planes) & (q2 >= cc_box_planes);
            double ux, uy, uz;
            if (open && cell_vertex) {
                dependent |= !(std::fabs(solve_vertex(p, q1, q2, ux, uy, uz)) > convex_cell_min_det);
            } else {
                const double dw = d_[w], t = dw / (dw - d_[v]);  // dw < -band < band < d[v]
                ux = x_[w] + t * (x_[v] - x_[w]);
                uy = y_[w] + t * (y_[v] - y_[w]);
                uz = z_[w] + t * (z_[v] - z_[w]);
            }
            n_box += !cell_vertex;
            if (open) n_far += is_far(ux, uy, uz);  // closed: all vertices near, so is u
            x_[u] = ux, y_[u] = uy, z_[u] = uz;
            const double r2 = norm2(ux, uy, uz);
            r2_[u] = r2;
            new_r2 = r2 > new_r2 ? r2 : new_r2;
            int* pu = plane_[u];
            int* au = adj_[u];
            pu[i] = p, pu[s1] = q1, pu[s2] = q2;
            au[i] = w;
            int* aw = adj_[w];
            aw[(aw[1] == v) + 2 * (aw[2] == v)] = u;
            // The new face's edges: (p, q1) is opposite q2, (p, q2) opposite q1; each
            // plane on the boundary meets exactly two new vertices (a disk).
            n_pairs += link(q1, u, s2, base) + link(q2, u, s1, base);
        }
        // As clip: on a plane whose normal is an axis, a new vertex gets the offset itself
        // as that coordinate, not its rounding.
        const int axis = std::fabs(nx) == 1.0 ? 0 : std::fabs(ny) == 1.0 ? 1 : std::fabs(nz) == 1.0 ? 2 : -1;
        if (axis >= 0) {
            double* coordinate = axis == 0 ? x_ : axis == 1 ? y_ : z_;
            const double value = h * (axis == 0 ? nx : axis == 1 ? ny : nz);  // n_axis = +-1
            new_r2 = 0.0;  // the snapped vertices' norms replace the unsnapped ones
            for (int e = 0; e < n_new; ++e) {
                const int u = new_slot(slots, n_free, used, e);
                coordinate[u] = value;
                r2_[u] = norm2(x_[u], y_[u], z_[u]);
                new_r2 = r2_[u] > new_r2 ? r2_[u] : new_r2;
            }
        }
        if (n_new <= n_free) {
            n_free -= n_new;
        } else {
            used_ = used + n_new - n_free;
            n_free = 0;
        }
        const double nan = std::numeric_limits<double>::quiet_NaN();
        bool removed_farthest = false;
        for (int c = 0; c < n_removed; ++c) {
            const int v = removed_[c];
            if (open) n_box -= on_box(plane_[v]), n_far -= is_far(x_[v], y_[v], z_[v]);
            removed_farthest |= r2_[v] >= rho2_;
            x_[v] = y_[v] = z_[v] = r2_[v] = nan;
            plane_[v][0] = -1;
            slots[n_free++] = v;
        }
        n_free_ = n_free;
        n_box_ = n_box;
        n_far_ = n_far;
        pad();
        // The farthest vertex: a new one may raise the maximum; only when the farthest one
        // is cut away do the kept vertices need a scan (of their stored |v|^2).
        rho2_ = removed_farthest ? max_stored_norm2() : std::max(rho2_, new_r2);
        if (dependent) return unsettled;
        // Outside the band the cut of the exact polytope is a disk; check it anyway.
        return n_pairs == n_new ? cut : unsettled;
    }

    // Largest |v|^2 over the vertices, from their coordinates: the reference that the
    // running maximum (farthest_vertex_norm2) is tested against.
    double max_vertex_norm2() const noexcept {
        double m = 0.0;
        for (int v = 0; v < used_padded(); ++v) {
            const double r2 = x_[v] * x_[v] + y_[v] * y_[v] + z_[v] * z_[v];
            m = r2 > m ? r2 : m;  // NaN (dead slot) never wins
        }
        return m;
    }

    // Volume, areas and first moments (sums.area / sums.moment indexed by plane id,
    // entries 0..n_ids-1), in one pass over the directed edges.  The edge from v along face
    // p = plane[v][s] goes to adj[v][next(s)]; with c = h n the foot of plane p, the
    // triangle (c, a, b) has twice the signed area n . (a x b), so
    // A = (1/2) sum n . (a x b) and  int_F x = (A/3) c + (1/6) sum n . (a x b) (a + b).
    // V = (1/3) sum h A, SPEC (E5).  false: a box face is left (unbounded, or beyond the
    // box), or a face is too small or inverted (clip decides slivers) — unsettled.
    // `shift` is added to the vertices for max_vertex_norm2 (the input origin).
    template <bool WithMoments>
    bool finish(FaceSums& sums, int n_ids, const double shift[3]) noexcept {
        reached_box_ = false;
        // Sums by plane into the cell's own arrays (no aliasing with the vertices), handed
        // to `sums` by id at the end.
        for (int p = cc_box_planes; p < n_planes_; ++p) fa_[p] = fm_[p][0] = fm_[p][1] = fm_[p][2] = 0.0;
        double max_r2 = 0.0;
        for (int v = 0; v < used_; ++v) {
            const int* pl = plane_[v];
            if (pl[0] < 0) continue;
            if (on_box(pl)) return reached_box_ = true, false;
            const double ax = x_[v], ay = y_[v], az = z_[v];
            if constexpr (WithMoments) {
                const double vx = ax + shift[0], vy = ay + shift[1], vz = az + shift[2];
                const double r2 = vx * vx + vy * vy + vz * vz;
                max_r2 = r2 > max_r2 ? r2 : max_r2;
            }
            const int* ad = adj_[v];
            for (int s = 0; s < 3; ++s) {
                const int p = pl[s];
                const int w = ad[next(s)];
                const double bx = x_[w], by = y_[w], bz = z_[w];
                const double t2 = nx_[p] * (ay * bz - az * by) + ny_[p] * (az * bx - ax * bz) + nz_[p] * (ax * by - ay * bx);
                fa_[p] += t2;
                if constexpr (WithMoments) {
                    fm_[p][0] += t2 * (ax + bx);
                    fm_[p][1] += t2 * (ay + by);
                    fm_[p][2] += t2 * (az + bz);
                }
            }
        }
        sums.max_vertex_norm2 = max_r2;
        for (int k = 0; k < n_ids; ++k) {
            sums.area[k] = 0.0;
            if constexpr (WithMoments) sums.moment[k][0] = sums.moment[k][1] = sums.moment[k][2] = 0.0;
        }
        double volume = 0.0;
        // Faces clip may treat as slivers (its candidates in its larger box) go to clip.
        const double small = tolerance * clip_perimeter_per_box * clip_box_retry;
        for (int p = cc_box_planes; p < n_planes_; ++p) {
            const int k = id_[p];
            const double a = 0.5 * fa_[p];
            // 0 exactly: the face was cut away.  Small or inverted: clip's rules decide.
            if (a != 0.0 && !(a > small)) return false;
            sums.area[k] = a;
            volume += h_[p] * a;
            if constexpr (WithMoments) {
                const double ch = h_[p] * a / 3.0;
                sums.moment[k][0] = ch * nx_[p] + fm_[p][0] / 6.0;
                sums.moment[k][1] = ch * ny_[p] + fm_[p][1] / 6.0;
                sums.moment[k][2] = ch * nz_[p] + fm_[p][2] / 6.0;
            }
        }
        sums.volume = volume / 3.0;  // SPEC (E5)
        return n_planes_ > cc_box_planes;
    }

    // After a false finish(): was it for a box face (the cell reaches the box)?
    bool reached_box() const noexcept { return reached_box_; }
    // Does a vertex still lie on the box?
    bool touches_box() const noexcept { return n_box_ > 0; }
    // The largest |v|^2 over the vertices, kept up to date by every cut (equal to
    // max_vertex_norm2(), the scan of the coordinates, which tests compare it to).
    double farthest_vertex_norm2() const noexcept { return rho2_; }
    int vertex_count() const noexcept { return alive_count(); }
    int plane_count() const noexcept { return n_planes_ - cc_box_planes; }  // planes that cut

private:
    // c ? a : b on the bits (no branch: c is data-dependent).
    static double select(bool c, double a, double b) noexcept {
        std::uint64_t x, y;
        std::memcpy(&x, &a, sizeof x);
        std::memcpy(&y, &b, sizeof y);
        const std::uint64_t m = -static_cast<std::uint64_t>(c);
        const std::uint64_t r = (x & m) | (y & ~m);
        double out;
        std::memcpy(&out, &r, sizeof out);
        return out;
    }
    // The slot of the e-th new vertex of a cut: the free stack's top first, then fresh
    // slots from `used` (clip's order, so that both engines sum the faces alike).
    static int new_slot(const int* slots, int n_free, int used, int e) noexcept {
        return e < n_free ? slots[n_free - 1 - e] : used + (e - n_free);
    }
    // Is a point beyond reach_ in some coordinate?  Without a branch.
    int is_far(double x, double y, double z) const noexcept {
        return (std::fabs(x) > reach_) | (std::fabs(y) > reach_) | (std::fabs(z) > reach_);
    }
    // Does a vertex (its three planes) lie on the box?  Without a branch.
    static int on_box(const int* pl) noexcept {
        return (pl[0] < cc_box_planes) | (pl[1] < cc_box_planes) | (pl[2] < cc_box_planes);
    }
    // 0 -> 1 -> 2 -> 0 without a branch (a data-dependent slot would be mispredicted).
    static constexpr int next_slot[3] = {1, 2, 0};
    static int next(int s) noexcept { return next_slot[s]; }
    int alive_count() const noexcept { return used_ - n_free_; }
    int used_padded() const noexcept { return (used_ + 1) & ~1; }
    // The slot after the last one used holds NaN, so that the side test may run over
    // pairs of slots.
    void pad() noexcept {
        if (used_ & 1) x_[used_] = y_[used_] = z_[used_] = r2_[used_] = std::numeric_limits<double>::quiet_NaN();
    }
    static double norm2(double x, double y, double z) noexcept { return x * x + y * y + z * z; }

    // max r2_ over the slots (dead and padding slots hold NaN, which never wins), two
    // slots per SSE2 instruction.
    double max_stored_norm2() const noexcept {
        const int end = used_padded();
#if defined(__SSE2__)
        __m128d m = _mm_setzero_pd();
        for (int v = 0; v < end; v += 2) m = _mm_max_pd(_mm_loadu_pd(r2_ + v), m);  // NaN first: m is kept
        const double lo = _mm_cvtsd_f64(m), hi = _mm_cvtsd_f64(_mm_unpackhi_pd(m, m));
        return lo > hi ? lo : hi;
#else
        double m = 0.0;
        for (int v = 0; v < end; ++v) m = r2_[v] > m ? r2_[v] : m;
        return m;
#endif
    }

    // d_[v] = n . v - h for every slot; lists the vertices with d > 0 in removed_ and
    // returns their count, or -1 when a vertex lies within the band.  The distance is
    // evaluated as ((nx x + ny y) + nz z) - h in both paths (no contraction under ISO C++).
    int side_test(double nx, double ny, double nz, double h) noexcept {
        int n_removed = 0;
        const int end = used_padded();
#if defined(__SSE2__)
        const __m128d vnx = _mm_set1_pd(nx), vny = _mm_set1_pd(ny), vnz = _mm_set1_pd(nz), vh = _mm_set1_pd(h);
        const __m128d zero = _mm_setzero_pd(), band = _mm_set1_pd(convex_cell_band);
        const __m128d abs_mask = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL));
        __m128d in_band = zero;
        for (int v = 0; v < end; v += 2) {
            const __m128d dv = _mm_sub_pd(_mm_add_pd(_mm_add_pd(_mm_mul_pd(vnx, _mm_loadu_pd(x_ + v)),
                                                                _mm_mul_pd(vny, _mm_loadu_pd(y_ + v))),
                                                     _mm_mul_pd(vnz, _mm_loadu_pd(z_ + v))),
                                          vh);
            _mm_storeu_pd(d_ + v, dv);
            in_band = _mm_or_pd(in_band, _mm_cmplt_pd(_mm_and_pd(dv, abs_mask), band));
            const int out = _mm_movemask_pd(_mm_cmpgt_pd(dv, zero));
            removed_[n_removed] = v;
            n_removed += out & 1;
            removed_[n_removed] = v + 1;
            n_removed += out >> 1;
        }
        if (_mm_movemask_pd(in_band)) return -1;
#else
        bool in_band = false;
        for (int v = 0; v < end; ++v) {
            const double dv = nx * x_[v] + ny * y_[v] + nz * z_[v] - h;
            d_[v] = dv;
            in_band |= std::fabs(dv) < convex_cell_band;
            removed_[n_removed] = v;
            n_removed += dv > 0.0;
        }
        if (in_band) return -1;
#endif
        return n_removed;
    }

    // The point on planes p, q1, q2 (Cramer's rule) in (x, y, z); returns the determinant
    // of their normals (the point is meaningless when it is close to 0).
    double solve_vertex(int p, int q1, int q2, double& x, double& y, double& z) const noexcept {
        const double ax = nx_[p], ay = ny_[p], az = nz_[p], bx = nx_[q1], by = ny_[q1], bz = nz_[q1];
        const double cx = nx_[q2], cy = ny_[q2], cz = nz_[q2];
        const double bcx = by * cz - bz * cy, bcy = bz * cx - bx * cz, bcz = bx * cy - by * cx;  // n_q1 x n_q2
        const double det = ax * bcx + ay * bcy + az * bcz;
        const double cax = cy * az - cz * ay, cay = cz * ax - cx * az, caz = cx * ay - cy * ax;  // n_q2 x n_p
        const double abx = ay * bz - az * by, aby = az * bx - ax * bz, abz = ax * by - ay * bx;  // n_p x n_q1
        const double hp = h_[p], h1 = h_[q1], h2 = h_[q2], inv = 1.0 / det;
        x = (hp * bcx + h1 * cax + h2 * abx) * inv;
        y = (hp * bcy + h1 * cay + h2 * aby) * inv;
        z = (hp * bcz + h1 * caz + h2 * abz) * inv;
        return det;
    }

    // New vertex u meets plane q (edge slot s of u); links it to the other new vertex on
    // q.  Branch-free (first and second visits alternate at random): the first visit
    // leaves u as a placeholder that the second one overwrites.  Returns 1 when it closes
    // a pair.  A plane met three times leaves the pair count short; four times cannot
    // happen outside the band (the cut of a convex polytope is a disk).
    int link(int q, int u, int s, int base) noexcept {
        const int t = tag_[q], pv = pend_v_[q], ps = pend_s_[q];  // loaded first: the selects stay cmovs
        const int second = t == base + 1;
        const int u2 = second ? pv : u;
        const int s2 = second ? ps : s;
        adj_[u][s] = u2;
        adj_[u2][s2] = u;
        tag_[q] = base + 1 + second;
        pend_v_[q] = u;
        pend_s_[q] = s;
        return second;
    }

    double box_ = 0.0;
    bool reached_box_ = false;
    int n_planes_ = 0, used_ = 0, n_free_ = 0, cut_id_ = 0;
    int n_box_ = 0;  // live vertices on a box plane
    int n_far_ = 0;  // live vertices beyond reach_ (after a tetrahedron start)
    double reach_ = 0.0;
    // Planes as (n, h), structure of arrays; id_ = the caller's index of the plane.
    double nx_[cc_max_planes], ny_[cc_max_planes], nz_[cc_max_planes], h_[cc_max_planes];
    int id_[cc_max_planes];
    double fa_[cc_max_planes], fm_[cc_max_planes][3];  // finish(): twice the areas, six times the moments
    int tag_[cc_max_planes], pend_v_[cc_max_planes], pend_s_[cc_max_planes];
    // Vertices (uninitialised on purpose: only slots below used_padded() are read).
    double x_[cc_max_vertices], y_[cc_max_vertices], z_[cc_max_vertices], d_[cc_max_vertices];
    double r2_[cc_max_vertices];  // |v|^2 of each vertex (NaN: dead or padding slot)
    double rho2_ = 0.0;           // the largest of them
    int plane_[cc_max_vertices][3];  // plane_[v][0] < 0: dead slot
    int adj_[cc_max_vertices][3];    // adj_[v][i]: the vertex across the edge opposite plane_[v][i]
    int removed_[cc_max_vertices + 1];
    static constexpr int stack = cc_max_vertices + 1;  // free_[stack ..): the free slots (a stack)
    int free_[stack + cc_max_vertices];
    int boundary_[3 * cc_max_vertices];
};

}  // namespace detail

namespace detail {

// Settle a normalised cell with the filtered engine, rows cut in index order; false: left
// to clip.  Works on cells with or without merge_dependent_rows: a row parallel to another
// within `tolerance` either misses the cell (the outer of two: zero area, as if merged
// away) or has vertices in the band.
enum class Settled { yes, to_clip, to_lasserre };

// The order in which convex_cell_settle cuts a cell's rows: first four whose normals are
// close to those of a regular tetrahedron (pairwise cosines -1/3), so that they usually
// bound a compact tetrahedron around the origin that start_tetrahedron builds directly —
// row 0; the row whose cosine with it is nearest -1/3; the row nearest -1/3 to both; the
// row most opposite the sum of the three — then the others in index order.  The volume
// does not depend on the order (only its rounding does).
inline constexpr double regular_tetrahedron_cosine = -1.0 / 3.0;

inline void tetrahedron_first_order(const NormalisedCell& cell, int* order) noexcept {
    const int n = cell.n_active;
    for (int a = 0; a < n; ++a) order[a] = a;
    if (n < 4) return;
    auto dot = [&cell](int a, const double* v) {
        const double* q = cell.normal[a];
        return q[0] * v[0] + q[1] * v[1] + q[2] * v[2];
    };
    auto pick = [&](int k, auto&& score) {  // the row of least score among order[k..n) into slot k
        int best = k;
        double best_score = std::numeric_limits<double>::infinity();
        for (int i = k; i < n; ++i) {
            const double v = score(order[i]);
            if (v < best_score) best_score = v, best = i;
        }
        std::swap(order[k], order[best]);
    };
    const double* n0 = cell.normal[order[0]];
    pick(1, [&](int a) { return std::fabs(dot(a, n0) - regular_tetrahedron_cosine); });
    const double* n1 = cell.normal[order[1]];
    pick(2, [&](int a) {
        return std::fabs(dot(a, n0) - regular_tetrahedron_cosine) + std::fabs(dot(a, n1) - regular_tetrahedron_cosine);
    });
    const double* n2 = cell.normal[order[2]];
    const double sum[3] = {n0[0] + n1[0] + n2[0], n0[1] + n1[1] + n2[1], n0[2] + n1[2] + n2[2]};
    pick(3, [&](int a) { return dot(a, sum); });
}

template <bool WithMoments>
Settled convex_cell_settle(const NormalisedCell& cell, FaceSums& sums) noexcept {
    ConvexCell poly;
    // One build in the engine's box: a cell still on it at the end reaches clip's large box
    // too, which clip would give to Lasserre.
    int order[max_rows];
    tetrahedron_first_order(cell, order);
    int first = 0;
    if (cell.n_active >= 4) {
        double n[4][3], h[4];
        for (int j = 0; j < 4; ++j) {
            const int a = order[j];
            for (int l = 0; l < 3; ++l) n[j][l] = cell.normal[a][l];
            h[j] = cell.offset[a];
        }
        if (poly.start_tetrahedron(n, h, order)) first = 4;
    }
    if (first == 0) poly.start_box(convex_cell_box);
    for (int i = first; i < cell.n_active; ++i) {
        const int a = order[i];
        const double* nrm = cell.normal[a];
        if (poly.clip(nrm[0], nrm[1], nrm[2], cell.offset[a], a) == ConvexCell::unsettled) return Settled::to_clip;
    }
    if (poly.finish<WithMoments>(sums, cell.n_active, cell.shift)) return Settled::yes;
    return poly.reached_box() ? Settled::to_lasserre : Settled::to_clip;
}

}  // namespace detail

// The incremental interface of ClipSession (clip.hpp), for a cell search that adds
// neighbour planes in distance order, with this engine: the same box (64 L, L the power of
// two ClipSession picks), the same cut / missed / empty / failed answers, the same kept
// rows, the farthest vertex and the box test, and finish() with V, faces and G.  Outside
// the band every answer is the exact one, so ClipSession gives the same; when a plane
// leaves the cell unsettled (a vertex within the band: touching, duplicated or lattice
// planes), or when finish() cannot settle it directly, the session replays its kept rows
// into a ClipSession, which then answers everything (ClipSession's results exactly).
// Settled cells equal ClipSession's to rounding (tests/cpp/test_convex_cell.cpp).
// ~100 KB: keep one per thread.
class ConvexSession {
public:
    using Clip = ClipSession::Clip;

    void start(double half_width) noexcept {
        half_width_ = half_width;
        const bool in_range = start_session_frame(half_width, cell_, length_);
        poly_.start_box(detail::clip_box_retry);
        on_clip_ = !in_range;  // beyond the double range: ClipSession's own path
        if (on_clip_) clip_.start(half_width);
    }

    Clip clip(const double r[3], double f) noexcept { return clip(r, f, row_norm(r)); }
    // The same with norm = row_norm(r), which the caller has at hand.
    Clip clip(const double r[3], double f, double norm) noexcept {
        if (on_clip_) return clip_.clip(r, f, norm);
        const int p = cell_.n_active;
        if (p >= max_rows || !(norm > 0.0) || !std::isfinite(norm) || !std::isfinite(f)) return hand_over(r, f);
        const double n[3] = {r[0] / norm, r[1] / norm, r[2] / norm};
        const double h = f / (norm * length_);
        switch (poly_.clip(n[0], n[1], n[2], h, p)) {
            case detail::ConvexCell::missed: return Clip::missed;
            case detail::ConvexCell::unsettled: return hand_over(r, f);
            default: break;
        }
        for (int l = 0; l < 3; ++l) cell_.normal[p][l] = n[l], R_[3 * p + l] = r[l];
        cell_.offset[p] = h;
        f_[p] = f;
        cell_.index[p] = p;
        cell_.row_norm[p] = norm;
        cell_.row_exp[p] = 0;
        cell_.n_active = cell_.n_input = p + 1;
        return Clip::cut;
    }

    double farthest_vertex() const noexcept {
        return on_clip_ ? clip_.farthest_vertex() : std::sqrt(poly_.farthest_vertex_norm2()) * length_;
    }
    bool touches_box() const noexcept { return on_clip_ ? clip_.touches_box() : poly_.touches_box(); }
    bool failed() const noexcept { return on_clip_ && clip_.failed(); }
    int n_rows() const noexcept { return on_clip_ ? clip_.n_rows() : cell_.n_active; }
    const double* rows() const noexcept { return on_clip_ ? clip_.rows() : R_; }
    const double* offsets() const noexcept { return on_clip_ ? clip_.offsets() : f_; }
    // Did a plane or finish() hand the cell to ClipSession?
    bool handed_over() const noexcept { return on_clip_; }

    // V and what `out` asks for (indexed by kept row), max_vertex_distance always filled:
    // from this polytope when it is closed by the rows, the origin strictly inside and no
    // face a sliver candidate; otherwise ClipSession's finish on the same rows.
    CellSummary finish(const CellOutputs& out) noexcept {
        if (!on_clip_) {
            const int n = cell_.n_active;
            bool direct = n >= 4 && !poly_.touches_box();
            for (int a = 0; a < n && direct; ++a) direct = cell_.offset[a] > tolerance;  // origin strictly inside
            const double no_shift[3] = {0.0, 0.0, 0.0};
            if (direct && (out.wants_moments() ? poly_.finish<true>(sums_, n, no_shift)
                                               : poly_.finish<false>(sums_, n, no_shift))) {
                CellSummary summary = write_cell_outputs(R_, cell_, sums_, Status::bounded, out);
                summary.max_vertex_distance = farthest_vertex();
                return summary;
            }
            replay();
        }
        return clip_.finish(out);
    }

private:
    // ClipSession from the start with the rows kept so far (each one cut there too: outside
    // the band the decisions are the exact ones).
    void replay() noexcept {
        on_clip_ = true;
        clip_.start(half_width_);
        for (int p = 0; p < cell_.n_active; ++p) clip_.clip(R_ + 3 * p, f_[p]);
    }
    Clip hand_over(const double r[3], double f) noexcept {
        replay();
        return clip_.clip(r, f);
    }

    detail::ConvexCell poly_;
    NormalisedCell cell_;
    FaceSums sums_;
    ClipSession clip_;
    double R_[3 * max_rows];
    double f_[max_rows];
    double half_width_ = 0.0, length_ = 1.0;
    bool on_clip_ = false;
};

// Face areas, first moments and volume of a normalised cell, as clip_face_sums: the cells
// the filtered engine settles, and the others by clip_face_sums (whose own hard cases go
// to Lasserre).
template <bool WithMoments>
Status convex_cell_face_sums(const NormalisedCell& cell, FaceSums& sums) noexcept {
    switch (detail::convex_cell_settle<WithMoments>(cell, sums)) {
        case detail::Settled::yes: return Status::bounded;
        case detail::Settled::to_lasserre: return lasserre_face_sums<WithMoments>(cell, sums);
        default: return clip_face_sums<WithMoments>(cell, sums);
    }
}

// Volume (and whatever `out` asks for) of {x : R x <= f}, as clip_cell, with this engine.
// Tied f (the common case) skips merge_dependent_rows, O(n^2), unless the cell goes to
// clip: this engine needs it only for the cells in its band.
inline CellSummary convex_cell_cell(const double* R, const double* f, int n, const CellOutputs& out = {}) noexcept {
    if (f) {
        return solve_cell(R, f, n, out, [](const NormalisedCell& cell, FaceSums& sums, bool moments) {
            return moments ? convex_cell_face_sums<true>(cell, sums) : convex_cell_face_sums<false>(cell, sums);
        });
    }
    NormalisedCell cell;
    FaceSums sums;
    int bad_row = -1;
    Status status = normalise_cell(R, nullptr, n, cell, bad_row, /*merge_rows=*/false);
    // A cell whose farthest plane is 16x its nearest may hold a slab that normalise_cell
    // would compute in an aligned frame (its width is at least twice the nearest offset;
    // align_thin_slab acts below 1/slab_alignment_aspect of the farthest): clip's path.
    if (status == Status::bounded) {
        double lo = cell.offset[0], hi = cell.offset[0];
        for (int a = 1; a < cell.n_active; ++a) lo = std::min(lo, cell.offset[a]), hi = std::max(hi, cell.offset[a]);
        if (!(2.0 * lo * slab_alignment_aspect >= hi)) return clip_cell(R, nullptr, n, out);
    }
    if (status == Status::bounded) {
        const bool moments = out.wants_moments();
        const detail::Settled how = moments ? detail::convex_cell_settle<true>(cell, sums)
                                            : detail::convex_cell_settle<false>(cell, sums);
        // The cells it does not settle take the other engines' whole path, normalisation
        // included (merged rows, thin-slab alignment), so their outputs are those engines'.
        if (how == detail::Settled::to_clip) return clip_cell(R, nullptr, n, out);
        if (how == detail::Settled::to_lasserre) return lasserre_cell(R, nullptr, n, out);
    }
    CellSummary summary = write_cell_outputs(R, cell, sums, status, out);
    summary.bad_row = bad_row;
    return summary;
}

}  // namespace vorotrack
