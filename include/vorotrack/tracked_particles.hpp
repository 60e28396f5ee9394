// vorotrack — tracked particles: from the rows of every particle's cell, step after step,
// to tracked volumes with the LAMMPS fix's outputs.  The data path reads straight down:
//
//   particles -> rows   the caller (the fix: LAMMPS neighbour lists and regions; Python:
//                       particle_step_rows below, over our neighbour grid), through the
//                       one row policy (particle_rows.hpp: neighbor_row, wall_row, keys)
//   rows -> cell        StepRows::end_cell files each cell: tracked, untied (computed
//                       exactly, outside the tracker), invalid or over the row capacity
//   cell -> tracker     TrackedCells::step: the tracked cells in one VolumeTracker call
//   tracker -> output   per cell: volume, status, evaluation code, rows, solid fraction,
//                       face areas, vertex radius, wall rows, threshold (CellOutput)
//   accounting          counters, |eps_Delta| of the threshold updates (SPEC E35), the
//                       check of tracked against exact volumes, the global vector
//
// TrackedCells holds everything that is not about where rows come from, so the fix and
// the Python TrackedParticles share it; TrackedParticles (below) adds the rows from
// positions, radii, ids, a box and walls.  The status and evaluation codes, the per-cell
// outputs and the global vector are those of fix voronoi/track (lammps/README.md).
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include "cell.hpp"
#include "cell_pressure.hpp"
#include "cell_search.hpp"
#include "domain.hpp"
#include "engine.hpp"
#include "face_certificate.hpp"
#include "neighbor_grid.hpp"
#include "particle_rows.hpp"
#include "tracker.hpp"

namespace vorotrack {

// The status of a particle's cell (the fix's status column).
enum class CellState : int32_t {
    not_in_group = -1,
    bounded = 0,
    unbounded = 1,
    empty = 2,
    too_many_rows = 3,
    invalid = 4,
    incomplete = 5,  // cutoff mode: not certified within the security radius
    underflow = 6,   // bounded, its volume below the normal doubles (0 or subnormal)
    overflow = 7,    // bounded, its volume beyond the largest double (inf)
};

// Evaluation code beyond vorotrack::Evaluation (tracker.hpp).
inline constexpr int32_t evaluation_not_computed = -2;   // not in the group

// How a cell's rows came out (StepRows::end_cell's flags).
enum RowFlags : int {
    rows_untied = 1,        // an untied row: the cell is tracked in its untied form (SPEC E21, E48)
    rows_coincident = 2,    // a neighbour at the centre: no normal cell
    rows_wall_unknown = 4,  // a wall without direction (a contact point at the centre)
    rows_search_exact = 8,  // cutoff mode exact: the cell search's cell, published as it is
};

// What an open (unbounded) cell reports as its volume.
enum class OpenVolume : int { zero = 0, inf = 1, nan = 2 };

// The check of tracked against exact volumes counts every cell and, separately, compact
// cells: those of V <= check_compact_volumes (4/3) pi a^3 (the loose, nearly open cells of
// contact mode are strongly non-linear and would dominate the measure).
inline constexpr double check_compact_volumes = 5.0;

inline constexpr double pi_value = 3.141592653589793;

struct TrackedCellsOptions {
    double epsilon = 1e-3;                 // the paper rule's threshold
    UpdateRule rule = UpdateRule::paper;
    double tol = 1e-5;                     // the tolerance rule's target |eps_V|
    TrackMode mode = TrackMode::approx;
    Engine engine = Engine::automatic;
    bool cutoff_mode = false;              // neighbours within a cutoff (else contacts)
    double cutoff = 0.0;                   // D (cutoff mode)
    bool radical = true;                   // radical planes from the radii (else bisectors)
    double r0 = 0.0;                       // the threshold's length scale; 0: each particle's radius
    OpenVolume open_volume = OpenVolume::zero;
    bool faces = true;                     // face areas at exact updates
    int64_t check_every = 0;               // check tracked against exact volumes every N steps (0: off)
    bool pressure = false;                 // the cell-pressure term (cell_pressure.hpp): p and E per cell
    double pressure_K = 0.0, pressure_phi_c = 0.0;
    // Forces come from the tracked volumes (the cell-pressure term here or in the caller,
    // as the LAMMPS fix computes them itself): the paper rule gets its volume guard
    // (PaperRuleLimits).  pressure implies it.
    bool forces_from_volumes = false;
};

// One cell's outputs at a step (the fix's per-atom columns, in their order).
struct CellOutput {
    double volume = 0.0;
    int32_t status = static_cast<int32_t>(CellState::not_in_group);
    int32_t rows = 0;
    double solid_fraction = 0.0;
    double face_area_particles = 0.0;  // at the last exact update
    double face_area_walls = 0.0;
    int32_t evaluation = evaluation_not_computed;
    double vertex_radius = 0.0;        // largest vertex distance at the last exact update
    int32_t wall_rows = 0;
    double threshold = 0.0;            // the cell's update threshold after the step (0: not tracked)
    double pressure = 0.0;             // the cell-pressure term's p (0 unless bounded, or without it)
    double pressure_energy = 0.0;      // its E
};

// ---------------------------------------------------------------------------------------
// One step's cells, filed as they are built: put_row() the rows of a cell (particles, then
// walls), then end_cell().  A cell with a coincident neighbour or a wall without direction
// is invalid; one with more than max_rows rows is over the capacity (neither is computed);
// cutoff mode exact publishes the cell search's cell (direct); the rest are tracked, a
// cell with an untied row in its untied form (R x <= f with the rows' f; SPEC E21).
class StepRows {
public:
    void clear() {
        R.clear(); f.clear(); key.clear(); source.clear(); offsets.assign(1, 0);
        ids.clear(); r0.clear(); radius.clear(); index.clear(); walls.clear(); untied.clear();
        n_untied = n_untied_direct = 0;
        direct_R.clear(); direct_f.clear(); direct_key.clear(); direct_source.clear(); direct_first.assign(1, 0);
        direct_id.clear(); direct_radius.clear(); direct_index.clear(); direct_walls.clear();
        direct_search.clear(); direct_area.clear();
        unevaluated.clear();
        n_selections = 0;
        n_candidate_faces = 0;
        certificates.clear();
        leaving.clear();
        n_coincident = n_wall_unknown = n_overflow = 0;
        first_coincident = -1;
    }

    // `src`: the caller's candidate the row was built from (kept with with_sources only)
    void put_row(const Row& row, int64_t k, int64_t src = no_source) {
        R.push_back(row.r[0]);  // not insert(): its range path costs more than the row
        R.push_back(row.r[1]);
        R.push_back(row.r[2]);
        f.push_back(row.f);
        key.push_back(k);
        if (with_sources) source.push_back(src);
    }

    // File the cell of the rows put since the last end_cell.  `id` is the particle's id
    // (the tracker's cell id), `where` the caller's index of the particle (outputs go
    // there), `a` its radius, `r0` the threshold's length scale, `n_walls` its wall rows.
    void end_cell(int64_t id, int64_t where, double a, double r0_cell, int n_walls, int flags) {
        const size_t start = static_cast<size_t>(offsets.back());
        const int n = static_cast<int>(key.size() - start);
        auto drop = [&]() {
            R.resize(3 * start);
            f.resize(start);
            key.resize(start);
            if (with_sources) source.resize(start);
        };
        if (flags & (rows_coincident | rows_wall_unknown)) {
            if (flags & rows_coincident) {
                ++n_coincident;
                if (first_coincident < 0 || id < first_coincident) first_coincident = id;
            } else {
                ++n_wall_unknown;
            }
            drop();
            leaving.push_back(id);
            unevaluated.push_back({id, where, CellState::invalid, n, n_walls});
            return;
        }
        if (n > max_rows) {
            ++n_overflow;
            drop();
            leaving.push_back(id);
            unevaluated.push_back({id, where, CellState::too_many_rows, n, n_walls});
            return;
        }
        if (flags & rows_search_exact) {  // cutoff mode exact: the search's cell, outside the tracker
            if (flags & rows_untied) ++n_untied_direct;
            direct_R.insert(direct_R.end(), R.begin() + 3 * static_cast<std::ptrdiff_t>(start), R.end());
            direct_f.insert(direct_f.end(), f.begin() + static_cast<std::ptrdiff_t>(start), f.end());
            direct_key.insert(direct_key.end(), key.begin() + static_cast<std::ptrdiff_t>(start), key.end());
            if (with_sources)
                direct_source.insert(direct_source.end(), source.begin() + static_cast<std::ptrdiff_t>(start),
                                     source.end());
            direct_first.push_back(static_cast<int64_t>(direct_key.size()));
            direct_id.push_back(id);
            direct_radius.push_back(a);
            direct_index.push_back(where);
            direct_walls.push_back(n_walls);
            direct_search.push_back(SearchCell{});
            drop();
            leaving.push_back(id);
            return;
        }
        const bool is_untied = (flags & rows_untied) != 0;  // SPEC E48, section 3.6: tracked with its f
        untied.push_back(is_untied ? 1 : 0);
        n_untied += is_untied ? 1 : 0;
        offsets.push_back(static_cast<int64_t>(key.size()));
        ids.push_back(id);
        r0.push_back(r0_cell);
        radius.push_back(a);
        index.push_back(where);
        walls.push_back(n_walls);
    }

    int64_t tracked() const noexcept { return static_cast<int64_t>(ids.size()); }
    int64_t direct() const noexcept { return static_cast<int64_t>(direct_id.size()); }

    struct Unevaluated {
        int64_t id, where;
        CellState status;
        int rows, walls;
    };

    // Tracked cells (CSR; f read for the untied cells only: a tied row has f = |r|^2).
    std::vector<double> R, f;
    std::vector<int64_t> key, offsets{0}, ids, index;
    // With with_sources (set by the caller before the rows are put; clear() keeps it): per
    // row, parallel to key (and direct_source to direct_key), the caller's index of the
    // candidate the row was built from (cutoff_cell_rows: its index in CutoffCellInput::cands),
    // no_source for a wall.  The cell-pressure forces go to it without searching for it.
    static constexpr int64_t no_source = -1;
    bool with_sources = false;
    std::vector<int64_t> source;
    std::vector<double> r0, radius;
    std::vector<int32_t> walls;
    std::vector<uint8_t> untied;  // per tracked cell: 1 if it has an untied row
    int64_t n_untied = 0;         // tracked cells with an untied row
    int64_t n_untied_direct = 0;  // direct cells with an untied row
    // Cutoff mode exact: the cells published as the cell search computed them (CSR with f).
    std::vector<double> direct_R, direct_f;
    std::vector<int64_t> direct_key, direct_first{0}, direct_id, direct_index;
    std::vector<int64_t> direct_source;  // with with_sources (see source)
    std::vector<double> direct_radius;
    std::vector<int32_t> direct_walls;
    // The cell search's own cell of a direct cell (published as it is: the search may
    // settle a cell as open that its rows alone would close far away), and its face areas
    // (direct_first CSR; empty: computed from the rows when published).
    struct SearchCell {
        bool known = false;
        double volume = 0.0, vertex_radius = 0.0;
        bool areas = false;
    };
    std::vector<SearchCell> direct_search;
    std::vector<double> direct_area;
    int64_t n_selections = 0;        // cutoff mode, tracked: new row selections of this step
    int64_t n_candidate_faces = 0;   // of them, selections whose S gained a key (a candidate became a face)
    // Cutoff mode, tracked: the certificates of this step's selections (TrackedCells::step
    // installs them; certified false: the cell has none now).
    struct CertificateUpdate {
        int64_t id;
        bool certified;
        CellCertificates cert;
    };
    std::vector<CertificateUpdate> certificates;
    // Cells not computed, and the ids the tracker must forget at this step.
    std::vector<Unevaluated> unevaluated;
    std::vector<int64_t> leaving;
    int64_t n_coincident = 0, n_wall_unknown = 0, n_overflow = 0;
    int64_t first_coincident = -1;  // the smallest id of a cell with a coincident neighbour
};

// ---------------------------------------------------------------------------------------
// The global vector (the fix's f_ID[1..23], lammps/README.md), in its order.
enum class GlobalEntry : int {
    exact_updates, new_cell, contact_change, threshold_updates, open_reference, mode_exact, approximate,
    open_cells, open_cell_steps, eps_delta_max, eps_delta_mean, incomplete_cells, invalid_cell_steps, untied,
    cells, steps, check_max_eps_v, check_mean_eps_v, check_cell_steps, check_compact_max_eps_v,
    check_compact_mean_eps_v, check_compact_cell_steps, coincident_cells, selections, fix_time,
    pressure_energy_sum, pressure_cells, no_pressure_cells, candidate_faces, count
};
inline constexpr int global_entries = static_cast<int>(GlobalEntry::count);
inline constexpr const char* global_entry_names[global_entries] = {
    "exact_updates", "new_cell", "contact_change", "threshold_updates", "open_reference", "mode_exact",
    "approximate", "open_cells", "open_cell_steps", "eps_delta_max", "eps_delta_mean", "incomplete_cells",
    "invalid_cell_steps", "untied", "cells", "steps", "check_max_eps_v", "check_mean_eps_v", "check_cell_steps",
    "check_compact_max_eps_v", "check_compact_mean_eps_v", "check_compact_cell_steps", "coincident_cells",
    "selections", "fix_time", "pressure_energy_sum", "pressure_cells", "no_pressure_cells", "candidate_faces"};

// What a rank sums (Sums) and maximises (Maxes) before the global vector is formed: the
// fix reduces these over ranks (MPI_SUM, MPI_MAX) and calls global_vector on the results.
enum SumEntry : int {
    sum_new, sum_contact, sum_threshold, sum_open_reference, sum_every_step, sum_approximate, sum_open_now,
    sum_open_steps, sum_incomplete_now, sum_invalid, sum_untied, sum_cells_now, sum_coincident_now, sum_eps,
    sum_eps_count, sum_check, sum_check_count, sum_check_compact, sum_check_compact_count, sum_selections,
    sum_pressure_energy, sum_pressure_cells, sum_no_pressure_cells, sum_candidate_faces, sum_entries
};
enum MaxEntry : int { max_eps, max_check, max_check_compact, max_time, max_entries };

inline void global_vector(const double* sums, const double* maxes, int64_t steps, double* v) {
    auto mean = [](double total, double count) { return count > 0.0 ? total / count : 0.0; };
    auto at = [&](GlobalEntry e) -> double& { return v[static_cast<int>(e)]; };
    at(GlobalEntry::new_cell) = sums[sum_new];
    at(GlobalEntry::contact_change) = sums[sum_contact];
    at(GlobalEntry::threshold_updates) = sums[sum_threshold];
    at(GlobalEntry::open_reference) = sums[sum_open_reference];
    at(GlobalEntry::mode_exact) = sums[sum_every_step];
    at(GlobalEntry::exact_updates) = sums[sum_new] + sums[sum_contact] + sums[sum_threshold] +
                                     sums[sum_open_reference] + sums[sum_every_step];
    at(GlobalEntry::approximate) = sums[sum_approximate];
    at(GlobalEntry::open_cells) = sums[sum_open_now];
    at(GlobalEntry::open_cell_steps) = sums[sum_open_steps];
    at(GlobalEntry::eps_delta_max) = maxes[max_eps];
    at(GlobalEntry::eps_delta_mean) = mean(sums[sum_eps], sums[sum_eps_count]);
    at(GlobalEntry::incomplete_cells) = sums[sum_incomplete_now];
    at(GlobalEntry::invalid_cell_steps) = sums[sum_invalid];
    at(GlobalEntry::untied) = sums[sum_untied];
    at(GlobalEntry::cells) = sums[sum_cells_now];
    at(GlobalEntry::steps) = static_cast<double>(steps);
    at(GlobalEntry::check_max_eps_v) = maxes[max_check];
    at(GlobalEntry::check_mean_eps_v) = mean(sums[sum_check], sums[sum_check_count]);
    at(GlobalEntry::check_cell_steps) = sums[sum_check_count];
    at(GlobalEntry::check_compact_max_eps_v) = maxes[max_check_compact];
    at(GlobalEntry::check_compact_mean_eps_v) = mean(sums[sum_check_compact], sums[sum_check_compact_count]);
    at(GlobalEntry::check_compact_cell_steps) = sums[sum_check_compact_count];
    at(GlobalEntry::coincident_cells) = sums[sum_coincident_now];
    at(GlobalEntry::selections) = sums[sum_selections];
    at(GlobalEntry::fix_time) = maxes[max_time];
    at(GlobalEntry::pressure_energy_sum) = sums[sum_pressure_energy];
    at(GlobalEntry::pressure_cells) = sums[sum_pressure_cells];
    at(GlobalEntry::no_pressure_cells) = sums[sum_no_pressure_cells];
    at(GlobalEntry::candidate_faces) = sums[sum_candidate_faces];
}

// The security radius of a cutoff D (cutoff mode): every row not within D has its plane at
// least this far from the centre, so a cell whose vertices lie within it is complete.
inline double security_radius(const TrackedCellsOptions& o, double a_i, double a_max) noexcept {
    return plane_distance_bound(o.cutoff, a_i, o.radical ? a_max : 0.0, o.radical);
}

// Completeness (cutoff mode): every vertex within the security radius, with a margin
// between exact updates of twice the rule's bound on any row's displacement: 2 sqrt(3)
// eps r0 (paper: each component <= eps r0) or 2 Delta (tolerance: ||dR||_F <= Delta
// bounds every row's |dr|).  The cutoff-mode tracking rule, in one place.
inline bool cutoff_cell_complete(const TrackedCellsOptions& o, double a_i, double a_max, double r0_cell,
                                 double vertex_radius, bool exact_now, double threshold) noexcept {
    const double bound = o.rule == UpdateRule::tolerance ? 2.0 * threshold : 2.0 * std::sqrt(3.0) * o.epsilon * r0_cell;
    const double margin = (o.mode == TrackMode::exact || exact_now) ? 0.0 : bound;
    return vertex_radius + margin <= security_radius(o, a_i, a_max);
}

// ---------------------------------------------------------------------------------------
// The per-step logic shared by the fix and the Python TrackedParticles.
class TrackedCells {
public:
    explicit TrackedCells(const TrackedCellsOptions& o = TrackedCellsOptions{})
        : opt_(o), tracker_(o.epsilon, 1.0, o.mode, o.engine, o.rule, o.tol) {
        configure_tracker();
    }

    const TrackedCellsOptions& options() const noexcept { return opt_; }
    VolumeTracker& tracker() noexcept { return tracker_; }
    const VolumeTracker& tracker() const noexcept { return tracker_; }
    int64_t last_step() const noexcept { return last_step_; }
    int64_t steps_evaluated() const noexcept { return steps_; }
    // The threshold updates of the last step (SPEC E35): exact and approximate volume.
    const std::vector<UpdateRecord>& records() const noexcept { return records_; }

    // The length scale of the threshold of a particle of radius a.
    double r0_of(double a) const noexcept { return opt_.r0 > 0.0 ? opt_.r0 : a; }

    // Cutoff mode, tracked: every cell's certificates (face_certificate.hpp), installed by
    // step() from the rows' selections.  They move with a particle between ranks
    // (certificates().export_cell / import_cell) and are in save(); a cell without them
    // (e.g. imported from an older save) is selected again at its next step, which keeps
    // its tracked rows, and so its reference, when no face changed.
    const CutoffCertificates& certificates() const noexcept { return certs_; }
    CutoffCertificates& certificates() noexcept { return certs_; }

    // What moves with a particle between ranks or goes to a restart file, besides its
    // tracker state (tracker().export_cell / import_cell) and certificates: its face areas.
    struct FaceAreas {
        double particles = 0.0, walls = 0.0;
    };
    FaceAreas face_areas(int64_t id) const {
        const auto it = faces_.find(id);
        return it == faces_.end() ? FaceAreas{} : it->second;
    }
    void set_face_areas(int64_t id, const FaceAreas& fa) { faces_[id] = fa; }
    // Forget cells (their tracker state and face areas): particles that left.
    void forget(const int64_t* ids, int64_t count) {
        tracker_.remove(ids, count);
        for (int64_t k = 0; k < count; ++k) {
            faces_.erase(ids[k]);
            certs_.erase(ids[k]);
        }
    }

    // The global accounting (what a restart file keeps besides the tracker's counters).
    struct Accounting {
        int64_t untied_evals = 0, invalid_evals = 0, eps_count = 0;
        double eps_sum = 0.0, eps_max = 0.0;
        double check_sum[2] = {0.0, 0.0}, check_max[2] = {0.0, 0.0};  // every cell, compact cells
        int64_t check_count[2] = {0, 0};
        int64_t selections = 0;  // cutoff mode, tracked: new row selections
        int64_t candidate_faces = 0;  // of them, those whose rows gained a key
        double time = 0.0;       // wall time of the steps (seconds; the caller adds it: add_time)
    };
    void add_time(double seconds) noexcept { acc_.time += seconds; }
    const Accounting& accounting() const noexcept { return acc_; }
    void set_accounting(const Accounting& a, int64_t last_step, int64_t steps) {
        acc_ = a;
        last_step_ = last_step;
        steps_ = steps;
    }

    // Forget the cells whose ids are not in `present` (sorted): particles that left.
    void keep_only(const std::vector<int64_t>& present_sorted) {
        std::vector<int64_t> gone;
        for (int64_t id : tracker_.cell_ids())
            if (!std::binary_search(present_sorted.begin(), present_sorted.end(), id)) gone.push_back(id);
        if (!gone.empty()) tracker_.remove(gone.data(), static_cast<int64_t>(gone.size()));
        for (auto it = faces_.begin(); it != faces_.end();)
            it = std::binary_search(present_sorted.begin(), present_sorted.end(), it->first) ? std::next(it)
                                                                                              : faces_.erase(it);
        certs_.keep_if([&](int64_t id) { return std::binary_search(present_sorted.begin(), present_sorted.end(), id); });
    }

    // The check's exact cell of tracked cell c of a step's rows (cutoff mode: the caller
    // may rebuild the complete cell from every candidate, so that a candidate the tracked
    // rows miss shows); false: the cell is not counted.  Without it the check computes the
    // cell of the same rows.
    using CheckCell = std::function<bool(int64_t c, CellSummary& exact)>;

    // One evaluation of every filed cell: step the tracker on the tracked ones, publish the
    // direct ones, and write each cell's outputs to out[where].  `a_max` is the largest
    // radius of the system (the security radius of radical rows).  A silent evaluation (of
    // a step evaluated before) writes the outputs and changes no counter.
    void step(const StepRows& rows, double a_max, int64_t step_number, bool silent, CellOutput* out,
              const CheckCell& check_cell = CheckCell{}) {
        const TrackerCounters saved = tracker_.counters();
        now_ = Now{};
        records_.clear();
        step_tracker(rows, step_number);
        for (int64_t id : rows.leaving) certs_.erase(id);
        for (const StepRows::CertificateUpdate& u : rows.certificates) {
            if (u.certified)
                certs_.put(u.id, u.cert);
            else
                certs_.erase(u.id);
        }
        publish_tracked(rows, a_max, silent, out);
        publish_direct(rows, a_max, out);
        for (const StepRows::Unevaluated& u : rows.unevaluated) publish_unevaluated(u, out[u.where]);
        if (opt_.pressure) publish_pressure(rows, out);
        now_.coincident = rows.n_coincident;
        now_.cells = rows.tracked() + rows.direct();
        if (silent) {
            tracker_.set_counters(saved);
            tracker_.clear_records();
        } else {
            acc_.untied_evals += rows.n_untied + rows.n_untied_direct;
            account(rows, step_number, out, check_cell);
            acc_.selections += rows.n_selections;
            acc_.candidate_faces += rows.n_candidate_faces;
            ++steps_;
        }
        last_step_ = step_number;
    }

    // The sums and maxes of this rank (see SumEntry, MaxEntry).
    void local_sums(double* sums, double* maxes) const {
        const TrackerCounters& c = tracker_.counters();
        const double s[sum_entries] = {
            double(c.new_cell), double(c.contact_change), double(c.threshold), double(c.unbounded_reference),
            double(c.every_step), double(c.approximate), double(now_.unbounded), double(c.unbounded),
            double(now_.incomplete), double(acc_.invalid_evals), double(acc_.untied_evals), double(now_.cells),
            double(now_.coincident), acc_.eps_sum, double(acc_.eps_count), acc_.check_sum[0],
            double(acc_.check_count[0]), acc_.check_sum[1], double(acc_.check_count[1]), double(acc_.selections),
            now_.pressure_energy, double(now_.pressure_cells), double(now_.no_pressure_cells),
            double(acc_.candidate_faces)};
        std::copy(s, s + sum_entries, sums);
        maxes[max_eps] = acc_.eps_max;
        maxes[max_check] = acc_.check_max[0];
        maxes[max_check_compact] = acc_.check_max[1];
        maxes[max_time] = acc_.time;
    }
    // The global vector of a single rank.
    void global(double* v) const {
        double sums[sum_entries], maxes[max_entries];
        local_sums(sums, maxes);
        global_vector(sums, maxes, steps_, v);
    }

    // Everything as doubles: [magic, format, accounting (accounting_values), last step,
    // steps, face entries, (id bits, particles, walls) x entries, the certificates'
    // save (CutoffCertificates::save), the tracker's save].
    std::vector<double> save() const {
        std::vector<double> out = {save_magic, save_format};
        const Accounting& a = acc_;
        for (double v : {double(a.untied_evals), double(a.invalid_evals), a.eps_sum, a.eps_max, double(a.eps_count),
                         a.check_sum[0], a.check_max[0], double(a.check_count[0]), a.check_sum[1], a.check_max[1],
                         double(a.check_count[1]), double(a.selections), a.time, double(a.candidate_faces)})
            out.push_back(v);
        out.push_back(static_cast<double>(last_step_));
        out.push_back(static_cast<double>(steps_));
        out.push_back(static_cast<double>(faces_.size()));
        std::vector<int64_t> ids;
        for (const auto& kv : faces_) ids.push_back(kv.first);
        std::sort(ids.begin(), ids.end());
        for (int64_t id : ids) {
            double bits;
            std::memcpy(&bits, &id, sizeof bits);
            const FaceAreas& fa = faces_.at(id);
            out.insert(out.end(), {bits, fa.particles, fa.walls});
        }
        const std::vector<double> c = certs_.save();
        out.insert(out.end(), c.begin(), c.end());
        const std::vector<double> t = tracker_.save();
        out.insert(out.end(), t.begin(), t.end());
        return out;
    }
    // Replace the state by a save(); false (and nothing changed) with *why when it is not
    // one.  The tracker's parameters must be this one's (the options are not in the save).
    bool restore(const double* data, int64_t size, std::string* why) {
        auto fail = [&](const std::string& w) {
            if (why) *why = w;
            return false;
        };
        // format 2: accounting without candidate_faces, no certificates (every tracked
        // cutoff cell is selected again at its next step)
        const bool with_certificates = size >= 2 && data[1] == save_format;
        const int n_accounting = with_certificates ? accounting_values : accounting_values - 1;
        const int64_t head = 2 + n_accounting + 3;
        if (size < head || data[0] != save_magic || (data[1] != save_format && data[1] != save_format_before_certificates))
            return fail("not a saved TrackedParticles state: it does not start with the save marker and format");
        const double* a = data + 2;
        // Every double that becomes an integer is range-checked before the conversion.
        auto whole = [](double x, double lo) { return x >= lo && x <= max_saved_count && x == std::floor(x); };
        for (int k = 0; k < n_accounting; ++k) {
            const bool count = k == 0 || k == 1 || k == 4 || k == 7 || k == 10 || k == 11 || k == 13;
            if (count ? !whole(a[k], 0.0) : !(std::isfinite(a[k]) && a[k] >= 0.0))
                return fail("not a saved TrackedParticles state: a counter is not a finite number >= 0 (counts whole)");
        }
        if (!whole(data[2 + n_accounting], -1.0) || !whole(data[3 + n_accounting], 0.0))
            return fail("not a saved TrackedParticles state: its step numbers are not whole numbers >= -1 and >= 0");
        const double nf = data[head - 1];
        if (!(whole(nf, 0.0) && head + 3 * nf <= size))
            return fail("not a saved TrackedParticles state: the face-area entries do not fit");
        const int64_t n_faces = static_cast<int64_t>(nf);
        std::unordered_map<int64_t, FaceAreas> faces;
        for (int64_t k = 0; k < n_faces; ++k) {
            const double* e = data + head + 3 * k;
            int64_t id;
            std::memcpy(&id, e, sizeof id);
            if (!(std::isfinite(e[1]) && std::isfinite(e[2])) || faces.count(id))
                return fail("not a saved TrackedParticles state: a face-area entry is not finite or repeats");
            faces[id] = FaceAreas{e[1], e[2]};
        }
        CutoffCertificates certs;
        int64_t at = head + 3 * n_faces;
        std::string problem;
        if (with_certificates) {
            const int64_t used = CutoffCertificates::restore_into(certs, data + at, size - at, &problem);
            if (used < 0) return fail(problem);
            at += used;
        }
        VolumeTracker t;
        if (!t.restore(data + at, size - at, &problem)) return fail(problem);
        if (t.mode() != opt_.mode || t.rule() != opt_.rule || t.engine() != opt_.engine ||
            t.epsilon() != opt_.epsilon || t.tol() != opt_.tol)
            return fail("the saved state was made with other mode, rule, epsilon, tol or engine options");
        tracker_ = std::move(t);
        configure_tracker();
        faces_ = std::move(faces);
        certs_ = std::move(certs);
        acc_.untied_evals = static_cast<int64_t>(a[0]);
        acc_.invalid_evals = static_cast<int64_t>(a[1]);
        acc_.eps_sum = a[2];
        acc_.eps_max = a[3];
        acc_.eps_count = static_cast<int64_t>(a[4]);
        for (int k = 0; k < 2; ++k) {
            acc_.check_sum[k] = a[5 + 3 * k];
            acc_.check_max[k] = a[6 + 3 * k];
            acc_.check_count[k] = static_cast<int64_t>(a[7 + 3 * k]);
        }
        acc_.selections = static_cast<int64_t>(a[11]);
        acc_.time = a[12];
        acc_.candidate_faces = with_certificates ? static_cast<int64_t>(a[13]) : 0;
        last_step_ = static_cast<int64_t>(data[2 + n_accounting]);
        steps_ = static_cast<int64_t>(data[3 + n_accounting]);
        now_ = Now{};
        records_.clear();
        return true;
    }

private:
    // Forces from tracked volumes need the paper rule's volume guard (PaperRuleLimits).
    void configure_tracker() noexcept {
        if ((opt_.pressure || opt_.forces_from_volumes) && opt_.rule == UpdateRule::paper)
            tracker_.set_paper_volume_guard(PaperRuleLimits::pressure_volume_guard * opt_.epsilon);
    }
    static constexpr double save_magic = 7305867.0;
    static constexpr double save_format = 3.0;  // 2: 13 accounting values (no candidate_faces), no certificates
    static constexpr double save_format_before_certificates = 2.0;
    static constexpr int accounting_values = 14;
    // Counts and step numbers in a save are whole doubles up to 2^53 (exact as doubles).
    static constexpr double max_saved_count = 9007199254740992.0;

    struct Now {  // this step's cells
        int64_t cells = 0, unbounded = 0, incomplete = 0, coincident = 0;
        double pressure_energy = 0.0;
        int64_t pressure_cells = 0, no_pressure_cells = 0;
    };

    void step_tracker(const StepRows& rows, int64_t step_number) {
        if (!rows.leaving.empty()) {
            tracker_.remove(rows.leaving.data(), static_cast<int64_t>(rows.leaving.size()));
        }
        const int64_t m = rows.tracked();
        volume_.resize(static_cast<size_t>(m));
        eval_.resize(static_cast<size_t>(m));
        vradius_.resize(static_cast<size_t>(m));
        threshold_.resize(static_cast<size_t>(m));
        StepOutputs outs;
        outs.volumes = volume_.data();
        outs.evaluations = eval_.data();
        outs.vertex_radius = vradius_.data();
        outs.update_threshold = threshold_.data();
        if (opt_.faces) {
            area_.resize(static_cast<size_t>(rows.offsets[static_cast<size_t>(m)]));
            outs.face_areas = area_.data();  // written for the cells updated exactly
        }
        // untied cells in their form R x <= f (SPEC E21); tied cells read no f
        tracker_.step(rows.R.data(), rows.key.data(), rows.offsets.data(), m, rows.ids.data(), rows.r0.data(), outs, 1,
                      step_number, rows.n_untied > 0 ? rows.f.data() : nullptr,
                      rows.n_untied > 0 ? rows.untied.data() : nullptr);
    }

    // The face areas of a cell, split into faces shared with particles and wall faces
    // (negative keys); none when the cell has no faces.
    void store_face_areas(int64_t id, const int64_t* keys, const double* areas, int n, bool has_faces) {
        FaceAreas fa;
        if (has_faces)
            for (int k = 0; k < n; ++k) (keys[k] < 0 ? fa.walls : fa.particles) += areas[k];
        faces_[id] = fa;
    }

    void publish_tracked(const StepRows& rows, double a_max, bool silent, CellOutput* out) {
        for (int64_t c = 0; c < rows.tracked(); ++c) {
            const size_t cc = static_cast<size_t>(c);
            const int ev = eval_[cc];
            const int64_t first = rows.offsets[cc];
            const int n = static_cast<int>(rows.offsets[cc + 1] - first);
            const bool exact_now = ev != static_cast<int>(Evaluation::approximate) &&
                                   ev != static_cast<int>(Evaluation::invalid);
            if (exact_now && opt_.faces)
                store_face_areas(rows.ids[cc], rows.key.data() + first, area_.data() + first, n,
                                 std::isfinite(volume_[cc]));
            const double thr = (opt_.mode == TrackMode::exact || !std::isfinite(threshold_[cc])) ? 0.0 : threshold_[cc];
            publish(rows.ids[cc], rows.radius[cc], rows.r0[cc], a_max, volume_[cc], ev, vradius_[cc], n, rows.walls[cc],
                    exact_now, thr, silent, out[rows.index[cc]]);
        }
    }

    // Cutoff mode exact: the cell search's cells, as they are (mode-exact updates).
    void publish_direct(const StepRows& rows, double a_max, CellOutput* out) {
        for (int64_t u = 0; u < rows.direct(); ++u) {
            const size_t uu = static_cast<size_t>(u);
            const int64_t first = rows.direct_first[uu];
            const int n = static_cast<int>(rows.direct_first[uu + 1] - first);
            scratch_.resize(4 * static_cast<size_t>(std::max(n, 1)));
            CellOutputs co;
            co.face_areas = scratch_.data();
            co.face_centroids = scratch_.data() + n;
            const StepRows::SearchCell& sc = rows.direct_search[uu];
            // face areas of the cell; mode exact without faces keeps none (as the fix)
            double V, vr;
            const double* area = scratch_.data();
            bool has_faces;
            if (sc.known) {  // the cell search's cell, as it is
                V = sc.volume;
                vr = sc.vertex_radius;
                if (sc.areas)
                    area = rows.direct_area.data() + first;
                else if (opt_.faces)
                    compute_cell(opt_.engine, rows.direct_R.data() + 3 * first, rows.direct_f.data() + first, n, co);
                has_faces = opt_.faces && std::isfinite(V) && V > 0.0;
            } else {
                const CellSummary cs = compute_cell(opt_.engine, rows.direct_R.data() + 3 * first,
                                                    rows.direct_f.data() + first, n, co);
                V = cs.volume;
                vr = cs.max_vertex_distance;
                has_faces = opt_.faces && cs.status == Status::bounded;
            }
            store_face_areas(rows.direct_id[uu], rows.direct_key.data() + first, area, n, has_faces);
            const double a = rows.direct_radius[uu];
            publish(rows.direct_id[uu], a, r0_of(a), a_max, V, static_cast<int32_t>(Evaluation::every_step), vr, n,
                    rows.direct_walls[uu], true, 0.0, false, out[rows.direct_index[uu]]);
        }
        if (rows.direct() > 0) {  // counted as the tracker's mode-exact updates
            TrackerCounters c = tracker_.counters();
            c.every_step += rows.direct();
            tracker_.set_counters(c);
        }
    }

    // The cell-pressure term (cell_pressure.hpp) of every evaluated cell: p and E of a
    // bounded cell from its published volume, 0 otherwise (counted as without pressure,
    // as are the cells not computed).
    void publish_pressure(const StepRows& rows, CellOutput* out) {
        auto term = [&](int64_t where, double a) {
            CellOutput& o = out[where];
            if (o.status != static_cast<int32_t>(CellState::bounded)) {
                ++now_.no_pressure_cells;
                return;
            }
            const CellPressure cp = cell_pressure(o.volume, sphere_volume(a), opt_.pressure_K, opt_.pressure_phi_c);
            o.pressure = cp.pressure;
            o.pressure_energy = cp.energy;
            now_.pressure_energy += cp.energy;
            if (cp.pressure > 0.0) ++now_.pressure_cells;
        };
        for (int64_t c = 0; c < rows.tracked(); ++c) term(rows.index[static_cast<size_t>(c)], rows.radius[static_cast<size_t>(c)]);
        for (int64_t u = 0; u < rows.direct(); ++u)
            term(rows.direct_index[static_cast<size_t>(u)], rows.direct_radius[static_cast<size_t>(u)]);
        now_.no_pressure_cells += static_cast<int64_t>(rows.unevaluated.size());  // no cell: invalid, too many rows
    }

    void publish(int64_t id, double a, double r0_cell, double a_max, double V, int ev, double vr, int n, int nwall,
                 bool exact_now, double thr, bool silent, CellOutput& o) {
        CellState status;
        if (ev == static_cast<int>(Evaluation::invalid)) {
            status = CellState::invalid;
            if (!silent) ++acc_.invalid_evals;
        } else if (std::isnan(V)) {
            status = CellState::invalid;
        } else if (std::isinf(V)) {  // the core's overflow keeps its vertex radius finite; an open cell's is inf
            status = std::isfinite(vr) ? CellState::overflow : CellState::unbounded;
        } else if (V < std::numeric_limits<double>::min() && vr > 0.0) {  // underflow: a cell with vertices
            status = CellState::underflow;
        } else if (V == 0.0) {
            status = CellState::empty;
        } else {
            status = CellState::bounded;
        }
        if (status == CellState::unbounded) ++now_.unbounded;
        if (opt_.cutoff_mode && status == CellState::bounded &&
            !cutoff_cell_complete(opt_, a, a_max, r0_cell, vr, exact_now, thr)) {
            status = CellState::incomplete;
            ++now_.incomplete;
        }
        double Vrep = V;
        if (status == CellState::unbounded)
            Vrep = opt_.open_volume == OpenVolume::zero ? 0.0
                   : opt_.open_volume == OpenVolume::inf ? std::numeric_limits<double>::infinity()
                                                         : std::numeric_limits<double>::quiet_NaN();
        const FaceAreas fa = face_areas(id);
        o.volume = Vrep;
        o.status = static_cast<int32_t>(status);
        o.rows = n;
        o.solid_fraction = (std::isfinite(V) && V > 0.0) ? particle_volume(a) / V : 0.0;
        o.face_area_particles = fa.particles;
        o.face_area_walls = fa.walls;
        o.evaluation = ev;
        o.vertex_radius = vr;
        o.wall_rows = nwall;
        o.threshold = thr;
    }

    // A cell that is not computed: invalid rows, or more rows than the core's capacity (its
    // face areas stay those of its last exact update).
    void publish_unevaluated(const StepRows::Unevaluated& u, CellOutput& o) const {
        const FaceAreas fa = face_areas(u.id);
        o.face_area_particles = fa.particles;
        o.face_area_walls = fa.walls;
        o.volume = std::numeric_limits<double>::quiet_NaN();
        o.status = static_cast<int32_t>(u.status);
        o.rows = u.rows;
        o.solid_fraction = 0.0;
        o.evaluation = static_cast<int32_t>(Evaluation::invalid);
        o.vertex_radius = 0.0;
        o.wall_rows = u.walls;
        o.threshold = 0.0;
    }

    static double particle_volume(double a) noexcept { return (4.0 * pi_value / 3.0) * a * a * a; }

    // Accounting: the check, the threshold-update records and |eps_Delta| (SPEC E35).
    void account(const StepRows& rows, int64_t step_number, const CellOutput* out, const CheckCell& check_cell) {
        acc_.invalid_evals += rows.n_coincident + rows.n_wall_unknown;
        if (opt_.check_every > 0 && step_number % opt_.check_every == 0) check_volumes(rows, out, check_cell);
        for (const UpdateRecord& rec : tracker_.records()) {
            const double dV = rec.V_exact - rec.V0;
            if (dV != 0.0 && std::isfinite(dV) && std::isfinite(rec.V_approx)) {
                const double e = std::fabs((rec.V_approx - rec.V_exact) / dV);
                acc_.eps_sum += e;
                acc_.eps_max = std::max(acc_.eps_max, e);
                ++acc_.eps_count;
            }
        }
        records_ = tracker_.records();
        tracker_.clear_records();
    }

    // The check: |eps_V| = |V_tracked - V_exact| / V_exact of this step's cells.  The exact
    // volume comes from the same rows (with their f: untied cells) by the core's free
    // function, or from check_cell when given (the tracker state is not touched).  Cells
    // updated exactly count with error 0; only cells bounded both tracked and exact count.
    // Direct cells (cutoff mode exact) are exact every step and count with error 0.
    void check_volumes(const StepRows& rows, const CellOutput* out, const CheckCell& check_cell) {
        auto add = [&](double a, double V_exact, double e) {
            const int compact = V_exact <= check_compact_volumes * particle_volume(a) ? 1 : 0;
            for (int k = 0; k <= compact; ++k) {
                acc_.check_sum[k] += e;
                acc_.check_max[k] = std::max(acc_.check_max[k], e);
                ++acc_.check_count[k];
            }
        };
        for (int64_t c = 0; c < rows.tracked(); ++c) {
            const size_t cc = static_cast<size_t>(c);
            const double V = volume_[cc];
            if (!(std::isfinite(V) && V > 0.0)) continue;
            const int ev = eval_[cc];
            if (ev == static_cast<int>(Evaluation::approximate)) {
                const int64_t first = rows.offsets[cc];
                CellSummary cs;
                if (check_cell) {
                    if (!check_cell(c, cs)) continue;
                } else {
                    cs = compute_cell(opt_.engine, rows.R.data() + 3 * first, rows.untied[cc] ? rows.f.data() + first : nullptr,
                                      static_cast<int>(rows.offsets[cc + 1] - first), CellOutputs{});
                }
                if (!(cs.status == Status::bounded && std::isfinite(cs.volume) && cs.volume > 0.0)) continue;
                add(rows.radius[cc], cs.volume, std::fabs(V - cs.volume) / cs.volume);
            } else if (ev > 0) {
                add(rows.radius[cc], V, 0.0);  // exact at this step: error 0
            }
        }
        for (int64_t u = 0; u < rows.direct(); ++u) {
            const CellOutput& o = out[rows.direct_index[static_cast<size_t>(u)]];
            if (std::isfinite(o.volume) && o.volume > 0.0 && o.status == static_cast<int32_t>(CellState::bounded))
                add(rows.direct_radius[static_cast<size_t>(u)], o.volume, 0.0);
        }
    }

    TrackedCellsOptions opt_;
    VolumeTracker tracker_;
    std::unordered_map<int64_t, FaceAreas> faces_;
    CutoffCertificates certs_;
    Accounting acc_;
    Now now_;
    int64_t last_step_ = -1, steps_ = 0;
    std::vector<UpdateRecord> records_;
    std::vector<double> volume_, vradius_, threshold_, area_, scratch_;
    std::vector<int32_t> eval_;
};

// ---------------------------------------------------------------------------------------
// Rows from positions (the Python path): every particle's rows from our neighbour grid and
// the domain's walls, through the one row policy, into a StepRows.
//
// Which neighbours and walls become rows:
//   contact mode: the neighbours in contact (overlap a_i + a_j - |d| >= 0) and the walls
//     closer than a_i (the particle touches them);
//   cutoff mode: the fix's rule (cutoff_cell_rows): the candidates are every neighbour
//     closer than D and every wall closer than the security radius; the rows are the
//     planes of the cell search that cut, plus for tracked cells the reference's rows or
//     the candidates within the keep margin (cutoff_tracked_rows).
// Keys (particle_rows.hpp): the neighbour's id, plus its periodic image relative to the
// minimum image (so a particle crossing a periodic boundary keeps its keys; in a box
// larger than twice the cutoff every key is the plain id); walls their (negative) ids.

struct ParticleRowsInput {
    const double* x = nullptr;        // n x 3, prepared (prepare_particles: checked and wrapped)
    const double* radius = nullptr;   // n
    const int64_t* ids = nullptr;     // n, unique, 0 <= id < 2^32
    int64_t n = 0;
    const ParticleDomain* domain = nullptr;
};

// Cutoff mode: is a neighbour at |d|^2 = dist2, or a wall at gap, a candidate of the
// cell search?  Every neighbour closer than D, every wall closer than the security radius.
inline bool cutoff_rows_rule_neighbor(double dist2, double cutoff) noexcept { return dist2 < cutoff * cutoff; }
inline bool cutoff_rows_rule_wall(double gap, double security) noexcept { return gap < security; }

// ---------------------------------------------------------------------------------------
// Cutoff mode, the rows of a cell (lammps/README.md and docs/tracking.md, "Tracking true
// Voronoi cells"): the cell search (cell_search.hpp) clips the candidates in order of
// distance and keeps only the planes that cut.  Mode exact publishes the search's cell (as
// does a cell with an untied row).  A tracked cell follows a set S of rows chosen at its
// last *selection* while certificates (face_certificate.hpp) prove that no other candidate
// can cut the cell of S:
//   selection (cutoff_select_rows): S = the search's rows plus every candidate whose
//     certified clearance (its plane's distance beyond the cell, (C1)) is below
//     certificate_keep_margin b (rows with zero gradient until they cut: touching planes
//     of lattices), or the previous S when that holds all of these (a face that shrank
//     away stays keyed, and the tracker sees no contact change); one certificate per
//     other candidate near the cell, six for R_max (C2);
//   between selections (cutoff_tracked_rows): S's rows from the current positions, and
//     every other candidate must clear R_max(t) or its certificate (C1) by
//     certificate_tolerance rho0; else the cell is selected again at this step.
// b is the rule's bound on how far any row moves between exact updates
// (cutoff_row_motion_bound).  The test is a proof at every step (no model of vertex
// motion), so the cell of S is the cell of every candidate whenever S is tracked.
// The search's first shell holds about this many candidates (shells only group candidates).
inline constexpr double cutoff_first_shell_neighbors = 12.0;
// A candidate whose certified clearance at a selection is below this many b joins S with
// zero gradient: one threshold interval's row motion could bring it to the cell, so a
// certificate would fail within about one interval (planes touching the cell, as in
// lattices, would otherwise force a selection at almost every step).
inline constexpr double certificate_keep_margin = 2.0;
// A candidate whose plane lies beyond this many R_max of the selection gets no certificate
// (the test against R_max alone decides it: the cell would have to double to reach it).
inline constexpr double certificate_horizon = 2.0;

// b: paper rule, every component of dR within eps r0, so |dr| <= sqrt(3) eps r0; tolerance
// rule, ||dR||_F <= Delta bounds every row's |dr| (threshold: the cell's Delta; <= 0: the
// rule's first one, r0 sqrt(tol)).
inline double cutoff_row_motion_bound(bool tolerance_rule, double epsilon, double tol, double r0_cell,
                                      double threshold) noexcept {
    if (!tolerance_rule) return std::sqrt(3.0) * epsilon * r0_cell;
    return threshold > 0.0 ? threshold : r0_cell * std::sqrt(tol);
}
inline double cutoff_row_motion_bound(const TrackedCellsOptions& o, double r0_cell, double threshold) noexcept {
    return cutoff_row_motion_bound(o.rule == UpdateRule::tolerance, o.epsilon, o.tol, r0_cell, threshold);
}

// One candidate of a cutoff cell: the neighbour (grid entry) and its key.
struct CutoffCandidate {
    Neighbor nb;
    int64_t key;
};

// The plane of a neighbour candidate, u . x <= h (|u| = 1): u = d / |d| and h = lambda |d|
// (SPEC E45, E46; h <= 0 for a plane behind the centre).
inline double candidate_plane(const Neighbor& nb, double a_i, double a_j, bool radical, double u[3]) noexcept {
    const double dist = std::sqrt(nb.dist2);
    for (int l = 0; l < 3; ++l) u[l] = nb.d[l] / dist;
    return row_lambda(nb.d, a_i, a_j, radical) * dist;
}

// The slots of S's keys (a sorted copy, looked up by key; -1: not in S).
class SlotIndex {
public:
    void build(const int64_t* keys, int n) noexcept {
        n_ = n;
        for (int k = 0; k < n; ++k) sorted_[k] = {keys[k], k};
        std::sort(sorted_, sorted_ + n);
    }
    int slot(int64_t key) const noexcept {
        const auto* it = std::lower_bound(sorted_, sorted_ + n_, std::make_pair(key, -1));
        return (it == sorted_ + n_ || it->first != key) ? -1 : it->second;
    }

private:
    std::pair<int64_t, int> sorted_[max_rows];
    int n_ = 0;
};

// Between selections: the rows of the certified keys S, in their order, into
// slot_rows/slot_keys; false when the cell needs a new selection: no certificates, a key
// of S no longer a candidate, a row no longer tied, a coincident candidate, no finite
// R_max (C2), or another candidate that clears neither R_max nor its certificate (C1) by
// certificate_tolerance rho0.  Each candidate's slot in S or certificate comes from the
// cell's memo (CandidateLookup) while its candidates are the same keys in the same order,
// and is looked up (and memorised) otherwise.
inline bool cutoff_tracked_rows(const TrackedCellsOptions& opt, const CellCertificates* cert, const double* xi,
                                double a_i, double a_max_rows, double coincident2,
                                const std::vector<CutoffCandidate>& cands, const double* radius,
                                const std::vector<const Wall*>& walls, std::vector<Row>& slot_rows,
                                std::vector<int64_t>& slot_keys, std::vector<int64_t>* slot_sources = nullptr) {
    if (!cert) return false;
    const int n = static_cast<int>(cert->keys.size());
    SlotIndex index;
    bool indexed = false;
    auto slot_of = [&](int64_t key) {
        if (!indexed) {
            index.build(cert->keys.data(), n);
            indexed = true;
        }
        return index.slot(key);
    };
    CandidateLookup& look = cert->lookup;
    const size_t m = cands.size();
    bool same = look.keys.size() == m;
    for (size_t k = 0; same && k < m; ++k) same = look.keys[k] == cands[k].key;
    if (!same) {
        look.keys.resize(m);
        look.where.resize(m);
        for (size_t k = 0; k < m; ++k) {
            const int64_t key = cands[k].key;
            look.keys[k] = key;
            const int slot = slot_of(key);
            const int64_t c = slot >= 0 ? -1 : cert->find_index(key);
            look.where[k] = slot >= 0 ? slot : c >= 0 ? static_cast<int32_t>(-2 - c) : CandidateLookup::candidate_unlisted;
        }
    }
    const int32_t* where = look.where.data();
    slot_rows.assign(static_cast<size_t>(n), Row{{0.0, 0.0, 0.0}, 0.0, true});
    slot_keys.assign(cert->keys.begin(), cert->keys.end());
    if (slot_sources) slot_sources->assign(static_cast<size_t>(n), StepRows::no_source);
    int filled = 0;
    for (size_t k = 0; k < m; ++k) {
        const CutoffCandidate& c = cands[k];
        if (c.nb.dist2 <= coincident2) return false;  // the search reports it
        if (where[k] < 0) continue;
        if (slot_sources) (*slot_sources)[static_cast<size_t>(where[k])] = static_cast<int64_t>(k);
        Row& row = slot_rows[static_cast<size_t>(where[k])];
        neighbor_row(c.nb.d, a_i, radius[c.nb.j], opt.radical, row);
        if (!row.tied) return false;
        ++filled;
    }
    for (const Wall* w : walls) {
        const int slot = slot_of(static_cast<int64_t>(w->id));
        if (slot < 0) continue;
        Row& row = slot_rows[static_cast<size_t>(slot)];
        wall_row(*w, xi, a_i, row);
        if (!row.tied) return false;
        ++filled;
    }
    if (filled != n) return false;  // a key of S is no candidate any more
    double normals[3 * max_rows], h[max_rows];
    for (int k = 0; k < n; ++k) tied_row_planes(slot_rows[static_cast<size_t>(k)].r, 1, normals + 3 * k, h + k);
    double box[6];
    const double R_max = cert->radius_bound(normals, h, box);
    if (!std::isfinite(R_max)) return false;
    const double margin = certificate_tolerance * cert->rho0;
    const double reach = R_max + margin;  // a plane at least this far cannot cut (C2)
    const double far = needed_distance(reach, a_i, a_max_rows, opt.radical);  // nor a candidate this far
    const double far2 = far * far;
    auto clears = [&](const PlaneCertificate* p, const double u[3], double h_j) {
        if (h_j >= reach || box_support(box, u) <= h_j - margin) return true;  // (C2), or the box
        return p && certified_bound(*p, normals, h, u, R_max) <= h_j - margin;  // (C1)
    };
    for (size_t k = 0; k < m; ++k) {
        const CutoffCandidate& c = cands[k];
        if (!(c.nb.dist2 < far2) || where[k] >= 0) continue;
        double u[3];
        const double h_j = candidate_plane(c.nb, a_i, radius[c.nb.j], opt.radical, u);
        const PlaneCertificate* p =
            where[k] == CandidateLookup::candidate_unlisted ? nullptr : &cert->cands[static_cast<size_t>(-2 - where[k])].cert;
        if (!clears(p, u, h_j)) return false;
    }
    for (const Wall* w : walls) {
        const int64_t key = static_cast<int64_t>(w->id);
        if (slot_of(key) >= 0) continue;
        const WallContact wc = wall_contact(*w, xi);
        if (!clears(cert->find(key), wc.normal, wc.gap)) return false;
    }
    return true;
}

// A selection's outcome: S (rows and keys, in the order the tracker gets them), its
// certificates, and whether S gained a key the previous selection did not have (a
// candidate became a face or came within the keep margin).
struct CutoffSelection {
    std::vector<Row> rows;
    std::vector<int64_t> keys;
    CellCertificates cert;
    bool certified = false;
    bool gained = false;
};

// A selection of a tracked cutoff cell whose search found the bounded cell of the tied
// rows (R, keys; n rows, rho its farthest vertex): S and its certificates into `out`
// (see the rule above).  `previous` (may be null): the certificates of the last selection.
// Not certified (S = the search's rows; the cell is selected again next step) when the
// search's rows have no vertex or no finite R_max.
inline void cutoff_select_rows(const TrackedCellsOptions& opt, const CellCertificates* previous, const double* xi,
                               double a_i, double r0_cell, const double* R, const int64_t* keys, int n, double rho,
                               const std::vector<CutoffCandidate>& cands, const double* radius,
                               const std::vector<const Wall*>& walls, CellVertices& vertices, CutoffSelection& out) {
    out.rows.clear();
    out.keys.clear();
    out.cert = CellCertificates{};
    out.certified = false;
    out.gained = false;
    for (int k = 0; k < n; ++k) {
        out.rows.push_back(Row{{R[3 * k], R[3 * k + 1], R[3 * k + 2]}, 0.0, true});
        out.keys.push_back(keys[k]);
    }
    double normals[3 * max_rows], h[max_rows];
    tied_row_planes(R, n, normals, h);
    vertices.build(normals, h, n);
    if (vertices.empty()) return;
    const double margin = certificate_tolerance * rho;
    CellCertificates& cert = out.cert;
    cert.rho0 = rho;
    for (int a = 0; a < 6; ++a) {  // the six axis certificates (R only weighs a residual: none at the selection)
        double u[3];
        certificate_axis(a, u);
        vertices.certify(normals, h, u, rho, margin, cert.axis[a]);
    }
    const double R_max = cert.radius_bound(normals, h);
    if (!std::isfinite(R_max)) return;
    SlotIndex search;
    search.build(keys, n);
    const double keep = certificate_keep_margin * cutoff_row_motion_bound(opt, r0_cell, 0.0);
    // every other candidate near the cell: into S when its clearance is below `keep`, else certified
    std::vector<Row> near_rows;
    std::vector<int64_t> near_keys;
    auto consider = [&](int64_t key, const double u[3], double h_j, const Row& row) {
        if (h_j >= certificate_horizon * R_max) return;
        PlaneCertificate p;
        const double bound = vertices.certify(normals, h, u, R_max, margin, p);
        if (h_j - bound < keep + margin && row.tied) {
            near_rows.push_back(row);
            near_keys.push_back(key);
        } else {
            cert.cands.push_back({key, p});
        }
    };
    for (const CutoffCandidate& c : cands) {
        if (search.slot(c.key) >= 0) continue;
        double u[3];
        const double a_j = radius[c.nb.j];
        const double h_j = candidate_plane(c.nb, a_i, a_j, opt.radical, u);
        if (h_j >= certificate_horizon * R_max) continue;
        Row row{{0.0, 0.0, 0.0}, 0.0, true};
        neighbor_row(c.nb.d, a_i, a_j, opt.radical, row);
        consider(c.key, u, h_j, row);
    }
    for (const Wall* w : walls) {
        const int64_t key = static_cast<int64_t>(w->id);
        if (search.slot(key) >= 0) continue;
        const WallContact wc = wall_contact(*w, xi);
        Row row{{0.0, 0.0, 0.0}, 0.0, true};
        wall_row(*w, xi, a_i, row);
        consider(key, wc.normal, wc.gap, row);
    }
    // S: the previous S when it holds the search's rows and the near ones (and every key
    // of it is still a tied candidate: its rows are rebuilt the way cutoff_tracked_rows
    // does), else the search's rows and the near ones.
    std::vector<Row> kept;
    bool keep_previous = previous != nullptr && static_cast<int>(previous->keys.size()) >= n + static_cast<int>(near_keys.size());
    if (keep_previous) {
        SlotIndex old;
        old.build(previous->keys.data(), static_cast<int>(previous->keys.size()));
        for (int k = 0; k < n && keep_previous; ++k) keep_previous = old.slot(keys[k]) >= 0;
        for (size_t k = 0; k < near_keys.size() && keep_previous; ++k) keep_previous = old.slot(near_keys[k]) >= 0;
        if (keep_previous) {
            std::vector<Row> rows;  // the previous rows, rebuilt (S's cell is the search's cell)
            rows.assign(previous->keys.size(), Row{{0.0, 0.0, 0.0}, 0.0, true});
            size_t filled = 0;
            for (const CutoffCandidate& c : cands) {
                const int slot = old.slot(c.key);
                if (slot < 0) continue;
                neighbor_row(c.nb.d, a_i, radius[c.nb.j], opt.radical, rows[static_cast<size_t>(slot)]);
                filled += rows[static_cast<size_t>(slot)].tied ? 1 : 0;
            }
            for (const Wall* w : walls) {
                const int slot = old.slot(static_cast<int64_t>(w->id));
                if (slot < 0) continue;
                wall_row(*w, xi, a_i, rows[static_cast<size_t>(slot)]);
                filled += rows[static_cast<size_t>(slot)].tied ? 1 : 0;
            }
            keep_previous = filled == previous->keys.size();
            if (keep_previous) kept = std::move(rows);
        }
    }
    if (keep_previous) {
        out.rows = std::move(kept);
        out.keys = previous->keys;
        // candidates of the previous S outside the search's rows and the near ones are rows
        // now: they need no certificate
        SlotIndex final_slots;
        final_slots.build(out.keys.data(), static_cast<int>(out.keys.size()));
        cert.cands.erase(std::remove_if(cert.cands.begin(), cert.cands.end(),
                                        [&](const CandidateCertificate& c) { return final_slots.slot(c.key) >= 0; }),
                         cert.cands.end());
    } else if (n + static_cast<int>(near_keys.size()) <= max_rows) {
        out.rows.insert(out.rows.end(), near_rows.begin(), near_rows.end());
        out.keys.insert(out.keys.end(), near_keys.begin(), near_keys.end());
    } else {
        return;  // beyond the capacity: the search's rows, selected again next step
    }
    if (previous) {
        SlotIndex old;
        old.build(previous->keys.data(), static_cast<int>(previous->keys.size()));
        for (int64_t k : out.keys) out.gained = out.gained || old.slot(k) < 0;
    }
    // the certificates' slots: from the search's rows to S's order
    SlotIndex final_slots;
    final_slots.build(out.keys.data(), static_cast<int>(out.keys.size()));
    auto remap = [&](PlaneCertificate& p) {
        for (int m = 0; m < 3; ++m) p.slot[m] = final_slots.slot(keys[p.slot[m]]);
    };
    for (PlaneCertificate& p : cert.axis) remap(p);
    for (CandidateCertificate& c : cert.cands) remap(c.cert);
    std::sort(cert.cands.begin(), cert.cands.end(),
              [](const CandidateCertificate& p, const CandidateCertificate& q) { return p.key < q.key; });
    cert.keys = out.keys;
    out.certified = true;
}

// The image of neighbour d relative to its minimum image, along the periodic axes.
inline void relative_image(const ParticleDomain& dom, const double Hi[9], const double d[3], int32_t image[3]) noexcept {
    for (int a = 0; a < 3; ++a) {
        image[a] = 0;
        if (!dom.has_box || !dom.periodic[a]) continue;
        const double s = Hi[3 * a] * d[0] + Hi[3 * a + 1] * d[1] + Hi[3 * a + 2] * d[2];
        image[a] = static_cast<int32_t>(std::lround(s));
    }
}

// Cutoff mode: the rows of one cell (see cutoff_tracked_rows above) into `rows`, ended,
// from any neighbour source (our grid: cutoff_particle_input; the LAMMPS fix: its
// neighbour list and ghosts).  The caller gives every candidate (CutoffCellInput::cands:
// each neighbour closer than D with its key, nb.j its index in cands, its radius
// radius[nb.j]) and the walls within the security radius (their tangent planes or the
// walls themselves); `wall_unknown` marks a wall without direction at the centre.
struct CutoffCellInput {
    const double* x = nullptr;  // the centre
    double a = 0.0;             // its radius
    int64_t id = 0, where = 0;  // the tracker's cell id; the caller's index (outputs go there)
    double a_max = 0.0;         // the largest radius of the system
    double spacing = 0.0;       // the mean spacing (coincidence, first shell)
    const std::vector<CutoffCandidate>* cands = nullptr;
    const double* radius = nullptr;  // radius[nb.j] of candidate nb
    const std::vector<const Wall*>* walls = nullptr;
    bool wall_unknown = false;
};

struct CutoffScratch {
    CellSearch search;
    std::vector<Neighbor> found;
    std::vector<CutoffCandidate> cands;
    std::vector<double> cand_radius;
    std::vector<const Wall*> walls;
    std::vector<WallCandidate> wall_cands;
    std::vector<Row> slot_rows;
    std::vector<double> area;
    std::vector<int64_t> slot_keys, search_keys, slot_sources;
    CellVertices vertices;
    CutoffSelection selection;
    std::vector<std::pair<int64_t, int64_t>> cand_keys;    // StepRows::with_sources: (key, candidate), sorted
};

// The cell search of one cutoff cell (the candidates within the fetched shells); face areas
// of its rows into sc.area when asked for.  The check (TrackedCells::step's exact cells)
// calls it too.
inline CellSearchResult cutoff_search(const CutoffCellInput& c, const TrackedCellsOptions& opt, CutoffScratch& sc,
                                      bool want_areas) {
    sc.wall_cands.clear();
    for (const Wall* w : *c.walls) {
        const WallContact wc0 = wall_contact(*w, c.x);
        WallCandidate wc;
        wc.gap = std::max(0.0, wc0.gap);
        for (int l = 0; l < 3; ++l) wc.normal[l] = wc0.normal[l];
        wc.wall = w;
        sc.wall_cands.push_back(wc);
    }
    std::stable_sort(sc.wall_cands.begin(), sc.wall_cands.end(),
                     [](const WallCandidate& p, const WallCandidate& q) { return p.gap < q.gap; });
    CellSearchParams p;
    p.x_i = c.x;
    p.a_i = c.a;
    p.a_max = opt.radical ? c.a_max : 0.0;
    p.radical = opt.radical;
    p.radius = opt.cutoff;
    p.first_shell = std::min(opt.cutoff, c.spacing * std::cbrt(3.0 * cutoff_first_shell_neighbors / (4.0 * pi_value)));
    p.coincident_scale = c.spacing;
    p.engine = opt.engine;
    auto fetch = [&](double inner, double outer, std::vector<Neighbor>& into) {
        const double in2 = inner < 0.0 ? -1.0 : inner * inner, out2 = outer * outer;
        for (const CutoffCandidate& cd : *c.cands) {
            const Neighbor& nb = cd.nb;
            if (nb.dist2 > in2 && nb.dist2 <= out2) into.push_back(nb);
        }
    };
    CellOutputs co;
    if (want_areas) {
        sc.area.resize(std::max(c.cands->size() + c.walls->size(), static_cast<size_t>(max_rows)));
        co.face_areas = sc.area.data();
    }
    return sc.search.run(p, c.radius, fetch, sc.wall_cands, co);
}

// `certs`: the tracked cells' certificates (null: none, every tracked cell is selected).
inline void cutoff_cell_rows(const CutoffCellInput& c, const TrackedCellsOptions& opt, const CutoffCertificates* certs,
                             CutoffScratch& sc, StepRows& rows) {
    const double* xi = c.x;
    const double a_i = c.a;
    const int64_t id = c.id;
    const double r0_cell = opt.r0 > 0.0 ? opt.r0 : a_i;
    const double a_max_rows = opt.radical ? c.a_max : 0.0;
    const double near = coincident_tolerance * c.spacing;
    const bool exact_mode = opt.mode == TrackMode::exact;
    const int ncand = static_cast<int>(c.cands->size() + c.walls->size());
    const int nwall_cand = static_cast<int>(c.walls->size());
    auto unevaluated = [&](CellState st, int n) {
        rows.leaving.push_back(id);
        rows.unevaluated.push_back({id, c.where, st, n, nwall_cand});
    };
    if (c.wall_unknown) {
        ++rows.n_wall_unknown;
        unevaluated(CellState::invalid, ncand);
        return;
    }
    // with_sources: each neighbour row's candidate, by its key (keys are unique among the
    // candidates; walls have negative keys and no candidate); the keys are sorted only when
    // a row needs it (the test between selections reports its slots' candidates itself)
    bool cand_keys_sorted = false;
    auto source_of = [&](int64_t key) {
        if (!rows.with_sources || key < 0) return StepRows::no_source;
        if (!cand_keys_sorted) {
            sc.cand_keys.clear();
            for (size_t j = 0; j < c.cands->size(); ++j)
                sc.cand_keys.emplace_back((*c.cands)[j].key, static_cast<int64_t>(j));
            std::sort(sc.cand_keys.begin(), sc.cand_keys.end());
            cand_keys_sorted = true;
        }
        auto it = std::lower_bound(sc.cand_keys.begin(), sc.cand_keys.end(), std::make_pair(key, static_cast<int64_t>(-1)));
        return (it == sc.cand_keys.end() || it->first != key) ? StepRows::no_source : it->second;
    };
    // between selections: S's rows while the certificates hold
    const CellCertificates* cert = (!exact_mode && certs) ? certs->find(id) : nullptr;
    if (cert && cutoff_tracked_rows(opt, cert, xi, a_i, a_max_rows, near * near, *c.cands, c.radius, *c.walls,
                                    sc.slot_rows, sc.slot_keys, rows.with_sources ? &sc.slot_sources : nullptr)) {
        int n_walls = 0;
        for (size_t k = 0; k < sc.slot_rows.size(); ++k) {
            rows.put_row(sc.slot_rows[k], sc.slot_keys[k], rows.with_sources ? sc.slot_sources[k] : StepRows::no_source);
            if (sc.slot_keys[k] < 0) ++n_walls;
        }
        rows.end_cell(id, c.where, a_i, r0_cell, n_walls, 0);
        return;
    }
    const bool want_areas = exact_mode && opt.faces;
    const CellSearchResult res = cutoff_search(c, opt, sc, want_areas);
    if (res.error == ParticleError::coincident) {
        ++rows.n_coincident;
        if (rows.first_coincident < 0 || id < rows.first_coincident) rows.first_coincident = id;
        unevaluated(CellState::invalid, ncand);
        return;
    }
    if (res.error != ParticleError::none) {  // more cutting rows than max_rows
        ++rows.n_overflow;
        unevaluated(CellState::too_many_rows, res.n_rows);
        return;
    }
    const int n = res.n_rows;
    const double* R = sc.search.R();
    const double* f = sc.search.f();
    const RowSource* src = sc.search.sources();
    bool untied = false;
    for (int k = 0; k < n; ++k) untied = untied || !src[k].tied;
    int n_walls = 0;
    sc.search_keys.clear();
    for (int k = 0; k < n; ++k) {
        int64_t key = 0;
        if (src[k].origin == RowOrigin::wall) {
            key = static_cast<int64_t>(src[k].neighbor);
            ++n_walls;
        } else {
            key = (*c.cands)[static_cast<size_t>(src[k].neighbor)].key;
        }
        sc.search_keys.push_back(key);
    }
    auto put_search_rows = [&]() {
        for (int k = 0; k < n; ++k)
            rows.put_row(Row{{R[3 * k], R[3 * k + 1], R[3 * k + 2]}, f[k], src[k].tied},
                         sc.search_keys[static_cast<size_t>(k)], source_of(sc.search_keys[static_cast<size_t>(k)]));
    };
    if (exact_mode) {
        put_search_rows();  // the search's cell, as it is
        rows.end_cell(id, c.where, a_i, r0_cell, n_walls, rows_search_exact | (untied ? rows_untied : 0));
        StepRows::SearchCell& cell = rows.direct_search.back();
        cell.known = true;
        cell.volume = res.cell.volume;
        cell.vertex_radius = res.cell.max_vertex_distance;
        rows.direct_area.resize(rows.direct_key.size() - static_cast<size_t>(n), 0.0);
        if (want_areas) {
            // ours, or beyond max_rows the heap path's buffers (unread for a cell without faces)
            const double* area = n > max_rows ? sc.search.outputs().face_areas : sc.area.data();
            if (area)
                rows.direct_area.insert(rows.direct_area.end(), area, area + n);
            else
                rows.direct_area.resize(rows.direct_key.size(), 0.0);
            cell.areas = true;
        }
        return;
    }
    // a new selection: S and its certificates (cutoff_select_rows), staged in `rows` for
    // TrackedCells::step; a cell without them (open, no vertex, beyond the capacity) keeps
    // the search's rows and is selected again at the next step, as is a cell with an untied
    // row (cutoff_tracked_rows holds tied rows only; it is tracked with its offsets)
    ++rows.n_selections;
    const double rho = res.cell.max_vertex_distance;
    CutoffSelection& sel = sc.selection;
    sel.certified = false;
    if (!untied && res.cell.status == Status::bounded && std::isfinite(rho) && rho > 0.0)
        cutoff_select_rows(opt, certs ? certs->find(id) : nullptr, xi, a_i, r0_cell, R, sc.search_keys.data(), n, rho,
                           *c.cands, c.radius, *c.walls, sc.vertices, sel);
    if (sel.certified) {
        n_walls = 0;
        for (size_t k = 0; k < sel.rows.size(); ++k) {
            rows.put_row(sel.rows[k], sel.keys[k], source_of(sel.keys[k]));
            if (sel.keys[k] < 0) ++n_walls;
        }
        if (sel.gained) ++rows.n_candidate_faces;
        rows.certificates.push_back({id, true, std::move(sel.cert)});
    } else {
        put_search_rows();
        rows.certificates.push_back({id, false, CellCertificates{}});
    }
    rows.end_cell(id, c.where, a_i, r0_cell, n_walls, untied ? rows_untied : 0);
}

// Cutoff mode, our grid: particle i's candidates (every neighbour closer than D, every wall
// within the security radius) into `c` (its arrays in sc); false when a candidate has no
// key (an image beyond the key's range).
inline bool cutoff_particle_input(const ParticleRowsInput& in, const TrackedCellsOptions& opt, const NeighborGrid& grid,
                                  const std::vector<Wall>& all_walls, const double Hi[9], double a_max, int64_t i,
                                  CutoffScratch& sc, CutoffCellInput& c) {
    const ParticleDomain& dom = *in.domain;
    const double* xi = in.x + 3 * i;
    const double a_i = in.radius[i];
    sc.found.clear();
    grid.query(i, opt.cutoff, sc.found);
    sc.cands.clear();
    sc.cand_radius.clear();
    for (const Neighbor& nb : sc.found) {
        if (!cutoff_rows_rule_neighbor(nb.dist2, opt.cutoff)) continue;
        int32_t image[3];
        relative_image(dom, Hi, nb.d, image);
        int64_t key = 0;
        if (!neighbor_key(in.ids[nb.j], image, key)) return false;
        Neighbor local = nb;
        local.j = static_cast<int64_t>(sc.cands.size());
        sc.cands.push_back({local, key});
        sc.cand_radius.push_back(in.radius[nb.j]);
    }
    const double security = security_radius(opt, a_i, a_max);
    c = CutoffCellInput{};
    sc.walls.clear();
    for (const Wall& w : all_walls) {
        const WallContact wc = wall_contact(w, xi);
        if (!cutoff_rows_rule_wall(wc.gap, security)) continue;
        Row row{{0.0, 0.0, 0.0}, 0.0, true};
        if (wall_row(w, xi, a_i, row) == RowStatus::on_axis) c.wall_unknown = true;
        sc.walls.push_back(&w);
    }
    c.x = xi;
    c.a = a_i;
    c.id = in.ids[i];
    c.where = i;
    c.a_max = a_max;
    c.spacing = grid.spacing();
    c.cands = &sc.cands;
    c.radius = sc.cand_radius.data();
    c.walls = &sc.walls;
    return true;
}

// The rows of every particle into `rows` (cleared first); cutoff mode reads the tracker's
// references (null: none).  Returns the first particle whose neighbour has no key (an
// image beyond the key's range), or -1.
inline int64_t particle_step_rows(const ParticleRowsInput& in, const TrackedCellsOptions& opt, const NeighborGrid& grid,
                                  StepRows& rows, const CutoffCertificates* certs = nullptr) {
    rows.clear();
    const ParticleDomain& dom = *in.domain;
    std::vector<Wall> walls = box_face_walls(dom);
    walls.insert(walls.end(), dom.walls.begin(), dom.walls.end());
    double Hi[9] = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0};
    if (dom.has_box) upper_triangular_inverse(dom.H, Hi);
    double a_max = 0.0;
    for (int64_t i = 0; i < in.n; ++i) a_max = std::max(a_max, in.radius[i]);
    if (opt.cutoff_mode) {
        CutoffScratch sc;
        for (int64_t i = 0; i < in.n; ++i) {
            CutoffCellInput c;
            if (!cutoff_particle_input(in, opt, grid, walls, Hi, a_max, i, sc, c)) return i;
            cutoff_cell_rows(c, opt, certs, sc, rows);
        }
        return -1;
    }
    // Contact mode: rows from the neighbours in contact (overlap >= 0) and the walls closer
    // than a_i.  Centres closer than coincident_tolerance times the mean spacing coincide
    // (the core's relative zero-row test would drop their row).
    const double near = coincident_tolerance * grid.spacing();
    const double near2 = near * near;
    std::vector<Neighbor> cands;
    for (int64_t i = 0; i < in.n; ++i) {
        const double* xi = in.x + 3 * i;
        const double a_i = in.radius[i];
        int flags = 0;
        cands.clear();
        grid.query(i, a_i + a_max, cands);
        for (const Neighbor& nb : cands) {
            const double a_j = in.radius[nb.j];
            if (nb.dist2 > (a_i + a_j) * (a_i + a_j)) continue;  // rows from contacts: overlap >= 0
            Row row{{0.0, 0.0, 0.0}, 0.0, true};  // stays zero for a coincident neighbour
            if (neighbor_row(nb.d, a_i, a_j, opt.radical, row) == RowStatus::coincident || nb.dist2 <= near2)
                flags |= rows_coincident;
            if (!row.tied) flags |= rows_untied;
            int32_t image[3];
            relative_image(dom, Hi, nb.d, image);
            int64_t key = 0;
            if (!neighbor_key(in.ids[nb.j], image, key)) return i;
            rows.put_row(row, key);
        }
        int n_walls = 0;
        for (const Wall& w : walls) {
            const WallContact c = wall_contact(w, xi);
            if (!(c.gap < a_i)) continue;
            Row row{{0.0, 0.0, 0.0}, 0.0, true};
            if (wall_row(w, xi, a_i, row) == RowStatus::on_axis) flags |= rows_wall_unknown;
            if (!row.tied) flags |= rows_untied;
            rows.put_row(row, w.id);
            ++n_walls;
        }
        rows.end_cell(in.ids[i], i, a_i, opt.r0 > 0.0 ? opt.r0 : a_i, n_walls, flags);
    }
    return -1;
}

// The grid's bins for particle_step_rows: a search radius wide (the cutoff, or a diameter
// of the largest particle in contact mode).
inline double step_rows_bin_width(const TrackedCellsOptions& opt, const double* radius, int64_t n) noexcept {
    if (opt.cutoff_mode) return opt.cutoff;
    double a = 0.0;
    for (int64_t i = 0; i < n; ++i) a = std::max(a, radius[i]);
    return 2.0 * a;
}

// Positions -> tracked volumes, one step: check and wrap the input, build the rows, then
// TrackedCells::step.  The outputs of particle i go to out[i].
struct TrackedStepCheck {
    ParticleCheck input;           // prepare_particles' verdict
    int64_t no_key = -1;           // a particle with a neighbour image beyond the key's range
    int64_t too_many_rows = -1;    // the first particle whose cell has more than max_rows rows
    int rows_of_too_many = 0;
};

class TrackedParticles {
public:
    explicit TrackedParticles(const TrackedCellsOptions& o) : cells_(o) {}
    TrackedCells& cells() noexcept { return cells_; }
    const TrackedCells& cells() const noexcept { return cells_; }

    // Nothing is stepped when the check fails (the tracker state is untouched).
    TrackedStepCheck step(const double* x, const double* radius, const int64_t* ids, int64_t n,
                          const ParticleDomain& dom, int64_t step_number, double* wrapped, CellOutput* out) {
        TrackedStepCheck check;
        check.input = prepare_particles(x, radius, n, dom, wrapped);
        if (check.input.error != ParticleError::none) return check;
        const TrackedCellsOptions& opt = cells_.options();
        NeighborGrid grid(wrapped, n, dom, step_rows_bin_width(opt, radius, n));
        ParticleRowsInput in{wrapped, radius, ids, n, &dom};
        const auto start = std::chrono::steady_clock::now();
        check.no_key = particle_step_rows(in, opt, grid, rows_, &cells_.certificates());
        if (check.no_key >= 0) return check;
        for (const StepRows::Unevaluated& u : rows_.unevaluated)
            if (u.status == CellState::too_many_rows) {
                check.too_many_rows = u.where;
                check.rows_of_too_many = u.rows;
                return check;
            }
        std::vector<int64_t> present(ids, ids + n);
        std::sort(present.begin(), present.end());
        cells_.keep_only(present);
        double a_max = 0.0;
        for (int64_t i = 0; i < n; ++i) a_max = std::max(a_max, radius[i]);
        for (int64_t i = 0; i < n; ++i) out[i] = CellOutput{};
        cells_.step(rows_, a_max, step_number, false, out);
        cells_.add_time(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
        return check;
    }

    const StepRows& rows() const noexcept { return rows_; }

private:
    TrackedCells cells_;
    StepRows rows_;
};

}  // namespace vorotrack
