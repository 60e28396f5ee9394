// vorotrack — per-particle cells from positions and radii: a periodic or open
// (triclinic) box, plane and cylinder walls, a neighbour search with every periodic image,
// the rows of each particle's cell (bisectors or radical planes, SPEC §7), the exact cell
// (any engine of engine.hpp), and the chain rule from the cell gradient to dV_i/dx_j and
// dV_i/da_j (SPEC E43, E44, E44a, E47, E48).
//
// Coordinates of a cell are centred on its particle i.  A neighbour is a pair (j, image):
// particle j shifted by the lattice vector H * image, so every periodic image within the
// search radius is a distinct neighbour (a small box can hold several images of the same
// j, and images of i itself).
//
// Completeness (cutoff mode).  A cell built from all neighbours closer than D is the true
// Voronoi / power cell when its largest vertex distance rho satisfies the security test:
// the plane of a neighbour at |d| >= D lies at distance (|d|^2 + a_i^2 - a_j^2) / (2 |d|) >=
// (D^2 + a_i^2 - a_max^2) / (2 D) from x_i (D / 2 for bisectors), so it cannot cut the
// ball of radius rho that holds the cell when that bound is >= rho, i.e. when
//     D >= D_need(rho) = rho + sqrt(rho^2 + a_max^2 - a_i^2)     (2 rho for bisectors).
// Each particle starts from its `initial_neighbors` nearest candidates and computes the
// cell; every untested candidate closer than D_need (and wall closer than rho) is then
// tested against the cell's vertices: a plane that cuts it (or passes within a margin of a
// vertex) becomes a row, the others are settled for good (a plane that holds the cell
// holds every smaller one); repeat until no plane is added (select_cutoff).  The cell is
// certified when the search radius reaches D_need; otherwise it is reported incomplete
// (needed_radius = D_need), or with `grow` the search radius is enlarged and the particle
// done again.
//
// Rows, their tie rule, keys and Jacobians come from the one row policy of
// particle_rows.hpp (the LAMMPS fix uses the same one).
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <thread>
#include <vector>

#include "cell.hpp"
#include "engine.hpp"
#include "domain.hpp"
#include "particle_rows.hpp"

namespace vorotrack {

// The axis-aligned bounding box of n points (all zero for n = 0).
inline void bounding_box(const double* x, int64_t n, double lo[3], double hi[3]) noexcept {
    for (int l = 0; l < 3; ++l) lo[l] = hi[l] = 0.0;
    for (int64_t i = 0; i < n; ++i)
        for (int l = 0; l < 3; ++l) {
            const double v = x[3 * i + l];
            if (i == 0 || v < lo[l]) lo[l] = v;
            if (i == 0 || v > hi[l]) hi[l] = v;
        }
}


// ---------------------------------------------------------------------------------------
// Domain: box and walls.

// A plane wall {x : normal . x <= offset} in absolute coordinates, |normal| = 1 (the
// normal points out of the domain).  `id` is reported for its faces (negative).
struct PlaneWallSpec {
    double normal[3];
    double offset;
    int id;
};

// A cylindrical wall of radius `radius` around the axis through `point` with unit
// direction `axis`; particles inside.  Its row is the tangent plane at the closest point
// (SPEC E44a).
struct CylinderWallSpec {
    double point[3];
    double axis[3];
    double radius;
    int id;
};


// x = lo + H s with H upper triangular, columns a = (lx, 0, 0), b = (xy, ly, 0),
// c = (xz, yz, lz) (LAMMPS's tilt factors); s in [0, 1)^3 inside the box.
struct ParticleDomain {
    bool has_box = false;
    double lo[3] = {0.0, 0.0, 0.0};
    double H[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};  // row-major
    bool periodic[3] = {false, false, false};
    std::vector<PlaneWallSpec> planes;        // user plane walls
    std::vector<CylinderWallSpec> cylinders;  // user cylinder walls

    bool any_periodic() const noexcept { return has_box && (periodic[0] || periodic[1] || periodic[2]); }
    double volume() const noexcept { return H[0] * H[4] * H[8]; }
};

inline void upper_triangular_inverse(const double H[9], double Hi[9]) noexcept {
    // H = [[a, b, c], [0, d, e], [0, 0, f]]
    const double a = H[0], b = H[1], c = H[2], d = H[4], e = H[5], f = H[8];
    Hi[0] = 1.0 / a;
    Hi[1] = -b / (a * d);
    Hi[2] = (b * e - c * d) / (a * d * f);
    Hi[3] = 0.0;
    Hi[4] = 1.0 / d;
    Hi[5] = -e / (d * f);
    Hi[6] = 0.0;
    Hi[7] = 0.0;
    Hi[8] = 1.0 / f;
}

// The face walls of the non-periodic axes of the box: for axis a the plane s_a = 0 (normal
// -g_a / |g_a|) and s_a = 1 (normal g_a / |g_a|), with g_a row a of H^-1.
inline std::vector<PlaneWallSpec> box_face_walls(const ParticleDomain& dom) {
    std::vector<PlaneWallSpec> out;
    if (!dom.has_box) return out;
    double Hi[9];
    upper_triangular_inverse(dom.H, Hi);
    for (int a = 0; a < 3; ++a) {
        if (dom.periodic[a]) continue;
        const double g[3] = {Hi[3 * a], Hi[3 * a + 1], Hi[3 * a + 2]};
        const double gn = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        const double n[3] = {g[0] / gn, g[1] / gn, g[2] / gn};
        // Corner of the upper face: lo + column a of H.
        const double up[3] = {dom.lo[0] + dom.H[a], dom.lo[1] + dom.H[3 + a], dom.lo[2] + dom.H[6 + a]};
        PlaneWallSpec lower{{-n[0], -n[1], -n[2]}, -(n[0] * dom.lo[0] + n[1] * dom.lo[1] + n[2] * dom.lo[2]),
                            box_face_id(a, false)};
        PlaneWallSpec upper{{n[0], n[1], n[2]}, n[0] * up[0] + n[1] * up[1] + n[2] * up[2], box_face_id(a, true)};
        out.push_back(lower);
        out.push_back(upper);
    }
    return out;
}

// ---------------------------------------------------------------------------------------
// Input checks.

enum class ParticleError : int32_t {
    none = 0,
    non_finite_position = 1,
    bad_radius = 2,          // negative or non-finite
    outside_box = 3,         // a non-periodic axis: s outside [0, 1]
    outside_wall = 4,        // beyond a plane wall or outside a cylinder
    on_cylinder_axis = 5,    // no unique closest point on the cylinder
    coincident = 6,          // two centres (or a centre and an image of itself) coincide
    too_many_rows = 7,       // more than max_rows planes needed
    bad_box = 8,             // non-finite box, or a box without volume
};

inline const char* particle_error_name(ParticleError e) noexcept {
    switch (e) {
        case ParticleError::none: return "none";
        case ParticleError::non_finite_position: return "non_finite_position";
        case ParticleError::bad_radius: return "bad_radius";
        case ParticleError::outside_box: return "outside_box";
        case ParticleError::outside_wall: return "outside_wall";
        case ParticleError::on_cylinder_axis: return "on_cylinder_axis";
        case ParticleError::coincident: return "coincident";
        case ParticleError::too_many_rows: return "too_many_rows";
        case ParticleError::bad_box: return "bad_box";
    }
    return "unknown";
}

struct ParticleCheck {
    ParticleError error = ParticleError::none;
    int64_t particle = -1;  // the first offending particle
    int wall = 0;           // the wall's id for outside_wall / on_cylinder_axis
    int axis = -1;          // the box axis for outside_box
};

// Distance from x to the axis of a cylinder, and the unit vector from the axis to x.
inline double cylinder_radial(const CylinderWallSpec& c, const double x[3], double n[3]) noexcept {
    double v[3] = {x[0] - c.point[0], x[1] - c.point[1], x[2] - c.point[2]};
    const double along = v[0] * c.axis[0] + v[1] * c.axis[1] + v[2] * c.axis[2];
    for (int l = 0; l < 3; ++l) v[l] -= along * c.axis[l];
    const double rho = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int l = 0; l < 3; ++l) n[l] = rho > 0.0 ? v[l] / rho : 0.0;
    return rho;
}

// Check the input and write the positions wrapped into the box along periodic axes
// (`wrapped`, n x 3).  Particles on a face of a non-periodic axis, on a plane wall or on
// a cylinder are inside (their cell has a face through its centre, SPEC §3.6).
inline ParticleCheck prepare_particles(const double* x, const double* radius, int64_t n,
                                       const ParticleDomain& dom, double* wrapped) noexcept {
    ParticleCheck check;
    auto fail = [&](ParticleError e, int64_t i) {
        check.error = e;
        check.particle = i;
        return check;
    };
    double Hi[9];
    if (dom.has_box) {
        for (int k = 0; k < 9; ++k)
            if (!std::isfinite(dom.H[k])) return fail(ParticleError::bad_box, -1);
        for (int l = 0; l < 3; ++l)
            if (!std::isfinite(dom.lo[l])) return fail(ParticleError::bad_box, -1);
        if (!(dom.H[0] > 0.0 && dom.H[4] > 0.0 && dom.H[8] > 0.0) || dom.H[3] != 0.0 || dom.H[6] != 0.0 ||
            dom.H[7] != 0.0)
            return fail(ParticleError::bad_box, -1);
        upper_triangular_inverse(dom.H, Hi);
    }
    for (int64_t i = 0; i < n; ++i) {
        const double* xi = x + 3 * i;
        if (!std::isfinite(xi[0]) || !std::isfinite(xi[1]) || !std::isfinite(xi[2]))
            return fail(ParticleError::non_finite_position, i);
        if (!std::isfinite(radius[i]) || radius[i] < 0.0) return fail(ParticleError::bad_radius, i);
        double* w = wrapped + 3 * i;
        w[0] = xi[0];
        w[1] = xi[1];
        w[2] = xi[2];
        if (dom.has_box) {
            const double u[3] = {xi[0] - dom.lo[0], xi[1] - dom.lo[1], xi[2] - dom.lo[2]};
            double s[3];
            for (int a = 0; a < 3; ++a) s[a] = Hi[3 * a] * u[0] + Hi[3 * a + 1] * u[1] + Hi[3 * a + 2] * u[2];
            bool moved = false;
            for (int a = 0; a < 3; ++a) {
                if (dom.periodic[a]) {
                    if (s[a] < 0.0 || s[a] >= 1.0) {
                        s[a] -= std::floor(s[a]);
                        if (s[a] >= 1.0) s[a] = 0.0;
                        moved = true;
                    }
                } else if (s[a] < 0.0 || s[a] > 1.0) {
                    check.axis = a;
                    return fail(ParticleError::outside_box, i);
                }
            }
            if (moved)
                for (int r = 0; r < 3; ++r)
                    w[r] = dom.lo[r] + dom.H[3 * r] * s[0] + dom.H[3 * r + 1] * s[1] + dom.H[3 * r + 2] * s[2];
        }
        for (const PlaneWallSpec& p : dom.planes) {
            const double gap = p.offset - (p.normal[0] * w[0] + p.normal[1] * w[1] + p.normal[2] * w[2]);
            if (gap < 0.0) {
                check.wall = p.id;
                return fail(ParticleError::outside_wall, i);
            }
        }
        for (const CylinderWallSpec& c : dom.cylinders) {
            double nh[3];
            const double rho = cylinder_radial(c, w, nh);
            if (rho > c.radius) {
                check.wall = c.id;
                return fail(ParticleError::outside_wall, i);
            }
            if (!(rho > 0.0)) {
                check.wall = c.id;
                return fail(ParticleError::on_cylinder_axis, i);
            }
        }
    }
    return check;
}

// ---------------------------------------------------------------------------------------
// Neighbour search: a cell list in fractional coordinates, visiting every periodic image.

struct Neighbor {
    int64_t j;
    int32_t image[3];
    double d[3];   // x_j + H image - x_i
    double dist2;  // |d|^2
};

class NeighborGrid {
public:
    // Bins of width >= bin_radius / 2 (fewer when the grid would have more than ~4 bins per
    // particle).  Positions must be prepared (wrapped) already.
    NeighborGrid(const double* x, int64_t n, const ParticleDomain& dom, double bin_radius)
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
                H_[4 * l] = std::max(hi[l] - lo[l], 1e-6 * ext);
                periodic_[l] = false;
            }
        }
        upper_triangular_inverse(H_, Hi_);
        // Heights of the cell between opposite faces: 1 / |row a of H^-1|.
        for (int a = 0; a < 3; ++a) {
            const double g2 = Hi_[3 * a] * Hi_[3 * a] + Hi_[3 * a + 1] * Hi_[3 * a + 1] + Hi_[3 * a + 2] * Hi_[3 * a + 2];
            height_[a] = 1.0 / std::sqrt(g2);
        }
        const double want = bin_radius > 0.0 && std::isfinite(bin_radius) ? 0.5 * bin_radius : height_[0];
        const double cap = 4.0 * static_cast<double>(n) + 64.0;
        for (int a = 0; a < 3; ++a)
            nb_[a] = static_cast<int>(std::max(1.0, std::min(std::floor(height_[a] / want), 1024.0)));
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
        xs_.resize(static_cast<size_t>(3 * n));
        rank_.resize(static_cast<size_t>(n));
        for (int64_t q = 0; q < n; ++q) {
            const int64_t i = items_[static_cast<size_t>(q)];
            rank_[static_cast<size_t>(i)] = q;
            for (int l = 0; l < 3; ++l) xs_[static_cast<size_t>(3 * q + l)] = x[3 * i + l];
        }
    }

    bool periodic(int a) const noexcept { return periodic_[a]; }

    // Position of particle i in the bin order (neighbouring particles have close ranks).
    int64_t rank(int64_t i) const noexcept { return rank_[static_cast<size_t>(i)]; }

    // Every neighbour (j, image) != (i, 0) with |d| <= radius, appended to `out` (unsorted).
    void query(int64_t i, double radius, std::vector<Neighbor>& out) const {
        const double* xi = x_ + 3 * i;
        const double r2 = radius * radius;
        int M[3];
        for (int a = 0; a < 3; ++a) {
            const double m = std::ceil(radius / width_[a]);
            M[a] = static_cast<int>(std::min(m, 1.0e6));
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
                    if (!wrap(bi[0] + mx, 0, tx, ix)) continue;
                    const double shift[3] = {H_[0] * ix + H_[1] * iy + H_[2] * iz, H_[4] * iy + H_[5] * iz,
                                             H_[8] * iz};
                    const int64_t b = (static_cast<int64_t>(tz) * nb_[1] + ty) * nb_[0] + tx;
                    for (int64_t q = start_[static_cast<size_t>(b)]; q < start_[static_cast<size_t>(b + 1)]; ++q) {
                        const int64_t j = items_[static_cast<size_t>(q)];
                        if (j == i && ix == 0 && iy == 0 && iz == 0) continue;
                        const double* xj = &xs_[static_cast<size_t>(3 * q)];
                        Neighbor nb;
                        nb.d[0] = xj[0] + shift[0] - xi[0];
                        nb.d[1] = xj[1] + shift[1] - xi[1];
                        nb.d[2] = xj[2] + shift[2] - xi[2];
                        nb.dist2 = nb.d[0] * nb.d[0] + nb.d[1] * nb.d[1] + nb.d[2] * nb.d[2];
                        if (nb.dist2 > r2) continue;
                        nb.j = j;
                        nb.image[0] = ix;
                        nb.image[1] = iy;
                        nb.image[2] = iz;
                        out.push_back(nb);
                    }
                }
            }
        }
    }

private:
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
    double height_[3];
    double width_[3];
    int nb_[3];
    std::vector<int> bin_of_;
    std::vector<int64_t> start_;
    std::vector<int64_t> items_;
    std::vector<int64_t> rank_;
    std::vector<double> xs_;
};

// ---------------------------------------------------------------------------------------
// Rows and the chain rule.

enum class NeighborMode : int { contact = 0, cutoff = 1 };

// What the chain rule needs to know about one row of a particle's cell: a neighbour
// (j, image, d, a_j), a wall, or a row of the virtual cube (never reported).
enum class RowOrigin : int { neighbor = 0, wall = 1, virtual_box = 2 };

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

// One particle's row for neighbour nb, by the row policy (particle_rows.hpp).
inline RowStatus particle_row(const Neighbor& nb, double a_i, double a_j, bool radical, double* r, double& f,
                              RowSource& src) noexcept {
    src.origin = RowOrigin::neighbor;
    src.neighbor = nb.j;
    for (int l = 0; l < 3; ++l) {
        src.image[l] = nb.image[l];
        src.d[l] = nb.d[l];
    }
    src.a_j = a_j;
    const double dd = nb.dist2;
    const double inv = dd > 0.0 ? 1.0 / std::sqrt(dd) : 0.0;
    for (int l = 0; l < 3; ++l) src.normal[l] = nb.d[l] * inv;
    src.wall = nullptr;
    Row row{{0.0, 0.0, 0.0}, 0.0, true};
    const RowStatus status = neighbor_row(nb.d, a_i, a_j, radical, row);
    for (int l = 0; l < 3; ++l) r[l] = row.r[l];
    f = row.f;
    src.tied = row.tied;
    return status;
}

// Per-particle results.
struct ParticleCellSummary {
    double volume = 0.0;
    Status status = Status::empty;
    int n_faces = 0;
    int n_rows = 0;                   // rows of the final cell (neighbours + walls)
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
    int initial_neighbors = 12;   // candidates of the first round (cutoff mode)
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

struct WallCandidate {
    double gap;       // distance of the tangent plane from x_i (>= 0 for prepared input)
    double normal[3];
    const Wall* wall;
};

// Per-thread scratch.
struct ParticleScratch {
    std::vector<Neighbor> cands;
    std::vector<WallCandidate> walls;
    double R[3 * max_rows];
    double f[max_rows];
    RowSource src[max_rows];
    double area[max_rows];
    double centroid[3 * max_rows];
    double gradient[3 * max_rows];
    double gradient_R[3 * max_rows];
    double gradient_f[max_rows];
    struct Entry {
        int64_t j;
        double dx[3];
        double da;
    };
    std::vector<Entry> entries;
    // Row selection (cutoff mode).
    std::vector<int> sel_c, sel_w;
    std::vector<unsigned char> state_c, state_w;
    double plane_n[3 * max_rows];
    double plane_h[max_rows];
    std::vector<double> vertices;
    double virtual_half_width = 0.0;  // > 0: a virtual cube bounds the cell (cutoff mode)
    double vertex_margin = 0.0;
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
// prepared (prepare_particles: checked and wrapped).  a_max is the largest radius.
class ParticleCellBuilder {
public:
    ParticleCellBuilder(const double* x, const double* radius, int64_t n, const ParticleDomain& dom,
                        const ParticleCellOptions& opt)
        : x_(x), radius_(radius), n_(n), dom_(dom), opt_(opt),
          grid_(x, n, dom, bin_radius(radius, n, opt)) {
        // Every wall behind one interface: the box's faces, then the user's planes and cylinders.
        for (const PlaneWallSpec& p : box_face_walls(dom)) walls_.push_back(Wall::plane(p.normal, p.offset, p.id));
        for (const PlaneWallSpec& p : dom.planes) walls_.push_back(Wall::plane(p.normal, p.offset, p.id));
        for (const CylinderWallSpec& c : dom.cylinders) walls_.push_back(Wall::cylinder(c.point, c.axis, c.radius, c.id));
        a_max_ = 0.0;
        for (int64_t i = 0; i < n; ++i) a_max_ = std::max(a_max_, radius[i]);
        all_open_ = !dom.any_periodic();
        // The system's extent: the diagonal of the points' bounding box.
        double lo[3], hi[3];
        bounding_box(x, n, lo, hi);
        extent_ = std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                            (hi[2] - lo[2]) * (hi[2] - lo[2])) + 2.0 * a_max_ + opt.cutoff;
    }

    // Compute one particle into scratch; returns its summary.  Appends faces and
    // derivative entries to `out` when asked for.
    ParticleCellSummary compute(int64_t i, detail::ParticleScratch& sc, detail::ParticleChunkOut* out) const {
        ParticleCellSummary sum;
        const double* xi = x_ + 3 * i;
        const double a_i = radius_[i];
        collect_walls(xi, sc.walls);
        const int n_walls = static_cast<int>(sc.walls.size());
        CellSummary cs;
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
            sort_candidates(sc.cands);
            sum.search_radius = search;
            sc.sel_c.clear();
            sc.sel_w.clear();
            sc.virtual_half_width = 0.0;
            for (int k = 0; k < static_cast<int>(sc.cands.size()); ++k) sc.sel_c.push_back(k);
            for (int w = 0; w < n_walls; ++w) sc.sel_w.push_back(w);
            if (!build_and_compute(i, sc, sum, cs)) return nothing(sum, out);
            sum.complete = true;
            finish(i, sc, cs, out);
            return sum;
        }
        double radius = opt_.cutoff;
        for (int round = 0;; ++round) {
            sc.cands.clear();
            grid_.query(i, radius, sc.cands);
            sort_candidates(sc.cands);
            sum.search_radius = radius;
            const int64_t ncand = static_cast<int64_t>(sc.cands.size());
            const bool everything = all_open_ && ncand == n_ - 1;  // every other particle is a candidate
            if (!select_cutoff(i, sc, radius, everything, sum, cs)) return nothing(sum, out);
            // Growing stops at a candidate count no cell could use (a safeguard; in an open
            // system the radius stops growing anyway once every particle is a candidate).
            const bool flooded = !all_open_ && ncand > 64 * static_cast<int64_t>(max_rows);
            if (sum.complete || !opt_.grow || round >= opt_.max_grow_rounds || everything || flooded) {
                finish(i, sc, cs, out);
                return sum;
            }
            // At most double per round: the cell of the few candidates found so far can be far
            // larger than the true one, and so can its D_need.
            radius = std::isfinite(sum.needed_radius)
                         ? std::min(std::max(sum.needed_radius * (1.0 + 1e-9), radius * 1.25), 2.0 * radius)
                         : 2.0 * radius;
        }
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
        const int64_t chunk = 64;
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

    static double bin_radius(const double* radius, int64_t n, const ParticleCellOptions& opt) {
        if (opt.mode == NeighborMode::cutoff) return opt.cutoff;
        double a = 0.0;
        for (int64_t i = 0; i < n; ++i) a = std::max(a, radius[i]);
        return 2.0 * a;
    }

    static void sort_candidates(std::vector<Neighbor>& c) {
        // By distance, ties by (j, image): the same order on every run and thread count.
        std::sort(c.begin(), c.end(), [](const Neighbor& a, const Neighbor& b) {
            if (a.dist2 != b.dist2) return a.dist2 < b.dist2;
            if (a.j != b.j) return a.j < b.j;
            for (int l = 0; l < 3; ++l)
                if (a.image[l] != b.image[l]) return a.image[l] < b.image[l];
            return false;
        });
    }

    void collect_walls(const double* xi, std::vector<detail::WallCandidate>& walls) const {
        walls.clear();
        for (const Wall& w : walls_) {
            const WallContact c = wall_contact(w, xi);
            detail::WallCandidate wc;
            wc.gap = std::max(0.0, c.gap);
            for (int l = 0; l < 3; ++l) wc.normal[l] = c.normal[l];
            wc.wall = &w;
            walls.push_back(wc);
        }
        std::stable_sort(walls.begin(), walls.end(),
                         [](const detail::WallCandidate& a, const detail::WallCandidate& b) { return a.gap < b.gap; });
    }

    // Cutoff mode, one search radius: choose the rows of the true cell among the candidates
    // (sorted by distance) and the walls, and compute it.  State of each candidate and
    // wall: 0 untested, 1 a row, 2 settled (its half-space holds the cell).
    //   1. rows: the initial_neighbors nearest candidates, and the walls nearer than the
    //      farthest of them;
    //   2. compute; if unbounded, add a virtual cube of half-width 4 * radius about x_i
    //      (rows never reported) and compute again;
    //   3. bounded, with largest vertex distance rho: only candidates closer than
    //      D_need(rho) and walls closer than rho can cut the cell.  Each untested one is
    //      tested against the cell's vertices (enumerated from its face planes): if its
    //      plane passes within a small margin of a vertex or beyond, it becomes a row
    //      (at most `batch` per round, nearest first), otherwise it is settled.  Rows
    //      without a face are settled as well (a plane that holds the cell holds every
    //      smaller cell).  Recompute while rows were added.
    //   4. The cell is complete when the search radius reaches D_need; with the virtual
    //      cube, only if the cube has no face left (then it cut nothing); if it has one,
    //      the cell is unbounded as far as the candidates tell (complete if they are all
    //      the particles of an open system).
    // If the vertices cannot be trusted (a vertex missed: their largest distance falls
    // short of the engine's rho), every untested candidate closer than D_need becomes a
    // row (in batches as well).
    bool select_cutoff(int64_t i, detail::ParticleScratch& sc, double radius, bool everything,
                       ParticleCellSummary& sum, CellSummary& cs) const {
        const double a_i = radius_[i];
        const int ncand = static_cast<int>(sc.cands.size());
        const int n_walls = static_cast<int>(sc.walls.size());
        sc.state_c.assign(static_cast<size_t>(ncand), 0);
        sc.state_w.assign(static_cast<size_t>(n_walls), 0);
        sc.virtual_half_width = 0.0;
        const int K0 = std::min(ncand, std::max(1, opt_.initial_neighbors));
        for (int k = 0; k < K0; ++k) sc.state_c[static_cast<size_t>(k)] = 1;
        const double dk = K0 > 0 && K0 < ncand ? std::sqrt(sc.cands[static_cast<size_t>(K0 - 1)].dist2)
                                               : std::numeric_limits<double>::infinity();
        for (int w = 0; w < n_walls; ++w)
            if (sc.walls[static_cast<size_t>(w)].gap < dk) sc.state_w[static_cast<size_t>(w)] = 1;
        sum.complete = false;
        const int batch = std::max(8, std::min(opt_.initial_neighbors, 32));
        for (int iteration = 0;; ++iteration) {
            sc.sel_c.clear();
            sc.sel_w.clear();
            for (int k = 0; k < ncand; ++k)
                if (sc.state_c[static_cast<size_t>(k)] == 1) sc.sel_c.push_back(k);
            for (int w = 0; w < n_walls; ++w)
                if (sc.state_w[static_cast<size_t>(w)] == 1) sc.sel_w.push_back(w);
            if (!build_and_compute(i, sc, sum, cs)) return false;
            const bool virtual_box = sc.virtual_half_width > 0.0;
            if (cs.status == Status::empty) {
                // A superset of planes leaves it empty too (with the virtual cube: the cell
                // would lie entirely beyond 4 * radius, impossible to tell; incomplete).
                sum.complete = !virtual_box;
                sum.needed_radius = virtual_box ? std::numeric_limits<double>::infinity() : 0.0;
                return true;
            }
            if (cs.status != Status::bounded) {  // unbounded
                sum.needed_radius = std::numeric_limits<double>::infinity();
                if (!virtual_box) {
                    sc.virtual_half_width = 4.0 * radius;
                    continue;
                }
                return true;  // cannot happen: the cube bounds it
            }
            const double rho = cs.max_vertex_distance;
            const double need = needed_distance(rho, a_i, a_max_, opt_.radical);
            sum.needed_radius = need;
            const double need2 = need * need * (1.0 + 1e-9);
            const double wall_reach = rho * (1.0 + 1e-9);
            const int n_real = static_cast<int>(sc.sel_c.size() + sc.sel_w.size());
            const int n = n_real + (virtual_box ? 6 : 0);
            // Settle the rows without a face.
            for (int q = 0; q < n_real; ++q) {
                if (sc.area[q] > 0.0) continue;
                if (q < static_cast<int>(sc.sel_c.size()))
                    sc.state_c[static_cast<size_t>(sc.sel_c[static_cast<size_t>(q)])] = 2;
                else
                    sc.state_w[static_cast<size_t>(sc.sel_w[static_cast<size_t>(q - sc.sel_c.size())])] = 2;
            }
            if (iteration > 400) {  // a safeguard; not reached on any input we know of
                sum.complete = false;
                return true;
            }
            // The vertices are enumerated only when an untested plane needs them.
            int trust = -1;  // -1 not yet enumerated, 0 untrusted, 1 trusted
            auto reaches = [&](const double* r, double f) {
                if (trust < 0) trust = enumerate_vertices(sc, n, rho) ? 1 : 0;
                return trust == 0 || plane_reaches(sc, r, f);
            };
            int added = 0;
            for (int k = 0; k < ncand && sc.cands[static_cast<size_t>(k)].dist2 <= need2 && added < batch; ++k) {
                unsigned char& st = sc.state_c[static_cast<size_t>(k)];
                if (st != 0) continue;
                const Neighbor& nb = sc.cands[static_cast<size_t>(k)];
                double r[3], f;
                RowSource src;
                particle_row(nb, a_i, radius_[nb.j], opt_.radical, r, f, src);
                if (reaches(r, f)) {
                    st = 1;
                    ++added;
                } else {
                    st = 2;
                }
            }
            for (int w = 0; w < n_walls; ++w) {
                unsigned char& st = sc.state_w[static_cast<size_t>(w)];
                const detail::WallCandidate& wc = sc.walls[static_cast<size_t>(w)];
                if (st != 0 || wc.gap > wall_reach) continue;
                if (reaches(wc.normal, wc.gap)) {
                    st = 1;
                    ++added;
                } else {
                    st = 2;
                }
            }
            if (added > 0) continue;
            if (virtual_box) {
                bool touches = false;
                for (int q = n_real; q < n; ++q) touches = touches || sc.area[q] > 0.0;
                if (touches && everything && sc.virtual_half_width < 1e6 * extent_) {
                    // Every particle is a candidate: the cell is unbounded or larger than the
                    // cube.  Enlarge the cube and settle again (settling was relative to it).
                    sc.virtual_half_width *= 8.0;
                    for (auto& st : sc.state_c)
                        if (st == 2) st = 0;
                    for (auto& st : sc.state_w)
                        if (st == 2) st = 0;
                    continue;
                }
                if (touches) {
                    // Unbounded as far as the candidates tell (with every particle a
                    // candidate: beyond 1e6 times the system's extent, taken as unbounded).
                    sum.status = Status::unbounded;
                    sum.volume = std::numeric_limits<double>::infinity();
                    sum.n_faces = 0;
                    sum.max_vertex_distance = std::numeric_limits<double>::infinity();
                    sum.needed_radius = std::numeric_limits<double>::infinity();
                    cs.status = Status::unbounded;
                    sum.complete = everything;
                    return true;
                }
            }
            // Every plane that could cut is a row or settled; the rest are beyond D_need,
            // provided the search radius reached it.
            sum.complete = need <= radius || everything;
            return true;
        }
    }

    // The vertices of the cell just computed (rows 0..n-1 of the scratch, faces only): each
    // face's polygon, clipped in its own plane from a square of half-width 2 rho (the face
    // lies in the disc of radius rho) by every other face plane, each relaxed by a margin
    // (a vertex appears once per face through it).  false when they cannot be trusted
    // (a corner of a square survives, or their largest distance falls short of rho).
    static bool enumerate_vertices(detail::ParticleScratch& sc, int n, double rho) {
        int F = 0;
        for (int q = 0; q < n; ++q) {
            if (!(sc.area[q] > 0.0)) continue;
            const double* r = sc.R + 3 * q;
            const double norm = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
            double* pn = sc.plane_n + 3 * F;
            for (int l = 0; l < 3; ++l) pn[l] = r[l] / norm;
            sc.plane_h[F] = sc.f[q] / norm;
            ++F;
        }
        sc.vertices.clear();
        sc.vertex_margin = 0.0;
        if (F < 4 || !(rho > 0.0) || !std::isfinite(rho)) return false;
        const double tol = 1e-9 * rho;
        const double half = 2.0 * rho;
        double vmax2 = 0.0;
        constexpr int cap = max_rows + 8;
        double buf_s[2][cap], buf_t[2][cap];
        bool buf_c[2][cap];
        double val[cap];
        for (int a = 0; a < F; ++a) {
            const double* na = sc.plane_n + 3 * a;
            // An orthonormal basis (u, w) of plane a, and its point nearest the origin.
            double u[3];
            if (std::fabs(na[0]) < 0.6) {
                u[0] = 0.0; u[1] = na[2]; u[2] = -na[1];
            } else {
                u[0] = -na[2]; u[1] = 0.0; u[2] = na[0];
            }
            const double un = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
            for (double& v : u) v /= un;
            const double w[3] = {na[1] * u[2] - na[2] * u[1], na[2] * u[0] - na[0] * u[2], na[0] * u[1] - na[1] * u[0]};
            const double ha = sc.plane_h[a];
            const double c0[3] = {ha * na[0], ha * na[1], ha * na[2]};
            int m = 4, cur = 0;
            double* ps = buf_s[0];
            double* pt = buf_t[0];
            bool* corner = buf_c[0];
            ps[0] = -half; pt[0] = -half;
            ps[1] = half;  pt[1] = -half;
            ps[2] = half;  pt[2] = half;
            ps[3] = -half; pt[3] = half;
            for (int k = 0; k < 4; ++k) corner[k] = true;
            bool gone = false;
            for (int b = 0; b < F && !gone; ++b) {
                if (b == a) continue;
                const double* nb = sc.plane_n + 3 * b;
                const double as = nb[0] * u[0] + nb[1] * u[1] + nb[2] * u[2];
                const double at = nb[0] * w[0] + nb[1] * w[1] + nb[2] * w[2];
                const double lim = sc.plane_h[b] + tol - (nb[0] * c0[0] + nb[1] * c0[1] + nb[2] * c0[2]);
                bool any_out = false, any_in = false;
                for (int k = 0; k < m; ++k) {
                    val[k] = as * ps[k] + at * pt[k] - lim;
                    if (val[k] > 0.0) any_out = true; else any_in = true;
                }
                if (!any_out) continue;
                if (!any_in) {
                    gone = true;
                    break;
                }
                double* qs = buf_s[1 - cur];
                double* qt = buf_t[1 - cur];
                bool* qcorner = buf_c[1 - cur];
                int mq = 0;
                for (int k = 0; k < m; ++k) {
                    const int k1 = k + 1 == m ? 0 : k + 1;
                    const bool in0 = val[k] <= 0.0, in1 = val[k1] <= 0.0;
                    if (in0) {
                        qs[mq] = ps[k]; qt[mq] = pt[k]; qcorner[mq] = corner[k]; ++mq;
                    }
                    if (in0 != in1 && mq < cap) {
                        const double t = val[k] / (val[k] - val[k1]);
                        qs[mq] = ps[k] + t * (ps[k1] - ps[k]);
                        qt[mq] = pt[k] + t * (pt[k1] - pt[k]);
                        qcorner[mq] = false;
                        ++mq;
                    }
                    if (mq >= cap - 1) return false;  // cannot happen for a convex polygon
                }
                m = mq;
                cur = 1 - cur;
                ps = qs;
                pt = qt;
                corner = qcorner;
            }
            if (gone) continue;  // a face within the margin of nothing: no vertex
            for (int k = 0; k < m; ++k) {
                if (corner[k]) return false;  // the face is not closed within the square
                const double v[3] = {c0[0] + ps[k] * u[0] + pt[k] * w[0], c0[1] + ps[k] * u[1] + pt[k] * w[1],
                                     c0[2] + ps[k] * u[2] + pt[k] * w[2]};
                sc.vertices.push_back(v[0]);
                sc.vertices.push_back(v[1]);
                sc.vertices.push_back(v[2]);
                vmax2 = std::max(vmax2, v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
            }
        }
        sc.vertex_margin = 1e-9 * std::sqrt(vmax2);
        return std::sqrt(vmax2) >= rho * (1.0 - 1e-6);
    }

    // Does the half-space {r . x <= f} leave out (or pass within a margin of) a vertex?
    static bool plane_reaches(const detail::ParticleScratch& sc, const double* r, double f) {
        const double norm = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        if (!(norm > 0.0)) return true;
        const double n[3] = {r[0] / norm, r[1] / norm, r[2] / norm};
        const double limit = f / norm - sc.vertex_margin;
        const size_t nv = sc.vertices.size();
        const double* p = sc.vertices.data();
        for (size_t v = 0; v < nv; v += 3)
            if (n[0] * p[v] + n[1] * p[v + 1] + n[2] * p[v + 2] > limit) return true;
        return false;
    }

    // Rows from the selected candidates (sc.sel_c) and walls (sc.sel_w), in that order;
    // compute the cell.  false = an error (recorded in sum).
    bool build_and_compute(int64_t i, detail::ParticleScratch& sc, ParticleCellSummary& sum, CellSummary& cs) const {
        const int K = static_cast<int>(sc.sel_c.size()), W = static_cast<int>(sc.sel_w.size());
        const int n = K + W;
        sum.n_rows = n;
        if (n > max_rows) {
            sum.error = ParticleError::too_many_rows;
            sum.status = Status::too_many_rows;
            sum.volume = std::numeric_limits<double>::quiet_NaN();
            return false;
        }
        const double a_i = radius_[i];
        double scale = 0.0;
        for (int k = 0; k < K; ++k) {
            const Neighbor& nb = sc.cands[static_cast<size_t>(sc.sel_c[static_cast<size_t>(k)])];
            particle_row(nb, a_i, radius_[nb.j], opt_.radical, sc.R + 3 * k, sc.f[k], sc.src[k]);
            const double* r = sc.R + 3 * k;
            scale = std::max(scale, std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]));
        }
        for (int w = 0; w < W; ++w) scale = std::max(scale, sc.walls[static_cast<size_t>(sc.sel_w[static_cast<size_t>(w)])].gap);
        if (!(scale > 0.0)) scale = std::max(1.0, a_i);
        // Coincident centres: the row would be (nearly) zero and silently dropped.
        for (int k = 0; k < K; ++k) {
            const Neighbor& nb = sc.cands[static_cast<size_t>(sc.sel_c[static_cast<size_t>(k)])];
            const double dist = std::sqrt(nb.dist2);
            if (nb.dist2 == 0.0 || dist <= coincident_tolerance * std::max(scale, a_i + radius_[nb.j])) {
                sum.error = ParticleError::coincident;
                sum.partner = nb.j;
                sum.status = Status::empty;
                sum.volume = std::numeric_limits<double>::quiet_NaN();
                return false;
            }
        }
        const double* xi = x_ + 3 * i;
        for (int w = 0; w < W; ++w) {
            const detail::WallCandidate& wc = sc.walls[static_cast<size_t>(sc.sel_w[static_cast<size_t>(w)])];
            const int k = K + w;
            Row row{{0.0, 0.0, 0.0}, 0.0, true};
            wall_row(*wc.wall, xi, a_i, row);  // prepared input: never on an axis or outside
            for (int l = 0; l < 3; ++l) sc.R[3 * k + l] = row.r[l];
            sc.f[k] = row.f;
            RowSource& s = sc.src[k];
            s.origin = RowOrigin::wall;
            s.neighbor = wc.wall->id;
            s.image[0] = s.image[1] = s.image[2] = 0;
            for (int l = 0; l < 3; ++l) {
                s.d[l] = 0.0;
                s.normal[l] = wc.normal[l];
            }
            s.a_j = 0.0;
            s.wall = wc.wall;
            s.tied = row.tied;
        }
        int n_all = n;
        if (sc.virtual_half_width > 0.0) {
            if (n + 6 > max_rows) {
                sum.error = ParticleError::too_many_rows;
                sum.status = Status::too_many_rows;
                sum.volume = std::numeric_limits<double>::quiet_NaN();
                return false;
            }
            for (int q = 0; q < 6; ++q) {
                const int k = n + q;
                for (int l = 0; l < 3; ++l) sc.R[3 * k + l] = 0.0;
                sc.R[3 * k + q / 2] = q % 2 ? -scale : scale;
                sc.f[k] = scale * sc.virtual_half_width;
                RowSource& s = sc.src[k];
                s.origin = RowOrigin::virtual_box;
                s.neighbor = 0;
                s.image[0] = s.image[1] = s.image[2] = 0;
                for (int l = 0; l < 3; ++l) {
                    s.d[l] = 0.0;
                    s.normal[l] = sc.R[3 * k + l] / scale;
                }
                s.a_j = 0.0;
                s.wall = nullptr;
                s.tied = false;
            }
            n_all = n + 6;
        }
        CellOutputs out;
        out.face_areas = sc.area;
        out.face_centroids = sc.centroid;
        out.gradient = sc.gradient;
        out.gradient_R = sc.gradient_R;
        out.gradient_f = sc.gradient_f;
        cs = compute_cell(opt_.engine, sc.R, sc.f, n_all, out);
        sum.volume = cs.volume;
        sum.status = cs.status;
        sum.n_faces = cs.n_faces;
        sum.max_vertex_distance = cs.max_vertex_distance;
        return true;
    }

    // Faces and the chain rule (SPEC E43, E44, E44a, E47, E48) for the final cell.
    void finish(int64_t i, detail::ParticleScratch& sc, const CellSummary& cs, detail::ParticleChunkOut* out) const {
        if (!out) return;
        // Virtual cube rows (after the walls) are never reported.
        const int n = static_cast<int>(sc.sel_c.size() + sc.sel_w.size());
        const double* xi = x_ + 3 * i;
        const double a_i = radius_[i];
        const bool bounded = cs.status == Status::bounded;
        int64_t faces = 0;
        if (opt_.want_faces && bounded) {
            for (int k = 0; k < n; ++k) {
                if (!(sc.area[k] > 0.0)) continue;
                const RowSource& s = sc.src[k];
                out->face_neighbor.push_back(s.neighbor);
                for (int l = 0; l < 3; ++l) {
                    out->face_image.push_back(s.image[l]);
                    out->face_normal.push_back(s.normal[l]);
                    out->face_centroid.push_back(xi[l] + sc.centroid[3 * k + l]);
                }
                out->face_area.push_back(sc.area[k]);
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
                if (!(sc.area[k] > 0.0)) continue;
                const RowSource& s = sc.src[k];
                // The row's Jacobian from the same input that built it (particle_rows.hpp).
                const Row row{{sc.R[3 * k], sc.R[3 * k + 1], sc.R[3 * k + 2]}, sc.f[k], s.tied};
                RowJacobian J;
                if (s.origin == RowOrigin::neighbor)
                    neighbor_row_jacobian(s.d, a_i, s.a_j, opt_.radical, row, J);  // SPEC (E43), (E47), (E48)
                else
                    wall_row_jacobian(*s.wall, xi, a_i, row, J);  // SPEC (E44), (E44a)
                const RowDerivative g = chain_rule(J, sc.gradient_R + 3 * k, sc.gradient_f[k]);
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
                const RowSource& s = sc.src[k];
                int64_t key = s.neighbor;  // a wall's id
                if (s.origin == RowOrigin::neighbor && !neighbor_key(s.neighbor, s.image, key))
                    key = std::numeric_limits<int64_t>::min();  // no key: the image is out of the key's range
                for (int l = 0; l < 3; ++l) out->row_R.push_back(sc.R[3 * k + l]);
                out->row_f.push_back(sc.f[k]);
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
    const ParticleDomain& dom_;
    ParticleCellOptions opt_;
    NeighborGrid grid_;
    std::vector<Wall> walls_;
    double a_max_ = 0.0;
    double extent_ = 0.0;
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
