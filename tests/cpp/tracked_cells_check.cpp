// The per-step logic the LAMMPS fix and the Python TrackedParticles share
// (tracked_particles.hpp), driven the way the fix drives it: rows put cell by cell into a
// StepRows, filed by end_cell, stepped by TrackedCells.  Checks the filing (tracked, tracked
// untied, invalid, over capacity), the outputs against compute_cell on the same rows, a silent
// evaluation (outputs written, no counter changed), forget, and the global vector.  And the
// rows' candidates (StepRows::with_sources) of cutoff mode against the candidates rebuilt.
#include <vorotrack/vorotrack.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "check.hpp"

using namespace vorotrack;


// The 14 rows of a bcc cell (a truncated octahedron) of lattice constant 2, scaled by s.
static std::vector<Row> bcc_rows(double s) {
    std::vector<Row> rows;
    for (int x = -1; x <= 1; x += 2)
        for (int y = -1; y <= 1; y += 2)
            for (int z = -1; z <= 1; z += 2) rows.push_back(Row{{0.5 * s * x, 0.5 * s * y, 0.5 * s * z}, 0.0, true});
    for (int a = 0; a < 3; ++a)
        for (int sign = -1; sign <= 1; sign += 2) {
            Row r{{0.0, 0.0, 0.0}, 0.0, true};
            r.r[a] = sign * s;
            rows.push_back(r);
        }
    for (Row& r : rows) r.f = r.r[0] * r.r[0] + r.r[1] * r.r[1] + r.r[2] * r.r[2];
    return rows;
}

// Cell 0: tracked bcc; cell 1: bcc with an untied wall row through the centre (z <= 0);
// cell 2: a coincident neighbour; cell 3: more rows than max_rows.
static void fill(StepRows& rows, double s) {
    rows.clear();
    int64_t key = 1;
    for (const Row& r : bcc_rows(s)) rows.put_row(r, key++);
    rows.end_cell(100, 0, 0.5, 0.5, 0, 0);
    key = 1;
    for (const Row& r : bcc_rows(s)) rows.put_row(r, key++);
    rows.put_row(Row{{0.0, 0.0, 0.5}, 0.0, false}, -7);
    rows.end_cell(101, 1, 0.5, 0.5, 1, rows_untied);
    rows.put_row(Row{{0.0, 0.0, 0.0}, 0.0, true}, 5);
    rows.end_cell(102, 2, 0.5, 0.5, 0, rows_coincident);
    for (int k = 0; k <= max_rows; ++k) rows.put_row(Row{{1.0, 0.0, 0.0}, 1.0, true}, k);
    rows.end_cell(103, 3, 0.5, 0.5, 0, 0);
}

// Cutoff mode over our grid, tracked (the search's rows, the kept extra rows, then the
// reference's rows) and exact (direct cells): with_sources changes no row, and each
// neighbour row's source is the candidate (cutoff_particle_input, rebuilt) with its key
// whose row is the stored one exactly; walls have no source.
// A jittered simple-cubic block of side^3 particles in the box [0, side]^3 (centres
// within 0.075 of the sites; radii 0.5 +- 0.05: two radii or more, radical rows, not
// bisectors), moved at every step by up to 5e-5 per coordinate (small moves: the
// references hold).
struct JitteredBlock {
    int n;
    std::vector<double> x, radius, wrapped;
    std::vector<int64_t> ids;
    ParticleDomain dom;
    double a_max = 0.0;
    std::mt19937_64 rng;
    std::uniform_real_distribution<double> u{-0.5, 0.5};

    JitteredBlock(int side, uint64_t seed, bool periodic_box)
        : n(side * side * side), x(3 * n), radius(n), wrapped(3 * n), ids(n), rng(seed) {
        for (int i = 0; i < n; ++i) {
            const int c[3] = {i % side, (i / side) % side, i / (side * side)};
            for (int l = 0; l < 3; ++l) x[3 * i + l] = c[l] + 0.5 + 0.15 * u(rng);
            radius[i] = 0.5 + 0.1 * u(rng);
            ids[i] = i + 1;
            a_max = std::max(a_max, radius[i]);
        }
        const double lo[3] = {0.0, 0.0, 0.0}, H[9] = {double(side), 0.0, 0.0, 0.0, double(side), 0.0, 0.0, 0.0,
                                                      double(side)};
        const bool periodic[3] = {periodic_box, periodic_box, periodic_box};
        dom = box_domain(lo, H, periodic);
    }
    // The next step's positions, wrapped into the box, as the rows' input.
    ParticleRowsInput step(const char* what) {
        for (double& v : x) v += 1e-4 * u(rng);
        check(prepare_particles(x.data(), radius.data(), n, dom, wrapped.data()).error == ParticleError::none, what);
        ParticleRowsInput in;
        in.x = wrapped.data();
        in.radius = radius.data();
        in.ids = ids.data();
        in.n = n;
        in.domain = &dom;
        return in;
    }
};

static void check_cutoff_sources(TrackMode mode) {
    JitteredBlock b(4, 7, false);
    const int n = b.n;
    const std::vector<double>& radius = b.radius;
    const ParticleDomain& dom = b.dom;
    TrackedCellsOptions o;
    o.cutoff_mode = true;
    o.cutoff = 1.8;
    o.mode = mode;
    TrackedCells cells(o);
    std::vector<CellOutput> out(n);
    const double a_max = b.a_max;
    int64_t checked = 0, reference_cells = 0, direct_cells = 0;
    for (int step = 0; step < 3; ++step) {
        const ParticleRowsInput in = b.step("sources: particles");
        const NeighborGrid grid(b.wrapped.data(), n, dom, step_rows_bin_width(o, radius.data(), n));
        StepRows plain, rows;
        rows.with_sources = true;
        check(particle_step_rows(in, o, grid, plain, &cells.certificates()) < 0, "sources: keys");
        particle_step_rows(in, o, grid, rows, &cells.certificates());
        check(rows.R == plain.R && rows.key == plain.key && rows.direct_R == plain.direct_R &&
                  rows.direct_key == plain.direct_key && plain.source.empty(),
              "with_sources changes no row");
        check(rows.source.size() == rows.key.size() && rows.direct_source.size() == rows.direct_key.size(),
              "a source per row");
        if (step > 0) reference_cells += rows.tracked() - rows.n_selections;
        std::vector<Wall> walls = box_face_walls(dom);
        double Hi[9];
        upper_triangular_inverse(dom.H, Hi);
        CutoffScratch sc;
        auto check_cell = [&](int64_t i, const int64_t* key, const int64_t* src, const double* R, int64_t count) {
            CutoffCellInput c;
            cutoff_particle_input(in, o, grid, walls, Hi, a_max, i, sc, c);
            for (int64_t k = 0; k < count; ++k) {
                if (key[k] < 0) {
                    check(src[k] == StepRows::no_source, "a wall row has no source");
                    continue;
                }
                const bool in_range = src[k] >= 0 && src[k] < static_cast<int64_t>(sc.cands.size());
                check(in_range, "a neighbour row's source is a candidate", static_cast<double>(src[k]));
                if (!in_range) continue;
                const CutoffCandidate& cd = sc.cands[static_cast<size_t>(src[k])];
                Row row{{0.0, 0.0, 0.0}, 0.0, true};
                neighbor_row(cd.nb.d, radius[i], sc.cand_radius[static_cast<size_t>(cd.nb.j)], o.radical, row);
                check(cd.key == key[k] && row.r[0] == R[3 * k] && row.r[1] == R[3 * k + 1] && row.r[2] == R[3 * k + 2],
                      "the source's row is the stored row");
                ++checked;
            }
        };
        for (int64_t c = 0; c < rows.tracked(); ++c) {
            const int64_t first = rows.offsets[c];
            check_cell(rows.index[c], rows.key.data() + first, rows.source.data() + first, rows.R.data() + 3 * first,
                       rows.offsets[c + 1] - first);
        }
        direct_cells += rows.direct();
        for (int64_t c = 0; c < rows.direct(); ++c) {
            const int64_t first = rows.direct_first[c];
            check_cell(rows.direct_index[c], rows.direct_key.data() + first, rows.direct_source.data() + first,
                       rows.direct_R.data() + 3 * first, rows.direct_first[c + 1] - first);
        }
        cells.step(rows, a_max, step, false, out.data());
    }
    check(checked > 10 * n, "sources: rows checked", static_cast<double>(checked));
    if (mode == TrackMode::approx) check(reference_cells > 0, "sources: cells on their reference's rows");
    else check(direct_cells > 0, "sources: direct cells checked");
}

// Cutoff mode, the test between selections (cutoff_tracked_rows) with its per-cell memo of
// slots and certificates (CandidateLookup): on the cells of a tracked run, the stored
// certificates (memo primed by the run) give the same answer and rows as a copy (which
// starts without a memo), for the candidates in their order, reversed (the memo must see
// the change) and without one row of S (no selection holds); a copy has no memo.
static void check_lookup_memo() {
    JitteredBlock b(4, 11, true);
    const int n = b.n;
    const std::vector<double>& radius = b.radius;
    const std::vector<int64_t>& ids = b.ids;
    const ParticleDomain& dom = b.dom;
    TrackedCellsOptions o;
    o.cutoff_mode = true;
    o.cutoff = 1.8;
    TrackedCells cells(o);
    std::vector<CellOutput> out(n);
    const double a_max = b.a_max;
    double Hi[9];
    upper_triangular_inverse(dom.H, Hi);
    const std::vector<Wall> walls;
    int64_t compared = 0, held = 0, memo_used = 0;
    for (int step = 0; step < 4; ++step) {
        const ParticleRowsInput in = b.step("memo: particles");
        const NeighborGrid grid(b.wrapped.data(), n, dom, step_rows_bin_width(o, radius.data(), n));
        StepRows rows;
        check(particle_step_rows(in, o, grid, rows, &cells.certificates()) < 0, "memo: keys");
        CutoffScratch sc;
        for (int64_t i = 0; i < n && step > 1; ++i) {
            const CellCertificates* cert = cells.certificates().find(ids[i]);
            if (!cert) continue;
            CutoffCellInput c;
            check(cutoff_particle_input(in, o, grid, walls, Hi, a_max, i, sc, c), "memo: input");
            const double near = coincident_tolerance * c.spacing;
            memo_used += cert->lookup.keys.size() == sc.cands.size() ? 1 : 0;
            auto same_answer = [&](const std::vector<CutoffCandidate>& cands, const char* what) {
                std::vector<Row> r1, r0;
                std::vector<int64_t> k1, k0;
                const bool t1 = cutoff_tracked_rows(o, cert, c.x, c.a, a_max, near * near, cands, c.radius, *c.walls, r1, k1);
                const CellCertificates fresh = *cert;
                check(fresh.lookup.keys.empty() && fresh.lookup.where.empty(), "a copy of certificates has no memo");
                const bool t0 = cutoff_tracked_rows(o, &fresh, c.x, c.a, a_max, near * near, cands, c.radius, *c.walls, r0, k0);
                bool same = t1 == t0;
                if (same && t0) {
                    same = k1 == k0 && r1.size() == r0.size();
                    for (size_t k = 0; same && k < r0.size(); ++k)
                        same = std::memcmp(r1[k].r, r0[k].r, sizeof r0[k].r) == 0 && r1[k].tied == r0[k].tied;
                }
                check(same, what, static_cast<double>(ids[i]));
                ++compared;
                return t0;
            };
            held += same_answer(sc.cands, "memo: the candidates in order") ? 1 : 0;
            std::vector<CutoffCandidate> reversed(sc.cands.rbegin(), sc.cands.rend());
            held += same_answer(reversed, "memo: the candidates reversed") ? 1 : 0;
            std::vector<CutoffCandidate> fewer;
            for (const CutoffCandidate& cd : sc.cands)
                if (cd.key != cert->keys[0]) fewer.push_back(cd);
            check(!same_answer(fewer, "memo: a row of S missing"), "memo: no selection holds without a row of S");
            held += same_answer(sc.cands, "memo: the candidates in order again") ? 1 : 0;
        }
        cells.step(rows, a_max, step, false, out.data());
    }
    check(compared > 4 * n && held > n, "memo: cells compared, and holding", static_cast<double>(held));
    check(memo_used > 0, "memo: primed by the run", static_cast<double>(memo_used));
}

int main() {
    check_lookup_memo();
    check_cutoff_sources(TrackMode::approx);
    check_cutoff_sources(TrackMode::exact);
    TrackedCellsOptions o;
    o.epsilon = 1e-3;
    TrackedCells cells(o);
    StepRows rows;
    std::vector<CellOutput> out(4);

    fill(rows, 1.0);
    check(rows.tracked() == 2 && rows.n_untied == 1 && rows.direct() == 0 && rows.unevaluated.size() == 2, "filing");
    check(rows.leaving.size() == 2, "invalid and over-capacity cells leave the tracker");
    cells.step(rows, 0.5, 0, false, out.data());
    const double bcc = 4.0;  // the Voronoi cell of a bcc lattice of constant 2: 2^3 / 2
    check(std::fabs(out[0].volume - bcc) <= 1e-14 * bcc, "tracked bcc volume", out[0].volume);
    check(out[0].evaluation == static_cast<int>(Evaluation::new_cell) && out[0].status == 0, "new cell");
    check(std::fabs(out[1].volume - 0.5 * bcc) <= 1e-14 * bcc, "untied half cell", out[1].volume);
    check(out[1].evaluation == static_cast<int>(Evaluation::new_cell) && out[1].wall_rows == 1, "untied cell tracked");
    // the wall face z = 0 of the half cell: the square |x|, |y| <= 1 less its four corners
    // |x| + |y| > 3/2 (right triangles with legs 1/2): 4 - 4 / 8 = 3.5
    check(std::fabs(out[1].face_area_walls - 3.5) <= 1e-14 && out[1].threshold == o.epsilon * 0.5,
          "untied wall face, paper threshold", out[1].face_area_walls);
    check(out[2].status == static_cast<int>(CellState::invalid) && std::isnan(out[2].volume), "coincident");
    check(out[3].status == static_cast<int>(CellState::too_many_rows) && out[3].rows == max_rows + 1, "capacity");
    check(out[0].threshold == o.epsilon * 0.5, "paper threshold", out[0].threshold);

    // A small move: approximate; the first-order volume of a uniform scaling s^3 ~ 1 + 3 ds.
    const double ds = 1e-5;
    fill(rows, 1.0 + ds);
    cells.step(rows, 0.5, 1, false, out.data());
    check(out[0].evaluation == static_cast<int>(Evaluation::approximate), "approximate step");
    check(std::fabs(out[0].volume - bcc * (1.0 + 3.0 * ds)) <= 1e-13 * bcc, "first-order volume", out[0].volume);
    // the half cell z <= 0 scales as s^3 too (its wall row through the centre stays): the
    // untied cell's first-order volume V0 + G^R0 : dR + G^f0 . df (SPEC E21)
    check(out[1].evaluation == static_cast<int>(Evaluation::approximate), "untied approximate step");
    // (with df = (2 ds + ds^2) f of its tied rows and the homogeneity G^R0 : R = -3 V0,
    // G^f0 . f = 3 V0: V0 (1 + 3 ds + 3 ds^2))
    check(std::fabs(out[1].volume - 0.5 * bcc * (1.0 + 3.0 * ds + 3.0 * ds * ds)) <= 1e-13 * bcc, "untied first-order volume",
          out[1].volume);
    double v[global_entries];
    cells.global(v);
    check(v[static_cast<int>(GlobalEntry::new_cell)] == 2 && v[static_cast<int>(GlobalEntry::approximate)] == 2,
          "counters");
    check(v[static_cast<int>(GlobalEntry::untied)] == 2 && v[static_cast<int>(GlobalEntry::exact_updates)] == 2,
          "untied cell-steps are counted; their exact updates are the tracker's");
    check(v[static_cast<int>(GlobalEntry::invalid_cell_steps)] == 2 && v[static_cast<int>(GlobalEntry::steps)] == 2,
          "invalid cell-steps, steps");
    check(v[static_cast<int>(GlobalEntry::coincident_cells)] == 1 && v[static_cast<int>(GlobalEntry::cells)] == 2,
          "cells at this step");

    // A silent evaluation of a step evaluated before: the outputs again, no counter moves.
    const std::vector<double> before = cells.save();
    std::vector<CellOutput> again(4);
    cells.step(rows, 0.5, 1, true, again.data());
    check(again[0].volume == out[0].volume && again[0].evaluation == out[0].evaluation, "silent outputs");
    const std::vector<double> after = cells.save();
    // bit for bit (keys are bit copies: a wall's negative key is a NaN pattern)
    check(before.size() == after.size() &&
              std::memcmp(before.data(), after.data(), sizeof(double) * before.size()) == 0,
          "a silent evaluation changes no state");

    // Forget: the cell is new again.
    const int64_t gone = 100;
    cells.forget(&gone, 1);
    cells.step(rows, 0.5, 2, false, out.data());
    check(out[0].evaluation == static_cast<int>(Evaluation::new_cell), "forgotten cell is new");

    // The global vector of summed local values is the single-rank one.
    double sums[sum_entries], maxes[max_entries], w[global_entries];
    cells.local_sums(sums, maxes);
    global_vector(sums, maxes, cells.steps_evaluated(), w);
    cells.global(v);
    for (int k = 0; k < global_entries; ++k) check(v[k] == w[k], "global vector");

    if (failures) std::printf("%d failure(s)\n", failures);
    else std::printf("tracked_cells_check: all passed\n");
    return failures ? 1 : 0;
}
