// The tracker's restore and import paths (include/vorotrack/tracker.hpp), which read
// buffers from outside: Python saves, LAMMPS restart files and exchange buffers.  Run
// plain and under ASan + UBSan (with float-cast-overflow), so that a corrupted value
// can neither convert out of range nor read out of bounds.
//
//   test_restore            # every group
//   test_restore GROUP      # one group: header cell_state format2 mutations batch_inputs reference
//
// Each corrupted buffer must be refused with a reason and leave the tracker exactly as it
// was; a buffer that is accepted must give a tracker whose own save restores again and
// whose cells step without an invalid evaluation.  Exit status 0 iff every check passed.
#include <vorotrack/vorotrack.hpp>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "test_groups.hpp"
#include "test_random.hpp"

namespace vt = vorotrack;

namespace {

const double nan = std::numeric_limits<double>::quiet_NaN();
const double inf = std::numeric_limits<double>::infinity();

// Values a damaged buffer may hold where a count, code, length or volume belongs: the
// non-finite ones, signs, fractions, and magnitudes beyond int32, int64 and uint64.
const double hostile[] = {nan, inf, -inf, 0.0, -0.0, -1.0, 0.5, 2.5, 99.0, 1e300, -1e300,
                          2147483648.0, 9223372036854775808.0, 18446744073709551616.0, 1e19,
                          -9223372036854775808.0, 5e-324, 129.0, 1e-300};

// A tracker of both kinds of reference (bounded random cells and one unbounded cell), a few
// steps old, with the tolerance rule so that every cell carries a threshold.
struct Fixture {
    std::vector<double> R;
    std::vector<int64_t> keys, offsets, ids;
};

Fixture make_cells(vorotrack_test::Rng& rng, int cells) {
    Fixture f;
    f.offsets.push_back(0);
    for (int c = 0; c < cells; ++c) {
        const int n = c == 0 ? 3 : 6 + c % 9;  // cell 0: three rows, an unbounded cell
        for (int k = 0; k < n; ++k) {
            double u[3];
            rng.unit(u);
            const double r = rng.uniform(0.4, 1.0);
            if (c == 0) {  // three rows within one half-space: the cell holds a ray
                u[2] = std::fabs(u[2]) + 0.5;
            }
            for (double v : u) f.R.push_back(r * v);
            f.keys.push_back(100 * c + k);
        }
        if (c != 0) {  // make sure of boundedness: the six axis rows at distance 1
            const double axes[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
            for (int a = 0; a < 6; ++a) {
                for (double v : axes[a]) f.R.push_back(v);
                f.keys.push_back(100 * c + 50 + a);
            }
        }
        f.offsets.push_back(static_cast<int64_t>(f.keys.size()));
        f.ids.push_back(c == 3 ? -5 : 7 * c);  // a negative id goes to the hash map
    }
    return f;
}

void step(vt::VolumeTracker& t, const Fixture& f, std::vector<double>& volumes, std::vector<int32_t>& evals) {
    const int64_t m = static_cast<int64_t>(f.ids.size());
    volumes.assign(static_cast<size_t>(m), 0.0);
    evals.assign(static_cast<size_t>(m), 0);
    vt::StepOutputs out;
    out.volumes = volumes.data();
    out.evaluations = evals.data();
    t.step(f.R.data(), f.keys.data(), f.offsets.data(), m, f.ids.data(), nullptr, out);
}

vt::VolumeTracker made_tracker(Fixture& f, vorotrack_test::Rng& rng) {
    vt::VolumeTracker t(1e-3, 1.0, vt::TrackMode::approx, vt::Engine::automatic, vt::UpdateRule::tolerance, 1e-5);
    std::vector<double> v;
    std::vector<int32_t> e;
    for (int s = 0; s < 4; ++s) {
        step(t, f, v, e);
        for (double& x : f.R) x *= 1.0 + 1e-4 * rng.uniform(-1.0, 1.0);
    }
    return t;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0);
}

// A tracker that took a buffer must be one that a tracker could have made: its save
// restores again to the same bits, every cell's state passes the import check, and
// stepping its cells (on their own reference rows) gives no invalid evaluation.  The steps
// are taken on a copy, so the tracker itself is left as it is.
void check_valid(const vt::VolumeTracker& original) {
    vt::VolumeTracker t = original;
    const std::vector<double> saved = t.save();
    vt::VolumeTracker again;
    std::string why;
    CHECK(again.restore(saved.data(), static_cast<int64_t>(saved.size()), &why));
    CHECK(same_bits(again.save(), saved));
    Fixture f;
    f.offsets.push_back(0);
    for (int64_t id : t.cell_ids()) {
        const std::vector<double> state = t.export_cell(id);
        CHECK(vt::VolumeTracker::state_problem(state.data(), static_cast<int64_t>(state.size())).empty());
        const int n = static_cast<int>(state[0]);
        for (int k = 0; k < n; ++k) {
            int64_t key;
            std::memcpy(&key, &state[5 + k], sizeof key);
            f.keys.push_back(key);
            for (int l = 0; l < 3; ++l) f.R.push_back(state[5 + n + 6 * k + l]);
        }
        f.offsets.push_back(static_cast<int64_t>(f.keys.size()));
        f.ids.push_back(id);
    }
    std::vector<double> v;
    std::vector<int32_t> e;
    step(t, f, v, e);
    for (size_t c = 0; c < e.size(); ++c) {
        CHECK(e[c] != static_cast<int32_t>(vt::Evaluation::invalid));
        CHECK(!std::isnan(v[c]));
    }
}

// Restore `buf` into `target`: refused with a reason and nothing changed, or accepted and valid.
// Returns whether it was accepted.
bool try_restore(vt::VolumeTracker& target, const std::vector<double>& buf) {
    const std::vector<double> before = target.save();
    std::string why;
    const bool ok = target.restore(buf.data(), static_cast<int64_t>(buf.size()), &why);
    if (ok) {
        CHECK(why.empty());
        check_valid(target);
    } else {
        CHECK(!why.empty());
        CHECK(same_bits(target.save(), before));
    }
    return ok;
}

// ---------------------------------------------------------------- header
// Every parameter, counter and the cell count with each hostile value; the only ones a
// tracker may take are those the parameter allows (checked by name below).
void test_header() {
    vorotrack_test::Rng rng(1, 0x7E57);
    Fixture f = make_cells(rng, 6);
    vt::VolumeTracker t = made_tracker(f, rng);
    const std::vector<double> good = t.save();
    vt::VolumeTracker target(2e-3, 0.5);
    CHECK(try_restore(target, good));
    CHECK(same_bits(target.save(), good));
    vt::VolumeTracker other(5e-3, 2.0);
    const int header = 8 + 8 + 1;
    for (int pos = 0; pos < header; ++pos) {
        for (double value : hostile) {
            std::vector<double> buf = good;
            buf[pos] = value;
            const bool ok = try_restore(other, buf);
            // What may be taken: positive finite epsilon and r0, tol in (0, 1), the codes
            // and counters that are whole numbers of their range, the unchanged cell count.
            bool allowed = false;
            if (pos == 2 || pos == 3) allowed = std::isfinite(value) && value > 0.0;
            if (pos == 4) allowed = value == 0.0 || value == 1.0;
            if (pos == 5) allowed = value == 0.0 || value == 1.0 || value == 2.0;
            if (pos == 6) allowed = value == 0.0 || value == 1.0;
            if (pos == 7) allowed = value > 0.0 && value < 1.0;
            if (pos >= 8 && pos < 16) allowed = value >= 0.0 && value == std::floor(value) && value < 9.2e18;
            if (pos == 16) allowed = value == good[16];
            if (!allowed) CHECK(!ok);
            if (ok) CHECK(allowed);
        }
    }
    // Truncated and extended buffers, and lone headers.
    for (size_t cut = 0; cut < good.size(); cut += 7) {
        std::vector<double> buf(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(cut));
        CHECK(!try_restore(other, buf));
    }
    std::vector<double> longer = good;
    longer.push_back(0.0);
    CHECK(!try_restore(other, longer));
    // The same cell id twice.
    std::vector<double> twice(good.begin(), good.begin() + header);
    const std::vector<double> state = t.export_cell(7);
    for (int k = 0; k < 2; ++k) {
        double bits;
        const int64_t id = 7;
        std::memcpy(&bits, &id, sizeof bits);
        twice.push_back(bits);
        twice.insert(twice.end(), state.begin(), state.end());
    }
    twice[16] = 2.0;
    std::string why;
    CHECK(!other.restore(twice.data(), static_cast<int64_t>(twice.size()), &why));
    CHECK(why.find("twice") != std::string::npos);
    twice.resize(twice.size() - state.size() - 1);
    twice[16] = 1.0;
    CHECK(try_restore(other, twice));
}

// ---------------------------------------------------------------- cell_state
// import_cell with every position of a bounded and of an unbounded state set to each
// hostile value: refused (nothing changed) or accepted as a valid state.
void test_cell_state() {
    vorotrack_test::Rng rng(2, 0x7E57);
    Fixture f = make_cells(rng, 4);
    vt::VolumeTracker t = made_tracker(f, rng);
    int refused = 0, taken = 0;
    for (int64_t id : {int64_t{0}, int64_t{7}}) {  // unbounded, bounded
        const std::vector<double> good = t.export_cell(id);
        CHECK(!good.empty());
        CHECK(vt::VolumeTracker::state_problem(good.data(), static_cast<int64_t>(good.size())).empty());
        for (size_t pos = 0; pos < good.size(); ++pos) {
            for (double value : hostile) {
                std::vector<double> buf = good;
                buf[pos] = value;
                vt::VolumeTracker u = t;
                const std::vector<double> before = u.save();
                std::string why;
                if (u.import_cell(99, buf.data(), static_cast<int64_t>(buf.size()), &why)) {
                    ++taken;
                    CHECK(why.empty());
                    check_valid(u);
                } else {
                    ++refused;
                    CHECK(!why.empty());
                    CHECK(same_bits(u.save(), before));
                    CHECK(!u.contains(99));
                }
            }
        }
        // The named corruptions are all refused.
        const int n = static_cast<int>(good[0]);
        auto refused_with = [&](size_t pos, double value) {
            std::vector<double> buf = good;
            buf[pos] = value;
            vt::VolumeTracker u = t;
            return !u.import_cell(99, buf.data(), static_cast<int64_t>(buf.size()));
        };
        CHECK(refused_with(0, nan) && refused_with(0, 1e300) && refused_with(0, n + 0.5));
        CHECK(refused_with(1, nan) && refused_with(2, 99.0) && refused_with(2, 3.0) && refused_with(2, 4.0));
        CHECK(refused_with(3, nan) && refused_with(4, 0.0) && refused_with(4, inf) && refused_with(4, nan));
        CHECK(refused_with(5 + n, nan) && refused_with(5 + n + 1, inf));  // R0
        if (id == 7) {
            CHECK(refused_with(1, inf) && refused_with(1, -1.0) && refused_with(5 + n + 3, nan));  // V0, G0
            CHECK(refused_with(2, 1.0) && refused_with(2, 2.0));  // status not matching V0
        } else {
            CHECK(refused_with(1, 1.0) && refused_with(2, 0.0));
        }
        std::vector<double> dup = good;
        std::memcpy(&dup[6], &dup[5], sizeof(double));  // key 1 = key 0
        vt::VolumeTracker u = t;
        std::string why;
        CHECK(!u.import_cell(99, dup.data(), static_cast<int64_t>(dup.size()), &why));
        CHECK(why.find("key") != std::string::npos);
    }
    CHECK(refused > 0 && taken > 0);
    // Sizes that do not match the row count, including a null buffer of size 0.
    const std::vector<double> good = t.export_cell(7);
    vt::VolumeTracker u = t;
    CHECK(!u.import_cell(99, nullptr, 0));
    for (int64_t size : {int64_t{1}, int64_t{4}, static_cast<int64_t>(good.size()) - 1})
        CHECK(!u.import_cell(99, good.data(), size));
}

// ---------------------------------------------------------------- format2
// The converter of the earlier cell-state layout (save format 2, restart format 1).
void test_format2() {
    vorotrack_test::Rng rng(3, 0x7E57);
    Fixture f = make_cells(rng, 3);
    vt::VolumeTracker t = made_tracker(f, rng);
    const std::vector<double> state = t.export_cell(7);
    std::vector<double> old(state.begin(), state.begin() + 4);
    old.insert(old.end(), state.begin() + 5, state.end());
    CHECK(!vt::VolumeTracker::state_from_format2(old.data(), static_cast<int64_t>(old.size())).empty());
    for (double value : hostile) {
        std::vector<double> buf = old;
        buf[0] = value;
        const std::vector<double> out = vt::VolumeTracker::state_from_format2(buf.data(), static_cast<int64_t>(buf.size()));
        if (!out.empty()) CHECK(value == old[0]);
    }
    CHECK(vt::VolumeTracker::state_from_format2(old.data(), 3).empty());
    CHECK(vt::VolumeTracker::state_from_format2(nullptr, 0).empty());
    // A whole format-2 save with hostile values in its header restores or is refused cleanly.
    const std::vector<double> v3 = t.save();
    std::vector<double> v2 = {v3[0], 2.0, v3[2], v3[3], v3[4], v3[5]};
    v2.insert(v2.end(), v3.begin() + 8, v3.begin() + 17);
    size_t pos = 17;
    for (int c = 0; c < static_cast<int>(v3[16]); ++c) {
        const int n = static_cast<int>(v3[pos + 1]);
        v2.push_back(v3[pos]);
        v2.insert(v2.end(), v3.begin() + static_cast<std::ptrdiff_t>(pos + 1), v3.begin() + static_cast<std::ptrdiff_t>(pos + 5));
        v2.insert(v2.end(), v3.begin() + static_cast<std::ptrdiff_t>(pos + 6),
                  v3.begin() + static_cast<std::ptrdiff_t>(pos + 6 + 7 * n));
        pos += 1 + vt::VolumeTracker::state_size(n);
    }
    CHECK(pos == v3.size());
    vt::VolumeTracker target;
    CHECK(try_restore(target, v2));
    CHECK(target.rule() == vt::UpdateRule::paper);
    for (size_t p = 0; p < v2.size(); ++p)
        for (double value : hostile) {
            std::vector<double> buf = v2;
            buf[p] = value;
            try_restore(target, buf);
        }
}

// ---------------------------------------------------------------- mutations
// Random damage: 1..3 positions of a save set to hostile values, random bits, neighbours'
// values or nudged; the buffer cut or extended.  Fixed seeds: the same buffers every run.
void test_mutations(int rounds) {
    vorotrack_test::Rng rng(4, 0x7E57);
    Fixture f = make_cells(rng, 8);
    vt::VolumeTracker t = made_tracker(f, rng);
    const std::vector<double> good = t.save();
    vt::VolumeTracker target(3e-3, 0.25);
    int accepted = 0;
    for (int r = 0; r < rounds; ++r) {
        std::vector<double> buf = good;
        const int changes = 1 + static_cast<int>(rng.next() % 3);
        for (int k = 0; k < changes; ++k) {
            const size_t pos = static_cast<size_t>(rng.next() % buf.size());
            switch (rng.next() % 5) {
                case 0: buf[pos] = hostile[rng.next() % (sizeof hostile / sizeof hostile[0])]; break;
                case 1: {
                    const uint64_t bits = rng.next();
                    std::memcpy(&buf[pos], &bits, sizeof bits);
                    break;
                }
                case 2: buf[pos] = buf[static_cast<size_t>(rng.next() % buf.size())]; break;
                case 3: buf[pos] += (rng.next() & 1) ? 1.0 : -1.0; break;
                default: buf[pos] *= rng.uniform(-2.0, 2.0); break;
            }
        }
        if (rng.next() % 8 == 0) buf.resize(static_cast<size_t>(rng.next() % (buf.size() + 3)), 1.0);
        if (try_restore(target, buf)) ++accepted;
    }
    std::printf("mutations: %d of %d damaged saves were valid saves\n", accepted, rounds);
    CHECK(accepted < rounds);
}

// ---------------------------------------------------------------- batch_inputs
// compute_cells on what a file reader can hand over: any finite double (tiny, huge,
// negative zero) and non-finite values, which must come back as the non_finite status.
void test_batch_inputs() {
    const double cube[18] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
    for (double value : hostile) {
        for (int pos = 0; pos < 18; ++pos) {
            double R[18];
            std::memcpy(R, cube, sizeof R);
            R[pos] = value;
            const int64_t offsets[2] = {0, 6};
            double volume = -1.0;
            int32_t status = -1, n_faces = -1, bad_row = -1;
            vt::BatchOutputs out;
            out.volumes = &volume;
            out.status = &status;
            out.n_faces = &n_faces;
            out.bad_row = &bad_row;
            vt::compute_cells(vt::Engine::automatic, R, nullptr, offsets, 1, out, 1);
            if (!std::isfinite(value)) {
                CHECK(status == static_cast<int32_t>(vt::Status::non_finite));
                CHECK(bad_row == pos / 3);
            } else {
                CHECK(status != static_cast<int32_t>(vt::Status::non_finite));
                CHECK(!std::isnan(volume));
            }
        }
    }
}

using vorotrack_test::Group;

// reference(id): the keys, status, vertex radius and threshold of a cell's stored state,
// as export_cell writes them; none for an unknown or removed id; an imported state's own.
void test_reference() {
    vorotrack_test::Rng rng(6, 0x7E57);
    Fixture f = make_cells(rng, 8);
    vt::VolumeTracker t = made_tracker(f, rng);
    for (int64_t id : f.ids) {
        const vt::VolumeTracker::Reference r = t.reference(id);
        const std::vector<double> s = t.export_cell(id);
        CHECK(r.keys != nullptr && !s.empty());
        if (!r.keys || s.empty()) continue;
        CHECK(r.n == static_cast<int>(s[0]));
        CHECK(r.status == static_cast<int32_t>(s[2]));
        CHECK(std::memcmp(&r.vertex_radius, &s[3], sizeof(double)) == 0);
        CHECK(std::memcmp(&r.threshold, &s[4], sizeof(double)) == 0);
        CHECK(std::memcmp(r.keys, s.data() + 5, sizeof(int64_t) * r.n) == 0);
    }
    CHECK(t.reference(123456).keys == nullptr);
    const int64_t gone = f.ids[1];
    const std::vector<double> state = t.export_cell(gone);
    t.remove(&gone, 1);
    CHECK(t.reference(gone).keys == nullptr);
    CHECK(t.import_cell(gone, state.data(), static_cast<int64_t>(state.size())));
    const vt::VolumeTracker::Reference back = t.reference(gone);
    CHECK(back.keys != nullptr && back.n == static_cast<int>(state[0]) &&
          std::memcmp(&back.vertex_radius, &state[3], sizeof(double)) == 0);
}

const Group groups[] = {
    {"header", test_header},
    {"cell_state", test_cell_state},
    {"format2", test_format2},
    {"mutations", [] { test_mutations(4000); }},
    {"batch_inputs", test_batch_inputs},
    {"reference", test_reference},
};

}  // namespace

int main(int argc, char** argv) {
    return vorotrack_test::run_groups(groups, static_cast<int>(sizeof groups / sizeof groups[0]), argc, argv);
}
