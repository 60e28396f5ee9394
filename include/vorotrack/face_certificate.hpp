// vorotrack — certificates that a plane cannot cut a convex cell (cutoff mode's tracked
// rows; lammps/README.md and docs/tracking.md, "Tracking true Voronoi cells").
//
// A tracked cutoff cell follows a set S of tied rows, P(t) = {x : n_k(t) . x <= h_k(t),
// k in S} (SPEC E1, E2: r_k . x <= |r_k|^2 with n_k = r_k / |r_k|, h_k = |r_k|).  Another
// candidate j, the plane n_j . x <= h_j (|n_j| = 1), changes nothing while it cannot cut
// P(t), i.e. while max_{x in P(t)} n_j . x <= h_j.  LP duality gives a bound of that maximum
// that holds for *any* multipliers lambda_k >= 0 on any three rows k of S and any x in P(t):
//
//   n_j . x = sum lambda_k n_k . x + (n_j - sum lambda_k n_k) . x
//           <= sum lambda_k h_k(t) + |sum lambda_k n_k(t) - n_j(t)| |x|            (C1)
//
// since n_k . x <= h_k on P and lambda_k >= 0 (Cauchy-Schwarz for the rest).  A
// certificate is a basis: the three rows through the vertex of P that maximises n_j . x
// at the selection (n_j in the cone of their normals: the LP's dual solution).  At every
// step the multipliers are solved afresh on the current rows, n_j = sum lambda_k n_k over
// the three, and clamped at 0: while n_j stays in the cone (the basis stays dual
// feasible) the residual vanishes and (C1) is sum lambda_k h_k, the value of that
// vertex: the true maximum while it is a vertex of P, an upper bound in any case (weak
// duality).  When n_j leaves the cone (the maximum moved to another vertex) the clamped
// multipliers leave a residual and (C1) grows until the cell is selected again.  The
// bound follows the rows however badly conditioned the vertex is (nearly parallel faces:
// large multipliers, whose bound moves accordingly): a proof at every step, not a model
// of vertex motion.
//
// |x| is bounded the same way: the six certificates of +-e_a (a = x, y, z) give
// |x_a| <= A_a + B_a |x| on P with A_a = max(bound+, bound-) (the sums of lambda h) and
// B_a = max(|residual+|, |residual-|), so |x| <= |A| + |B| |x| (triangle inequality) and
//
//   |x| <= R_max = |A| / (1 - |B|)   when |B| < 1 (else no bound: the cell is reselected).  (C2)
//
// j cannot cut P(t) when (C1) with R_max is <= h_j(t) - certificate_tolerance rho0, or
// plainly when R_max <= h_j(t) - certificate_tolerance rho0 (a candidate that entered the
// list after the selection has only this test).  The margin covers the rounding of the
// bound: at the selection every term lambda_k h_k is <= the maximum <= rho0 (lambda >= 0,
// h > 0), so the sums carry a rounding of a few ulps of rho0.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "cell.hpp"

namespace vorotrack {

// The margin, relative to the cell's farthest vertex at its selection (rho0), by which a
// candidate's plane must clear its bound (C1)/(C2): far above the bound's rounding (a few
// ulps of rho0), far below any motion the tracker resolves.
inline constexpr double certificate_tolerance = 1e-9;
// Three rows meet in a vertex of P when the point lies within this (relative to the
// largest h of the cell) inside every other row; a near-vertex taken by rounding only
// makes a certificate a little less tight, never wrong ((C1) holds for any lambda >= 0).
inline constexpr double certificate_vertex_tolerance = 1e-9;
// Three unit normals whose determinant is below this in magnitude span no vertex (nearly
// dependent: the point would be far away or undefined).
inline constexpr double certificate_det_floor = 1e-12;

// Three rows (slots into the tracked rows S, in S's order) whose normals' cone held the
// direction at the selection.
struct PlaneCertificate {
    int32_t slot[3] = {0, 0, 0};
};

struct CandidateCertificate {
    int64_t key = 0;
    PlaneCertificate cert;
};

// The planes of tied rows: n_k = r_k / |r_k| (3 n), h_k = |r_k| (n).
inline void tied_row_planes(const double* R, int n, double* normals, double* h) noexcept {
    for (int k = 0; k < n; ++k) {
        const double* r = R + 3 * k;
        const double len = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
        h[k] = len;
        for (int l = 0; l < 3; ++l) normals[3 * k + l] = r[l] / len;
    }
}

namespace detail {
inline double dot3c(const double* a, const double* b) noexcept { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline void cross3c(const double* a, const double* b, double* c) noexcept {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}
}  // namespace detail

// The multipliers of u on the three normals n_a, n_b, n_c (u = sum lambda_m n_m, Cramer's
// rule): false when the normals are nearly dependent (no vertex).
inline bool basis_multipliers(const double* na, const double* nb, const double* nc, const double u[3],
                              double lambda[3]) noexcept {
    double bc[3], ca[3], ab[3];
    detail::cross3c(nb, nc, bc);
    detail::cross3c(nc, na, ca);
    detail::cross3c(na, nb, ab);
    const double det = detail::dot3c(na, bc);
    if (!(std::fabs(det) > certificate_det_floor)) return false;
    lambda[0] = detail::dot3c(bc, u) / det;
    lambda[1] = detail::dot3c(ca, u) / det;
    lambda[2] = detail::dot3c(ab, u) / det;
    return true;
}

// (C1)'s two parts on the current planes: sum lambda_k h_k and |sum lambda_k n_k - u|,
// lambda the basis's multipliers of u clamped at 0; false when the basis spans no vertex.
inline bool dual_bound_parts(const PlaneCertificate& c, const double* normals, const double* h, const double u[3],
                             double& sum, double& residual) noexcept {
    const double* n[3] = {normals + 3 * c.slot[0], normals + 3 * c.slot[1], normals + 3 * c.slot[2]};
    double lambda[3];
    if (!basis_multipliers(n[0], n[1], n[2], u, lambda)) return false;
    double res[3] = {-u[0], -u[1], -u[2]};
    sum = 0.0;
    for (int m = 0; m < 3; ++m) {
        const double lam = std::max(0.0, lambda[m]);
        sum += lam * h[c.slot[m]];
        for (int l = 0; l < 3; ++l) res[l] += lam * n[m][l];
    }
    residual = std::sqrt(detail::dot3c(res, res));
    return true;
}

// (C1): sum lambda_k h_k + |sum lambda_k n_k - u| R (inf when the basis spans no vertex).
inline double certified_bound(const PlaneCertificate& c, const double* normals, const double* h, const double u[3],
                              double R) noexcept {
    double sum = 0.0, residual = 0.0;
    if (!dual_bound_parts(c, normals, h, u, sum, residual)) return std::numeric_limits<double>::infinity();
    return residual > 0.0 ? sum + residual * R : sum;
}

// The axis directions of the six R_max certificates: +x, -x, +y, -y, +z, -z.
inline void certificate_axis(int a, double u[3]) noexcept {
    u[0] = u[1] = u[2] = 0.0;
    u[a / 2] = (a % 2 == 0) ? 1.0 : -1.0;
}

// What the test between selections (cutoff_tracked_rows) looked up for one cell's
// candidates at its last call: their keys, in the caller's order, and per candidate its
// slot in S (>= 0), or -2 - the index of its certificate in cands, or candidate_unlisted.
// Between reneighbourings a cell's candidates come in the same order every step, and one
// binary search in S and one in cands per candidate per step were most of that test's
// cost; the memo is valid while the keys match (checked at every call).  Not part of the
// certificates' value (not exported, saved or compared): a copy starts empty, and code
// that changes a certificate's keys or cands in place must call forget().  It costs 12
// bytes per candidate of the cell (~0.5 kB per cell at D = 2 in a dense packing).
class CandidateLookup {
public:
    static constexpr int32_t candidate_unlisted = -1;  // not in S and without a certificate
    CandidateLookup() = default;
    CandidateLookup(const CandidateLookup&) noexcept {}
    CandidateLookup& operator=(const CandidateLookup&) noexcept {
        forget();
        return *this;
    }
    void forget() noexcept {
        keys.clear();
        where.clear();
    }
    std::vector<int64_t> keys;
    std::vector<int32_t> where;
};

// One cell's certificates: the tracked rows S (keys, in order), rho0, the six axis
// certificates of (C2) and one certificate per other candidate (sorted by key).
struct CellCertificates {
    std::vector<int64_t> keys;
    double rho0 = 0.0;
    PlaneCertificate axis[6];
    std::vector<CandidateCertificate> cands;
    mutable CandidateLookup lookup;  // cutoff_tracked_rows' memo (see CandidateLookup)

    // The index in cands of key's certificate, or -1.
    int64_t find_index(int64_t key) const noexcept {
        auto it = std::lower_bound(cands.begin(), cands.end(), key,
                                   [](const CandidateCertificate& c, int64_t k) { return c.key < k; });
        return (it == cands.end() || it->key != key) ? -1 : static_cast<int64_t>(it - cands.begin());
    }
    const PlaneCertificate* find(int64_t key) const noexcept {
        const int64_t k = find_index(key);
        return k < 0 ? nullptr : &cands[static_cast<size_t>(k)].cert;
    }

    // (C2) on the current planes of S: R_max, or inf when |B| >= 1.  With `box` (6 values,
    // in certificate_axis order) also the box that holds the cell: +-x_a <= box[2a + s]
    // on it (the axis bounds (C1) at R_max).
    double radius_bound(const double* normals, const double* h, double* box = nullptr) const noexcept {
        constexpr double inf = std::numeric_limits<double>::infinity();
        double sums[6], residuals[6], A2 = 0.0, B2 = 0.0;
        for (int a = 0; a < 6; ++a) {
            double u[3];
            certificate_axis(a, u);
            if (!dual_bound_parts(axis[a], normals, h, u, sums[a], residuals[a])) return inf;
        }
        for (int a = 0; a < 3; ++a) {
            const double Aa = std::max(sums[2 * a], sums[2 * a + 1]);
            const double Ba = std::max(residuals[2 * a], residuals[2 * a + 1]);
            A2 += Aa * Aa;
            B2 += Ba * Ba;
        }
        const double B = std::sqrt(B2);
        if (!(B < 1.0)) return inf;
        const double R = std::sqrt(A2) / (1.0 - B);
        if (box)
            for (int a = 0; a < 6; ++a) box[a] = residuals[a] > 0.0 ? sums[a] + residuals[a] * R : sums[a];
        return R;
    }
};

// The support of the box of radius_bound in direction u: an upper bound of u . x on the
// cell (u_a x_a <= u_a box[2a] for u_a >= 0, <= -u_a box[2a + 1] otherwise).
inline double box_support(const double box[6], const double u[3]) noexcept {
    double s = 0.0;
    for (int a = 0; a < 3; ++a) s += u[a] >= 0.0 ? u[a] * box[2 * a] : -u[a] * box[2 * a + 1];
    return s;
}

// The vertices of P = {n_k . x <= h_k} (n rows, tied: h_k > 0, the origin inside), each
// with the three rows that define it; a degenerate point (four or more rows) appears once
// per triple, so the cone of some triple holds every direction that point maximises.
// Found by trying every triple (n is small: the cut rows of one cell), which keeps this an
// independent computation of the cell, not the engines'.
class CellVertices {
public:
    struct Vertex {
        double x[3];
        int32_t slot[3];
        double inv[9];  // rows: (n_j x n_k, n_k x n_i, n_i x n_j) / det, so lambda = inv u
    };

    void build(const double* normals, const double* h, int n) {
        v_.clear();
        double hmax = 0.0;
        for (int k = 0; k < n; ++k) hmax = std::max(hmax, h[k]);
        const double slack = certificate_vertex_tolerance * hmax;
        int last_out = 0;
        for (int i = 0; i < n; ++i)
            for (int j = i + 1; j < n; ++j) {
                double c_ij[3];
                cross(normals + 3 * i, normals + 3 * j, c_ij);
                for (int k = j + 1; k < n; ++k) {
                    const double* nk = normals + 3 * k;
                    const double det = dot(nk, c_ij);
                    if (!(std::fabs(det) > certificate_det_floor)) continue;
                    Vertex w;
                    double c_jk[3], c_ki[3];
                    cross(normals + 3 * j, nk, c_jk);
                    cross(nk, normals + 3 * i, c_ki);
                    for (int l = 0; l < 3; ++l) {
                        w.inv[l] = c_jk[l] / det;
                        w.inv[3 + l] = c_ki[l] / det;
                        w.inv[6 + l] = c_ij[l] / det;
                        w.x[l] = (h[i] * c_jk[l] + h[j] * c_ki[l] + h[k] * c_ij[l]) / det;
                    }
                    // the row that rejected the last point first: most points are cut off by a few rows
                    if (dot(normals + 3 * last_out, w.x) > h[last_out] + slack) continue;
                    bool inside = true;
                    for (int m = 0; m < n && inside; ++m) {
                        inside = dot(normals + 3 * m, w.x) <= h[m] + slack;
                        if (!inside) last_out = m;
                    }
                    if (!inside) continue;
                    w.slot[0] = i;
                    w.slot[1] = j;
                    w.slot[2] = k;
                    v_.push_back(w);
                }
            }
    }

    bool empty() const noexcept { return v_.empty(); }

    // The certificate of direction u (unit): among the vertices that maximise u . x (within
    // the rounding band `band`), the basis that holds u deepest inside its cone (largest
    // smallest multiplier, so it stays dual feasible longest as the rows move; at a
    // degenerate point some triple holds u).  Returns its bound (C1) at R (inf when there
    // is no vertex).
    double certify(const double* normals, const double* h, const double u[3], double R, double band,
                   PlaneCertificate& out) const noexcept {
        double best = -std::numeric_limits<double>::infinity();
        for (const Vertex& w : v_) best = std::max(best, dot(u, w.x));
        double deepest = -std::numeric_limits<double>::infinity();
        bool found = false;
        for (const Vertex& w : v_) {
            if (dot(u, w.x) < best - band) continue;
            double depth = std::numeric_limits<double>::infinity();
            for (int m = 0; m < 3; ++m) depth = std::min(depth, dot(w.inv + 3 * m, u));
            if (depth > deepest) {
                deepest = depth;
                for (int m = 0; m < 3; ++m) out.slot[m] = w.slot[m];
                found = true;
            }
        }
        return found ? certified_bound(out, normals, h, u, R) : std::numeric_limits<double>::infinity();
    }

private:
    static double dot(const double* a, const double* b) noexcept { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
    static void cross(const double* a, const double* b, double* c) noexcept {
        c[0] = a[1] * b[2] - a[2] * b[1];
        c[1] = a[2] * b[0] - a[0] * b[2];
        c[2] = a[0] * b[1] - a[1] * b[0];
    }
    std::vector<Vertex> v_;
};

// The certificates of every tracked cutoff cell, by cell id: what moves with a particle
// between ranks and goes to a restart file (export_cell / import_cell, save / restore).
class CutoffCertificates {
public:
    const CellCertificates* find(int64_t id) const {
        const auto it = cells_.find(id);
        return it == cells_.end() ? nullptr : &it->second;
    }
    void put(int64_t id, CellCertificates c) { cells_[id] = std::move(c); }
    void erase(int64_t id) { cells_.erase(id); }
    void clear() { cells_.clear(); }
    size_t size() const noexcept { return cells_.size(); }
    template <class Keep>
    void keep_if(Keep keep) {
        for (auto it = cells_.begin(); it != cells_.end();) it = keep(it->first) ? std::next(it) : cells_.erase(it);
    }

    // One cell's certificates as doubles: [n, rho0, keys (bit copies) x n, 6 x 3 slots, m,
    // (key bits, 3 slots) x m]; empty when the cell has none.
    std::vector<double> export_cell(int64_t id) const {
        std::vector<double> out;
        const CellCertificates* c = find(id);
        if (!c) return out;
        out.push_back(static_cast<double>(c->keys.size()));
        out.push_back(c->rho0);
        for (int64_t k : c->keys) out.push_back(bits(k));
        for (const PlaneCertificate& p : c->axis) put_plane(p, out);
        out.push_back(static_cast<double>(c->cands.size()));
        for (const CandidateCertificate& cc : c->cands) {
            out.push_back(bits(cc.key));
            put_plane(cc.cert, out);
        }
        return out;
    }
    // export_cell(id).size(), without building it.
    int64_t export_size(int64_t id) const {
        const CellCertificates* c = find(id);
        return c ? export_length(*c) : 0;
    }
    // The longest export_cell over every cell (0: none): what a cell's certificates add
    // to a migrating atom at most.
    int64_t max_export_size() const {
        int64_t m = 0;
        for (const auto& kv : cells_) m = std::max(m, export_length(kv.second));
        return m;
    }
    // Install an export_cell state (size 0: the cell has none).  False (nothing changed),
    // with *why, when it is not one a selection could have stored.
    bool import_cell(int64_t id, const double* s, int64_t size, std::string* why = nullptr) {
        CellCertificates c;
        const std::string problem = parse(s, size, c);
        if (!problem.empty()) {
            if (why) *why = "not valid cell certificates: " + problem;
            return false;
        }
        if (size == 0)
            cells_.erase(id);
        else
            cells_[id] = std::move(c);
        return true;
    }

    // Every cell: [cells, (id bits, length, export_cell) x cells], ids ascending.
    std::vector<double> save() const {
        std::vector<int64_t> ids;
        for (const auto& kv : cells_) ids.push_back(kv.first);
        std::sort(ids.begin(), ids.end());
        std::vector<double> out = {static_cast<double>(ids.size())};
        for (int64_t id : ids) {
            const std::vector<double> e = export_cell(id);
            out.push_back(bits(id));
            out.push_back(static_cast<double>(e.size()));
            out.insert(out.end(), e.begin(), e.end());
        }
        return out;
    }
    // Read a save() from data[0, size): the values it used (*used), or -1 with *why.
    static int64_t restore_into(CutoffCertificates& into, const double* data, int64_t size, std::string* why) {
        auto fail = [&](const std::string& w) {
            if (why) *why = "not valid saved certificates: " + w;
            return int64_t(-1);
        };
        if (size < 1 || !whole(data[0]) || data[0] > static_cast<double>(size)) return fail("no cell count");
        const int64_t cells = static_cast<int64_t>(data[0]);
        int64_t at = 1;
        for (int64_t c = 0; c < cells; ++c) {
            if (at + 2 > size || !whole(data[at + 1]) || at + 2 + static_cast<int64_t>(data[at + 1]) > size)
                return fail("a cell's entry does not fit");
            int64_t id;
            std::memcpy(&id, data + at, sizeof id);
            const int64_t len = static_cast<int64_t>(data[at + 1]);
            if (into.cells_.count(id)) return fail("a cell id repeats");
            CellCertificates cc;
            const std::string problem = parse(data + at + 2, len, cc);
            if (!problem.empty() || len == 0) return fail(problem.empty() ? "an empty cell entry" : problem);
            into.cells_[id] = std::move(cc);
            at += 2 + len;
        }
        return at;
    }

private:
    // export_cell's layout: [n, rho0, keys x n, 6 axis planes, m, (key, plane) x m]
    static int64_t export_length(const CellCertificates& c) noexcept {
        return 2 + static_cast<int64_t>(c.keys.size()) + 6 * plane_values + 1 +
               (plane_values + 1) * static_cast<int64_t>(c.cands.size());
    }
    static double bits(int64_t k) noexcept {
        double b;
        std::memcpy(&b, &k, sizeof b);
        return b;
    }
    static bool whole(double x) noexcept { return x >= 0.0 && x <= 9007199254740992.0 && x == std::floor(x); }
    static constexpr int64_t plane_values = 3;  // a certificate: its three slots
    static void put_plane(const PlaneCertificate& p, std::vector<double>& out) {
        for (int m = 0; m < 3; ++m) out.push_back(static_cast<double>(p.slot[m]));
    }
    static bool get_plane(const double* s, int64_t n, PlaneCertificate& p) noexcept {
        for (int m = 0; m < 3; ++m) {
            if (!whole(s[m]) || !(s[m] < static_cast<double>(n))) return false;
            p.slot[m] = static_cast<int32_t>(s[m]);
        }
        return p.slot[0] != p.slot[1] && p.slot[1] != p.slot[2] && p.slot[0] != p.slot[2];
    }
    // Why s[0, size) is not an export_cell state ("" when it is; size 0 is none).
    static std::string parse(const double* s, int64_t size, CellCertificates& c) {
        if (size == 0) return "";
        if (size < 2 || !whole(s[0]) || s[0] < 3.0 || s[0] > static_cast<double>(max_rows))
            return "the number of tracked rows is not between 3 and the row capacity";
        const int64_t n = static_cast<int64_t>(s[0]);
        const int64_t head = 2 + n + 6 * plane_values + 1;
        if (size < head || !(std::isfinite(s[1]) && s[1] >= 0.0)) return "it is shorter than its header or rho0 < 0";
        c.rho0 = s[1];
        c.keys.resize(static_cast<size_t>(n));
        std::memcpy(c.keys.data(), s + 2, sizeof(int64_t) * static_cast<size_t>(n));
        std::vector<int64_t> sorted = c.keys;
        std::sort(sorted.begin(), sorted.end());
        if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) return "a tracked key repeats";
        for (int a = 0; a < 6; ++a)
            if (!get_plane(s + 2 + n + plane_values * a, n, c.axis[a])) return "an axis certificate's rows are not three slots";
        const double m = s[head - 1];
        if (!whole(m) || head + (plane_values + 1) * m != static_cast<double>(size)) return "its candidate entries do not fit";
        c.cands.resize(static_cast<size_t>(m));
        for (size_t k = 0; k < c.cands.size(); ++k) {
            const double* e = s + head + (plane_values + 1) * static_cast<int64_t>(k);
            std::memcpy(&c.cands[k].key, e, sizeof(int64_t));
            if (!get_plane(e + 1, n, c.cands[k].cert)) return "a candidate certificate's rows are not three slots";
            if (k > 0 && !(c.cands[k - 1].key < c.cands[k].key)) return "candidate keys are not ascending";
            if (std::binary_search(sorted.begin(), sorted.end(), c.cands[k].key)) return "a candidate is a tracked row";
        }
        return "";
    }

    std::unordered_map<int64_t, CellCertificates> cells_;
};

}  // namespace vorotrack
