// vorotrack — our own neighbour source: a cell list in fractional coordinates of the box
// (or of the points' bounding box in an open system) that visits every periodic image, so
// a small box yields several images of the same particle (and images of the particle
// itself) as distinct neighbours (j, image).  An external list (LAMMPS's) plugs into the
// cell search the same way: any source of Neighbor records in a distance range.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "domain.hpp"

namespace vorotrack {

// Slack of the bin-skipping bounds of a query, in bin widths: far above the rounding of a
// fractional coordinate (~1e-16), far below a bin.
inline constexpr double query_slack = 1e-9;
// The grid has at most this many bins per particle (plus grid_min_bins): more bins would
// mostly be empty and cost memory and empty visits.
inline constexpr double grid_bins_per_particle = 4.0;
inline constexpr double grid_min_bins = 64.0;
// Bins per axis at most (keeps bin indices and memory small).
inline constexpr int grid_max_bins_per_axis = 1024;
// An open system's bounding box is at least this fraction of its largest extent thick on
// every axis (flat point sets still get a proper grid).
inline constexpr double grid_min_thickness = 1e-6;
// Offsets per axis the per-centre tables of a query hold (2 M + 1 <= this); wider queries
// take query_wide, which skips nothing.
inline constexpr int query_table = 64;
// Bin offsets per axis of a query at most (a radius of this many bins reaches any image a
// double can index).
inline constexpr double query_max_offset = 1.0e6;

struct Neighbor {
    Neighbor() noexcept {}  // uninitialised: the grid makes room for a range of records at once
    int64_t j;
    int32_t image[3];
    double d[3];   // x_j + H image - x_i
    double dist2;  // |d|^2
    double a_j;    // radius of j, read with its position (0 when the grid has no radii)
};

class NeighborGrid {
public:
    // Bins of width >= bin_width (fewer when the grid would have more than ~4 bins per
    // particle).  Positions must be prepared (wrapped) already.
    // `radius` (optional) fills Neighbor::a_j.
    NeighborGrid(const double* x, int64_t n, const ParticleDomain& dom, double bin_width,
                 const double* radius = nullptr)
        : x_(x), n_(n) {
        if (dom.has_box) {
            for (int l = 0; l < 3; ++l) lo_[l] = dom.lo[l];
            for (int k = 0; k < 9; ++k) H_[k] = dom.H[k];
            for (int a = 0; a < 3; ++a) periodic_[a] = dom.periodic[a];
        } else {
            // Open system: the bounding box of the points, orthorhombic, not periodic.
            double lo[3], hi[3];
            bounding_box(x, n, lo, hi);
            double ext = 0.0;
            for (int l = 0; l < 3; ++l) ext = std::max(ext, hi[l] - lo[l]);
            if (!(ext > 0.0)) ext = 1.0;
            for (int k = 0; k < 9; ++k) H_[k] = 0.0;
            for (int l = 0; l < 3; ++l) {
                lo_[l] = lo[l];
                H_[4 * l] = std::max(hi[l] - lo[l], grid_min_thickness * ext);
                periodic_[l] = false;
            }
        }
        upper_triangular_inverse(H_, Hi_);
        orthogonal_ = H_[1] == 0.0 && H_[2] == 0.0 && H_[5] == 0.0;
        // Heights of the cell between opposite faces: 1 / |row a of H^-1|.
        for (int a = 0; a < 3; ++a) {
            const double g2 = Hi_[3 * a] * Hi_[3 * a] + Hi_[3 * a + 1] * Hi_[3 * a + 1] + Hi_[3 * a + 2] * Hi_[3 * a + 2];
            height_[a] = 1.0 / std::sqrt(g2);
        }
        const double want = bin_width > 0.0 && std::isfinite(bin_width) ? bin_width : height_[0];
        const double cap = grid_bins_per_particle * static_cast<double>(n) + grid_min_bins;
        for (int a = 0; a < 3; ++a)
            nb_[a] = static_cast<int>(
                std::max(1.0, std::min(std::floor(height_[a] / want), static_cast<double>(grid_max_bins_per_axis))));
        while (static_cast<double>(nb_[0]) * nb_[1] * nb_[2] > cap) {
            int a = 0;
            if (nb_[1] > nb_[a]) a = 1;
            if (nb_[2] > nb_[a]) a = 2;
            nb_[a] = std::max(1, nb_[a] / 2);
        }
        for (int a = 0; a < 3; ++a) width_[a] = height_[a] / nb_[a];
        const int64_t bins = static_cast<int64_t>(nb_[0]) * nb_[1] * nb_[2];
        bin_of_.resize(static_cast<size_t>(3 * n));
        start_.assign(static_cast<size_t>(bins + 1), 0);
        std::vector<int64_t> flat(static_cast<size_t>(n));
        for (int64_t i = 0; i < n; ++i) {
            const double* xi = x + 3 * i;
            const double u[3] = {xi[0] - lo_[0], xi[1] - lo_[1], xi[2] - lo_[2]};
            int b[3];
            for (int a = 0; a < 3; ++a) {
                const double s = Hi_[3 * a] * u[0] + Hi_[3 * a + 1] * u[1] + Hi_[3 * a + 2] * u[2];
                b[a] = static_cast<int>(std::floor(s * nb_[a]));
                b[a] = std::min(std::max(b[a], 0), nb_[a] - 1);
                bin_of_[static_cast<size_t>(3 * i + a)] = b[a];
            }
            flat[static_cast<size_t>(i)] = (static_cast<int64_t>(b[2]) * nb_[1] + b[1]) * nb_[0] + b[0];
            ++start_[static_cast<size_t>(flat[static_cast<size_t>(i)] + 1)];
        }
        for (int64_t b = 0; b < bins; ++b) start_[static_cast<size_t>(b + 1)] += start_[static_cast<size_t>(b)];
        items_.resize(static_cast<size_t>(n));
        std::vector<int64_t> fill(start_.begin(), start_.end() - 1);
        for (int64_t i = 0; i < n; ++i) items_[static_cast<size_t>(fill[static_cast<size_t>(flat[static_cast<size_t>(i)])]++)] = i;
        // The positions in bin order, so that a query reads contiguous memory.
        // With the radii: a candidate's radius is read with its position, not from the
        // caller's array in input order (a cache miss per candidate).
        xs_.resize(static_cast<size_t>(4 * n));
        rank_.resize(static_cast<size_t>(n));
        for (int64_t q = 0; q < n; ++q) {
            const int64_t i = items_[static_cast<size_t>(q)];
            rank_[static_cast<size_t>(i)] = q;
            for (int l = 0; l < 3; ++l) xs_[static_cast<size_t>(4 * q + l)] = x[3 * i + l];
            xs_[static_cast<size_t>(4 * q + 3)] = radius ? radius[i] : 0.0;
        }
    }

    bool periodic(int a) const noexcept { return periodic_[a]; }

    // Position of particle i in the bin order (neighbouring particles have close ranks).
    int64_t rank(int64_t i) const noexcept { return rank_[static_cast<size_t>(i)]; }

    // Mean distance between particles: the cube root of the volume per particle (of the box,
    // or of the points' bounding box in an open system).
    double spacing() const noexcept {
        return std::cbrt(H_[0] * H_[4] * H_[8] / static_cast<double>(n_ > 0 ? n_ : 1));
    }

    // Every neighbour (j, image) != (i, 0) with inner < |d| <= radius (inner < 0: from 0),
    // appended to `out` (unsorted).
    void query(int64_t i, double radius, std::vector<Neighbor>& out, double inner = -1.0) const {
        const double* xi = x_ + 3 * i;
        const double r2 = radius * radius;
        const double inner2 = inner < 0.0 ? -1.0 : inner * inner;
        int M[3];
        for (int a = 0; a < 3; ++a) {
            const double m = std::ceil(radius / width_[a]);
            M[a] = static_cast<int>(std::min(m, query_max_offset));
            if (!periodic_[a]) M[a] = std::min(M[a], nb_[a]);
        }
        const int* bi = &bin_of_[static_cast<size_t>(3 * i)];
        // Per axis and bin offset m: the bin, its image, and the range of the distance across
        // that axis's planes from x_i to the bin's slab (from x_i's fractional coordinate,
        // widened by a slack far above its rounding, so that no point is lost between the
        // shells of a search).  Bins wholly outside (inner, radius] are skipped; in a
        // triclinic box the axes are not orthogonal, so only the largest lower bound counts
        // and no bin is skipped as too near.
        const double u[3] = {xi[0] - lo_[0], xi[1] - lo_[1], xi[2] - lo_[2]};
        constexpr int table = query_table;
        if (2 * M[0] + 1 > table || 2 * M[1] + 1 > table || 2 * M[2] + 1 > table) {
            query_wide(i, radius, out, inner);
            return;
        }
        int tb[3][table], im[3][table], count[3];
        double lo2[3][table], hi2[3][table];
        for (int a = 0; a < 3; ++a) {
            const double si = Hi_[3 * a] * u[0] + Hi_[3 * a + 1] * u[1] + Hi_[3 * a + 2] * u[2];
            const double slack = query_slack * width_[a];
            count[a] = 0;
            for (int m = -M[a]; m <= M[a]; ++m) {
                int t, img;
                if (!wrap(bi[a] + m, a, t, img)) continue;
                const double b0 = static_cast<double>(bi[a] + m) / nb_[a], b1 = static_cast<double>(bi[a] + m + 1) / nb_[a];
                const double lo = std::max(0.0, std::max(b0 - si, si - b1) * height_[a] - slack);
                const double hi = std::max(std::fabs(b0 - si), std::fabs(b1 - si)) * height_[a] + slack;
                const int c = count[a]++;
                tb[a][c] = t;
                im[a][c] = img;
                lo2[a][c] = lo * lo;
                hi2[a][c] = hi * hi;
            }
        }
        const bool skip_near = orthogonal_ && inner2 >= 0.0;
        for (int cz = 0; cz < count[2]; ++cz) {
            if (lo2[2][cz] > r2) continue;
            for (int cy = 0; cy < count[1]; ++cy) {
                const double lyz = orthogonal_ ? lo2[2][cz] + lo2[1][cy] : std::max(lo2[2][cz], lo2[1][cy]);
                if (lyz > r2) continue;
                const double hyz = hi2[2][cz] + hi2[1][cy];
                const int iy = im[1][cy], iz = im[2][cz];
                const int64_t row = (static_cast<int64_t>(tb[2][cz]) * nb_[1] + tb[1][cy]) * nb_[0];
                // The bins of a row that pass are visited as runs: consecutive bins of one
                // image hold consecutive points (bins are stored x fastest), so a run is one
                // loop over points, not a visit per bin (bins hold about one point each).
                int run_x = -1, run_image = 0;  // the run's next bin along x, and its image
                int64_t q0 = 0, q1 = 0;
                for (int cx = 0; cx < count[0]; ++cx) {
                    const double low2 = orthogonal_ ? lyz + lo2[0][cx] : std::max(lyz, lo2[0][cx]);
                    if (low2 > r2 || (skip_near && hyz + hi2[0][cx] <= inner2)) {
                        run_x = -1;
                        continue;
                    }
                    const int tx = tb[0][cx], ix = im[0][cx];
                    const int64_t b = row + tx;
                    if (tx != run_x || ix != run_image) {
                        if (q1 > q0) visit_points(i, xi, q0, q1, run_image, iy, iz, r2, inner2, out);
                        q0 = start_[static_cast<size_t>(b)];
                        run_image = ix;
                    }
                    q1 = start_[static_cast<size_t>(b + 1)];
                    run_x = tx + 1;
                }
                if (q1 > q0) visit_points(i, xi, q0, q1, run_image, iy, iz, r2, inner2, out);
            }
        }
    }

    // The order of candidates: by distance, ties by (j, image), the same on every run and
    // thread count.
    static bool closer(const Neighbor& a, const Neighbor& b) noexcept {
        if (a.dist2 != b.dist2) return a.dist2 < b.dist2;
        if (a.j != b.j) return a.j < b.j;
        for (int l = 0; l < 3; ++l)
            if (a.image[l] != b.image[l]) return a.image[l] < b.image[l];
        return false;
    }
    static void sort_by_distance(Neighbor* begin, Neighbor* end) { std::sort(begin, end, closer); }

private:
    // The points of bin (tx, ty, tz) seen in image (ix, iy, iz) with inner2 < |d|^2 <= r2.
    void visit_bin(int64_t i, const double* xi, int tx, int ty, int tz, int ix, int iy, int iz, double r2,
                   double inner2, std::vector<Neighbor>& out) const {
        const int64_t b = (static_cast<int64_t>(tz) * nb_[1] + ty) * nb_[0] + tx;
        visit_points(i, xi, start_[static_cast<size_t>(b)], start_[static_cast<size_t>(b + 1)], ix, iy, iz, r2, inner2,
                     out);
    }

    // The points q0 .. q1-1 (bin order) seen in image (ix, iy, iz) with inner2 < |d|^2 <= r2.
    void visit_points(int64_t i, const double* xi, int64_t q0, int64_t q1, int ix, int iy, int iz, double r2,
                      double inner2, std::vector<Neighbor>& out) const {
        const double shift[3] = {H_[0] * ix + H_[1] * iy + H_[2] * iz, H_[4] * iy + H_[5] * iz, H_[8] * iz};
        // i itself (image 0) is at its own rank in the bin order.
        const int64_t self = ix == 0 && iy == 0 && iz == 0 ? rank_[static_cast<size_t>(i)] : -1;
        // Written in place into room made for every point of the range (a record built aside
        // and copied in is read back before its stores retire: a stall per candidate).
        size_t k = out.size();
        out.resize(k + static_cast<size_t>(q1 - q0));  // uninitialised records (Neighbor's constructor)
        Neighbor* o = out.data();
        for (int64_t q = q0; q < q1; ++q) {
            const double* xj = &xs_[static_cast<size_t>(4 * q)];
            // (x_j + H image) - x_i, in that order: what a code that shifts its ghosts computes
            const double d0 = xj[0] + shift[0] - xi[0], d1 = xj[1] + shift[1] - xi[1], d2 = xj[2] + shift[2] - xi[2];
            const double dist2 = d0 * d0 + d1 * d1 + d2 * d2;
            Neighbor& nb = o[k];
            nb.j = items_[static_cast<size_t>(q)];
            nb.image[0] = ix;
            nb.image[1] = iy;
            nb.image[2] = iz;
            nb.d[0] = d0;
            nb.d[1] = d1;
            nb.d[2] = d2;
            nb.dist2 = dist2;
            nb.a_j = xj[3];
            k += (dist2 <= r2) & (dist2 > inner2) & (q != self);
        }
        out.resize(k);
    }

    // A query wider than the tables: every bin of the range, no skipping.
    void query_wide(int64_t i, double radius, std::vector<Neighbor>& out, double inner) const {
        const double* xi = x_ + 3 * i;
        const double r2 = radius * radius, inner2 = inner < 0.0 ? -1.0 : inner * inner;
        int M[3];
        for (int a = 0; a < 3; ++a) {
            M[a] = static_cast<int>(std::min(std::ceil(radius / width_[a]), query_max_offset));
            if (!periodic_[a]) M[a] = std::min(M[a], nb_[a]);
        }
        const int* bi = &bin_of_[static_cast<size_t>(3 * i)];
        for (int mz = -M[2]; mz <= M[2]; ++mz) {
            int tz, iz;
            if (!wrap(bi[2] + mz, 2, tz, iz)) continue;
            for (int my = -M[1]; my <= M[1]; ++my) {
                int ty, iy;
                if (!wrap(bi[1] + my, 1, ty, iy)) continue;
                for (int mx = -M[0]; mx <= M[0]; ++mx) {
                    int tx, ix;
                    if (wrap(bi[0] + mx, 0, tx, ix)) visit_bin(i, xi, tx, ty, tz, ix, iy, iz, r2, inner2, out);
                }
            }
        }
    }

    // Bin t along axis a: the bin inside the grid and the image it belongs to.
    bool wrap(int t, int a, int& bin, int& image) const noexcept {
        if (t >= 0 && t < nb_[a]) {
            bin = t;
            image = 0;
            return true;
        }
        if (!periodic_[a]) return false;
        const int n = nb_[a];
        image = t >= 0 ? t / n : -((-t + n - 1) / n);
        bin = t - image * n;
        return true;
    }

    const double* x_;
    int64_t n_;
    double lo_[3];
    double H_[9];
    double Hi_[9];
    bool periodic_[3];
    bool orthogonal_ = true;
    double height_[3];
    double width_[3];
    int nb_[3];
    std::vector<int> bin_of_;
    std::vector<int64_t> start_;
    std::vector<int64_t> items_;
    std::vector<int64_t> rank_;
    std::vector<double> xs_;  // x, y, z, radius of each particle, in bin order
};


}  // namespace vorotrack
