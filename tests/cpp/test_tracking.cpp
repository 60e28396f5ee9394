// The tracker's untied rows, open cells and folded step (tracker.hpp):
//   untied_gradient  dV/df and dV/dR at fixed f (SPEC E21) against central differences
//   untied_tracking  V0 + G^R0 : dR + G^f0 . df against exact volumes: second order, and
//                    the offsets' term is what makes it so
//   untied_state     untied states export, import, save (format 4) and restore bit for bit
//   format3          a save written by the tracker before untied rows (format 3) restores
//                    and continues exactly as a tracker that never stopped
//   open_cells       an open cell is recomputed only when its recession direction fails;
//                    over random motion, every cell reported open is open
//   folded_step      new, grown and known cells in one step, 1 and 2 threads: the same bits
//
//   test_tracking [GROUP]
#include <vorotrack/vorotrack.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "test_groups.hpp"
#include "test_random.hpp"
#include "tracker_fixture.hpp"

namespace vt = vorotrack;

namespace {

using vorotrack_test::Rng;

// Central differences in f and R agree with the analytic partials to this, relative to the
// largest partial of the cell (step 1e-6 of the cell size: truncation ~1e-12, rounding ~1e-10).
constexpr double fd_step = 1e-6;
constexpr double fd_tolerance = 1e-6;

struct UntiedCell {
    std::vector<double> R, f;
    std::vector<int64_t> keys;
    int n() const { return static_cast<int>(keys.size()); }
};

// A bounded random cell in untied form: random tied rows r_k written as (s r_hat, s |r|)
// with s in [0.5, 2], one wall through the centre (R = a n, f = 0, SPEC §3.6) and, when
// `outside`, a row with its plane beyond the centre (f < 0: the centre outside the cell,
// as for a radical row with lambda <= 0, SPEC E48).
UntiedCell untied_cell(Rng& rng, int n, bool outside) {
    UntiedCell c;
    for (int k = 0; k < n; ++k) {
        double u[3];
        rng.unit(u);
        const double h = rng.uniform(0.45, 0.5), s = rng.uniform(0.5, 2.0);
        for (double v : u) c.R.push_back(s * v);
        c.f.push_back(s * h);
        c.keys.push_back(k);
    }
    for (int a = 0; a < 6; ++a) {  // bounded for certain
        for (int l = 0; l < 3; ++l) c.R.push_back(l == a / 2 ? (a % 2 ? -1.0 : 1.0) : 0.0);
        c.f.push_back(0.6);
        c.keys.push_back(50 + a);
    }
    double w[3];
    rng.unit(w);
    const double a = rng.uniform(0.5, 1.0);
    for (double v : w) c.R.push_back(a * v);
    c.f.push_back(outside ? -0.1 * a : 0.0);
    c.keys.push_back(-1);  // a wall's key
    return c;
}

double volume_of(const double* R, const double* f, int n) {
    return vt::compute_cell(vt::Engine::automatic, R, f, n, vt::CellOutputs{}).volume;
}

void test_untied_gradient() {
    Rng rng(11, 3);
    for (int trial = 0; trial < 40; ++trial) {
        UntiedCell c = untied_cell(rng, 6 + trial % 9, trial % 2 == 1);
        const int n = c.n();
        std::vector<double> GR(3 * n), Gf(n);
        vt::CellOutputs out;
        out.gradient_R = GR.data();
        out.gradient_f = Gf.data();
        const vt::CellSummary cs = vt::compute_cell(vt::Engine::automatic, c.R.data(), c.f.data(), n, out);
        CHECK(cs.status == vt::Status::bounded);
        double scale = 0.0;
        for (double g : GR) scale = std::max(scale, std::fabs(g));
        for (double g : Gf) scale = std::max(scale, std::fabs(g));
        for (int k = 0; k < n; ++k) {
            std::vector<double> f = c.f;
            f[k] = c.f[k] + fd_step;
            const double up = volume_of(c.R.data(), f.data(), n);
            f[k] = c.f[k] - fd_step;
            const double down = volume_of(c.R.data(), f.data(), n);
            CHECK_NEAR((up - down) / (2 * fd_step), Gf[k], fd_tolerance * scale);  // A_k / |r_k|
            for (int l = 0; l < 3; ++l) {
                std::vector<double> R = c.R;
                R[3 * k + l] = c.R[3 * k + l] + fd_step;
                const double up_r = volume_of(R.data(), c.f.data(), n);
                R[3 * k + l] = c.R[3 * k + l] - fd_step;
                const double down_r = volume_of(R.data(), c.f.data(), n);
                CHECK_NEAR((up_r - down_r) / (2 * fd_step), GR[3 * k + l], fd_tolerance * scale);
            }
        }
    }
}

// One untied cell tracked with a threshold it never reaches: the tracker's volume after a
// move t (dR, df) from the reference, and the exact one.
struct Move {
    double tracked, exact, V0;
};
Move tracked_move(const UntiedCell& c, const std::vector<double>& dR, const std::vector<double>& df, double t) {
    vt::VolumeTracker tracker(1e300, 1.0);
    const int n = c.n();
    const int64_t offsets[2] = {0, n};
    double V0 = 0.0, V = 0.0;
    vt::StepOutputs out;
    out.volumes = &V0;
    tracker.step(c.R.data(), c.keys.data(), offsets, 1, nullptr, nullptr, out, 1, -1, c.f.data());
    std::vector<double> R(c.R), f(c.f);
    for (int i = 0; i < 3 * n; ++i) R[i] += t * dR[i];
    for (int i = 0; i < n; ++i) f[i] += t * df[i];
    out.volumes = &V;
    int32_t e = -2;
    out.evaluations = &e;
    tracker.step(R.data(), c.keys.data(), offsets, 1, nullptr, nullptr, out, 1, -1, f.data());
    CHECK(e == static_cast<int32_t>(vt::Evaluation::approximate));
    return {V, volume_of(R.data(), f.data(), n), V0};
}

void test_untied_tracking() {
    Rng rng(12, 3);
    int second_order = 0, trials = 30;
    for (int trial = 0; trial < trials; ++trial) {
        const UntiedCell c = untied_cell(rng, 8 + trial % 6, trial % 3 == 0);
        const int n = c.n();
        std::vector<double> dR(3 * n), df(n), none(n, 0.0);
        for (double& x : dR) x = rng.uniform(-1.0, 1.0);
        for (double& x : df) x = rng.uniform(-1.0, 1.0);
        const Move a = tracked_move(c, dR, df, 2e-3), b = tracked_move(c, dR, df, 1e-3);
        const double ea = std::fabs(a.tracked - a.exact), eb = std::fabs(b.tracked - b.exact);
        // Moves of 2e-3 of the cell's size: the offsets' first-order term alone is ~1e-3 V0,
        // the second-order error ~1e-5 V0.
        CHECK(ea <= 1e-4 * a.V0);
        // Second order: halving the move quarters the error (3x-5x allows the cubic term).
        if (eb > 0.0 && ea / eb > 3.0 && ea / eb < 5.0) ++second_order;
        // A pure change of the offsets is followed too (a wall moving along its normal).
        const Move w = tracked_move(c, std::vector<double>(3 * n, 0.0), df, 1e-3);
        CHECK(std::fabs(w.tracked - w.exact) <= 1e-4 * w.V0);
        CHECK(std::fabs(w.exact - w.V0) > 1e-5 * w.V0);  // the offsets' move changed the volume
    }
    CHECK(second_order >= trials * 8 / 10);
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}

void test_untied_state() {
    Rng rng(13, 3);
    for (vt::UpdateRule rule : {vt::UpdateRule::paper, vt::UpdateRule::tolerance}) {
        vt::VolumeTracker t(2e-3, 1.0, vt::TrackMode::approx, vt::Engine::automatic, rule, 1e-5);
        // Two untied cells and one tied cell in one step.
        std::vector<UntiedCell> cells = {untied_cell(rng, 9, false), untied_cell(rng, 7, true), untied_cell(rng, 8, false)};
        auto step = [&](vt::VolumeTracker& tr, std::vector<double>& V) {
            std::vector<double> R, f;
            std::vector<int64_t> keys, offsets{0};
            for (const UntiedCell& c : cells) {
                R.insert(R.end(), c.R.begin(), c.R.end());
                f.insert(f.end(), c.f.begin(), c.f.end());
                keys.insert(keys.end(), c.keys.begin(), c.keys.end());
                offsets.push_back(static_cast<int64_t>(keys.size()));
            }
            const int64_t ids[3] = {4, -9, 12};
            const uint8_t untied[3] = {1, 1, 0};  // cell 12 tied: its rows' own f = |r|^2
            V.assign(3, 0.0);
            vt::StepOutputs out;
            out.volumes = V.data();
            tr.step(R.data(), keys.data(), offsets.data(), 3, ids, nullptr, out, 1, -1, f.data(), untied);
        };
        std::vector<double> V;
        for (int s = 0; s < 3; ++s) {
            step(t, V);
            for (UntiedCell& c : cells) {
                for (double& x : c.R) x *= 1.0 + 5e-4 * rng.uniform(-1.0, 1.0);
                for (double& x : c.f) x += 5e-4 * rng.uniform(-1.0, 1.0);
            }
        }
        const std::vector<double> s4 = t.export_cell(4), s12 = t.export_cell(12);
        CHECK(static_cast<int>(s4.size()) == vt::VolumeTracker::untied_state_size(cells[0].n()));
        CHECK(static_cast<int>(s12.size()) == vt::VolumeTracker::state_size(cells[2].n()));
        CHECK(vt::VolumeTracker::state_problem(s4.data(), static_cast<int64_t>(s4.size())).empty());
        std::vector<double> bad = s4;
        bad[vt::VolumeTracker::state_size(cells[0].n())] = std::numeric_limits<double>::quiet_NaN();  // f0
        CHECK(!vt::VolumeTracker::state_problem(bad.data(), static_cast<int64_t>(bad.size())).empty());
        bad = s4;
        bad.pop_back();  // neither 5 + 7n nor 5 + 9n values
        CHECK(!vt::VolumeTracker::state_problem(bad.data(), static_cast<int64_t>(bad.size())).empty());
        const std::vector<double> saved = t.save();
        CHECK(saved[1] == 4.0);
        vt::VolumeTracker u, w(2e-3, 1.0, vt::TrackMode::approx, vt::Engine::automatic, rule, 1e-5);
        std::string why;
        CHECK(u.restore(saved.data(), static_cast<int64_t>(saved.size()), &why));
        CHECK(same_bits(u.save(), saved));
        for (int64_t id : t.cell_ids()) {  // cell by cell, as a fix's restart moves them
            const std::vector<double> st = t.export_cell(id);
            CHECK(w.import_cell(id, st.data(), static_cast<int64_t>(st.size())));
        }
        w.set_counters(t.counters());
        // The restored trackers continue exactly as the original.
        for (int s = 0; s < 4; ++s) {
            std::vector<double> a, b, c;
            step(t, a);
            step(u, b);
            step(w, c);
            CHECK(same_bits(a, b) && same_bits(a, c));
            for (UntiedCell& cell : cells)
                for (double& x : cell.f) x += 5e-4 * rng.uniform(-1.0, 1.0);
        }
        // Damage in the size field of a format-4 cell is refused.
        std::vector<double> broken = saved;
        broken[17 + 1] = 1e300;
        CHECK(!u.restore(broken.data(), static_cast<int64_t>(broken.size()), &why));
        broken[17 + 1] = saved[17 + 1] + 1;
        CHECK(!u.restore(broken.data(), static_cast<int64_t>(broken.size()), &why));
        // Cells that change form are updated exactly, as a contact change.
        const int64_t before = t.counters().contact_change;
        cells.push_back(cells[0]);  // keep sizes; switch cell 4 to tied
        cells.pop_back();
        {
            std::vector<double> R, f;
            std::vector<int64_t> keys, offsets{0};
            for (const UntiedCell& c : cells) {
                R.insert(R.end(), c.R.begin(), c.R.end());
                f.insert(f.end(), c.f.begin(), c.f.end());
                keys.insert(keys.end(), c.keys.begin(), c.keys.end());
                offsets.push_back(static_cast<int64_t>(keys.size()));
            }
            const int64_t ids[3] = {4, -9, 12};
            const uint8_t untied[3] = {0, 1, 1};
            double Vs[3];
            int32_t e[3];
            vt::StepOutputs out;
            out.volumes = Vs;
            out.evaluations = e;
            t.step(R.data(), keys.data(), offsets.data(), 3, ids, nullptr, out, 1, -1, f.data(), untied);
            CHECK(e[0] == static_cast<int32_t>(vt::Evaluation::contact_change));
            CHECK(e[2] == static_cast<int32_t>(vt::Evaluation::contact_change));
            CHECK(t.counters().contact_change == before + 2);
        }
    }
}

// Equal lengths and every value within rel_tol relative (exactly equal where zero or not
// finite): states made by engines that round differently in the last bits.
bool close_values(const std::vector<double>& a, const std::vector<double>& b, double rel_tol) {
    if (a.size() != b.size()) return false;
    for (size_t k = 0; k < a.size(); ++k) {
        if (a[k] == b[k] || (std::isnan(a[k]) && std::isnan(b[k]))) continue;
        if (!std::isfinite(a[k]) || !std::isfinite(b[k])) return false;
        if (std::fabs(a[k] - b[k]) > rel_tol * std::max(std::fabs(a[k]), std::fabs(b[k]))) return false;
    }
    return true;
}

// The save file was written by an older engine: volumes and gradients may differ from
// today's in the last bits (tracked volumes to ~1e-15 relative; the derivatives of tiny
// faces more), never in structure.
constexpr double format3_rel_tol = 1e-9;

// One double per line as the hex digits of its 64 bits.
std::vector<double> read_hex_doubles(const char* path) {
    std::ifstream in(path);
    std::vector<double> out;
    std::string line;
    while (std::getline(in, line)) {
        const std::uint64_t bits = std::strtoull(line.c_str(), nullptr, 16);
        double x;
        std::memcpy(&x, &bits, sizeof x);
        out.push_back(x);
    }
    return out;
}

#ifndef VOROTRACK_TEST_DATA
#define VOROTRACK_TEST_DATA "tests/cpp/data"
#endif

void test_format3() {
    const std::vector<double> old = read_hex_doubles(VOROTRACK_TEST_DATA "/format3_save.txt");
    CHECK(old.size() > 17 && old[1] == 3.0);
    if (old.size() <= 17) return;
    vt::VolumeTracker restored;
    std::string why;
    CHECK(restored.restore(old.data(), static_cast<int64_t>(old.size()), &why));
    // The same scenario run by today's tracker: the same save (tied cells still save as
    // format 3; values to the engines' rounding), and the restored tracker continues as the
    // one that never stopped; restored from today's own save, bit for bit.
    vt::VolumeTracker fresh = vorotrack_test::fixture_tracker();
    std::vector<double> v;
    vorotrack_test::fixture_steps(fresh, 0, 6, v);
    const std::vector<double> today = fresh.save();
    CHECK(today.size() == old.size() && today[1] == 3.0);
    CHECK(close_values(today, old, format3_rel_tol));
    vt::VolumeTracker again;
    CHECK(again.restore(today.data(), static_cast<int64_t>(today.size()), &why));
    std::vector<double> a, b, c;
    vorotrack_test::fixture_steps(fresh, 6, 5, a);
    vorotrack_test::fixture_steps(restored, 6, 5, b);
    vorotrack_test::fixture_steps(again, 6, 5, c);
    CHECK(close_values(a, b, format3_rel_tol));
    CHECK(same_bits(a, c));
    CHECK(close_values(fresh.save(), restored.save(), format3_rel_tol));
    CHECK(same_bits(fresh.save(), again.save()));
}

// An open cell: n rows, their normals in the lower half-space (a cone open upward), at
// least `depth` below the horizontal (before normalising).
std::vector<double> cone(Rng& rng, int n, double depth = 0.3) {
    std::vector<double> R;
    for (int k = 0; k < n; ++k) {
        double u[3];
        rng.unit(u);
        u[2] = -std::fabs(u[2]) - depth;
        const double s = rng.uniform(0.45, 0.5) / std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
        for (double x : u) R.push_back(s * x);
    }
    return R;
}

void test_open_cells() {
    Rng rng(14, 3);
    for (vt::UpdateRule rule : {vt::UpdateRule::paper, vt::UpdateRule::tolerance}) {
        // Rows that move far past the threshold but keep the cone open: never recomputed.
        vt::VolumeTracker t(1e-3, 1.0, vt::TrackMode::approx, vt::Engine::automatic, rule, 1e-5);
        std::vector<double> R = cone(rng, 4);
        const std::vector<int64_t> keys = {1, 2, 3, 4};
        const int64_t offsets[2] = {0, 4};
        double V;
        int32_t e;
        vt::StepOutputs out;
        out.volumes = &V;
        out.evaluations = &e;
        t.step(R.data(), keys.data(), offsets, 1, nullptr, nullptr, out);
        CHECK(e == static_cast<int32_t>(vt::Evaluation::new_cell) && std::isinf(V));
        for (int s = 0; s < 50; ++s) {
            for (int i = 0; i < 12; ++i)
                if (i % 3 != 2) R[i] *= 1.0 + 0.01 * rng.uniform(-1.0, 1.0);  // 1e-2: 10x the paper threshold
            t.step(R.data(), keys.data(), offsets, 1, nullptr, nullptr, out);
            CHECK(e == static_cast<int32_t>(vt::Evaluation::approximate) && std::isinf(V));
            CHECK(std::isinf(volume_of(R.data(), nullptr, 4)));
        }
        CHECK(t.counters().unbounded_reference == 0);
        // A row turning upward closes the cell: an exact update, bounded.  Four rows whose
        // normals span the horizontal plane positively, and a fifth pointing down.
        const std::vector<int64_t> keys5 = {1, 2, 3, 4, 5};
        const int64_t offsets5[2] = {0, 5};
        std::vector<double> R5 = {0.3, 0.0, -0.3, -0.3, 0.0, -0.3, 0.0, 0.3, -0.3, 0.0, -0.3, -0.3, 0.0, 0.0, -0.01};
        t.step(R5.data(), keys5.data(), offsets5, 1, nullptr, nullptr, out);  // a new contact
        CHECK(e == static_cast<int32_t>(vt::Evaluation::contact_change));
        const bool open_before = std::isinf(V);
        int closed_at = -1;
        for (int s = 0; s < 400 && closed_at < 0; ++s) {
            R5[14] += 0.002;  // the new row turns up through the horizontal: the cone closes
            t.step(R5.data(), keys5.data(), offsets5, 1, nullptr, nullptr, out);
            const bool exact_open = std::isinf(volume_of(R5.data(), nullptr, 5));
            if (!exact_open) {
                closed_at = s;
                CHECK(e != static_cast<int32_t>(vt::Evaluation::approximate));  // recomputed at once
                CHECK(std::isfinite(V));
            } else {
                CHECK(std::isinf(V));
            }
        }
        CHECK(open_before && closed_at >= 0);
    }
    // Random motion of many open and nearly open cells: a cell the tracker reports open is
    // open; a closed cell is never reported open.
    vt::VolumeTracker t(1e-3, 1.0);
    const int m = 60;
    std::vector<std::vector<double>> cells;
    std::vector<int64_t> keys, offsets{0};
    for (int c = 0; c < m; ++c) {
        cells.push_back(cone(rng, 3 + c % 4, 0.05));
        for (int k = 0; k < 3 + c % 4; ++k) keys.push_back(k);
        offsets.push_back(static_cast<int64_t>(keys.size()));
    }
    int opened = 0, closed = 0, skipped = 0;
    for (int s = 0; s < 60; ++s) {
        std::vector<double> R;
        for (auto& c : cells) {
            for (double& x : c) x += 0.05 * rng.uniform(-1.0, 1.0);
            R.insert(R.end(), c.begin(), c.end());
        }
        std::vector<double> V(m);
        std::vector<int32_t> e(m);
        vt::StepOutputs out;
        out.volumes = V.data();
        out.evaluations = e.data();
        t.step(R.data(), keys.data(), offsets.data(), m, nullptr, nullptr, out);
        for (int c = 0; c < m; ++c) {
            const int n = static_cast<int>(offsets[c + 1] - offsets[c]);
            const double exact = volume_of(R.data() + 3 * offsets[c], nullptr, n);
            if (std::isinf(exact)) {
                ++opened;
                if (e[c] == static_cast<int32_t>(vt::Evaluation::approximate)) ++skipped;
            } else {
                ++closed;
            }
            CHECK(std::isinf(V[c]) == std::isinf(exact));
            if (std::isfinite(exact) && e[c] != static_cast<int32_t>(vt::Evaluation::approximate)) {
                CHECK(V[c] == exact);
            }
        }
    }
    CHECK(opened > 0 && closed > 0 && skipped > 0);
    std::printf("open_cells: %d open and %d closed cell-steps, %d open ones not recomputed\n", opened, closed, skipped);
}

void test_folded_step() {
    Rng rng(15, 3);
    // Cells that are new, grow (more rows than their block holds), stay, or change, in
    // every step; the same steps on 1 and 2 threads give the same bits and counters.
    vt::VolumeTracker one(2e-3, 1.0), two(2e-3, 1.0);
    const int m = 300;
    for (int s = 0; s < 8; ++s) {
        std::vector<double> R;
        std::vector<int64_t> keys, offsets{0}, ids;
        for (int c = 0; c < m; ++c) {
            if ((c + s) % 7 == 0) continue;  // cells that come and go
            const int n = 8 + (c % 5) + ((c + s) % 11 == 0 ? s : 0);  // some grow
            Rng cell_rng(1000 + static_cast<std::uint64_t>(c), 9);
            for (int k = 0; k < n; ++k) {
                double u[3];
                cell_rng.unit(u);
                const double r = cell_rng.uniform(0.45, 0.5) * (1.0 + 1e-3 * s * rng.uniform(-1.0, 1.0));
                for (double x : u) R.push_back(r * x);
                keys.push_back(k);
            }
            offsets.push_back(static_cast<int64_t>(keys.size()));
            ids.push_back(c % 2 ? c : -c - 1);  // dense and hash-map ids
        }
        const int64_t mm = static_cast<int64_t>(ids.size());
        std::vector<double> V1(mm), V2(mm);
        std::vector<int32_t> e1(mm), e2(mm);
        vt::StepOutputs o1, o2;
        o1.volumes = V1.data(), o1.evaluations = e1.data();
        o2.volumes = V2.data(), o2.evaluations = e2.data();
        one.step(R.data(), keys.data(), offsets.data(), mm, ids.data(), nullptr, o1, 1);
        two.step(R.data(), keys.data(), offsets.data(), mm, ids.data(), nullptr, o2, 2);
        CHECK(same_bits(V1, V2) && e1 == e2);
        for (int64_t c = 0; c < mm; ++c) {  // every exact evaluation is the engine's volume
            if (e1[c] == static_cast<int32_t>(vt::Evaluation::approximate)) continue;
            const int n = static_cast<int>(offsets[c + 1] - offsets[c]);
            const double exact = volume_of(R.data() + 3 * offsets[c], nullptr, n);
            CHECK(V1[c] == exact || (std::isinf(V1[c]) && std::isinf(exact)));
        }
    }
    CHECK(same_bits(one.save(), two.save()));
    // A cell of more rows than the engines hold is invalid (NaN), beside a valid one.
    {
        std::vector<double> R;
        std::vector<int64_t> keys;
        const int n = vt::max_rows + 2;
        for (int k = 0; k < n + 6; ++k) {
            double u[3];
            rng.unit(u);
            for (double x : u) R.push_back(0.5 * x);
            keys.push_back(k);
        }
        const int64_t offsets[3] = {0, n, n + 6}, ids[2] = {5000, 5001};
        double V[2];
        int32_t e[2];
        vt::StepOutputs out;
        out.volumes = V, out.evaluations = e;
        one.step(R.data(), keys.data(), offsets, 2, ids, nullptr, out);
        CHECK(e[0] == static_cast<int32_t>(vt::Evaluation::invalid) && std::isnan(V[0]));
        CHECK(e[1] == static_cast<int32_t>(vt::Evaluation::new_cell));
    }
    CHECK(one.counters().new_cell > 0 && one.counters().contact_change > 0 && one.counters().approximate > 0);
}

const vorotrack_test::Group groups[] = {
    {"untied_gradient", test_untied_gradient}, {"untied_tracking", test_untied_tracking},
    {"untied_state", test_untied_state},       {"format3", test_format3},
    {"open_cells", test_open_cells},           {"folded_step", test_folded_step},
};

}  // namespace

int main(int argc, char** argv) {
    return vorotrack_test::run_groups(groups, static_cast<int>(sizeof groups / sizeof groups[0]), argc, argv);
}
