// vorotrack — the fast exact engine: incremental plane clipping of a convex polytope.
//
// Same geometry as the Lasserre engine (lasserre.hpp), only the rounding differs.  The
// cell starts as a box and is cut by each row in turn, in index order (so that the lower
// index of a duplicated plane owns the face, as in SPEC §3.2); face areas and first
// moments come from one pass over the edges at the end, the volume from the pyramids of
// SPEC (E5).  Cost ~ n * (vertex count) ~ n^2 instead of Lasserre's n^3; no allocation,
// about 33 KB of scratch on the stack.
//
// Representation (after geogram's VBW::ConvexCell, with voro++'s stored coordinates):
// every vertex is a triangle of three plane indices in the dual of the polytope, kept
// counter-clockwise seen from outside (det of the three outward normals > 0), with
// adj[v][i] = the vertex at the other end of the edge *opposite* plane[v][i] (the edge on
// the other two planes, along which one leaves plane[v][i]).  A degenerate vertex (four
// or more planes through one point) is simply several triangles at the same point,
// joined by zero-length edges, so no case needs variable vertex degrees.
//
// A cut removes the vertices more than clip_snap_tolerance outside the plane; each edge
// from a removed vertex to a kept one gets a new vertex (interpolated along the edge, or a
// copy of the kept vertex when that one lies on the plane).  The new vertices are linked
// into the new face's cycle through their shared planes.  A cut is accepted only when the
// removed region is a topological disk (every plane on its boundary met exactly twice;
// one cycle); anything else cannot happen in exact arithmetic.  Rows parallel within
// `tolerance` follow Lasserre's plane-level rule (SPEC §3.2) rather than vertex
// distances, and faces that only touch the cell (mean width <= `tolerance`) get exactly
// zero area, as Lasserre's collapsed faces (SPEC §3.3).
//
// Fallbacks (each rare; none occurs on bounded tied-f cells of normal shape):
//   - the cell reaches the tight initial box: built again in the large box;
//   - then, to lasserre_face_sums (the reference, which decides these cases): the cell
//     reaches the large box too (unbounded, or huge); a cut removes every vertex or
//     leaves them all within clip_flat_tolerance of its plane (empty or flat P: only
//     possible with general f); a row antiparallel to an earlier face within `tolerance`
//     in angle and offset (flat P); no face passes is_face (empty as Lasserre counts
//     it); a cut whose removed region is not a disk (rounding on near-degenerate
//     vertices); storage overflow (cannot happen by Euler's formula, checked anyway).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "cell.hpp"
#include "lasserre.hpp"
#include "tolerance.hpp"

namespace vorotrack {
namespace detail {

// The initial boxes (clip_box, clip_box_retry) and the engine's three tolerances
// (clip_snap_tolerance, clip_flat_tolerance, clip_near_tolerance) are in tolerance.hpp,
// each with why it has its value.

inline constexpr int clip_box_planes = 6;
inline constexpr int clip_max_planes = max_rows + clip_box_planes;
// Alive vertices <= 2F - 4 for F planes (Euler, the dual is a triangulated sphere); a
// cut adds at most one vertex per plane before freeing the removed ones.
inline constexpr int clip_max_vertices = 3 * clip_max_planes;

struct ClipPolytope {
    int n_rows = 0;      // planes 0..n_rows-1 are cell rows, n_rows..n_rows+5 the box
    double box = clip_box;
    int used = 0;        // slots 0..used-1 have been used (alive or on the free list)
    int n_free = 0;      // free slots below `used`: free_slot[0..n_free-1]
    int cut_id = 0;      // stamps the per-plane scratch of the current cut
    // Uninitialised on purpose: only the first `used` slots are ever read.
    double x[clip_max_vertices], y[clip_max_vertices], z[clip_max_vertices];
    double d[clip_max_vertices];  // signed distance to the plane being cut (scratch)
    int plane[clip_max_vertices][3];  // plane[v][0] < 0: dead slot
    int adj[clip_max_vertices][3];
    int removed[clip_max_vertices];   // scratch: vertices outside the current plane
    int boundary[3 * clip_max_vertices];  // scratch: 4 v + i for each edge leaving it
    int free_slot[clip_max_vertices];
    int stamp[clip_max_planes];       // per plane: cut_id of the last cut that saw it
    int pend_v[clip_max_planes];      // per plane: new vertex waiting for its partner
    int pend_s[clip_max_planes];      //            and the slot of the shared edge
    int tag[clip_max_planes];         //            and how many new vertices met q

    static int next(int s) noexcept { return s == 2 ? 0 : s + 1; }

    // Branch-free: the slot is data-dependent and would be mispredicted half the time.
    static int slot_of(const int* pl, int p) noexcept { return (pl[1] == p) + 2 * (pl[2] == p); }

    bool alive(int v) const noexcept { return plane[v][0] >= 0; }

    // The box [-B, B]^3: vertex index = ix + 2 iy + 4 iz (1 = + side).
    void init_box(int n, double half_width) noexcept {
        n_rows = n;
        box = half_width;
        used = 8;
        n_free = 0;
        cut_id = 0;
        for (int p = 0; p < n + clip_box_planes; ++p) stamp[p] = tag[p] = 0;
        for (int v = 0; v < 8; ++v) {
            const int ix = v & 1, iy = (v >> 1) & 1, iz = (v >> 2) & 1;
            x[v] = ix ? box : -box;
            y[v] = iy ? box : -box;
            z[v] = iz ? box : -box;
            const int X = n + (ix ? 0 : 1), Y = n + (iy ? 2 : 3), Z = n + (iz ? 4 : 5);
            // Outward normals (sx e_x, sy e_y, sz e_z): det = sx sy sz, so swap Y and Z
            // when it is negative to keep every triangle counter-clockwise.
            if ((ix ^ iy ^ iz) == 1) {  // odd number of + signs: sx sy sz > 0
                plane[v][0] = X, plane[v][1] = Y, plane[v][2] = Z;
                adj[v][0] = v ^ 1, adj[v][1] = v ^ 2, adj[v][2] = v ^ 4;
            } else {
                plane[v][0] = X, plane[v][1] = Z, plane[v][2] = Y;
                adj[v][0] = v ^ 1, adj[v][1] = v ^ 4, adj[v][2] = v ^ 2;
            }
        }
    }

    // New vertex u meets plane q along the new face; the shared edge is u's slot s.  It is
    // linked to the other new vertex on q (on a disk there are exactly two).  Branch-free,
    // since first and second visits alternate at random: a first visit leaves a
    // placeholder (u itself) that the partner overwrites.  Returns the visit count, kept
    // in tag[q] = 4 cut_id + count (older tags are smaller).
    int link(int q, int u, int s) noexcept {
        const int base = 4 * cut_id;
        const bool seen = tag[q] > base;
        const int count = seen ? tag[q] - base + 1 : 1;
        const int u2 = seen ? pend_v[q] : u;
        const int s2 = seen ? pend_s[q] : s;
        adj[u][s] = u2;
        adj[u2][s2] = u;
        tag[q] = base + count;
        pend_v[q] = u;
        pend_s[q] = s;
        return count;
    }

    enum class Pair { none, skip, fallback };

    // SPEC §3.2 for the new row p against the earlier rows q of the vertices within
    // clip_near_tolerance of plane p (q < p: rows are cut in index order).
    Pair dependent_rows(const NormalisedCell& cell, int p) noexcept {
        const double* np = cell.normal[p];
        ++cut_id;
        for (int v = 0; v < used; ++v) {
            if (!(std::fabs(d[v]) <= clip_near_tolerance)) continue;  // also skips dead slots
            for (int s = 0; s < 3; ++s) {
                const int q = plane[v][s];
                if (q >= n_rows || stamp[q] == cut_id) continue;
                stamp[q] = cut_id;
                const double* nq = cell.normal[q];
                const double cx = nq[1] * np[2] - nq[2] * np[1];
                const double cy = nq[2] * np[0] - nq[0] * np[2];
                const double cz = nq[0] * np[1] - nq[1] * np[0];
                if (cx * cx + cy * cy + cz * cz > tolerance * tolerance) continue;
                const bool parallel = nq[0] * np[0] + nq[1] * np[1] + nq[2] * np[2] > 0.0;
                const double gap = parallel ? cell.offset[q] - cell.offset[p] : cell.offset[q] + cell.offset[p];
                if (parallel) {
                    // Duplicate (the lower index q owns the face) or p the outer plane:
                    // face p is empty and p changes nothing.  p the inner plane: Lasserre
                    // drops face q, and the ordinary cut removes it (all of its vertices lie
                    // outside p, unless p and q cross on it: then the exact remnant stays).
                    if (gap <= tolerance) return Pair::skip;
                    continue;
                }
                if (gap <= tolerance) return Pair::fallback;  // flat or empty P
            }
        }
        return Pair::none;
    }

    // Cut by row p: {x : normal . x <= offset}.  false = give the cell to Lasserre.
    bool cut(const NormalisedCell& cell, int p) noexcept {
        const double* nrm = cell.normal[p];
        const double nx = nrm[0], ny = nrm[1], nz = nrm[2], h = cell.offset[p];
        // Dead slots hold NaN coordinates: they fail every comparison, and minsd-style
        // minima (x < m ? x : m) skip them.
        int n_removed = 0;
        double d_min = 0.0, near = clip_near_tolerance;
        for (int v = 0; v < used; ++v) {
            const double dv = nx * x[v] + ny * y[v] + nz * z[v] - h;
            d[v] = dv;
            removed[n_removed] = v;
            n_removed += dv > clip_snap_tolerance;  // outside beyond the tolerance: removed
            d_min = dv < d_min ? dv : d_min;
            const double a = std::fabs(dv);
            near = a < near ? a : near;
        }
        if (n_removed == 0) return true;            // plane misses the cell or only touches it
        if (!(d_min < -clip_flat_tolerance)) return false;  // empty or flat: Lasserre decides
        const bool any_near = near < clip_near_tolerance;
        if (any_near) {
            const Pair pair = dependent_rows(cell, p);
            if (pair == Pair::skip) return true;
            if (pair == Pair::fallback) return false;
        }

        // The edges leaving the removed region, collected without branching on the
        // neighbours (which are kept or removed at random).
        int n_new = 0;
        for (int c = 0; c < n_removed; ++c) {
            const int v = removed[c];
            for (int i = 0; i < 3; ++i) {
                boundary[n_new] = 4 * v + i;
                n_new += !(d[adj[v][i]] > clip_snap_tolerance);
            }
        }
        if (n_new < 3) return false;  // a cut face has three vertices at least (cannot happen)
        if (n_new > n_free + (clip_max_vertices - used)) return false;  // storage (cannot happen)

        // New vertex e goes to a free slot (taken from the top of the stack) or a fresh one.
        auto slot_for = [&](int e) { return e < n_free ? free_slot[n_free - 1 - e] : used + (e - n_free); };
        ++cut_id;
        int n_pairs = 0;
        bool pinched = false;  // a plane met more than twice: not a disk
        const int first_new = slot_for(0);
        for (int e = 0; e < n_new; ++e) {
            const int v = boundary[e] >> 2, i = boundary[e] & 3;
            const int w = adj[v][i];
            const int u = slot_for(e);
            const double dw = d[w];
            // w on the plane: the edge is cut at w itself (t = 0 copies w exactly, which
            // makes faces that only touch the cell collapse to exactly zero area).
            const double t = dw >= -clip_snap_tolerance ? 0.0 : dw / (dw - d[v]);  // dw < 0 < d[v]
            x[u] = x[w] + t * (x[v] - x[w]);
            y[u] = y[w] + t * (y[v] - y[w]);
            z[u] = z[w] + t * (z[v] - z[w]);
            // u is v with plane i replaced by p: same orientation, since both planes are
            // the one left when walking the edge from v (or u) towards w.
            const int s1 = next(i), s2 = next(s1);
            const int q1 = plane[v][s1], q2 = plane[v][s2];
            plane[u][i] = p, plane[u][s1] = q1, plane[u][s2] = q2;
            adj[u][i] = w;
            int* aw = adj[w];
            aw[(aw[1] == v) + 2 * (aw[2] == v)] = u;
            // Edge (p, q1) is opposite q2, edge (p, q2) opposite q1.
            const int c1 = link(q1, u, s2), c2 = link(q2, u, s1);
            n_pairs += (c1 == 2) + (c2 == 2);
            pinched |= (c1 > 2) | (c2 > 2);
        }
        // On a plane whose normal is an axis (a slab aligned by align_thin_slab, a lattice
        // face) an interpolated vertex gets the offset itself as that coordinate, not its
        // rounding (copies of vertices on the plane stay exact copies).
        const int axis = std::fabs(nx) == 1.0 ? 0 : std::fabs(ny) == 1.0 ? 1 : std::fabs(nz) == 1.0 ? 2 : -1;
        if (axis >= 0) {
            double* coordinate = axis == 0 ? x : axis == 1 ? y : z;
            const double value = h * nrm[axis];  // n_axis = +-1
            for (int e = 0; e < n_new; ++e) {
                const int v = boundary[e] >> 2, i = boundary[e] & 3;
                if (d[adj[v][i]] < -clip_snap_tolerance) coordinate[slot_for(e)] = value;
            }
        }
        if (n_new <= n_free) {
            n_free -= n_new;
        } else {
            used += n_new - n_free;
            n_free = 0;
        }
        // A disk: every boundary plane paired (2 n_new incidences, n_new pairs) and the
        // new face one single cycle through all new vertices.
        if (pinched || n_pairs != n_new) return false;
        if (any_near) {
            // Rounding can break the disk only when vertices lie this close to the plane:
            // otherwise their signs are those of the exact polytope, whose cut is a disk.
            int count = 0, u = first_new;
            do {
                u = adj[u][next(slot_of(plane[u], p))];
                ++count;
            } while (u != first_new && count <= n_new);
            if (count != n_new || u != first_new) return false;
        }

        const double nan = std::numeric_limits<double>::quiet_NaN();
        for (int c = 0; c < n_removed; ++c) {
            const int v = removed[c];
            x[v] = y[v] = z[v] = nan;
            plane[v][0] = -1;
            free_slot[n_free++] = v;
        }
        return true;
    }

    bool build(const NormalisedCell& cell, double half_width) noexcept {
        init_box(cell.n_active, half_width);
        for (int p = 0; p < cell.n_active; ++p)
            if (!cut(cell, p)) return false;
        return true;
    }

    // Face areas and first moments, volume from the pyramids, SPEC (E5).  false = give
    // the cell to Lasserre.  One pass over the directed edges instead of a walk per face:
    // the edge from v along face p = plane[v][s] goes to adj[v][next(s)] (counter-clockwise
    // seen from outside), and with c = h n the foot of plane p, the triangle (c, a, b) has
    // twice the signed area n . ((a - c) x (b - c)) = n . (a x b), since n . (c x e) = 0.
    // So A = (1/2) sum n . (a x b) and the integral of x over the face is
    // sum of (triangle area) (c + a + b) / 3 = (A / 3) c + (1/6) sum n . (a x b) (a + b).
    template <bool WithMoments>
    bool face_sums(const NormalisedCell& cell, FaceSums& sums) noexcept {
        const int n = n_rows;
        for (int p = 0; p < n; ++p) {
            sums.area[p] = 0.0;
            sums.moment[p][0] = sums.moment[p][1] = sums.moment[p][2] = 0.0;
        }
        double max_r2 = 0.0;  // largest vertex distance from the input origin, squared
        for (int v = 0; v < used; ++v) {
            if (!alive(v)) continue;
            const double ax = x[v], ay = y[v], az = z[v];
            if constexpr (WithMoments) {  // filled with the moments, as Lasserre does
                const double vx = ax + cell.shift[0], vy = ay + cell.shift[1], vz = az + cell.shift[2];
                const double r2 = vx * vx + vy * vy + vz * vz;
                max_r2 = r2 > max_r2 ? r2 : max_r2;
            }
            for (int s = 0; s < 3; ++s) {
                const int p = plane[v][s];
                if (p >= n) return false;  // a box face: unbounded or beyond the box
                const int w = adj[v][next(s)];
                const double bx = x[w], by = y[w], bz = z[w];
                const double* nrm = cell.normal[p];
                const double t2 = nrm[0] * (ay * bz - az * by) + nrm[1] * (az * bx - ax * bz) +
                                  nrm[2] * (ax * by - ay * bx);
                sums.area[p] += t2;
                if constexpr (WithMoments) {
                    sums.moment[p][0] += t2 * (ax + bx);
                    sums.moment[p][1] += t2 * (ay + by);
                    sums.moment[p][2] += t2 * (az + bz);
                }
            }
        }
        sums.max_vertex_norm2 = max_r2;
        double volume = 0.0;
        bool any_face = false, slivers = false;
        const double candidate = tolerance * clip_perimeter_per_box * box;
        for (int p = 0; p < n; ++p) {
            const double area = 0.5 * sums.area[p];
            sums.area[p] = area;
            if (area < -candidate) return false;  // inverted face: broken polytope
            if (area <= candidate) slivers = true;
            volume += cell.offset[p] * area;
            any_face |= is_face(area);
            if constexpr (WithMoments) {
                const double* nrm = cell.normal[p];
                const double ch = cell.offset[p] * area / 3.0;
                for (int l = 0; l < 3; ++l) sums.moment[p][l] = ch * nrm[l] + sums.moment[p][l] / 6.0;
            }
        }
        if (slivers) {
            volume -= remove_slivers(cell, sums, candidate);
            any_face = false;
            for (int p = 0; p < n; ++p) any_face |= is_face(sums.area[p]);
        }
        sums.volume = volume / 3.0;  // SPEC (E5)
        return any_face;  // none (is_face): empty as Lasserre counts it, which decides
    }

    // Faces of mean width 2A / perimeter at most `tolerance` only touch the cell (along an
    // edge or at a vertex; Lasserre's collapsed face, SPEC §3.3): zero area and moment.
    // Returns the removed part of 3 V.  Rare: only faces of area <= `candidate` are tested.
    double remove_slivers(const NormalisedCell& cell, FaceSums& sums, double candidate) noexcept {
        double perimeter[clip_max_planes];
        for (int p = 0; p < n_rows; ++p) perimeter[p] = 0.0;
        for (int v = 0; v < used; ++v) {
            if (!alive(v)) continue;
            for (int s = 0; s < 3; ++s) {
                const int p = plane[v][s];
                if (!(sums.area[p] <= candidate) || sums.area[p] == 0.0) continue;
                const int w = adj[v][next(s)];
                const double ex = x[w] - x[v], ey = y[w] - y[v], ez = z[w] - z[v];
                perimeter[p] += std::sqrt(ex * ex + ey * ey + ez * ez);
            }
        }
        double removed_volume = 0.0;
        for (int p = 0; p < n_rows; ++p) {
            const double area = sums.area[p];
            if (!(area <= candidate) || !(2.0 * area <= tolerance * perimeter[p])) continue;
            removed_volume += cell.offset[p] * area;
            sums.area[p] = 0.0;
            sums.moment[p][0] = sums.moment[p][1] = sums.moment[p][2] = 0.0;
        }
        return removed_volume;
    }
};

}  // namespace detail

// Face areas, first moments and volume of a normalised cell, as lasserre_face_sums.
// Returns bounded, unbounded or empty.  WithMoments = false skips the first moments.
template <bool WithMoments>
Status clip_face_sums(const NormalisedCell& cell, FaceSums& sums) noexcept {
    detail::ClipPolytope poly;
    if (poly.build(cell, detail::clip_box) && poly.face_sums<WithMoments>(cell, sums)) return Status::bounded;
    // Reached the tight box (or a rare hard case): once more in the large box.
    if (poly.build(cell, detail::clip_box_retry) && poly.face_sums<WithMoments>(cell, sums))
        return Status::bounded;
    return lasserre_face_sums<WithMoments>(cell, sums);  // the rare hard cases (see top)
}

// The clip engine, one plane at a time, for callers that choose rows while clipping
// (cell_search.hpp): start with a box, clip a plane, ask for the farthest vertex, finish
// with V, faces and G.  A plane that removes nothing (it misses the polytope or only
// touches it, within clip_snap_tolerance) is not kept, so only rows that cut reach the
// cell; a kept row whose face later vanishes stays (area 0).  The box is in absolute
// units, centred on the origin; rows are normalised by L = half_width / clip_box_retry, so
// the box is the engine's large box.  Same geometry and tolerances as clip_cell.
// A clipping session's frame for cells within half_width of the centre, shared by
// ClipSession and ConvexSession: the length L = 2^E (a power of two, as normalise_cell's, so
// write_cell_outputs maps back exactly; the box, clip_box_retry L >= half_width, is at most
// twice what was asked for) into `cell` with no rows yet.  False (L = 1) for a half-width
// beyond the double range, which the reference path takes.
inline bool start_session_frame(double half_width, NormalisedCell& cell, double& length) noexcept {
    const int E = detail::pow2_exponent_above(half_width / detail::clip_box_retry);
    const bool in_range = E >= -1000 && E <= 1000;
    cell.n_input = cell.n_active = 0;
    cell.scale_exp = in_range ? E : 0;
    cell.rotated = cell.has_slab = false;
    for (int l = 0; l < 3; ++l) cell.shift[l] = 0.0;
    length = in_range ? detail::pow2(E) : 1.0;
    return in_range;
}

// |r| of a session's row, computed alike by the sessions and their callers (the same
// rounding: a caller's plane distance f / |r| is the session's).
inline double row_norm(const double r[3]) noexcept { return std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]); }

class ClipSession {
public:
    // empty: the plane leaves out every vertex, so the cell is empty (any further rows too);
    // failed: the engine cannot settle this cut.
    enum class Clip { cut, missed, empty, failed };

    void start(double half_width) noexcept {
        const bool in_range = start_session_frame(half_width, cell_, length_);
        poly_.init_box(max_rows, detail::clip_box_retry);  // box planes after every possible row
        rho2_ = 3.0 * detail::clip_box_retry * detail::clip_box_retry;
        far_ = -1;  // every box corner is farthest
        failed_ = !in_range;  // a half-width beyond the double range: the reference path
    }

    // Clip by {r . x <= f} (|r| > 0, finite).  After a failure the session only finishes
    // with the reference engine.
    Clip clip(const double r[3], double f) noexcept { return clip(r, f, row_norm(r)); }
    // The same with norm = row_norm(r), which the caller has at hand.
    Clip clip(const double r[3], double f, double norm) noexcept {
        if (failed_) return Clip::failed;
        const int p = cell_.n_active;
        if (p >= max_rows) return fail();
        if (!(norm > 0.0) || !std::isfinite(norm) || !std::isfinite(f)) return fail();
        for (int l = 0; l < 3; ++l) cell_.normal[p][l] = r[l] / norm;
        cell_.offset[p] = f / (norm * length_);
        const int used_before = poly_.used, stamp_before = poly_.cut_id;
        if (!poly_.cut(cell_, p)) {
            // A cut that removes everything returns before changing the polytope, with the
            // signed distances of its vertices in poly_.d.
            bool all_out = true;
            for (int v = 0; v < poly_.used && all_out; ++v)
                all_out = !poly_.alive(v) || poly_.d[v] > detail::clip_snap_tolerance;
            fail();
            return all_out ? Clip::empty : Clip::failed;
        }
        // Kept only if it removed a vertex.  A plane with no vertex beyond the snap band
        // returns before the cut stamps anything (cut_id unchanged); otherwise a removed
        // vertex is dead afterwards, while a plane that duplicates an earlier row leaves
        // every vertex alive (removed slots are freed only at the end of a cut, so none is
        // reused by it).  New vertices lie on old edges, so the farthest vertex changes only
        // if it was removed.
        if (poly_.cut_id == stamp_before) return Clip::missed;
        const int far = far_;
        bool removed_far = far >= 0 && !poly_.alive(far);
        bool removed = removed_far;
        for (int v = 0; v < used_before && !removed; ++v)
            removed = poly_.d[v] > detail::clip_snap_tolerance && !poly_.alive(v);
        if (!removed) return Clip::missed;
        if (removed_far || far < 0) refresh_farthest();
        for (int l = 0; l < 3; ++l) R_[3 * p + l] = r[l];
        f_[p] = f;
        cell_.index[p] = p;
        cell_.row_norm[p] = norm;
        cell_.row_exp[p] = 0;
        cell_.n_active = cell_.n_input = p + 1;
        return Clip::cut;
    }

    // Largest distance of a vertex from the origin (absolute units; a box corner before
    // the cell is closed).  Every plane farther than this misses the polytope.
    double farthest_vertex() const noexcept { return std::sqrt(rho2_) * length_; }
    // Does a vertex still lie on the box (the rows do not close the cell within it)?
    bool touches_box() const noexcept {
        for (int v = 0; v < poly_.used; ++v) {
            if (!poly_.alive(v)) continue;
            const int* pl = poly_.plane[v];
            if (pl[0] >= max_rows || pl[1] >= max_rows || pl[2] >= max_rows) return true;
        }
        return false;
    }
    bool failed() const noexcept { return failed_; }
    int n_rows() const noexcept { return cell_.n_active; }
    const double* rows() const noexcept { return R_; }     // kept rows, n_rows x 3, as given
    const double* offsets() const noexcept { return f_; }  // their f

    // V and what `out` asks for (indexed by kept row), with max_vertex_distance always
    // filled.  From the polytope itself when it is
    // closed by the rows and the origin is strictly inside; otherwise (box reached, a failed
    // cut, the origin on or outside a face, a degenerate case) clip_cell on the kept rows,
    // which hands what it cannot settle to Lasserre.
    CellSummary finish(const CellOutputs& out) noexcept;

private:
    Clip fail() noexcept {
        failed_ = true;
        return Clip::failed;
    }

    void refresh_farthest() noexcept {
        double rho2 = -1.0;
        for (int v = 0; v < poly_.used; ++v) {
            if (!poly_.alive(v)) continue;
            const double r2 = poly_.x[v] * poly_.x[v] + poly_.y[v] * poly_.y[v] + poly_.z[v] * poly_.z[v];
            if (r2 > rho2) {
                rho2 = r2;
                far_ = v;
            }
        }
        rho2_ = rho2;
    }

    NormalisedCell cell_;
    detail::ClipPolytope poly_;
    FaceSums sums_;
    double R_[3 * max_rows];
    double f_[max_rows];
    double centroid_[3 * max_rows];
    double length_ = 1.0;
    double rho2_ = 0.0;
    int far_ = -1;  // the farthest vertex's slot (-1: not yet known)
    bool failed_ = false;
};

// Volume (and, if `out` asks for them, face areas, centroids and gradients) of the cell
// {x : R x <= f}; f = nullptr means tied f_k = |r_k|^2.  R is n x 3, row-major.  Exactly
// as lasserre_cell (normalise, move a general-f origin inside, write the outputs), with
// this engine.
inline CellSummary clip_cell(const double* R, const double* f, int n,
                             const CellOutputs& out = {}) noexcept {
    return solve_cell(R, f, n, out, [](const NormalisedCell& cell, FaceSums& sums, bool moments) {
        return moments ? clip_face_sums<true>(cell, sums) : clip_face_sums<false>(cell, sums);
    });
}

inline CellSummary ClipSession::finish(const CellOutputs& out) noexcept {
    const int n = cell_.n_active;
    bool direct = !failed_ && n >= 4 && !touches_box();
    for (int a = 0; a < n && direct; ++a) direct = cell_.offset[a] > tolerance;  // origin strictly inside
    if (direct) {
        poly_.n_rows = n;  // the box planes sit after every row (start), so they count as box faces
        const bool ok = out.wants_moments() ? poly_.face_sums<true>(cell_, sums_) : poly_.face_sums<false>(cell_, sums_);
        poly_.n_rows = max_rows;
        if (ok) {
            CellSummary summary = write_cell_outputs(R_, cell_, sums_, Status::bounded, out);
            summary.max_vertex_distance = farthest_vertex();
            return summary;
        }
    }
    // The farthest vertex comes with the moments: ask for them (the caller's search needs it).
    CellOutputs o = out;
    if (!o.wants_moments()) o.face_centroids = centroid_;
    return clip_cell(R_, f_, n, o);
}

}  // namespace vorotrack

namespace vorotrack {

// ---------------------------------------------------------------------------------------
// The heap path: the cell {x : R x <= f} of any number of rows (a cell with more faces than
// max_rows, which sizes the engines' fixed storage).  The box [-half_width, half_width]^3
// is kept as convex polygons, each row clips every polygon and closes the cut with a new
// one (its intersection points in angular order around the row's normal); the volume from
// the pyramids of SPEC (E5), faces, centroids and gradients (SPEC E20, E21) from the
// polygons.  Vertices within heap_clip_snap of a plane (relative to the box) are on it.
// Slower than the clip engine (every polygon tested per row) and without its degenerate-case
// rules, so only cells beyond the fast path's capacity take it; tests compare it to voro++.
struct HeapCellOutputs {
    std::vector<double> area, centroid, gradient, gradient_R, gradient_f;
};

inline CellSummary heap_clip_cell(const double* R, const double* f, int n, double half_width, const CellOutputs& out) {
    using P3 = std::array<double, 3>;
    struct Face {
        int row;  // < 0: a face of the box
        std::vector<P3> v;
    };
    const double B = half_width;
    const double eps = heap_clip_snap * B;
    std::vector<Face> faces;
    // The box, each face counter-clockwise seen from outside.
    const int quad[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
    P3 corner[8];
    for (int c = 0; c < 8; ++c) corner[c] = {c & 1 ? B : -B, c & 2 ? B : -B, c & 4 ? B : -B};
    for (int q = 0; q < 6; ++q) faces.push_back(Face{-1 - q, {corner[quad[q][0]], corner[quad[q][1]], corner[quad[q][2]], corner[quad[q][3]]}});
    std::vector<double> norm(static_cast<size_t>(n));
    std::vector<P3> cap, kept;
    std::vector<double> d;
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        const double nr = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        norm[static_cast<size_t>(k)] = nr;
        if (!(nr > 0.0)) continue;
        const P3 u = {r[0] / nr, r[1] / nr, r[2] / nr};
        const double h = f[k] / nr;
        cap.clear();
        size_t w = 0;
        for (size_t q = 0; q < faces.size(); ++q) {
            Face& F = faces[q];
            const size_t m = F.v.size();
            d.resize(m);
            bool any_out = false;
            for (size_t a = 0; a < m; ++a) {
                d[a] = u[0] * F.v[a][0] + u[1] * F.v[a][1] + u[2] * F.v[a][2] - h;
                any_out |= d[a] > eps;
            }
            if (any_out) {
                kept.clear();
                for (size_t a = 0; a < m; ++a) {
                    const size_t b = (a + 1) % m;
                    const bool in_a = d[a] <= eps;
                    if (in_a) kept.push_back(F.v[a]);
                    if (in_a && d[a] >= -eps) cap.push_back(F.v[a]);
                    if ((d[a] < -eps && d[b] > eps) || (d[b] < -eps && d[a] > eps)) {
                        const double t = d[a] / (d[a] - d[b]);
                        const P3 p = {F.v[a][0] + t * (F.v[b][0] - F.v[a][0]), F.v[a][1] + t * (F.v[b][1] - F.v[a][1]),
                                      F.v[a][2] + t * (F.v[b][2] - F.v[a][2])};
                        kept.push_back(p);
                        cap.push_back(p);
                    }
                }
                F.v.swap(kept);
            }
            if (F.v.size() >= 3) {
                if (w != q) faces[w] = std::move(F);
                ++w;
            }
        }
        faces.resize(w);
        if (faces.empty()) break;
        if (cap.size() < 3) continue;
        // The cap: the cut points in angular order around u (a frame e1, e2 in its plane).
        const P3 a0 = std::fabs(u[0]) < frame_axis_switch ? P3{1.0, 0.0, 0.0} : P3{0.0, 1.0, 0.0};
        P3 e1 = {u[1] * a0[2] - u[2] * a0[1], u[2] * a0[0] - u[0] * a0[2], u[0] * a0[1] - u[1] * a0[0]};
        const double l1 = std::sqrt(e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]);
        for (double& c : e1) c /= l1;
        const P3 e2 = {u[1] * e1[2] - u[2] * e1[1], u[2] * e1[0] - u[0] * e1[2], u[0] * e1[1] - u[1] * e1[0]};
        P3 mid = {0.0, 0.0, 0.0};
        for (const P3& p : cap)
            for (int l = 0; l < 3; ++l) mid[l] += p[l] / static_cast<double>(cap.size());
        auto angle = [&](const P3& p) {
            const double x = (p[0] - mid[0]) * e1[0] + (p[1] - mid[1]) * e1[1] + (p[2] - mid[2]) * e1[2];
            const double y = (p[0] - mid[0]) * e2[0] + (p[1] - mid[1]) * e2[1] + (p[2] - mid[2]) * e2[2];
            return std::atan2(y, x);
        };
        std::sort(cap.begin(), cap.end(), [&](const P3& p, const P3& q) { return angle(p) < angle(q); });
        Face F{k, {}};
        for (const P3& p : cap) {
            if (!F.v.empty()) {
                const P3& b = F.v.back();
                if (std::fabs(p[0] - b[0]) <= eps && std::fabs(p[1] - b[1]) <= eps && std::fabs(p[2] - b[2]) <= eps) continue;
            }
            F.v.push_back(p);
        }
        while (F.v.size() > 1) {
            const P3& p = F.v.front();
            const P3& b = F.v.back();
            if (!(std::fabs(p[0] - b[0]) <= eps && std::fabs(p[1] - b[1]) <= eps && std::fabs(p[2] - b[2]) <= eps)) break;
            F.v.pop_back();
        }
        if (F.v.size() >= 3) faces.push_back(std::move(F));  // e1 x e2 = u: counter-clockwise from outside
    }
    CellSummary summary;
    for (int k = 0; k < n; ++k) out.zero_row(k);
    if (faces.empty()) {
        summary.status = Status::empty;
        return summary;
    }
    double volume = 0.0, rho2 = 0.0, scale = 0.0;
    for (int k = 0; k < n; ++k)
        if (norm[static_cast<size_t>(k)] > 0.0) scale = std::max(scale, std::fabs(f[k]) / norm[static_cast<size_t>(k)]);
    for (const Face& F : faces) {
        // Area vector and first moment by a fan of triangles from the first vertex.
        double A[3] = {0.0, 0.0, 0.0}, M[3] = {0.0, 0.0, 0.0};
        const P3& o = F.v[0];
        for (size_t a = 1; a + 1 < F.v.size(); ++a) {
            const P3& p = F.v[a];
            const P3& q = F.v[a + 1];
            const double x[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]}, y[3] = {q[0] - o[0], q[1] - o[1], q[2] - o[2]};
            const double c[3] = {0.5 * (x[1] * y[2] - x[2] * y[1]), 0.5 * (x[2] * y[0] - x[0] * y[2]), 0.5 * (x[0] * y[1] - x[1] * y[0])};
            const double t = std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
            for (int l = 0; l < 3; ++l) {
                A[l] += c[l];
                M[l] += t * (o[l] + p[l] + q[l]) / 3.0;
            }
        }
        for (const P3& p : F.v) rho2 = std::max(rho2, p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
        const double area = std::sqrt(A[0] * A[0] + A[1] * A[1] + A[2] * A[2]);
        volume += (A[0] * o[0] + A[1] * o[1] + A[2] * o[2]) / 3.0;  // SPEC (E5)
        if (F.row < 0) {
            if (area > face_area_tolerance * scale * scale) summary.status = Status::unbounded;
            continue;
        }
        if (!(area > face_area_tolerance * scale * scale)) continue;
        const int k = F.row;
        const double nr = norm[static_cast<size_t>(k)];
        ++summary.n_faces;
        if (out.face_areas) out.face_areas[k] = area;
        if (out.gradient_f) out.gradient_f[k] = area / nr;  // SPEC (E21)
        for (int l = 0; l < 3; ++l) {
            const double gR = -M[l] / nr;  // SPEC (E21)
            if (out.face_centroids) out.face_centroids[3 * k + l] = M[l] / area;
            if (out.gradient_R) out.gradient_R[3 * k + l] = gR;
            if (out.gradient) out.gradient[3 * k + l] = gR + 2.0 * (area / nr) * R[3 * k + l];  // SPEC (E20)
        }
    }
    if (summary.status == Status::unbounded) {
        summary.volume = std::numeric_limits<double>::infinity();
        summary.max_vertex_distance = std::numeric_limits<double>::infinity();
        summary.n_faces = 0;
        return summary;
    }
    summary.status = Status::bounded;
    summary.volume = volume;
    summary.max_vertex_distance = std::sqrt(rho2);
    return summary;
}

}  // namespace vorotrack
