// vorotrack — the fast exact engine: incremental plane clipping of a convex polytope.
//
// Same geometry as the Lasserre engine (lasserre.hpp), only the rounding differs.  The
// cell starts as a box and is cut by each row in turn; the face areas and first moments
// come from one walk around every face at the end, and the volume from the pyramids of
// SPEC (E5).  Cost ~ n * (vertex count) instead of Lasserre's n^3.
//
// Representation (after geogram's VBW::ConvexCell, with voro++'s stored coordinates):
// every vertex is a triangle of three plane indices in the dual of the polytope, kept
// counter-clockwise seen from outside (det of the three outward normals > 0), with
// adj[v][i] = the vertex at the other end of the edge *opposite* plane[v][i] (the edge on
// the other two planes, along which one leaves plane[v][i]).  A degenerate vertex (four
// or more planes through one point) is simply several triangles at the same point,
// joined by zero-length edges, so no case needs variable vertex degrees.
//
// A cut removes the vertices more than `tolerance` outside the plane; each edge from a
// removed vertex to a kept one gets a new vertex (interpolated, or snapped onto the kept
// vertex when that one lies on the plane within `tolerance`).  The new vertices are linked
// into the new face's cycle by their shared planes.  The cut is accepted only when the
// removed region is a topological disk (each plane on its boundary exactly twice, one
// cycle); anything else cannot happen in exact arithmetic and sends the cell to Lasserre.
//
// Fallbacks to lasserre_face_sums (the reference, which decides these cases exactly):
//   - the final cell still touches the initial box (unbounded, or larger than the box);
//   - a cut removes every vertex, or leaves them all within clip_flat_tolerance of the
//     plane (empty or flat P: only possible with general f);
//   - no face of area > tolerance^2 is left (empty, as Lasserre counts it);
//   - a cut whose removed region is not a disk (rounding noise on near-degenerate
//     vertices), a broken face cycle, or storage overflow (cannot happen by Euler's
//     formula, checked anyway).
// Costs: none of these occur on bounded cells with tied f unless the cell is huge.
#pragma once

#include <cmath>
#include <limits>

#include "cell.hpp"
#include "lasserre.hpp"
#include "tolerance.hpp"

namespace vorotrack {
namespace detail {

// Half-width of the initial box in normalised units (every plane is within distance 1 of
// the origin).  Bounded cells reaching beyond it need near-parallel planes and go to
// Lasserre; a larger box would cost accuracy, since vertices cut from its long edges
// carry rounding of order u * clip_box.
inline constexpr double clip_box = 16.0;

// A cut that leaves every kept vertex within this distance of its plane has made the cell
// flat or empty.  Lasserre calls such a cell empty when two rows are antiparallel within
// `tolerance` in angle and offset; the slab they leave is then up to ~ tolerance * (cell
// diameter <= 2 sqrt(3) clip_box) thick.  This threshold sits far above that, so every
// such cell goes to Lasserre and both engines give the same status; no usable cell is
// this thin.
inline constexpr double clip_flat_tolerance = 1e-6;

// A convex polygon inside the box [-B, B]^3 has perimeter <= pi * 2 sqrt(3) B < 11 B.
// Faces below tolerance * this bound in area are candidates for the sliver test below.
inline constexpr double clip_perimeter_bound = 11.0 * clip_box;

inline constexpr int clip_box_planes = 6;
inline constexpr int clip_max_planes = max_rows + clip_box_planes;
// Alive vertices <= 2F - 4 for F planes (Euler, the dual is a triangulated sphere); a
// cut adds at most one vertex per plane before freeing the removed ones.
inline constexpr int clip_max_vertices = 3 * clip_max_planes;

struct ClipPolytope {
    int n_rows = 0;      // planes 0..n_rows-1 are cell rows, n_rows..n_rows+5 the box
    int used = 0;        // slots 0..used-1 have been used (alive or on the free list)
    int free_head = -1;  // free list threaded through adj[v][0]
    int cut_id = 0;      // stamps the per-plane scratch of the current cut
    // Uninitialised on purpose: only the first `used` slots are ever read.
    double x[clip_max_vertices], y[clip_max_vertices], z[clip_max_vertices];
    double d[clip_max_vertices];  // signed distance to the plane being cut (scratch)
    int plane[clip_max_vertices][3];  // plane[v][0] < 0: dead slot
    int adj[clip_max_vertices][3];
    int removed[clip_max_vertices];   // scratch: vertices outside the current plane
    int stamp[clip_max_planes];       // per plane: cut_id of the last cut that saw it
    int pend_v[clip_max_planes];      // per plane: new vertex waiting for its partner
    int pend_s[clip_max_planes];      //            and the slot of the shared edge

    static int next(int s) noexcept { return s == 2 ? 0 : s + 1; }

    static int slot_of(const int* pl, int p) noexcept { return pl[0] == p ? 0 : pl[1] == p ? 1 : 2; }

    bool alive(int v) const noexcept { return plane[v][0] >= 0; }

    // The box [-B, B]^3: vertex index = ix + 2 iy + 4 iz (1 = + side).
    void init_box(int n) noexcept {
        n_rows = n;
        used = 8;
        free_head = -1;
        cut_id = 0;
        for (int p = 0; p < n + clip_box_planes; ++p) stamp[p] = 0;
        for (int v = 0; v < 8; ++v) {
            const int ix = v & 1, iy = (v >> 1) & 1, iz = (v >> 2) & 1;
            x[v] = ix ? clip_box : -clip_box;
            y[v] = iy ? clip_box : -clip_box;
            z[v] = iz ? clip_box : -clip_box;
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

    int allocate() noexcept {
        if (free_head >= 0) {
            const int v = free_head;
            free_head = adj[v][0];
            return v;
        }
        return used < clip_max_vertices ? used++ : -1;
    }

    // New vertex u meets plane q along the new face; the shared edge is u's slot s.
    // The other new vertex on q (there are exactly two when the cut is a disk) is linked.
    bool link(int q, int u, int s) noexcept {
        if (stamp[q] != cut_id) {
            stamp[q] = cut_id;
            pend_v[q] = u;
            pend_s[q] = s;
            return true;
        }
        const int u2 = pend_v[q];
        if (u2 < 0) return false;  // q on the cut boundary a third time: not a disk
        adj[u][s] = u2;
        adj[u2][pend_s[q]] = u;
        pend_v[q] = -1;
        return true;
    }

    // Cut by plane p: {x : nrm . x <= h}.  false = give the cell to Lasserre.
    bool cut(int p, const double* nrm, double h) noexcept {
        const double nx = nrm[0], ny = nrm[1], nz = nrm[2];
        // Dead slots hold NaN coordinates, so they fail both comparisons.
        int n_removed = 0, n_deep = 0;
        for (int v = 0; v < used; ++v) {
            const double dv = nx * x[v] + ny * y[v] + nz * z[v] - h;
            d[v] = dv;
            removed[n_removed] = v;
            n_removed += dv > tolerance;  // outside beyond the tolerance: removed
            n_deep += dv < -clip_flat_tolerance;
        }
        if (n_removed == 0) return true;  // plane misses the cell or only touches it
        if (n_deep == 0) return false;    // empty or flat: Lasserre decides

        ++cut_id;
        int n_new = 0, n_pairs = 0, first_new = -1;
        for (int c = 0; c < n_removed; ++c) {
            const int v = removed[c];
            for (int i = 0; i < 3; ++i) {
                const int w = adj[v][i];
                if (d[w] > tolerance) continue;  // edge inside the removed region
                const int u = allocate();
                if (u < 0) return false;
                const double dw = d[w];
                if (dw >= -tolerance) {
                    // w lies on the plane: the edge is cut at w itself.  Copying w exactly
                    // makes faces that only touch the cell collapse to exactly zero area.
                    x[u] = x[w], y[u] = y[w], z[u] = z[w];
                } else {
                    const double t = dw / (dw - d[v]);  // in (0, 1): dw < 0 < d[v]
                    x[u] = x[w] + t * (x[v] - x[w]);
                    y[u] = y[w] + t * (y[v] - y[w]);
                    z[u] = z[w] + t * (z[v] - z[w]);
                }
                // u is v with plane i replaced by p: same orientation, since both planes
                // are the one left when walking the edge from v (or u) towards w.
                const int s1 = next(i), s2 = next(s1);
                const int q1 = plane[v][s1], q2 = plane[v][s2];
                plane[u][i] = p, plane[u][s1] = q1, plane[u][s2] = q2;
                adj[u][i] = w;
                int* aw = adj[w];
                if (aw[0] == v) aw[0] = u;
                else if (aw[1] == v) aw[1] = u;
                else aw[2] = u;
                // Edge (p, q1) is opposite q2, edge (p, q2) opposite q1.
                if (stamp[q1] == cut_id) ++n_pairs;
                if (!link(q1, u, s2)) return false;
                if (stamp[q2] == cut_id) ++n_pairs;
                if (!link(q2, u, s1)) return false;
                if (first_new < 0) first_new = u;
                ++n_new;
            }
        }
        // A disk: every boundary plane paired (2 n_new incidences, n_new pairs) and the
        // new face one single cycle through all new vertices.
        if (n_pairs != n_new) return false;
        int count = 0, u = first_new;
        do {
            u = adj[u][next(slot_of(plane[u], p))];
            ++count;
        } while (u != first_new && count <= n_new);
        if (count != n_new || u != first_new) return false;

        const double nan = std::numeric_limits<double>::quiet_NaN();
        for (int c = 0; c < n_removed; ++c) {
            const int v = removed[c];
            x[v] = y[v] = z[v] = nan;
            plane[v][0] = -1;
            adj[v][0] = free_head;
            free_head = v;
        }
        return true;
    }

    bool build(const NormalisedCell& cell) noexcept {
        init_box(cell.n_active);
        for (int p = 0; p < cell.n_active; ++p)
            if (!cut(p, cell.normal[p], cell.offset[p])) return false;
        return true;
    }

    // Walk every face once: area and first moment by a fan of triangles from its first
    // vertex, volume from the pyramids, SPEC (E5).  false = give the cell to Lasserre.
    template <bool WithMoments>
    bool face_sums(const NormalisedCell& cell, FaceSums& sums) noexcept {
        const int n = n_rows;
        cut_id += 1;  // stamp = cut_id marks a walked face
        double volume = 0.0;
        bool any_face = false;
        for (int v = 0; v < used; ++v) {
            if (!alive(v)) continue;
            for (int s = 0; s < 3; ++s) {
                const int p = plane[v][s];
                if (stamp[p] == cut_id) continue;
                stamp[p] = cut_id;
                if (p >= n) return false;  // a box face: unbounded or beyond the box
                const double* nrm = cell.normal[p];
                const double x0 = x[v], y0 = y[v], z0 = z[v];
                int a = adj[v][next(s)];
                int b = adj[a][next(slot_of(plane[a], p))];
                double area2 = 0.0, mx = 0.0, my = 0.0, mz = 0.0;
                int steps = 0;
                while (b != v) {
                    if (++steps > used) return false;  // broken cycle
                    const double ax = x[a] - x0, ay = y[a] - y0, az = z[a] - z0;
                    const double bx = x[b] - x0, by = y[b] - y0, bz = z[b] - z0;
                    // Twice the triangle area, signed along the outward normal.
                    const double t2 = nrm[0] * (ay * bz - az * by) + nrm[1] * (az * bx - ax * bz) +
                                      nrm[2] * (ax * by - ay * bx);
                    area2 += t2;
                    if constexpr (WithMoments) {
                        // Triangle area times 3 x its centroid, relative to x0.
                        mx += t2 * (ax + bx);
                        my += t2 * (ay + by);
                        mz += t2 * (az + bz);
                    }
                    a = b;
                    b = adj[a][next(slot_of(plane[a], p))];
                }
                double area = 0.5 * area2;
                if (area <= tolerance * clip_perimeter_bound) {
                    // Sliver test: mean width 2A / perimeter at most `tolerance` is a face
                    // that only touches the cell (Lasserre's collapsed face, SPEC §3.3).
                    if (area < -tolerance * clip_perimeter_bound) return false;  // inverted
                    if (2.0 * area <= tolerance * face_perimeter(v, p)) continue;
                }
                sums.area[p] = area;
                volume += cell.offset[p] * area;
                if (area > tolerance * tolerance) any_face = true;
                if constexpr (WithMoments) {
                    // integral of x = A x0 + sum (t2 / 2) (a + b) / 3.
                    sums.moment[p][0] = area * x0 + mx / 6.0;
                    sums.moment[p][1] = area * y0 + my / 6.0;
                    sums.moment[p][2] = area * z0 + mz / 6.0;
                }
            }
        }
        sums.volume = volume / 3.0;  // SPEC (E5)
        return any_face;
    }

    double face_perimeter(int v, int p) const noexcept {
        double perimeter = 0.0;
        int a = v, steps = 0;
        do {
            const int b = adj[a][next(slot_of(plane[a], p))];
            const double ex = x[b] - x[a], ey = y[b] - y[a], ez = z[b] - z[a];
            perimeter += std::sqrt(ex * ex + ey * ey + ez * ez);
            a = b;
        } while (a != v && ++steps <= used);
        return perimeter;
    }
};

}  // namespace detail

// Face areas, first moments and volume of a normalised cell, as lasserre_face_sums.
// Returns bounded, unbounded or empty.  WithMoments = false skips the first moments.
template <bool WithMoments>
Status clip_face_sums(const NormalisedCell& cell, FaceSums& sums) noexcept {
    detail::ClipPolytope poly;
    for (int a = 0; a < cell.n_active; ++a) {
        sums.area[a] = 0.0;
        sums.moment[a][0] = sums.moment[a][1] = sums.moment[a][2] = 0.0;
    }
    if (poly.build(cell) && poly.face_sums<WithMoments>(cell, sums)) return Status::bounded;
    return lasserre_face_sums<WithMoments>(cell, sums);  // the rare hard cases (see top)
}

// Volume (and, if `out` asks for them, face areas, centroids and gradients) of the cell
// {x : R x <= f}; f = nullptr means tied f_k = |r_k|^2.  R is n x 3, row-major.
inline CellSummary clip_cell(const double* R, const double* f, int n,
                             const CellOutputs& out = {}) noexcept {
    NormalisedCell cell;
    FaceSums sums;
    int bad_row = -1;
    Status status = normalise_cell(R, f, n, cell, bad_row);
    if (status == Status::bounded)
        status = out.wants_moments() ? clip_face_sums<true>(cell, sums)
                                     : clip_face_sums<false>(cell, sums);
    CellSummary summary = write_cell_outputs(R, cell, sums, status, out);
    summary.bad_row = bad_row;
    return summary;
}

}  // namespace vorotrack
