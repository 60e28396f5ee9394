// vorotrack — a cell's input, its normalised form shared by the engines, and its results.
//
// A cell is P = {x : R x <= f} (SPEC E1): n rows r_k (row-major, n x 3) and offsets f_k,
// tied f_k = |r_k|^2 (SPEC E2) when f is null.  Engines work on a *normalised* copy
// (unit normals, offsets in units of the cell length scale) so that every zero test in
// tolerance.hpp is scale-free; `write_cell_outputs` maps their results back.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

#include "chebyshev.hpp"
#include "tolerance.hpp"

namespace vorotrack {

// Fixed capacity: rows per cell.  All scratch is sized by it, so no engine allocates.
inline constexpr int max_rows = 128;

enum class Status : int {
    bounded = 0,        // finite volume
    unbounded = 1,      // P contains a ray: volume = +inf (SPEC §3.5)
    empty = 2,          // P has no interior (empty or flat): volume = 0 (SPEC §3.2)
    too_many_rows = 3,  // n > max_rows: nothing computed
    non_finite = 4,     // a row or offset is NaN/inf: nothing computed
    underflow = 5,      // bounded, but V < the smallest normal double: volume is 0 or subnormal
    overflow = 6,       // bounded, but V > the largest double: volume = +inf
};

inline const char* status_name(Status s) noexcept {
    switch (s) {
        case Status::bounded: return "bounded";
        case Status::unbounded: return "unbounded";
        case Status::empty: return "empty";
        case Status::too_many_rows: return "too_many_rows";
        case Status::non_finite: return "non_finite";
        case Status::underflow: return "underflow";
        case Status::overflow: return "overflow";
    }
    return "unknown";
}

// Bounded, whether or not its volume is representable: every per-row output is computed.
inline bool has_geometry(Status s) noexcept {
    return s == Status::bounded || s == Status::underflow || s == Status::overflow;
}

// Per-row outputs, each optional (null = not wanted).  Shapes: n, n x 3, n x 3, n x 3, n.
struct CellOutputs {
    double* face_areas = nullptr;      // A_k
    double* face_centroids = nullptr;  // c_k (zeros where A_k = 0)
    double* gradient = nullptr;        // G = G^R + 2 diag(G^f) R, dV/dR for tied f (SPEC E20, E21)
    double* gradient_R = nullptr;      // dV/dR at fixed f (SPEC E21)
    double* gradient_f = nullptr;      // dV/df at fixed R (SPEC E21)

    bool wants_faces() const noexcept {
        return face_areas || face_centroids || gradient || gradient_R || gradient_f;
    }
    bool wants_moments() const noexcept { return face_centroids || gradient || gradient_R; }
    // Row k's outputs 0 (a row without a face).
    void zero_row(int k) const noexcept {
        if (face_areas) face_areas[k] = 0.0;
        if (gradient_f) gradient_f[k] = 0.0;
        for (int l = 0; l < 3; ++l) {
            if (face_centroids) face_centroids[3 * k + l] = 0.0;
            if (gradient) gradient[3 * k + l] = 0.0;
            if (gradient_R) gradient_R[3 * k + l] = 0.0;
        }
    }
};

struct CellSummary {
    double volume = 0.0;
    Status status = Status::empty;
    int n_faces = 0;     // rows with a face of non-zero area (0 unless bounded)
    int bad_row = -1;    // the offending row for non_finite / too_many_rows
    // Largest |v| over the cell's vertices (inf if unbounded, 0 if empty); computed with the
    // moments (only when `out` asks for centroids or gradients), else 0.  A cell built from
    // the neighbours closer than D is the true Voronoi cell when this is <= D/2.
    double max_vertex_distance = 0.0;
};

// The cell after removing zero rows and normalising: row a (active) is input row index[a],
// with unit normal normal[a] and offset offset[a] = (f - r.origin) / (|r| L), i.e. in the
// coordinates y = x / L - shift, where the length scale L = 2^scale_exp is an exact power
// of two (so normalising and mapping back are exact, and results scale-covariant bit for
// bit).  The origin, L * shift, is 0 unless a general-f cell had to be moved to an
// interior point (see normalise_cell and solve_cell).
struct NormalisedCell {
    int n_input = 0;
    int n_active = 0;
    int scale_exp = 0;                   // L = 2^scale_exp
    double shift[3] = {0.0, 0.0, 0.0};   // the origin / L: vertex v (normalised) is at v + shift
    // The engines' frame: normals, offsets, shift and vertices are rotated by the
    // reflection `frame` (symmetric, its own inverse) when `rotated` (see align_thin_slab).
    bool rotated = false;
    double frame[3][3];
    bool has_slab = false;  // merge_dependent_rows kept an antiparallel pair (partner >= 0)
    int index[max_rows];
    int partner[max_rows];      // the kept antiparallel row of the same direction, or -1
    double normal[max_rows][3];
    double offset[max_rows];
    // Input row k: |r_k| = row_norm[k] * 2^row_exp[k] (row_exp = 0 unless the row had to be
    // scaled to be squared safely).
    double row_norm[max_rows];
    int row_exp[max_rows];
};

// What an engine produces, in the normalised frame, per active row.
struct FaceSums {
    double volume = 0.0;
    double max_vertex_norm2 = 0.0;  // max |v|^2 over vertices (filled with the moments)
    double area[max_rows];        // A_a
    double moment[max_rows][3];   // integral of x over face a
};

namespace detail {

// The exponents k of the normal powers of two 2^k: [-1022, 1023].
inline constexpr int min_normal_exponent = std::numeric_limits<double>::min_exponent - 1;
inline constexpr int max_normal_exponent = std::numeric_limits<double>::max_exponent - 1;
inline constexpr int exponent_bias = max_normal_exponent;      // of the IEEE binary64 format
inline constexpr int mantissa_bits = std::numeric_limits<double>::digits - 1;  // 52 stored bits

inline constexpr bool is_normal_exponent(int k) noexcept { return k >= min_normal_exponent && k <= max_normal_exponent; }

// 2^k for k in the normal range.
inline double pow2(int k) noexcept {
    const std::uint64_t bits = static_cast<std::uint64_t>(k + exponent_bias) << mantissa_bits;
    double x;
    std::memcpy(&x, &bits, sizeof x);
    return x;
}

// x 2^k, as std::ldexp (exact unless the result leaves the normal range), but inline.
inline double times_pow2(double x, int k) noexcept {
    return is_normal_exponent(k) ? x * pow2(k) : std::ldexp(x, k);
}

// Multiplication by 2^k, the factor built once (for the outputs of one cell).
struct Pow2Scale {
    int k;
    bool plain;  // 2^k is a normal double: one exact multiplication
    double factor;
    explicit Pow2Scale(int k_) noexcept : k(k_), plain(is_normal_exponent(k_)), factor(plain ? pow2(k_) : 0.0) {}
    double operator()(double x) const noexcept { return plain ? x * factor : std::ldexp(x, k); }
};

// floor(log2 |x|) for finite x != 0.
inline int binary_exponent(double x) noexcept {
    std::uint64_t bits;
    std::memcpy(&bits, &x, sizeof bits);
    constexpr std::uint64_t exponent_mask = (std::uint64_t{1} << (64 - 1 - mantissa_bits)) - 1;  // 11 bits
    const int biased = static_cast<int>((bits >> mantissa_bits) & exponent_mask);
    return biased != 0 ? biased - exponent_bias : std::ilogb(x);
}

// The exponent of the smallest power of two >= s > 0: normalised lengths are then at
// most what s would give, so a cell that fits the clip engine's box with s still does.
inline int pow2_exponent_above(double s) noexcept {
    const int e = binary_exponent(s);
    return times_pow2(s, -e) > 1.0 ? e + 1 : e;
}

inline bool in_safe_range(double m) noexcept { return m >= safe_range_min && m <= safe_range_max; }

// A length scale for plane distances h[0..m) (any common unit): twice the smallest when
// the origin is strictly inside (a far redundant row, e.g. a distant wall, must not shrink
// the cell in normalised units, where every test compares with `tolerance`), but at least
// 2^-length_scale_floor_exponent times the fourth smallest (tolerance.hpp) and at most the
// largest; the largest |h| when the origin is not strictly inside; 1 for a cone through
// the origin (all h = 0).
inline double length_scale_of(const double* h, int m) noexcept {
    double lo = std::numeric_limits<double>::infinity(), hi = 0.0;
    for (int a = 0; a < m; ++a) {
        lo = std::min(lo, h[a]);
        hi = std::max(hi, std::fabs(h[a]));
    }
    if (!(hi > 0.0)) return 1.0;
    if (!(lo > 0.0)) return hi;
    double scale = 2.0 * lo;
    const double floor_factor = pow2(-length_scale_floor_exponent);
    if (scale < floor_factor * hi) {  // rare: a plane very close to the origin
        double four[4] = {hi, hi, hi, hi};  // the four smallest, ascending
        for (int a = 0; a < m; ++a) {
            double v = h[a];
            for (int i = 0; i < 4; ++i)
                if (v < four[i]) std::swap(v, four[i]);
        }
        scale = std::max(scale, floor_factor * four[3]);
    }
    return std::min(scale, hi);
}

// Divide the offsets (and the shift) by a new power of two chosen by length_scale_of.
inline void rescale(NormalisedCell& cell) noexcept {
    const int e = pow2_exponent_above(length_scale_of(cell.offset, cell.n_active));
    if (e == 0) return;
    for (int a = 0; a < cell.n_active; ++a)
        cell.offset[a] = std::min(times_pow2(cell.offset[a], -e), max_normalised_offset);
    for (int l = 0; l < 3; ++l) cell.shift[l] = times_pow2(cell.shift[l], -e);
    cell.scale_exp += e;
}

}  // namespace detail

// SPEC §3.2 once per cell, shared by the engines: rows whose unit normals are parallel or
// antiparallel within `tolerance` (|n_a x n_b| <= tolerance) form a group, closed
// transitively so that the verdict cannot depend on the order of comparison.  Of each
// orientation in a group only the innermost row is kept (smallest offset, the lowest index
// on an exact tie: a duplicated plane belongs to the lower index); the others, redundant,
// are removed.  Two kept antiparallel rows leave a slab: empty if it has negative width,
// flat (V = 0) if its width is zero within `tolerance`, else each is the other's partner.
inline Status merge_dependent_rows(NormalisedCell& cell) noexcept {
    const int m = cell.n_active;
    int group[max_rows];
    for (int a = 0; a < m; ++a) group[a] = a;
    auto root = [&](int a) {
        while (group[a] != a) a = group[a] = group[group[a]];
        return a;
    };
    bool any = false;
    for (int a = 0; a < m; ++a) {
        const double* na = cell.normal[a];
        for (int b = a + 1; b < m; ++b) {
            const double* nb = cell.normal[b];
            const double dot = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2];
            if (std::fabs(dot) < parallel_prefilter_cosine) continue;  // far from (anti)parallel
            const double cx = na[1] * nb[2] - na[2] * nb[1];
            const double cy = na[2] * nb[0] - na[0] * nb[2];
            const double cz = na[0] * nb[1] - na[1] * nb[0];
            if (cx * cx + cy * cy + cz * cz > tolerance * tolerance) continue;
            const int ra = root(a), rb = root(b);
            if (ra != rb) group[std::max(ra, rb)] = std::min(ra, rb);
            any = true;
        }
    }
    for (int a = 0; a < m; ++a) cell.partner[a] = -1;
    cell.has_slab = false;
    if (!any) return Status::bounded;
    // Innermost row of each orientation (relative to the group's root) per group.
    int best_same[max_rows], best_opposite[max_rows];
    for (int a = 0; a < m; ++a) best_same[a] = best_opposite[a] = -1;
    auto inner = [&](int a, int b) { return b < 0 || cell.offset[a] < cell.offset[b] || (cell.offset[a] == cell.offset[b] && a < b); };
    for (int a = 0; a < m; ++a) {
        const int g = root(a);
        const double* ng = cell.normal[g];
        const double* na = cell.normal[a];
        int& best = (na[0] * ng[0] + na[1] * ng[1] + na[2] * ng[2] > 0.0) ? best_same[g] : best_opposite[g];
        if (inner(a, best)) best = a;
    }
    for (int g = 0; g < m; ++g) {
        if (root(g) != g || best_opposite[g] < 0) continue;
        const double width = cell.offset[best_same[g]] + cell.offset[best_opposite[g]];
        if (!(width > tolerance)) return Status::empty;  // empty, or flat: P has no interior
        cell.partner[best_same[g]] = best_opposite[g];
        cell.partner[best_opposite[g]] = best_same[g];
        cell.has_slab = true;
    }
    // Keep the chosen rows, in input order.
    int kept = 0, new_index[max_rows];
    for (int a = 0; a < m; ++a) new_index[a] = -1;
    for (int a = 0; a < m; ++a) {
        const int g = root(a);
        if (a != best_same[g] && a != best_opposite[g]) continue;
        new_index[a] = kept++;
    }
    for (int a = 0; a < m; ++a) {
        const int b = new_index[a];
        if (b < 0) continue;
        const int p = cell.partner[a];
        cell.index[b] = cell.index[a];
        for (int l = 0; l < 3; ++l) cell.normal[b][l] = cell.normal[a][l];
        cell.offset[b] = cell.offset[a];
        cell.partner[b] = p < 0 ? -1 : new_index[p];
    }
    cell.n_active = kept;
    return Status::bounded;
}

// Is the (current) origin strictly inside every half-space?  Always true for tied f.
inline bool origin_strictly_inside(const NormalisedCell& cell) noexcept {
    for (int a = 0; a < cell.n_active; ++a)
        if (!(cell.offset[a] > tolerance)) return false;
    return true;
}

// Move the origin by t (normalised units) and renormalise the offsets.
inline void shift_origin(NormalisedCell& cell, const double t[3]) noexcept {
    for (int a = 0; a < cell.n_active; ++a) {
        const double* nk = cell.normal[a];
        cell.offset[a] -= nk[0] * t[0] + nk[1] * t[1] + nk[2] * t[2];
    }
    for (int l = 0; l < 3; ++l) cell.shift[l] += t[l];
    detail::rescale(cell);
}

// The point nearest to all planes in the least-squares sense, sum_k (n_k.t - h_k)^2 ->
// min: translation-covariant, so a cell far from the origin (general f, |origin| >> L)
// is brought to within a few cell sizes of it in one step, whatever the ratio.  A tiny
// ridge keeps directions without normals (slabs) at t = 0.  Normalised units.
inline void least_squares_point(const NormalisedCell& cell, double t[3]) noexcept {
    double A[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}}, b[3] = {0, 0, 0};
    for (int a = 0; a < cell.n_active; ++a) {
        const double* nk = cell.normal[a];
        for (int i = 0; i < 3; ++i) {
            b[i] += nk[i] * cell.offset[a];
            for (int j = 0; j < 3; ++j) A[i][j] += nk[i] * nk[j];
        }
    }
    const double ridge = least_squares_ridge * (A[0][0] + A[1][1] + A[2][2]);
    for (int i = 0; i < 3; ++i) A[i][i] += ridge;
    const double c00 = A[1][1] * A[2][2] - A[1][2] * A[2][1];
    const double c01 = A[1][2] * A[2][0] - A[1][0] * A[2][2];
    const double c02 = A[1][0] * A[2][1] - A[1][1] * A[2][0];
    const double det = A[0][0] * c00 + A[0][1] * c01 + A[0][2] * c02;
    t[0] = t[1] = t[2] = 0.0;
    if (!(det > 0.0)) return;
    // Cramer's rule on the symmetric system (the adjugate's rows are its columns).
    const double c11 = A[0][0] * A[2][2] - A[0][2] * A[2][0];
    const double c12 = A[0][2] * A[1][0] - A[0][0] * A[1][2];
    const double c22 = A[0][0] * A[1][1] - A[0][1] * A[1][0];
    t[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det;
    t[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det;
    t[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det;
}

// A thin slab (two kept antiparallel rows closer than 1/slab_alignment_aspect of the
// farthest plane) in a general frame loses its width to the rounding of coordinates of
// the cell's size: u L / width relative.  Reflect the frame so that the slab's normal is
// exactly a coordinate axis (the pair's normals set to +-e exactly, which they are up to
// rounding): then the engines form the slab's faces and edges from the offsets alone, and
// its width h_a + h_b is kept exactly.  Other rows turn by a reflection exact to ~u.
inline void align_thin_slab(NormalisedCell& cell) noexcept {
    if (!cell.has_slab) return;
    int thin = -1;
    double width = std::numeric_limits<double>::infinity(), hi = 0.0;
    for (int a = 0; a < cell.n_active; ++a) {
        hi = std::max(hi, std::fabs(cell.offset[a]));
        const int b = cell.partner[a];
        if (b > a && cell.offset[a] + cell.offset[b] < width) width = cell.offset[a] + cell.offset[b], thin = a;
    }
    if (thin < 0 || !(width * slab_alignment_aspect < hi)) return;
    const double* n = cell.normal[thin];
    int g = 0;
    if (std::fabs(n[1]) > std::fabs(n[g])) g = 1;
    if (std::fabs(n[2]) > std::fabs(n[g])) g = 2;
    const double sign = n[g] > 0.0 ? 1.0 : -1.0;
    if (n[g] == sign && n[(g + 1) % 3] == 0.0 && n[(g + 2) % 3] == 0.0) return;  // already an axis
    // Householder: H = I - 2 v v^T / v.v with v = n + sign e_g maps n to -sign e_g.
    double v[3] = {n[0], n[1], n[2]};
    v[g] += sign;
    const double c = 2.0 / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) cell.frame[i][j] = (i == j ? 1.0 : 0.0) - c * v[i] * v[j];
    auto reflect = [&](double* x) {
        double y[3];
        for (int i = 0; i < 3; ++i) y[i] = cell.frame[i][0] * x[0] + cell.frame[i][1] * x[1] + cell.frame[i][2] * x[2];
        for (int i = 0; i < 3; ++i) x[i] = y[i];
    };
    const int partner = cell.partner[thin];
    for (int a = 0; a < cell.n_active; ++a) reflect(cell.normal[a]);
    for (int i = 0; i < 3; ++i) cell.normal[thin][i] = cell.normal[partner][i] = 0.0;
    cell.normal[thin][g] = -sign;
    cell.normal[partner][g] = sign;
    reflect(cell.shift);
    cell.rotated = true;
}

// Validate and normalise.  Returns Status::bounded when the cell is ready for an engine;
// otherwise the final status (non_finite, too_many_rows, empty from an infeasible zero
// row or a flat slab, unbounded when no row is left: P = R^3).  SPEC §3.1, §3.2.
//
// Only exactly zero rows are dropped: a row r, however short, is the plane
// r/|r| . x <= f/|r| (tied: <= |r|).  Each row is scaled by a power of two before it is
// squared when it lies outside the safe range (tolerance.hpp), so that every finite input
// is normalised without overflow or underflow.  A general-f cell whose origin is not
// strictly inside is first moved to its Chebyshev centre (chebyshev.hpp; the
// least-squares point of its planes if that fails), so that the slab tests of
// merge_dependent_rows see the cell's own scale, not its distance.
inline Status normalise_cell(const double* R, const double* f, int n, NormalisedCell& cell,
                             int& bad_row, bool merge_rows = true) noexcept {
    bad_row = -1;
    cell.n_input = n;
    cell.n_active = 0;
    if (n > max_rows || n < 0) {
        bad_row = n > max_rows ? max_rows : 0;
        return Status::too_many_rows;
    }
    // Plane distances h_a = mant[a] 2^expo[a], expo = 0 for rows in the safe range.
    double mant[max_rows];
    int expo[max_rows];
    bool scaled = false, infeasible = false;
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        if (!std::isfinite(r[0]) || !std::isfinite(r[1]) || !std::isfinite(r[2]) ||
            (f && !std::isfinite(f[k]))) {
            bad_row = k;
            return Status::non_finite;
        }
        const double m = std::max(std::fabs(r[0]), std::max(std::fabs(r[1]), std::fabs(r[2])));
        if (m == 0.0) {
            // SPEC §3.1: a zero row reads 0 <= f_k.  Tied f: two coincident centres, ignored.
            if (f && f[k] < 0.0) infeasible = true;
            continue;
        }
        double x = r[0], y = r[1], z = r[2];
        int e = 0;
        if (!detail::in_safe_range(m)) {
            e = detail::binary_exponent(m) + 1;
            x = detail::times_pow2(x, -e), y = detail::times_pow2(y, -e), z = detail::times_pow2(z, -e);
            scaled = true;
        }
        const double norm = std::sqrt(x * x + y * y + z * z);
        cell.row_norm[k] = norm;
        cell.row_exp[k] = e;
        const int a = cell.n_active++;
        cell.index[a] = k;
        cell.normal[a][0] = x / norm, cell.normal[a][1] = y / norm, cell.normal[a][2] = z / norm;
        if (!f) {
            mant[a] = norm, expo[a] = e;
        } else if (f[k] == 0.0 || detail::in_safe_range(std::fabs(f[k]))) {
            mant[a] = f[k] / norm, expo[a] = -e;
        } else {
            const int fe = detail::binary_exponent(f[k]) + 1;
            mant[a] = detail::times_pow2(f[k], -fe) / norm, expo[a] = fe - e;
            scaled = true;
        }
    }
    if (infeasible) return Status::empty;
    if (cell.n_active == 0) return Status::unbounded;  // no constraint left: P = R^3
    // The length scale, from the distances in a common unit 2^top (top = 0 unless a row
    // was scaled; then distances below 2^-1074 of the largest read as 0).
    int top = 0;
    if (scaled) {
        top = std::numeric_limits<int>::min();
        for (int a = 0; a < cell.n_active; ++a)
            if (mant[a] != 0.0) top = std::max(top, expo[a] + detail::binary_exponent(mant[a]));
        if (top == std::numeric_limits<int>::min()) top = 0;
        for (int a = 0; a < cell.n_active; ++a) cell.offset[a] = detail::times_pow2(mant[a], expo[a] - top);
    } else {
        for (int a = 0; a < cell.n_active; ++a) cell.offset[a] = mant[a];
    }
    const int E = top + detail::pow2_exponent_above(detail::length_scale_of(cell.offset, cell.n_active));
    cell.scale_exp = E;
    if (!scaled && E >= -1023 && E <= 1022) {  // one factor for all rows
        const double inv_L = detail::pow2(-E);
        for (int a = 0; a < cell.n_active; ++a) cell.offset[a] = std::min(mant[a] * inv_L, max_normalised_offset);
    } else {
        for (int a = 0; a < cell.n_active; ++a)
            cell.offset[a] = std::min(detail::times_pow2(mant[a], expo[a] - E), max_normalised_offset);
    }
    for (int l = 0; l < 3; ++l) cell.shift[l] = 0.0;
    cell.rotated = false;
    if (f && !origin_strictly_inside(cell)) {
        double t[3], rho;
        if (detail::chebyshev_centre(cell.normal, cell.offset, cell.n_active, t, rho) != detail::CentreOutcome::found)
            least_squares_point(cell, t);
        shift_origin(cell, t);
    }
    if (!merge_rows) {  // for an engine that detects (anti)parallel rows by itself
        for (int a = 0; a < cell.n_active; ++a) cell.partner[a] = -1;
        return Status::bounded;
    }
    const Status status = merge_dependent_rows(cell);
    if (status == Status::bounded) align_thin_slab(cell);
    return status;
}

// Map an engine's normalised face sums back to input units and fill the outputs.
// SPEC (E5) for the volume, (E20)-(E21) for the gradients.  Every factor of L is an exact
// power of two, applied last, so a result is exact whenever it is a normal double; a
// bounded cell whose volume is not one says so (underflow, overflow) and still gets its
// per-row outputs.
inline CellSummary write_cell_outputs(const double* R, const NormalisedCell& cell,
                                      const FaceSums& sums, Status status,
                                      const CellOutputs& out) noexcept {
    using detail::times_pow2;
    CellSummary summary;
    const int n = cell.n_input;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    if (status != Status::bounded) {
        // Unbounded: faces may be infinite, derivatives undefined.  Empty: all zero.
        summary.status = status;
        const double fill = status == Status::empty ? 0.0 : nan;
        summary.max_vertex_distance = status == Status::unbounded ? std::numeric_limits<double>::infinity() : 0.0;
        summary.volume = status == Status::unbounded ? std::numeric_limits<double>::infinity()
                         : status == Status::empty   ? 0.0
                                                     : nan;
        for (int k = 0; k < n; ++k) {
            if (out.face_areas) out.face_areas[k] = fill;
            if (out.gradient_f) out.gradient_f[k] = fill;
            for (int l = 0; l < 3; ++l) {
                if (out.face_centroids) out.face_centroids[3 * k + l] = fill;
                if (out.gradient) out.gradient[3 * k + l] = fill;
                if (out.gradient_R) out.gradient_R[3 * k + l] = fill;
            }
        }
        return summary;
    }
    const int E = cell.scale_exp;
    summary.volume = times_pow2(sums.volume, 3 * E);
    summary.status = !(summary.volume <= std::numeric_limits<double>::max()) ? Status::overflow
                     : summary.volume < std::numeric_limits<double>::min()   ? Status::underflow
                                                                             : Status::bounded;
    summary.max_vertex_distance = times_pow2(std::sqrt(sums.max_vertex_norm2), E);
    if (!out.wants_faces()) {
        for (int a = 0; a < cell.n_active; ++a)
            if (is_face(sums.area[a])) ++summary.n_faces;
        return summary;
    }
    // Rows without a face are 0: written row by row below when every input row is active
    // (the common case: each array is written once), else first for all rows.
    if (cell.n_active < n)
        for (int k = 0; k < n; ++k) out.zero_row(k);
    const detail::Pow2Scale L1(E), L2(2 * E), L3(3 * E);
    for (int a = 0; a < cell.n_active; ++a) {
        // Areas at the level of rounding noise (vertex or edge contact) are not faces.
        const double area_n = sums.area[a];
        if (!is_face(area_n)) {
            out.zero_row(cell.index[a]);
            continue;
        }
        ++summary.n_faces;
        const int k = cell.index[a];
        const int e = cell.row_exp[k];  // |r_k| = norm 2^e
        const double inv_norm = 1.0 / cell.row_norm[k];
        // e = 0 (rows in the safe range, the common case): the cell's own scales.
        const detail::Pow2Scale per_r2 = e == 0 ? L2 : detail::Pow2Scale(2 * E - e);
        const detail::Pow2Scale per_r3 = e == 0 ? L3 : detail::Pow2Scale(3 * E - e);
        if (out.face_areas) out.face_areas[k] = L2(area_n);
        if (out.gradient_f) out.gradient_f[k] = per_r2(area_n * inv_norm);  // A_k / |r_k|   SPEC (E21)
        if (!(out.face_centroids || out.gradient || out.gradient_R)) continue;
        // First moment about the input origin: about the normalised origin, plus the shift
        // times the area; back in the input frame.
        double moment[3];
        for (int l = 0; l < 3; ++l) moment[l] = sums.moment[a][l] + cell.shift[l] * area_n;
        // r_hat_k of the input row: the engines' normal unless the frame was reflected.
        double rhat[3] = {cell.normal[a][0], cell.normal[a][1], cell.normal[a][2]};
        if (cell.rotated) {
            const double m0 = moment[0], m1 = moment[1], m2 = moment[2];
            for (int l = 0; l < 3; ++l) {
                moment[l] = cell.frame[l][0] * m0 + cell.frame[l][1] * m1 + cell.frame[l][2] * m2;
                rhat[l] = detail::times_pow2(R[3 * k + l], -e) * inv_norm;
            }
        }
        // G = G^R + 2 (A_k / |r_k|) r_k, the second term as 2 A_k r_hat_k (SPEC E20): both in
        // units of L^2 when L / |r_k| is representable, so that they cancel before scaling
        // (tied f: G ~ A, G^R ~ A |c| / |r| may each be out of range while G is not).
        const detail::Pow2Scale per_r1 = e == 0 ? L1 : detail::Pow2Scale(E - e);
        for (int l = 0; l < 3; ++l) {
            const double gR_n = -moment[l] * inv_norm;  // G^R in units of L^3 / 2^e   SPEC (E21)
            if (out.face_centroids) out.face_centroids[3 * k + l] = L1(moment[l] / area_n);
            if (out.gradient_R) out.gradient_R[3 * k + l] = per_r3(gR_n);
            if (out.gradient)
                out.gradient[3 * k + l] = per_r1.plain ? L2(per_r1(gR_n) + 2.0 * area_n * rhat[l])
                                                       : per_r3(gR_n) + L2(2.0 * area_n * rhat[l]);
        }
    }
    return summary;
}

// Run an engine, `face_sums(const NormalisedCell&, FaceSums&, bool with_moments) -> Status`,
// on the cell {x : R x <= f} and fill the outputs.  A general-f cell whose origin is not
// strictly inside (even after normalise_cell moved it to its Chebyshev centre) is moved to an
// interior point first: with the origin outside, the signed pyramids of (E5) cancel.  The
// point is the area-weighted mean of the face centroids (a convex combination of boundary
// points, so inside P up to rounding), refined by at most `origin_passes` passes.
template <class FaceSumsFn>
CellSummary solve_cell(const double* R, const double* f, int n, const CellOutputs& out,
                       FaceSumsFn&& face_sums) noexcept {
    constexpr int origin_passes = 3;
    NormalisedCell cell;
    FaceSums sums;
    int bad_row = -1;
    Status status = normalise_cell(R, f, n, cell, bad_row);
    bool final_pass = status == Status::bounded;
    if (final_pass && f) {
        for (int pass = 0; pass < origin_passes && !origin_strictly_inside(cell); ++pass) {
            // "empty" here may only mean that the faces are small against the current
            // length scale (the origin is far away); any area at all gives a point.
            const Status trial = face_sums(cell, sums, true);
            double t[3] = {0.0, 0.0, 0.0}, total = 0.0;
            for (int a = 0; a < cell.n_active; ++a) {
                total += sums.area[a];
                for (int l = 0; l < 3; ++l) t[l] += sums.moment[a][l];
            }
            if (trial == Status::unbounded || !(total > 0.0)) {
                status = trial;
                final_pass = false;
                break;
            }
            for (int l = 0; l < 3; ++l) t[l] /= total;
            shift_origin(cell, t);
        }
    }
    if (final_pass) status = face_sums(cell, sums, out.wants_moments());
    CellSummary summary = write_cell_outputs(R, cell, sums, status, out);
    summary.bad_row = bad_row;
    return summary;
}

}  // namespace vorotrack
