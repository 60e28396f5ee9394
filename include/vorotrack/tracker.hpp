// vorotrack — linearised volume tracking (SPEC §5).
//
// Per cell the tracker keeps the reference state of its last exact update: contact keys,
// R0, G0 = dV/dR at R0 (tied f) and V0.  At each step a cell gets
//   an exact update when it is new, when its set of contact keys changed (rows are
//   matched by key, so a reordering is not a change), or when max |R - R0| > eps * r0
//   (SPEC E34, the paper's rule); otherwise V0 + G0 : (R - R0) (SPEC E33).
// The tolerance rule (UpdateRule::tolerance) replaces E34 by a per-cell threshold on
// ||R - R0||_F that adapts to the cell's curvature so that |eps_V| stays near a volume
// tolerance the user gives (docs/update-rules.md).
// Untied cells (rows r_k . x <= f_k with f given, SPEC §3.6: a wall through the centre,
// radical rows with lambda <= 0, SPEC E48) are tracked in (R, f): the reference adds f0
// and G^f0 = dV/df (SPEC E21), V ~ V0 + G^R0 : dR + G^f0 . df, and a row's offset change
// counts as the plane shift df_k / |r0_k| beside dR in the rule's threshold.
// An open (unbounded) reference keeps a recession direction u with r_k . u < 0 for every
// row (OpenCellLimits): while every row still has r_k(t) . u <= 0 (and, untied, the centre
// is still inside: f_k >= 0) the cell is open for certain and nothing is recomputed.
// Reference states live in one arena, row-interleaved [R0_k, G0_k], in the order cells
// first appeared; a new cell's block is as long as its rows (no slack), so the approximate
// step streams through memory with few gaps (a block that must grow moves to the end with
// slack; a cell that shrinks keeps its block; compaction closes holes); untied cells keep
// [f0_k, G^f0_k] in a second arena with the same row index, made when the first untied
// cell appears.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include "batch.hpp"
#include "cell.hpp"
#include "chebyshev.hpp"
#include "engine.hpp"

namespace vorotrack {

// A cache hint (no effect on results); a no-op where the compiler has no builtin.
inline void prefetch(const void* p) noexcept {
#if defined(__GNUC__) || defined(__clang__)
    __builtin_prefetch(p);
#else
    (void)p;
#endif
}

enum class TrackMode : int { approx = 0, exact = 1 };

// When an unchanged cell is updated exactly.
//   paper:     max_kl |R - R0|_kl > eps r0 (SPEC E34).
//   tolerance: ||R - R0||_F > Delta, a per-cell threshold: Delta = r0 sqrt(tol) after a new
//              cell, a contact change or an open reference; at each threshold update, with
//              d = ||R1 - R0||_F, the second-order error of the last interval is estimated
//              from the gradient change, e = d ||G1 - G0||_F / (2 V1) (since
//              1/2 |dr^T H dr| <= 1/2 |dr| |H dr| and H dr ~ dG, SPEC E36/E37), and
//              Delta = d clamp(sqrt(tol / e), min_factor, max_factor), at most
//              max_threshold r0.  The error grows like d^2, so sqrt(tol / e) is the factor
//              that would have put this interval's error at tol.  A cell is also updated when
//              the predicted relative volume change |G0:(R - R0)| / V0 passes
//              volume_guard sqrt(tol) (ToleranceRuleLimits, below).
enum class UpdateRule : int { paper = 0, tolerance = 1 };

struct ToleranceRuleLimits {
    // One interval's estimate is noisy (faces appear, the motion turns): the threshold may
    // shrink at most 5x and grow at most 2x per update.
    static constexpr double min_factor = 0.2;
    static constexpr double max_factor = 2.0;
    // A nearly flat cell would otherwise double its threshold without end: Delta <= 0.1 r0,
    // beyond which faces appear or vanish that no gradient foresees (and the LAMMPS fix's
    // completeness margin, 2 Delta, stays bounded).
    static constexpr double max_threshold = 0.1;
    // Also update when the predicted relative volume change |G0:dR| / V0 passes
    // volume_guard sqrt(tol).  The second-order error of a cell whose volume changes by a
    // fraction x within an interval is about x^2 when V scales like a power of the cell's
    // size (SPEC E37: eps_Delta = O(eps)), so this caps |eps_V| near (2 sqrt(tol))^2 = 4 tol
    // for the cells the threshold on ||R - R0||_F misjudges: nearly open or loose cells
    // (few rows, far vertices) whose volume moves much faster than their rows, and the
    // first interval after a contact change.  Under uniform compression (V ~ lambda^3) the
    // threshold fires first (the guard would at |dV|/V = sqrt(3 tol)), so well-behaved
    // cells do not see it (docs/update-rules.md).
    static constexpr double volume_guard = 2.0;
};

struct PaperRuleLimits {
    // The paper rule has no bound on a cell's volume change (SPEC E34 bounds its rows): a
    // nearly open cell (few rows, far vertices, V0 many times its particle) can see its
    // linear estimate V0 + G0:dR fall to a fraction of V0 while its rows move less than
    // eps r0.  Where forces come from the tracked volumes (the cell-pressure term), that
    // estimate would give a huge pressure, so with it the paper rule also updates a cell
    // whose predicted relative volume change |G0:dR| / V0 passes pressure_volume_guard eps:
    // twice the change 3 eps of a uniformly compressed cell at the rule's threshold, so
    // well-behaved cells do not see it.  Without the term the paper rule is the paper's.
    static constexpr double pressure_volume_guard = 6.0;
};

// The recession direction of an open reference cell (SPEC §3.5): u maximises the margin
// rho in  n_k . u + rho <= 0  (unit normals n_k of the rows) within the box |u_l| <= 1, a
// Chebyshev centre (chebyshev.hpp).  A cone without interior (rho at rounding level: a
// slab, a prism open along one line) gives no direction that survives motion; such a cell
// is followed by the rule's threshold as before.
struct OpenCellLimits {
    // rho must exceed this (a sine: the angle by which every row must turn before u stops
    // being a recession direction); below it the cone is taken as flat.
    static constexpr double min_margin = 1e3 * tolerance;
};

// What a cell got at a step.
enum class Evaluation : int32_t {
    approximate = 0,     // V0 + G0 : dR
    new_cell = 1,        // exact: first time seen
    contact_change = 2,  // exact: keys added, removed or replaced
    threshold = 3,       // exact: the cell passed its threshold (max |dR| > eps r0, or ||dR||_F > Delta)
    unbounded = 4,       // exact: the reference cell was open and its recession direction failed
                         // (some r_k . u > 0), or, without one, its rows passed the threshold
    every_step = 5,      // exact: mode exact
    invalid = -1,        // non-finite row or duplicate key: nothing stored, volume NaN
};

struct TrackerCounters {
    int64_t new_cell = 0, contact_change = 0, threshold = 0, unbounded_reference = 0, every_step = 0;
    int64_t approximate = 0;
    int64_t unbounded = 0;  // cell-steps whose volume was unbounded (inf)
    int64_t steps = 0;
    int64_t exact() const { return new_cell + contact_change + threshold + unbounded_reference + every_step; }
};

// The exact and approximate volume just before a threshold update (SPEC E35).
struct UpdateRecord {
    int64_t step, cell_id;
    double V0, V_exact, V_approx;
};

// Per-cell outputs of a step (each of length m; volumes required, the rest optional).
struct StepOutputs {
    double* volumes = nullptr;
    int32_t* evaluations = nullptr;   // Evaluation codes
    double* vertex_radius = nullptr;  // max |v| over the cell's vertices at its last exact update
    double* face_areas = nullptr;     // stacked like R (offsets[m]): A_k, written only for the
                                      // cells updated exactly at this step (others untouched)
    double* update_threshold = nullptr;  // the cell's threshold after this step (length): the
                                         // bound on max |dR| (paper: eps r0) or on ||dR||_F
                                         // (tolerance: Delta); NaN for an invalid cell
};

class VolumeTracker {
public:
    // epsilon is used by the paper rule, tol by the tolerance rule (0 < tol < 1; the target
    // |eps_V| of SPEC E35).
    explicit VolumeTracker(double epsilon = 1e-3, double r0 = 1.0, TrackMode mode = TrackMode::approx,
                           Engine engine = Engine::automatic, UpdateRule rule = UpdateRule::paper,
                           double tol = 1e-5)
        : epsilon_(epsilon), r0_(r0), mode_(mode), engine_(engine), rule_(rule), tol_(tol),
          sqrt_tol_(std::sqrt(tol)), volume_guard_(ToleranceRuleLimits::volume_guard * std::sqrt(tol)) {}

    // The paper rule's volume guard (PaperRuleLimits): also update a cell when the
    // predicted |G0:dR| passes fraction V0; 0 (the default, the paper's rule): off.  Not
    // part of save(): the owner sets it again (TrackedCells does, from its options).
    void set_paper_volume_guard(double fraction) noexcept { paper_volume_guard_ = fraction > 0.0 ? fraction : 0.0; }
    double paper_volume_guard() const noexcept { return paper_volume_guard_; }

    UpdateRule rule() const { return rule_; }
    double tol() const { return tol_; }
    double epsilon() const { return epsilon_; }
    double r0() const { return r0_; }
    TrackMode mode() const { return mode_; }
    Engine engine() const { return engine_; }
    const TrackerCounters& counters() const { return counters_; }
    const std::vector<UpdateRecord>& records() const { return records_; }
    void clear_records() { records_.clear(); }
    int64_t size() const { return live_; }
    bool contains(int64_t id) const { return find_slot(id) >= 0; }

    // A cell's reference state (its last exact update), for a caller that chooses the rows
    // it hands over from the reference (the LAMMPS fix in cutoff mode): its keys (valid
    // until the next step, import or remove), status, vertex radius and the tolerance rule's
    // threshold (<= 0: not set).  keys == nullptr for an unknown id or no reference.
    struct Reference {
        const int64_t* keys = nullptr;
        int n = 0;
        int32_t status = 0;
        double vertex_radius = 0.0;
        double threshold = 0.0;
    };
    Reference reference(int64_t id) const {
        Reference r;
        const int32_t slot = find_slot(id);
        if (slot < 0 || !slots_[slot].has_reference) return r;
        const Slot& s = slots_[slot];
        r.keys = keys_.data() + s.row;
        r.n = s.n;
        r.status = s.status;
        r.vertex_radius = s.vertex_radius;
        r.threshold = s.threshold;
        return r;
    }

    // One step over m cells: rows R (offsets[m] x 3), keys (offsets[m]), CSR offsets
    // (m + 1, validated by the caller), cell ids (m; null = 0..m-1), per-cell r0 (m; null =
    // the tracker's r0).  Fills `out`.  step_number labels update records (negative: the
    // tracker's own step count).  Untied rows: f (offsets[m] offsets, null = every cell
    // tied) and `untied` (m flags; null with f given = every cell untied): cell c is the
    // polyhedron R x <= f when f && (!untied || untied[c]), else tied (f_k = |r_k|^2, its f
    // entries unread).  A cell whose form changes (tied <-> untied) is updated exactly, as a
    // contact change.
    void step(const double* R, const int64_t* keys, const int64_t* offsets, int64_t m,
              const int64_t* cell_ids, const double* r0, const StepOutputs& out, int threads = 1,
              int64_t step_number = -1, const double* f = nullptr, const uint8_t* untied = nullptr) {
        const int64_t label = step_number >= 0 ? step_number : counters_.steps;
        const int blocks = std::max(1, std::min<int>(threads <= 0 ? hardware_threads() : threads,
                                                     static_cast<int>(std::min<int64_t>(m, 1 << 20))));
        std::vector<TrackerCounters> part(static_cast<size_t>(blocks));
        std::vector<std::vector<UpdateRecord>> part_records(static_cast<size_t>(blocks));
        std::vector<std::vector<int64_t>>& deferred = scratch_deferred_;
        deferred.resize(static_cast<size_t>(blocks));
        const int64_t per = (m + blocks - 1) / std::max(1, blocks);
        auto id_of = [&](int64_t c) { return cell_ids ? cell_ids[c] : c; };
        auto rows_of = [&](int64_t c) { return static_cast<int>(offsets[c + 1] - offsets[c]); };
        auto untied_cell = [&](int64_t c) { return f != nullptr && (untied == nullptr || untied[c] != 0); };
        // One cell at its slot: the rule's step and the outputs.
        auto run = [&](int64_t c, int32_t slot, int b) {
            const double r0c = r0 ? r0[c] : r0_;
            const int n = rows_of(c);
            double* areas = out.face_areas ? out.face_areas + offsets[c] : nullptr;
            const double* fc = untied_cell(c) ? f + offsets[c] : nullptr;
            const Evaluation e =
                rule_ == UpdateRule::tolerance
                    ? step_cell<UpdateRule::tolerance>(slot, R + 3 * offsets[c], fc, keys + offsets[c], n, r0c,
                                                       out.volumes[c], areas, part[b], part_records[b], label)
                    : step_cell<UpdateRule::paper>(slot, R + 3 * offsets[c], fc, keys + offsets[c], n, r0c,
                                                   out.volumes[c], areas, part[b], part_records[b], label);
            if (out.evaluations) out.evaluations[c] = static_cast<int32_t>(e);
            if (out.update_threshold)
                out.update_threshold[c] = e == Evaluation::invalid ? std::numeric_limits<double>::quiet_NaN()
                                          : rule_ == UpdateRule::paper ? epsilon_ * r0c
                                                                       : slots_[slot].threshold;
            if (out.vertex_radius)
                out.vertex_radius[c] = e == Evaluation::invalid ? std::numeric_limits<double>::quiet_NaN()
                                                                : slots_[slot].vertex_radius;
        };
        // The slot of cell c if it can be stepped in place (known, its block big enough, the
        // untied arena there if it needs it), else -1: then its slot is made serially below.
        auto ready_slot = [&](int64_t c) {
            const int32_t slot = find_slot(id_of(c));
            if (slot < 0 || slots_[slot].capacity < rows_of(c) || (fref_.empty() && untied_cell(c))) return -1;
            return slot;
        };
        // Pass 1, the kernel with the slot lookup folded in: each block steps its known
        // cells and defers the others.  Nothing here changes the slot table or the arena.
        parallel_blocks(blocks, blocks, [&](int64_t b0, int64_t b1) {
            for (int64_t b = b0; b < b1; ++b) {
                const int64_t begin = std::min(m, b * per), end = std::min(m, begin + per);
                std::vector<int64_t>& later = deferred[static_cast<size_t>(b)];
                later.clear();
                // The slots of the next two cells, looked up ahead so that their reference
                // blocks can be asked for early (a hint; no effect on results).
                int32_t next1 = begin < end ? ready_slot(begin) : -1;
                int32_t next2 = begin + 1 < end ? ready_slot(begin + 1) : -1;
                for (int64_t c = begin; c < end; ++c) {
                    const int32_t slot = next1;
                    next1 = next2;
                    next2 = c + 2 < end ? ready_slot(c + 2) : -1;
                    if (next2 >= 0) {
                        const Slot& ahead = slots_[next2];
                        const char* p = reinterpret_cast<const char*>(ref_.data() + 6 * ahead.row);
                        for (int64_t o = 0; o < 48 * ahead.n; o += 64) prefetch(p + o);
                        prefetch(keys_.data() + ahead.row);
                    }
                    if (slot < 0) later.push_back(c);
                    else run(c, slot, static_cast<int>(b));
                }
            }
        });
        // Pass 2: slots for the new and grown cells (serial: it changes the table and the
        // arena), then their steps, all exact updates.
        int64_t n_deferred = 0;
        for (const auto& later : deferred) n_deferred += static_cast<int64_t>(later.size());
        if (n_deferred > 0) {
            std::vector<int32_t>& slot_of = scratch_slots_;
            slot_of.clear();
            for (const auto& later : deferred)
                for (int64_t c : later) {
                    if (untied_cell(c)) ensure_untied_arena();
                    slot_of.push_back(ensure_slot(id_of(c), rows_of(c)));
                }
            std::vector<int64_t> cells;
            cells.reserve(static_cast<size_t>(n_deferred));
            for (const auto& later : deferred) cells.insert(cells.end(), later.begin(), later.end());
            const int64_t per2 = (n_deferred + blocks - 1) / blocks;
            parallel_blocks(blocks, blocks, [&](int64_t b0, int64_t b1) {
                for (int64_t b = b0; b < b1; ++b)
                    for (int64_t i = std::min(n_deferred, b * per2); i < std::min(n_deferred, (b + 1) * per2); ++i)
                        run(cells[static_cast<size_t>(i)], slot_of[static_cast<size_t>(i)], static_cast<int>(b));
            });
        }
        maybe_compact();
        for (int b = 0; b < blocks; ++b) {
            add(counters_, part[b]);
            records_.insert(records_.end(), part_records[b].begin(), part_records[b].end());
        }
        ++counters_.steps;
    }

    // Forget cells (e.g. particles that left).  Unknown ids are ignored; returns how many went.
    int64_t remove(const int64_t* ids, int64_t count) {
        int64_t removed = 0;
        for (int64_t i = 0; i < count; ++i) {
            const int32_t slot = find_slot(ids[i]);
            if (slot < 0) continue;
            wasted_ += slots_[slot].capacity;
            slots_[slot] = Slot{};
            free_slots_.push_back(slot);
            set_slot(ids[i], -1);
            --live_;
            ++removed;
        }
        return removed;
    }

    // One cell's state as doubles: [n, V0, status, vertex radius, threshold, keys (bit copies)
    // x n, (R0, G0) x n] = 5 + 7 n values for a tied cell; an untied cell (n >= 1) appends
    // (f0, G^f0) x n: 5 + 9 n values, with G^R0 in place of G0.  Empty for an unknown id.
    // The threshold is the tolerance rule's Delta (the paper rule does not use it).
    static constexpr int state_size(int n) { return 5 + 7 * n; }
    static constexpr int untied_state_size(int n) { return 5 + 9 * n; }
    // The longest state of a cell (buffers that carry states, e.g. a fix's exchange).
    static constexpr int max_state_size = 5 + 9 * max_rows;  // untied_state_size(max_rows)
    std::vector<double> export_cell(int64_t id) const {
        std::vector<double> out;
        const int32_t slot = find_slot(id);
        if (slot < 0) return out;
        const Slot& s = slots_[slot];
        const bool untied = s.untied && s.n > 0;
        out.resize(static_cast<size_t>(untied ? untied_state_size(s.n) : state_size(s.n)));
        out[0] = s.n;
        out[1] = s.V0;
        out[2] = s.status;
        out[3] = s.vertex_radius;
        out[4] = s.threshold;
        if (s.n > 0) {  // as in import_cell: no block, no memcpy
            std::memcpy(out.data() + 5, keys_.data() + s.row, sizeof(int64_t) * s.n);
            std::memcpy(out.data() + 5 + s.n, ref_.data() + 6 * s.row, sizeof(double) * 6 * s.n);
        }
        if (untied) std::memcpy(out.data() + state_size(s.n), fref_.data() + 2 * s.row, sizeof(double) * 2 * s.n);
        return out;
    }
    // The reference rows of a cell after its last step, in place (no copy): n rows
    // interleaved [R0_k, G0_k] (6 doubles each) in the order of that step's rows, G0 = dV/dR
    // of the tracked volume (SPEC E33: V0 + G0 : (R - R0) has the derivative G0).  nullptr
    // for an unknown id or a cell without a reference.  Valid until the next step or removal.
    const double* reference_rows(int64_t id, int& n) const {
        const int32_t slot = find_slot(id);
        if (slot < 0 || !slots_[slot].has_reference) return nullptr;
        n = slots_[slot].n;
        return ref_.data() + 6 * slots_[slot].row;
    }

    // Install a state made by export_cell (replacing any state of that id).  Returns false
    // (and changes nothing) when the buffer is not a state an exact update could have made
    // (state_problem); *why, if given, then says what is wrong.
    bool import_cell(int64_t id, const double* state, int64_t size, std::string* why = nullptr) {
        const std::string problem = state_problem(state, size);
        if (!problem.empty()) {
            if (why) *why = problem;
            return false;
        }
        const int n = static_cast<int>(state[0]);
        const bool untied = n > 0 && size == untied_state_size(n);
        if (untied) ensure_untied_arena();
        const int32_t slot = ensure_slot(id, n);
        Slot& s = slots_[slot];
        s.n = n;
        s.V0 = state[1];
        s.status = static_cast<int32_t>(state[2]);
        s.vertex_radius = state[3];
        s.threshold = state[4];
        s.has_reference = true;
        s.untied = untied;
        if (n > 0) {  // a cell of no rows may own no block: memcpy must not see its null pointer
            std::memcpy(keys_.data() + s.row, state + 5, sizeof(int64_t) * n);
            std::memcpy(ref_.data() + 6 * s.row, state + 5 + n, sizeof(double) * 6 * n);
        }
        if (untied) std::memcpy(fref_.data() + 2 * s.row, state + state_size(n), sizeof(double) * 2 * n);
        set_recession(s);
        return true;
    }
    // Why `state` (export_cell's layout) is not one an exact update could have stored, or
    // empty if it is: n a whole number in 0..max_rows and 5 + 7 n values (or 5 + 9 n, n >= 1,
    // untied); a status an exact update stores, with the volume and vertex radius that
    // status has (bounded: finite, >= 0, n >= 4 rows, finite G0 (untied: and G^f0); unbounded:
    // both +inf; empty: both 0); unique keys; finite R0 (and f0); a threshold > 0 and finite,
    // or -1 (not set).  Every double that becomes an integer is range-checked before the
    // conversion.
    static std::string state_problem(const double* state, int64_t size) {
        if (size < 5) return "a cell state has at least 5 values, got " + std::to_string(size);
        if (!whole_in_range(state[0], 0.0, max_rows))
            return "its row count n is not a whole number in 0.." + std::to_string(max_rows);
        const int n = static_cast<int>(state[0]);
        const bool untied = n > 0 && size == untied_state_size(n);
        if (size != state_size(n) && !untied)
            return "a state of n = " + std::to_string(n) + " rows has " + std::to_string(state_size(n)) +
                   " values (" + std::to_string(untied_state_size(n)) + " untied), got " + std::to_string(size);
        const double V0 = state[1], vertex_radius = state[3], threshold = state[4];
        if (!whole_in_range(state[2], 0.0, std::numeric_limits<int32_t>::max()) ||
            !stored_status(static_cast<Status>(static_cast<int32_t>(state[2]))))
            return "its status is not bounded, unbounded, empty, underflow or overflow";
        const double inf = std::numeric_limits<double>::infinity();
        const double* ref = state + 5 + n;
        const double* fref = state + state_size(n);  // untied only
        switch (static_cast<Status>(static_cast<int32_t>(state[2]))) {
            case Status::bounded:
            case Status::underflow:  // bounded, its volume below the normal range (0 or subnormal)
                if (!(std::isfinite(V0) && V0 >= 0.0)) return "a bounded state needs a finite volume V0 >= 0";
                if (!(std::isfinite(vertex_radius) && vertex_radius >= 0.0))
                    return "a bounded state needs a finite vertex radius >= 0";
                if (n < 4) return "a bounded state needs at least 4 rows";
                for (int i = 0; i < n; ++i) {
                    for (int l = 3; l < 6; ++l)
                        if (!std::isfinite(ref[6 * i + l])) return "a bounded state needs a finite gradient G0";
                    if (untied && !std::isfinite(fref[2 * i + 1]))
                        return "a bounded untied state needs a finite offset gradient G^f0";
                }
                break;
            case Status::unbounded:
                if (!(V0 == inf && vertex_radius == inf)) return "an unbounded state has V0 and vertex radius +inf";
                break;
            case Status::overflow:  // bounded, its volume beyond the largest double
                if (!(V0 == inf)) return "an overflow state has V0 = +inf";
                break;
            case Status::empty:
                if (!(V0 == 0.0 && vertex_radius == 0.0)) return "an empty state has V0 and vertex radius 0";
                break;
            case Status::too_many_rows:
            case Status::non_finite:
                break;  // refused by stored_status above
        }
        for (int i = 0; i < n; ++i) {
            for (int l = 0; l < 3; ++l)
                if (!std::isfinite(ref[6 * i + l])) return "its reference rows R0 are not all finite";
            if (untied && !std::isfinite(fref[2 * i])) return "its reference offsets f0 are not all finite";
        }
        if (!(threshold == -1.0 || (threshold > 0.0 && std::isfinite(threshold))))
            return "its threshold is neither > 0 and finite nor -1 (not set)";
        int64_t keys[max_rows];
        std::memcpy(keys, state + 5, sizeof(int64_t) * n);
        if (has_duplicate_key(keys, n)) return "a contact key repeats";
        return {};
    }
    // A cell state of the earlier layout (4 + 7 n values: no threshold; save format 2, fix
    // voronoi/track restart format 1) in the current one, with the threshold not set (the
    // tolerance rule then starts the cell from r0 sqrt(tol)); empty if it is not of that size.
    static std::vector<double> state_from_format2(const double* state, int64_t size) {
        std::vector<double> out;
        if (size < 4 || !whole_in_range(state[0], 0.0, max_rows) ||
            size != state_size(static_cast<int>(state[0])) - 1)
            return out;
        out.assign(state, state + size);
        out.insert(out.begin() + 4, -1.0);
        return out;
    }
    // Ids of every tracked cell, in slot order.
    std::vector<int64_t> cell_ids() const {
        std::vector<int64_t> ids;
        ids.reserve(static_cast<size_t>(live_));
        for (const Slot& s : slots_)
            if (s.capacity > 0) ids.push_back(s.id);
        return ids;
    }
    void set_counters(const TrackerCounters& c) { counters_ = c; }

    // The whole tracker (parameters, counters, every cell's state) as doubles; update
    // records are a log, not state, and are not included.  Layout (format 3):
    // [magic, 3, epsilon, r0, mode, engine, rule, tol, 8 counters, cells, (id bits, state) x cells];
    // a tracker holding an untied cell writes format 4, whose cells are (id bits, state size,
    // state), since an untied state's length is not a function of its n alone.  A save of
    // tied cells only is format 3, as readers of that format expect.
    std::vector<double> save() const {
        const std::vector<int64_t> ids = cell_ids();
        bool any_untied = false;
        for (const Slot& s : slots_) any_untied = any_untied || (s.capacity > 0 && s.untied && s.n > 0);
        std::vector<double> out = {save_magic, any_untied ? 4.0 : 3.0, epsilon_, r0_, static_cast<double>(mode_),
                                   static_cast<double>(engine_), static_cast<double>(rule_), tol_};
        const TrackerCounters& c = counters_;
        for (int64_t v : {c.new_cell, c.contact_change, c.threshold, c.unbounded_reference, c.every_step,
                          c.approximate, c.unbounded, c.steps})
            out.push_back(static_cast<double>(v));
        out.push_back(static_cast<double>(ids.size()));
        for (int64_t id : ids) {
            double bits;
            std::memcpy(&bits, &id, sizeof bits);
            out.push_back(bits);
            const std::vector<double> state = export_cell(id);
            if (any_untied) out.push_back(static_cast<double>(state.size()));
            out.insert(out.end(), state.begin(), state.end());
        }
        return out;
    }
    // Replace everything by a saved tracker (format 4 or 3, or format 2 of the
    // paper-rule-only tracker).  Returns false (tracker unchanged) when the buffer is not a valid save; *why,
    // if given, then says what is wrong.  Everything is checked (parameters as the
    // constructor's callers require them, counters whole and >= 0, each cell's state as
    // import_cell requires, no id twice) into a new tracker, which then replaces this one
    // at once, so a bad save never leaves a half-restored tracker.
    bool restore(const double* data, int64_t size, std::string* why = nullptr) {
        std::string problem;
        VolumeTracker t;
        if (!restore_into(t, data, size, problem)) {
            if (why) *why = "not a valid saved tracker: " + problem;
            return false;
        }
        *this = std::move(t);
        return true;
    }

private:
    static constexpr double save_magic = 5653298.0;  // "VT" + format tag

    // x is a whole number in [lo, hi] (false for NaN): the test before any double -> integer
    // conversion of a value read from a buffer (out of range, the conversion is undefined).
    static bool whole_in_range(double x, double lo, double hi) { return x >= lo && x <= hi && x == std::floor(x); }

    // The statuses an exact update stores in a reference (the others store nothing).
    static bool stored_status(Status s) {
        switch (s) {
            case Status::bounded:
            case Status::unbounded:
            case Status::empty:
            case Status::underflow:  // held as open references: no linearisation
            case Status::overflow: return true;
            case Status::too_many_rows:
            case Status::non_finite: return false;
        }
        return false;  // not a status code at all
    }
    static bool known_engine(double code) {
        if (!whole_in_range(code, 0.0, 255.0)) return false;
        switch (static_cast<Engine>(static_cast<int>(code))) {
            case Engine::automatic:
            case Engine::lasserre:
            case Engine::clip:
            case Engine::fast: return true;
        }
        return false;
    }

    // restore()'s work: the save in data[0, size) into t (a default tracker), or false with
    // the reason in `why`.
    static bool restore_into(VolumeTracker& t, const double* data, int64_t size, std::string& why) {
        if (size < 2 || data[0] != save_magic || (data[1] != 2.0 && data[1] != 3.0 && data[1] != 4.0)) {
            why = "it does not start with the save marker and format 2, 3 or 4";
            return false;
        }
        const bool format2 = data[1] == 2.0;  // no rule and tol; its cell states have no threshold
        const bool sized = data[1] == 4.0;    // each state preceded by its size
        const int params = format2 ? 6 : 8;
        const int64_t header = params + 8 + 1;
        if (size < header) {
            why = "it ends inside the header (" + std::to_string(size) + " values)";
            return false;
        }
        const double epsilon = data[2], r0 = data[3], mode = data[4], engine = data[5];
        const double rule = format2 ? 0.0 : data[6], tol = format2 ? 1e-5 : data[7];
        if (!(std::isfinite(epsilon) && epsilon > 0.0)) why = "epsilon is not a finite number > 0";
        else if (!(std::isfinite(r0) && r0 > 0.0)) why = "r0 is not a finite length > 0";
        else if (!whole_in_range(mode, 0.0, 1.0)) why = "the mode code is neither 0 (approx) nor 1 (exact)";
        else if (!known_engine(engine)) why = "the engine code is not one of the engines";
        else if (!whole_in_range(rule, 0.0, 1.0)) why = "the rule code is neither 0 (paper) nor 1 (tolerance)";
        else if (!(tol > 0.0 && tol < 1.0)) why = "tol is not in (0, 1)";
        if (!why.empty()) return false;
        t = VolumeTracker(epsilon, r0, static_cast<TrackMode>(static_cast<int>(mode)),
                          static_cast<Engine>(static_cast<int>(engine)), static_cast<UpdateRule>(static_cast<int>(rule)),
                          tol);
        // Counters are int64 in the tracker; 2^63 is the first double past their range.
        constexpr double counter_limit = 9223372036854775807.0;  // rounds to 2^63
        TrackerCounters& c = t.counters_;
        int64_t* fields[] = {&c.new_cell, &c.contact_change, &c.threshold, &c.unbounded_reference,
                             &c.every_step, &c.approximate, &c.unbounded, &c.steps};
        const char* names[] = {"new_cell", "contact_change", "threshold", "unbounded_reference",
                               "every_step", "approximate", "unbounded", "steps"};
        for (int i = 0; i < 8; ++i) {
            const double v = data[params + i];
            if (!(whole_in_range(v, 0.0, counter_limit) && v < counter_limit)) {
                why = std::string("the counter ") + names[i] + " is not a whole number >= 0";
                return false;
            }
            *fields[i] = static_cast<int64_t>(v);
        }
        // Each cell takes at least 5 values (its id and a state of n = 0), which bounds the loop.
        const double cells_d = data[params + 8];
        if (!whole_in_range(cells_d, 0.0, static_cast<double>((size - header) / 5))) {
            why = "the cell count is not a whole number that fits the buffer";
            return false;
        }
        const int64_t cells = static_cast<int64_t>(cells_d);
        int64_t pos = header;
        for (int64_t i = 0; i < cells; ++i) {
            const int64_t at = pos + 1 + (sized ? 1 : 0);  // the state's first value
            if (at >= size) {
                why = "cell " + std::to_string(i) + ": the buffer ends before its state";
                return false;
            }
            int64_t id;
            std::memcpy(&id, data + pos, sizeof id);
            const std::string cell = "cell " + std::to_string(i) + " (id " + std::to_string(id) + ")";
            if (!whole_in_range(data[at], 0.0, max_rows)) {
                why = cell + ": its row count n is not a whole number in 0.." + std::to_string(max_rows);
                return false;
            }
            if (t.contains(id)) {
                why = cell + ": the id appears twice";
                return false;
            }
            int64_t len = state_size(static_cast<int>(data[at])) - (format2 ? 1 : 0);
            if (sized) {
                if (!whole_in_range(data[pos + 1], 0.0, max_state_size)) {
                    why = cell + ": its state size is not a whole number in 0.." + std::to_string(max_state_size);
                    return false;
                }
                len = static_cast<int64_t>(data[pos + 1]);
            }
            if (at + len > size) {
                why = cell + ": the buffer ends inside its state";
                return false;
            }
            std::string problem;
            bool ok;
            if (format2) {
                const std::vector<double> state = state_from_format2(data + at, len);
                ok = t.import_cell(id, state.data(), static_cast<int64_t>(state.size()), &problem);
            } else {
                ok = t.import_cell(id, data + at, len, &problem);
            }
            if (!ok) {
                why = cell + ": " + problem;
                return false;
            }
            pos = at + len;
        }
        if (pos != size) {
            why = std::to_string(size - pos) + " values after the last cell";
            return false;
        }
        return true;
    }

    struct Slot {
        int64_t id = 0;
        int64_t row = 0;       // first row of the block in keys_ / ref_ (x6)
        int32_t n = 0;         // rows of the reference state
        int32_t capacity = 0;  // rows the block can hold
        double V0 = 0.0;
        int32_t status = 0;
        bool has_reference = false;
        bool untied = false;         // the reference is in (R, f): f0, G^f0 in fref_
        bool has_recession = false;  // an open reference with its direction in recession_
        double vertex_radius = 0.0;
        double threshold = -1.0;  // tolerance rule: Delta (length); <= 0: not set yet
    };
    // Slots are read for every cell at every step: kept to 56 bytes (the recession
    // directions, needed by open cells only, live beside them).

    static int hardware_threads() { return static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }

    static void add(TrackerCounters& a, const TrackerCounters& b) {
        a.new_cell += b.new_cell;
        a.contact_change += b.contact_change;
        a.threshold += b.threshold;
        a.unbounded_reference += b.unbounded_reference;
        a.every_step += b.every_step;
        a.approximate += b.approximate;
        a.unbounded += b.unbounded;
    }

    // Slot lookup: a flat table for small non-negative ids (cell indices, atom tags), a
    // hash map for the rest.
    int32_t find_slot(int64_t id) const {
        if (id >= 0 && id < static_cast<int64_t>(dense_.size())) return dense_[static_cast<size_t>(id)];
        auto it = sparse_.find(id);
        return it == sparse_.end() ? -1 : it->second;
    }
    void set_slot(int64_t id, int32_t slot) {
        if (id >= 0 && id < static_cast<int64_t>(dense_.size())) {
            dense_[static_cast<size_t>(id)] = slot;
            return;
        }
        if (id >= 0 && slot >= 0 && id < 4 * (live_ + 1024)) {
            const int64_t old_size = static_cast<int64_t>(dense_.size());
            dense_.resize(static_cast<size_t>(id) + 1 + dense_.size() / 2, -1);
            // Ids that now fall into the flat table move there from the hash map.
            for (auto it = sparse_.begin(); it != sparse_.end();) {
                if (it->first >= old_size && it->first < static_cast<int64_t>(dense_.size())) {
                    dense_[static_cast<size_t>(it->first)] = it->second;
                    it = sparse_.erase(it);
                } else {
                    ++it;
                }
            }
            dense_[static_cast<size_t>(id)] = slot;
            return;
        }
        if (slot < 0) sparse_.erase(id);
        else sparse_[id] = slot;
    }

    int32_t ensure_slot(int64_t id, int n) {
        int32_t slot = find_slot(id);
        if (slot < 0) {
            if (!free_slots_.empty()) {
                slot = free_slots_.back();
                free_slots_.pop_back();
            } else {
                slot = static_cast<int32_t>(slots_.size());
                slots_.emplace_back();
                recession_.emplace_back();
            }
            slots_[slot] = Slot{};
            slots_[slot].id = id;
            set_slot(id, slot);
            ++live_;
        }
        Slot& s = slots_[slot];
        if (s.capacity < n) {
            // A new cell's block holds its n rows and no more (at least one row: capacity 0
            // marks a free slot): the approximate step reads every byte between blocks too,
            // since the hardware streams whole lines and pages, so slack in every block
            // would cost stream bandwidth at every step (5 rows in 19 at n = 14: ~1.2x the
            // bytes the step needs).  A block that must grow moves to the end with a
            // little slack, so that a contact more or less does not move it again; the
            // reference comes along.
            const int64_t old_row = s.row, old_capacity = s.capacity;
            wasted_ += old_capacity;
            s.capacity = old_capacity == 0 ? std::max(n, 1) : std::max(n, std::min(max_rows, n + 2 + n / 4));
            s.row = static_cast<int64_t>(keys_.size());
            keys_.resize(keys_.size() + static_cast<size_t>(s.capacity));
            ref_.resize(ref_.size() + 6 * static_cast<size_t>(s.capacity));
            std::copy(keys_.begin() + old_row, keys_.begin() + old_row + old_capacity, keys_.begin() + s.row);
            std::copy(ref_.begin() + 6 * old_row, ref_.begin() + 6 * (old_row + old_capacity), ref_.begin() + 6 * s.row);
            if (!fref_.empty()) {
                fref_.resize(2 * keys_.size() + 2);
                std::copy(fref_.begin() + 2 * old_row, fref_.begin() + 2 * (old_row + old_capacity),
                          fref_.begin() + 2 * s.row);
            }
        }
        return slot;
    }

    // The untied arena (f0, G^f0 per row), row for row beside keys_, made when first needed.
    void ensure_untied_arena() {
        if (fref_.empty()) fref_.assign(2 * keys_.size() + 2, 0.0);  // + 2: never empty once made
    }

    // Rebuild the arena in slot order when more than half of it is dead blocks.
    void maybe_compact() {
        const int64_t total = static_cast<int64_t>(keys_.size());
        if (wasted_ * 2 <= total || total < 4096) return;
        std::vector<int64_t> keys;
        std::vector<double> ref, fref;
        keys.reserve(static_cast<size_t>(total - wasted_));
        ref.reserve(6 * static_cast<size_t>(total - wasted_));
        for (Slot& s : slots_) {
            if (s.capacity == 0) continue;
            const int64_t row = static_cast<int64_t>(keys.size());
            keys.insert(keys.end(), keys_.begin() + s.row, keys_.begin() + s.row + s.capacity);
            ref.insert(ref.end(), ref_.begin() + 6 * s.row, ref_.begin() + 6 * (s.row + s.capacity));
            if (!fref_.empty()) fref.insert(fref.end(), fref_.begin() + 2 * s.row, fref_.begin() + 2 * (s.row + s.capacity));
            s.row = row;
        }
        if (!fref_.empty()) fref.resize(2 * keys.size() + 2, 0.0);
        keys_.swap(keys);
        ref_.swap(ref);
        fref_.swap(fref);
        wasted_ = 0;
    }

    // Same keys as the reference, possibly in another order?  On a reorder the stored rows
    // are permuted into the new order, so the next steps take the fast path again.
    bool same_contacts(Slot& s, const int64_t* keys, int n) {
        if (s.n != n || n < 0 || n > max_rows) return false;
        const int64_t* k0 = keys_.data() + s.row;
        int first_diff = 0;
        while (first_diff < n && k0[first_diff] == keys[first_diff]) ++first_diff;
        if (first_diff == n) return true;
        // Slow path: match by key.  n <= max_rows, so a quadratic match is cheap enough
        // and needs no allocation.
        // Stored keys are unique, so the match is a bijection or the contacts changed.
        int perm[max_rows];
        bool used[max_rows] = {};
        for (int i = 0; i < n; ++i) {
            int found = -1;
            for (int j = 0; j < n; ++j)
                if (k0[j] == keys[i]) { found = j; break; }
            if (found < 0 || used[found]) return false;
            used[found] = true;
            perm[i] = found;
        }
        double block[6 * max_rows];
        int64_t kblock[max_rows];
        double* ref = ref_.data() + 6 * s.row;
        for (int i = 0; i < n; ++i) {
            kblock[i] = k0[perm[i]];
            for (int l = 0; l < 6; ++l) block[6 * i + l] = ref[6 * perm[i] + l];
        }
        std::copy(kblock, kblock + n, keys_.data() + s.row);
        std::copy(block, block + 6 * n, ref);
        if (s.untied) {
            double* fref = fref_.data() + 2 * s.row;
            for (int i = 0; i < n; ++i)
                for (int l = 0; l < 2; ++l) block[2 * i + l] = fref[2 * perm[i] + l];
            std::copy(block, block + 2 * n, fref);
        }
        return true;
    }

    static bool has_duplicate_key(const int64_t* keys, int n) {
        int64_t sorted[max_rows];
        std::copy(keys, keys + n, sorted);
        std::sort(sorted, sorted + n);
        return std::adjacent_find(sorted, sorted + n) != sorted + n;
    }

    // The cell's displacement from its reference, in the rule's measure: max_kl |dR_kl|
    // (paper, SPEC E34) or ||dR||_F^2 (tolerance).  Non-finite rows make it non-finite.
    template <UpdateRule rule>
    static double displacement(const double* R, const double* ref, int n) {
        double mx = 0.0, my = 0.0, mz = 0.0;
        for (int i = 0; i < n; ++i) {
            const double dx = R[3 * i] - ref[6 * i], dy = R[3 * i + 1] - ref[6 * i + 1], dz = R[3 * i + 2] - ref[6 * i + 2];
            if constexpr (rule == UpdateRule::paper) {
                mx = std::max(mx, std::fabs(dx)); my = std::max(my, std::fabs(dy)); mz = std::max(mz, std::fabs(dz));
            } else {
                mx += dx * dx; my += dy * dy; mz += dz * dz;
            }
            if (!std::isfinite(dx + dy + dz)) return std::numeric_limits<double>::quiet_NaN();
        }
        return rule == UpdateRule::paper ? std::max(mx, std::max(my, mz)) : (mx + my) + mz;
    }

    // The offsets' part of an untied cell's step (SPEC E21): G^f0 . df added to `dot`, and
    // each row's plane shift at fixed normal, |df_k| / |r0_k|, joined to `moved` in the
    // rule's measure (max for the paper rule, sum of squares for the tolerance rule).
    template <UpdateRule rule>
    static void add_offset_terms(const double* f, const double* fref, const double* ref, int n, double& dot,
                                 double& moved) {
        double dotf = 0.0, m = 0.0;
        for (int i = 0; i < n; ++i) {
            const double df = f[i] - fref[2 * i];
            dotf += fref[2 * i + 1] * df;
            const double* q = ref + 6 * i;
            const double norm2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
            // A zero reference row (no plane: 0 <= f) has no shift; any change of its f
            // moves nothing the rows can see.
            const double shift2 = norm2 > 0.0 ? df * df / norm2 : 0.0;
            if constexpr (rule == UpdateRule::paper) m = std::max(m, std::sqrt(shift2));
            else m += shift2;
            if (!std::isfinite(df)) m = std::numeric_limits<double>::quiet_NaN();
        }
        dot += dotf;
        moved = rule == UpdateRule::paper ? std::max(moved, m) : moved + m;
        if (std::isnan(m)) moved = m;
    }

    // The recession direction of an open cell with rows R (n x 3) for its slot, or none
    // (OpenCellLimits).  No rows: P = R^3, every direction.
    static bool recession_direction(const double* R, int n, double u[3], int stride = 3) {
        double normal[max_rows + 6][3], h[max_rows + 6];
        int m = 0;
        for (int i = 0; i < n; ++i) {
            const double* r = R + stride * i;
            const double norm = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
            if (!(norm > 0.0) || !std::isfinite(norm)) continue;  // a zero row has no plane
            for (int l = 0; l < 3; ++l) normal[m][l] = r[l] / norm;
            h[m++] = 0.0;
        }
        if (m == 0) {
            u[0] = 1.0, u[1] = u[2] = 0.0;
            return true;
        }
        for (int l = 0; l < 6; ++l) {  // the box |u_l| <= 1
            normal[m][0] = normal[m][1] = normal[m][2] = 0.0;
            normal[m][l / 2] = l % 2 ? -1.0 : 1.0;
            h[m++] = 1.0;
        }
        double rho = 0.0;
        if (detail::chebyshev_centre(normal, h, m, u, rho) != detail::CentreOutcome::found) return false;
        if (!(rho > OpenCellLimits::min_margin)) return false;
        // Sound by itself, whatever the LP's rounding: every row must see u strictly inside.
        for (int i = 0; i < n; ++i) {
            const double* r = R + stride * i;
            if (r[0] * u[0] + r[1] * u[1] + r[2] * u[2] >= 0.0 && (r[0] != 0.0 || r[1] != 0.0 || r[2] != 0.0))
                return false;
        }
        return true;
    }

    // Is the open cell (rows R, offsets f or tied) still open by its recession direction u:
    // r_k . u <= 0 for every row, and the centre inside (tied, or every f_k >= 0), so that
    // the ray {t u} lies in P (SPEC §3.5)?
    static bool still_open(const double* R, const double* f, int n, const double u[3]) {
        for (int i = 0; i < n; ++i) {
            const double* r = R + 3 * i;
            if (!(r[0] * u[0] + r[1] * u[1] + r[2] * u[2] <= 0.0)) return false;
            if (f && !(f[i] >= 0.0)) return false;
        }
        return true;
    }

    // The rule's bound on displacement<rule> for this cell.
    template <UpdateRule rule>
    double bound(Slot& s, double r0) const {
        if constexpr (rule == UpdateRule::paper) {
            return epsilon_ * r0;
        } else {
            if (!(s.threshold > 0)) s.threshold = r0 * sqrt_tol_;  // imported without one
            return s.threshold * s.threshold;
        }
    }

    // SPEC (E33) and the rule's displacement in one pass over a bounded reference of n rows:
    // dot = G0 : (R - R0) and `moved` (max |dR| or ||dR||_F^2), the keys compared on the
    // way.  False (dot and moved unusable) when a key differs from the stored one at its
    // place.  Six partial sums break the add-latency chain; a non-finite row makes the dot
    // product non-finite (G0 is finite for a bounded reference), so one test catches it.
    template <UpdateRule rule>
    bool linear_terms(const Slot& s, const double* R, const int64_t* keys, int n, double& dot, double& moved) const {
        const double* ref = ref_.data() + 6 * s.row;
        const int64_t* k0 = keys_.data() + s.row;
        double ax = 0.0, ay = 0.0, az = 0.0, bx = 0.0, by = 0.0, bz = 0.0;  // partial sums
        double mx = 0.0, my = 0.0, mz = 0.0;  // max |dR| (paper) or sum dR^2 (tolerance)
        int64_t differ = 0;
        for (int i = 0; i < n; ++i) {
            const double* r = R + 3 * i;
            const double* q = ref + 6 * i;  // R0_i, G0_i (untied: G^R0_i)
            differ |= keys[i] ^ k0[i];
            const double dx = r[0] - q[0], dy = r[1] - q[1], dz = r[2] - q[2];
            if (i & 1) {
                bx += q[3] * dx; by += q[4] * dy; bz += q[5] * dz;
            } else {
                ax += q[3] * dx; ay += q[4] * dy; az += q[5] * dz;
            }
            if constexpr (rule == UpdateRule::paper) {
                mx = std::max(mx, std::fabs(dx));
                my = std::max(my, std::fabs(dy));
                mz = std::max(mz, std::fabs(dz));
            } else {
                mx += dx * dx;
                my += dy * dy;
                mz += dz * dz;
            }
        }
        dot = ((ax + bx) + (ay + by)) + (az + bz);
        moved = rule == UpdateRule::paper ? std::max(mx, std::max(my, mz)) : (mx + my) + mz;
        return differ == 0;
    }

    template <UpdateRule rule>
    Evaluation step_cell(int32_t slot, const double* R, const double* f, const int64_t* keys, int n, double r0,
                         double& volume, double* face_areas, TrackerCounters& count,
                         std::vector<UpdateRecord>& records, int64_t label) {
        Slot& s = slots_[slot];
        const bool untied = f != nullptr;
        Evaluation why;
        double V_approx = 0.0;
        double moved = 0.0;  // displacement<rule> at a threshold update
        auto invalid = [&]() {
            s.has_reference = false;
            volume = std::numeric_limits<double>::quiet_NaN();
            return Evaluation::invalid;
        };
        if (!s.has_reference) {
            why = Evaluation::new_cell;
        } else if (mode_ == TrackMode::exact) {
            why = Evaluation::every_step;
        } else if (s.untied != untied) {
            why = Evaluation::contact_change;
        } else if (s.status == static_cast<int32_t>(Status::bounded)) {
            // The streaming kernel, the keys compared in the same pass; keys in another
            // order are matched (and the reference permuted) by same_contacts, then the
            // kernel runs again.
            double dot = 0.0;
            bool in_order = s.n == n && linear_terms<rule>(s, R, keys, n, dot, moved);
            if (!in_order && same_contacts(s, keys, n)) in_order = linear_terms<rule>(s, R, keys, n, dot, moved);
            if (!in_order) {
                why = Evaluation::contact_change;
            } else {
                // Untied: + G^f0 . df (SPEC E21), and the planes' shifts join the threshold test.
                if (untied) add_offset_terms<rule>(f, fref_.data() + 2 * s.row, ref_.data() + 6 * s.row, n, dot, moved);
                if (!std::isfinite(dot)) return invalid();
                V_approx = s.V0 + dot;
                const bool volume_moved = rule == UpdateRule::tolerance
                                              ? std::fabs(dot) > volume_guard_ * s.V0
                                              : paper_volume_guard_ > 0.0 && std::fabs(dot) > paper_volume_guard_ * s.V0;
                if (!(moved > bound<rule>(s, r0)) && !volume_moved) {
                    volume = V_approx;
                    ++count.approximate;
                    return Evaluation::approximate;
                }
                why = Evaluation::threshold;
            }
        } else if (!same_contacts(s, keys, n)) {
            why = Evaluation::contact_change;
        } else {
            // An open reference cell has no linearisation.  With a recession direction it
            // stays open, exactly, while the direction holds.  Without one (and for empty,
            // underflow and overflow references) it stays while its rows stay within the
            // rule's threshold (SPEC E34 for the paper rule: a cell that opens or closes
            // within it would be far larger than its particle); past the threshold it is
            // recomputed.
            bool keep;
            if (s.has_recession) {
                keep = still_open(R, f, n, recession_[static_cast<size_t>(slot)].data());
            } else {
                double d = displacement<rule>(R, ref_.data() + 6 * s.row, n), dot = 0.0;
                if (untied) add_offset_terms<rule>(f, fref_.data() + 2 * s.row, ref_.data() + 6 * s.row, n, dot, d);
                if (!std::isfinite(d) || !std::isfinite(dot)) return invalid();
                keep = !(d > bound<rule>(s, r0));
            }
            if (keep) {
                volume = s.V0;
                ++count.approximate;
                if (std::isinf(s.V0)) ++count.unbounded;
                return Evaluation::approximate;
            }
            why = Evaluation::unbounded;
        }
        // More rows than the engines hold: nothing to compute (and no room to sort keys).
        if (n > max_rows) return invalid();
        // Keys are checked for duplicates whenever they are (or may be) new.
        if ((why == Evaluation::new_cell || why == Evaluation::contact_change || why == Evaluation::every_step) &&
            has_duplicate_key(keys, n))
            return invalid();
        // Exact update: SPEC §5 step 1.  Tied: G = dV/dR (SPEC E20); untied: G^R and G^f (E21).
        double G[3 * max_rows], Gf[max_rows];
        CellOutputs out;
        if (untied) {
            out.gradient_R = G;
            out.gradient_f = Gf;
        } else {
            out.gradient = G;
        }
        out.face_areas = face_areas;
        const CellSummary cs = compute_cell(engine_, R, f, n, out);
        if (cs.status == Status::non_finite || cs.status == Status::too_many_rows) return invalid();
        volume = cs.volume;
        if (cs.status == Status::unbounded) ++count.unbounded;
        if (why == Evaluation::threshold) records.push_back({label, s.id, s.V0, cs.volume, V_approx});
        switch (why) {
            case Evaluation::new_cell: ++count.new_cell; break;
            case Evaluation::contact_change: ++count.contact_change; break;
            case Evaluation::threshold: ++count.threshold; break;
            case Evaluation::unbounded: ++count.unbounded_reference; break;
            default: ++count.every_step; break;
        }
        if constexpr (rule == UpdateRule::tolerance)
            s.threshold = next_threshold(why, std::sqrt(moved), ref_.data() + 6 * s.row,
                                         s.untied && untied ? fref_.data() + 2 * s.row : nullptr, G,
                                         untied ? Gf : nullptr, R, n, cs, r0);
        store_reference(s, R, f, keys, n, cs, G, Gf);
        return why;
    }

    // The reference of an exact update (or of an imported state): keys, (R0, G0), untied
    // (f0, G^f0), and the open cell's recession direction.
    void store_reference(Slot& s, const double* R, const double* f, const int64_t* keys, int n,
                         const CellSummary& cs, const double* G, const double* Gf) {
        s.n = n;
        s.V0 = cs.volume;
        s.status = static_cast<int32_t>(cs.status);
        s.vertex_radius = cs.max_vertex_distance;
        s.has_reference = true;
        s.untied = f != nullptr;
        std::memcpy(keys_.data() + s.row, keys, sizeof(int64_t) * n);
        double* ref = ref_.data() + 6 * s.row;
        for (int i = 0; i < n; ++i)
            for (int l = 0; l < 3; ++l) {
                ref[6 * i + l] = R[3 * i + l];
                ref[6 * i + 3 + l] = G[3 * i + l];
            }
        if (f) {
            double* fref = fref_.data() + 2 * s.row;
            for (int i = 0; i < n; ++i) {
                fref[2 * i] = f[i];
                fref[2 * i + 1] = Gf[i];
            }
        }
        set_recession(s);
    }

    // An open reference's recession direction, from its rows R0 (a function of the state
    // alone, so an imported state gets the one its exact update made).
    void set_recession(Slot& s) {
        std::array<double, 3>& u = recession_[static_cast<size_t>(&s - slots_.data())];
        s.has_recession = s.status == static_cast<int32_t>(Status::unbounded) &&
                          recession_direction(ref_.data() + 6 * s.row, s.n, u.data(), 6);
    }

    // The tolerance rule's Delta after an exact update (see UpdateRule).  `ref` still holds
    // (R0, G0) of the interval that ended, `fref` its (f0, G^f0) when both ends are untied
    // (else null); d = ||R1 - R0||_F (untied: with the planes' shifts); G1 (and Gf1) the new
    // gradient, R1 the new rows.  Untied, the offsets' gradient enters as the change of
    // G^f_k |r_k| = A_k, the volume's derivative with respect to the plane shift.
    double next_threshold(Evaluation why, double d, const double* ref, const double* fref, const double* G1,
                          const double* Gf1, const double* R1, int n, const CellSummary& cs, double r0) const {
        const double start = r0 * sqrt_tol_;
        if (why != Evaluation::threshold || cs.status != Status::bounded || !(cs.volume > 0.0)) return start;
        double dG2 = 0.0;
        for (int i = 0; i < n; ++i) {
            for (int l = 0; l < 3; ++l) {
                const double g = G1[3 * i + l] - ref[6 * i + 3 + l];
                dG2 += g * g;
            }
            if (fref && Gf1) {
                const double* r = R1 + 3 * i;
                const double g = (Gf1[i] - fref[2 * i + 1]) * std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
                dG2 += g * g;
            }
        }
        const double e = d * std::sqrt(dG2) / (2.0 * cs.volume);  // estimated |eps_V| at the update
        const double factor = e > 0.0 ? std::min(ToleranceRuleLimits::max_factor,
                                                 std::max(ToleranceRuleLimits::min_factor, std::sqrt(tol_ / e)))
                                      : ToleranceRuleLimits::max_factor;
        return std::min(d * factor, ToleranceRuleLimits::max_threshold * r0);
    }

    double epsilon_, r0_;
    TrackMode mode_;
    Engine engine_;
    UpdateRule rule_;
    double tol_, sqrt_tol_, volume_guard_;
    double paper_volume_guard_ = 0.0;
    TrackerCounters counters_;
    std::vector<UpdateRecord> records_;
    std::vector<Slot> slots_;
    std::vector<std::array<double, 3>> recession_;  // per slot: an open reference's direction
    std::vector<int32_t> dense_;
    std::unordered_map<int64_t, int32_t> sparse_;
    int64_t live_ = 0;
    std::vector<int32_t> free_slots_;
    std::vector<int64_t> keys_;
    std::vector<double> ref_;
    std::vector<double> fref_;  // untied cells: (f0, G^f0) per row; empty, or 2 keys_.size() + 2
    int64_t wasted_ = 0;
    std::vector<int32_t> scratch_slots_;
    std::vector<std::vector<int64_t>> scratch_deferred_;
};

}  // namespace vorotrack
