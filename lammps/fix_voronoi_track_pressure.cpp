/* ----------------------------------------------------------------------
   fix voronoi/track - the cell-pressure term (keyword pressure K phi_c).

   Part of the vorotrack LAMMPS plugin.  This file is a derived work of LAMMPS and is
   licensed under the GNU General Public License version 2 (see LICENSE in this folder).

   Every bounded cell i carries the energy E_i(V_i) of vorotrack/cell_pressure.hpp and its
   pressure p_i = -dE_i/dV_i = K (phi_i - phi_c); the force on atom k is
   F_k = sum_i p_i dV_i/dx_k, through the Jacobians of the cell's rows
   (vorotrack/particle_rows.hpp) and the cell's gradient dV/dR: the tracker's G0 for tracked
   cells (the exact derivative of the tracked volume V0 + G0 : (R - R0), SPEC E33; in mode
   exact the exact gradient), the exact gradient for cells with an untied row.  Forces on
   ghost atoms reach their owners by this fix's reverse communication.  See README.md
   ("Cell pressure") and docs/pressure.md.
------------------------------------------------------------------------- */

#include "fix_voronoi_track.h"
#include "fix_voronoi_track_columns.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "modify.h"
#include "region.h"
#include "update.h"
#include "utils.h"

#include <vorotrack/vorotrack.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>

using namespace LAMMPS_NS;
using namespace VoronoiTrackColumns;
using namespace VoronoiTrackColumns::StatusCodes;

namespace {

// The curvature term dn/dx of a region wall's normal is taken by central differences of
// the region's own closest-point normal, at probe points this fraction of the particle's
// radius from its centre: small against any wall's curvature radius (error ~ (h / rho)^2,
// below 1e-10 relative for rho >= a), large against the rounding of coordinates (~1e-16 / h).
// A plane's normal does not change, so planes get dn = 0 up to rounding.
constexpr double WALL_CURVATURE_PROBE = 1e-5;

// LAMMPS region styles whose every surface is a plane (a moving or rotating one too): their
// walls' normals do not change along the wall, dn/dx = 0
constexpr const char *FLAT_REGION_STYLES[] = {"plane", "block", "prism"};

// Keyword pressure's global entries: [energy, cells with pressure, cells without, then
// 3 wall-reaction components per wall]
constexpr int PRESSURE_HEAD = 3;

// compute_pressure's look-ahead: the cells ahead of the one worked on whose data are
// requested from memory (about one memory latency of work), and the doubles of a cache line
constexpr int64_t PREFETCH_CELLS = 2;
constexpr int CACHE_LINE_DOUBLES = 8;

inline void prefetch(const void *p)
{
#if defined(__GNUC__)
  __builtin_prefetch(p);
#else
  (void) p;
#endif
}

// compute_pressure's scan for equal radii: atoms compared between tests for a difference
// (a block the compiler vectorises; the scan stops at the first block with one)
constexpr int RADIUS_SCAN_BLOCK = 256;

inline void add_outer(double v[6], const double a[3], const double b[3])
{
  // LAMMPS virial order xx, yy, zz, xy, xz, yz of sum a (x) b
  v[0] += a[0] * b[0];
  v[1] += a[1] * b[1];
  v[2] += a[2] * b[2];
  v[3] += a[0] * b[1];
  v[4] += a[0] * b[2];
  v[5] += a[1] * b[2];
}

}    // namespace

/* ----------------------------------------------------------------------
   keyword pressure K phi_c (from the constructor's loop); returns the next argument
------------------------------------------------------------------------- */

int FixVoronoiTrack::parse_pressure(int iarg, int narg, char **arg)
{
  if (iarg + 2 >= narg)
    error->all(FLERR, "Fix voronoi/track keyword pressure needs 2 values: K phi_c");
  pressure_K = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
  if (!(pressure_K > 0.0 && std::isfinite(pressure_K)))
    error->all(FLERR, "Fix voronoi/track pressure K must be finite and > 0, got {}", arg[iarg + 1]);
  pressure_phi_c = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
  if (!(pressure_phi_c > 0.0 && pressure_phi_c <= 1.0))
    error->all(FLERR, "Fix voronoi/track pressure phi_c must be > 0 and <= 1 (a critical solid "
                      "fraction), got {}", arg[iarg + 2]);
  pressure_flag = 1;
  return iarg + 3;
}

// after the keywords: the flags that make LAMMPS ask for the energy, the virial and the
// reverse communication of forces
void FixVoronoiTrack::setup_pressure()
{
  if (!pressure_flag) return;
  scalar_flag = 1;
  extscalar = 1;
  energy_global_flag = 1;
  virial_global_flag = 1;
  comm_reverse = 3;
  const int nwalls = static_cast<int>(region_ids.size() + wallfix_ids.size());
  size_vector = NUM_GLOBAL + WALL_REACTION_COMPONENTS * nwalls;
  wall_reaction.assign(static_cast<size_t>(WALL_REACTION_COMPONENTS * nwalls), 0.0);
  pressure_global.assign(PRESSURE_HEAD + wall_reaction.size(), 0.0);
}

/* ----------------------------------------------------------------------
   after an evaluation: every cell's p_i and E_i (per-atom columns), the forces (added to
   atom->f of local atoms as they come; those on ghost atoms gathered in pressure_f, then
   summed onto their owners), the wall reactions and, when LAMMPS asks for it at this step,
   the virial.  One pass over the rows the evaluation stored: each row knows its candidate
   (StepRows::source), so no neighbour is searched for, no Jacobian is formed for a tied
   neighbour row, and a cell without pressure is not visited past its p.
------------------------------------------------------------------------- */

void FixVoronoiTrack::compute_pressure(bool want_virial)
{
  const int nghost = atom->nghost;
  // zero between steps: the reverse communication packs every ghost once and zeroes it
  // (pack_pressure_reverse), so only ghosts new since the last step are zeroed here; unless
  // the last pass never reached its communication (an error thrown inside it and caught
  // by a caller that goes on, as the Python module can)
  if (pressure_f_pending) std::fill(pressure_f.begin(), pressure_f.end(), 0.0);
  pressure_f.resize(3 * static_cast<size_t>(nghost), 0.0);
  pressure_f_pending = 1;
  std::fill(wall_reaction.begin(), wall_reaction.end(), 0.0);
  for (double &v : pressure_virial) v = 0.0;
  pressure_energy = 0.0;
  pressure_now[0] = pressure_now[1] = 0;
  pressure_global_step = -1;

  const double *radius = atom->radius;
  // every atom here (local and ghost) of one radius: every neighbour-list row is a
  // bisector, and none needs its candidate's radius or position (an entry received from
  // another rank brings its radius, compared row by row).  A scan of one array in blocks,
  // cheaper than reading each row's candidate radius at random.
  const int nall = atom->nlocal + nghost;
  bool equal_radii = true;
  for (int start = 0; start < nall && equal_radii; start += RADIUS_SCAN_BLOCK) {
    const int end = std::min(nall, start + RADIUS_SCAN_BLOCK);
    bool differ = false;
    for (int k = start; k < end; k++) differ |= radius[k] != radius[0];
    equal_radii = !differ;
  }
  // p and E of atom i's cell from its published volume and status (both columns written:
  // 0 unless bounded and below the critical volume)
  auto cell_term = [&](int i) {
    double *out = array_atom[i];
    if (static_cast<int>(out[STATUS]) != ST_BOUNDED) {
      pressure_now[1]++;
      out[PRESSURE] = out[PRESSURE_ENERGY] = 0.0;
      return 0.0;
    }
    const vorotrack::CellPressure cp = vorotrack::cell_pressure(
        out[VOLUME], vorotrack::sphere_volume(radius[i]), pressure_K, pressure_phi_c);
    out[PRESSURE] = cp.pressure;
    out[PRESSURE_ENERGY] = cp.energy;
    pressure_energy += cp.energy;
    if (cp.pressure > 0.0) pressure_now[0]++;
    return cp.pressure;
  };
  // one cell's forces (TRACKED: G is the tracker's interleaved [R0, G0] + 3, no f, no G^f)
  auto cell = [&](auto tracked, int i, const double *R, const double *f, const int64_t *key,
                  const int64_t *src, int n, const double *G, const double *G_f, double p) {
    constexpr bool TRACKED = decltype(tracked)::value;
    if (want_virial)
      pressure_cell<true, TRACKED>(i, R, f, key, src, n, G, G_f, p, equal_radii);
    else
      pressure_cell<false, TRACKED>(i, R, f, key, src, n, G, G_f, p, equal_radii);
  };

  // cells with an exact gradient at the current rows (at fixed f and at fixed R): the
  // tracked cells in untied form and the direct ones
  std::vector<double> G_R, G_f;
  auto exact_term = [&](int i, const double *R, const double *f, const int64_t *key,
                        const int64_t *src, int n, double p) {
    G_R.assign(3 * static_cast<size_t>(n), 0.0);
    G_f.assign(static_cast<size_t>(n), 0.0);
    vorotrack::CellOutputs co;
    co.gradient_R = G_R.data();
    co.gradient_f = G_f.data();
    vorotrack::compute_cell(vorotrack::Engine::automatic, R, f, n, co);
    cell(std::false_type{}, i, R, f, key, src, n, G_R.data(), G_f.data(), p);
  };
  // an untied cell the tracker updated exactly at this step holds these very rows (keys, R,
  // f) as its reference, with their exact gradient G^R, G^f from that evaluation: used
  // as they are instead of a second evaluation (false: the cell was approximated)
  const vorotrack::VolumeTracker &tracker = cells->tracker();
  std::vector<double> state;
  auto untied_from_reference = [&](int i, int64_t id, const double *R, const double *f,
                                   const int64_t *key, const int64_t *src, int n, double p) {
    using Tracker = vorotrack::VolumeTracker;
    state = tracker.export_cell(id);
    if (state.size() != static_cast<size_t>(Tracker::untied_state_size(n)) ||
        static_cast<int>(state[0]) != n)
      return false;
    const double *keys0 = state.data() + 5;
    const double *ref = keys0 + n;                         // [R0_k, G^R0_k]
    const double *fref = state.data() + Tracker::state_size(n);    // [f0_k, G^f0_k]
    G_R.resize(3 * static_cast<size_t>(n));
    G_f.resize(static_cast<size_t>(n));
    for (int k = 0; k < n; k++) {
      int64_t k0;
      std::memcpy(&k0, keys0 + k, sizeof k0);    // the state's keys are bit copies
      if (k0 != key[k] || fref[2 * k] != f[k]) return false;
      for (int l = 0; l < 3; l++) {
        if (ref[6 * k + l] != R[3 * k + l]) return false;
        G_R[3 * k + l] = ref[6 * k + 3 + l];
      }
      G_f[k] = fref[2 * k + 1];
    }
    cell(std::false_type{}, i, R, f, key, src, n, G_R.data(), G_f.data(), p);
    return true;
  };

  // tracked cells (the core's StepRows): tied, dV/dR = G0 of the tracker's reference;
  // untied (tracked with their offsets), the exact gradient
  const vorotrack::StepRows &r = *rows;
  if (r.source.size() != r.key.size() || r.direct_source.size() != r.direct_key.size())
    error->one(FLERR, "Fix voronoi/track pressure: the rows were gathered without their candidates");
  const int64_t m = r.tracked();
  // the pass waits on memory (a cell's reference rows in the tracker, its atom's columns,
  // its neighbours' forces, each at its own place): the cell PREFETCH_CELLS ahead has them
  // requested while this one is worked on
  const int nlocal = atom->nlocal;
  double *F_local = atom->f[0];
  auto prefetch_cell = [&](int64_t c) {
    if (c >= m) return;
    const int i = static_cast<int>(r.index[c]);
    prefetch(array_atom[i]);
    int nref = 0;
    const double *ref = r.untied[c] ? nullptr : tracker.reference_rows(r.ids[c], nref);
    if (ref)
      for (int k = 0; k < 6 * nref; k += CACHE_LINE_DOUBLES) prefetch(ref + k);
    const int *list = nbr_index.data() + nbr_first[i];
    const int64_t nlist = nbr_first[i + 1] - nbr_first[i];
    for (int64_t k = r.offsets[c]; k < r.offsets[c + 1]; k++) {
      const int64_t cand = r.source[k];
      if (cand >= 0 && cand < nlist && list[cand] < nlocal)
        prefetch(F_local + 3 * static_cast<size_t>(list[cand]));
    }
  };
  for (int64_t c = 0; c < std::min<int64_t>(PREFETCH_CELLS, m); c++) prefetch_cell(c);
  for (int64_t c = 0; c < m; c++) {
    prefetch_cell(c + PREFETCH_CELLS);
    const int i = static_cast<int>(r.index[c]);
    const double p = cell_term(i);
    if (!(p > 0.0)) continue;
    const int64_t first = r.offsets[c];
    const int n = static_cast<int>(r.offsets[c + 1] - first);
    const double *R = r.R.data() + 3 * first;
    if (r.untied[c]) {
      const double *f = r.f.data() + first;
      const int64_t *key = r.key.data() + first, *src = r.source.data() + first;
      if (!untied_from_reference(i, r.ids[c], R, f, key, src, n, p)) exact_term(i, R, f, key, src, n, p);
      continue;
    }
    int nref = 0;
    const double *ref = tracker.reference_rows(r.ids[c], nref);
    if (!ref || nref != n)
      error->one(FLERR, "Fix voronoi/track pressure: the tracker holds no reference rows for the "
                        "bounded cell of atom {}", atom->tag[i]);
    cell(std::true_type{}, i, R, nullptr, r.key.data() + first, r.source.data() + first, n,
         ref + 3, nullptr, p);
  }

  // cells published directly (cutoff mode exact): the exact gradient
  for (int64_t u = 0; u < r.direct(); u++) {
    const int i = static_cast<int>(r.direct_index[u]);
    const double p = cell_term(i);
    if (!(p > 0.0)) continue;
    const int64_t first = r.direct_first[u];
    exact_term(i, r.direct_R.data() + 3 * first, r.direct_f.data() + first,
               r.direct_key.data() + first, r.direct_source.data() + first,
               static_cast<int>(r.direct_first[u + 1] - first), p);
  }

  // the other local atoms of the group had no cell (invalid rows, or too many rows); the
  // atoms outside the group have all columns 0 (publish_not_in_group)
  for (const vorotrack::StepRows::Unevaluated &un : r.unevaluated) {
    double *out = array_atom[un.where];
    out[PRESSURE] = out[PRESSURE_ENERGY] = 0.0;
  }
  pressure_now[1] += static_cast<bigint>(r.unevaluated.size());

  // forces on ghost atoms to their owners (newton on or off: the fix's own forces)
  reverse_forces = 1;
  comm->reverse_comm(this);
  reverse_forces = 0;
  pressure_f_pending = 0;

  // every rank learns that some cell carries no pressure; warned once
  if (!warned_pressure) {
    bigint without = pressure_now[1];
    if (comm->nprocs > 1) MPI_Allreduce(MPI_IN_PLACE, &without, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    if (without > 0) {
      if (comm->me == 0)
        error->warning(FLERR, "Fix voronoi/track pressure: {} cell(s) at step {} are not bounded "
                              "(open, empty, incomplete, invalid, ...) and carry no pressure "
                              "(global entry {} counts them)", without, update->ntimestep,
                       GLOBAL_VECTOR[NO_PRESSURE_CELLS].index);
      warned_pressure = 1;
    }
  }
}

/* ----------------------------------------------------------------------
   one cell's forces: for each row k, dV/dtheta = G^R_k . dr_k/dtheta + G^f_k df_k/dtheta
   (vorotrack::chain_rule); a tied row needs only G = G^R + 2 G^f r (the tracker's G0):
   dV/dd = J^T G without J (vorotrack::tied_neighbor_gradient, SPEC E46; G/2 for a bisector,
   a row of equal radii or of bisectors by option, which needs neither d nor the
   neighbour's position).  F = p dV/dtheta.  A neighbour row's candidate src[k]
   (StepRows::source) is its index among atom i's candidates, the neighbour list's then the
   entries received from other ranks (as particle_rows and cutoff_candidates number them);
   the force acts on the list's atom (local: into atom->f; ghost: into pressure_f) or on the
   received entry's image by the atom map (it reaches the owner by reverse communication).
   Wall rows have negative keys and no candidate.
   TRACKED: a tracked cell, every row tied, G = the tracker's interleaved [R0_k, G0_k] + 3
   (stride 6), f and G_f unused; else G = G^R (stride 3), G_f = G^f.
   VIRIAL: also the virial, sum d (x) F.  equal_radii: every local and ghost atom has one
   radius (an entry received from another rank is compared by itself).
------------------------------------------------------------------------- */

template <bool VIRIAL, bool TRACKED>
void FixVoronoiTrack::pressure_cell(int i, const double *R, const double *f, const int64_t *key,
                                    const int64_t *src, int n, const double *G, const double *G_f,
                                    double p, bool equal_radii)
{
  constexpr int G_STRIDE = TRACKED ? 6 : 3;
  const double *x = atom->x[0];    // LAMMPS' per-atom arrays are contiguous: x[j][l] = x[3 j + l]
  const double *radius = atom->radius;
  const bool rad = radical != 0;
  // every neighbour-list row a bisector: no list candidate's radius is read
  const bool bisectors = !rad || equal_radii;
  const double ai = radius[i];
  const double xi[3] = {x[3 * i], x[3 * i + 1], x[3 * i + 2]};
  double Fi[3] = {0.0, 0.0, 0.0};
  const int nlocal = atom->nlocal;
  double *F_local = atom->f[0];
  double *F_ghost = pressure_f.data();
  const int nregions = static_cast<int>(regions.size());
  const int *list = nbr_index.data() + nbr_first[i];
  const int64_t nlist = nbr_first[i + 1] - nbr_first[i];
  const int64_t ncand = nlist + static_cast<int64_t>(remote[i].size());
  auto no_candidate = [&](int i_, int k_) {
    error->one(FLERR, "Fix voronoi/track pressure: row {} of the cell of atom {} has no "
                      "candidate among its neighbours", k_, atom->tag[i_]);
  };

  for (int k = 0; k < n; k++) {
    // a row that is no face of the cell has zero gradient (the core reports it so): no force
    const double *Gk = G + G_STRIDE * k;
    if (Gk[0] == 0.0 && Gk[1] == 0.0 && Gk[2] == 0.0 && (TRACKED || G_f[k] == 0.0)) continue;
    // a neighbour row has its candidate, a wall row none (StepRows::no_source): the keys
    // are read for the walls only
    const int64_t c = src[k];
    if (c >= 0) {
      // a neighbour row: the local index, radius and (when needed) separation d of its candidate
      if (c >= ncand) no_candidate(i, k);
      int j;
      double aj;
      const double *xj = nullptr;    // the candidate's position, or
      const Entry *e = nullptr;      // the entry it came as
      if (c < nlist) {
        j = list[c];
        aj = bisectors ? ai : radius[j];
        xj = x + 3 * static_cast<size_t>(j);
      } else {
        e = &remote[i][static_cast<size_t>(c - nlist)];
        aj = e->radius;
        j = atom->map(e->tag);
        if (j < 0)
          error->one(FLERR, "Fix voronoi/track pressure: neighbour atom {} of atom {} is not "
                            "known on this rank", e->tag, atom->tag[i]);
      }
      // a bisector (lambda = 1/2, inside the tie window): dV/dd = G/2 with G the row's tied
      // gradient, from G alone (tied_neighbor_gradient's own case, to the bit)
      const bool bisector = !rad || aj == ai;    // aj = ai for the list's rows when bisectors
      double d[3] = {0.0, 0.0, 0.0};
      if (VIRIAL || !bisector)
        for (int l = 0; l < 3; l++) d[l] = xj ? xj[l] - xi[l] : e->d[l];
      double dv[3];    // dV_i/dd = dV_i/dx_j
      vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};
      if (!TRACKED && !bisector) vorotrack::neighbor_row(d, ai, aj, rad, row);    // tied or untied, as built
      if (row.tied) {
        // G = dV/dr of the tied row: the tracker's G0, or G^R + 2 G^f r of an exact gradient
        double Gt[3] = {Gk[0], Gk[1], Gk[2]};
        if (!TRACKED)
          for (int l = 0; l < 3; l++) Gt[l] += 2.0 * G_f[k] * R[3 * k + l];
        if (bisector)
          for (int l = 0; l < 3; l++) dv[l] = 0.5 * Gt[l];
        else
          vorotrack::tied_neighbor_gradient(d, ai, aj, rad, Gt, dv);
      } else {
        vorotrack::RowJacobian J;
        vorotrack::neighbor_row_jacobian(d, ai, aj, rad, row, J);    // SPEC E43, E47, E48
        const vorotrack::RowDerivative g = vorotrack::chain_rule(J, Gk, G_f[k]);
        for (int l = 0; l < 3; l++) dv[l] = g.dv[l];
      }
      const double F[3] = {p * dv[0], p * dv[1], p * dv[2]};
      double *Fj = j < nlocal ? F_local + 3 * static_cast<size_t>(j)
                              : F_ghost + 3 * static_cast<size_t>(j - nlocal);
      for (int l = 0; l < 3; l++) {
        Fj[l] += F[l];
        Fi[l] -= F[l];
      }
      if (VIRIAL) add_outer(pressure_virial, d, F);
      continue;
    }
    // a wall row: its normal and gap from the row itself (tied r = gap n, f = gap^2;
    // untied R = s n, f = s gap), dn/dx from the region (0 for a wall fix: its tangent plane)
    if (key[k] >= 0) no_candidate(i, k);    // a neighbour row whose candidate was not kept
    const double *r = R + 3 * k;
    const double rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    const bool tied = TRACKED || f[k] == rr;
    const double len = std::sqrt(rr);
    const double nrm[3] = {r[0] / len, r[1] / len, r[2] / len};
    const double gap = tied ? len : f[k] / len;
    int w, sub;
    vorotrack::decode_wall_key(key[k], w, sub);
    double dn[9] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    if (w < nregions) region_wall_dn(i, w, sub, dn);
    const vorotrack::Row row{{r[0], r[1], r[2]}, tied ? rr : f[k], tied};
    vorotrack::RowJacobian J;
    vorotrack::wall_row_jacobian_local(nrm, gap, dn, ai, row, J);    // SPEC E44, E44a
    const vorotrack::RowDerivative g =
        TRACKED ? vorotrack::chain_rule_tied(J, Gk) : vorotrack::chain_rule(J, Gk, G_f[k]);
    const double F[3] = {p * g.dv[0], p * g.dv[1], p * g.dv[2]};
    for (int l = 0; l < 3; l++) {
      Fi[l] += F[l];
      wall_reaction[WALL_REACTION_COMPONENTS * w + l] -= F[l];
    }
    // the wall's part of the virial as LAMMPS' wall fixes tally it: (x_i - contact) (x) F
    if (VIRIAL) {
      const double del[3] = {-gap * nrm[0], -gap * nrm[1], -gap * nrm[2]};
      add_outer(pressure_virial, del, F);
    }
  }
  double *Fo = F_local + 3 * static_cast<size_t>(i);
  for (int l = 0; l < 3; l++) Fo[l] += Fi[l];
}

// dn/dx at atom i of region wall w, surface sub: central differences of the region's
// normal at its closest point (see WALL_CURVATURE_PROBE); a probe that finds no contact
// (a centre on the surface) leaves that column 0, the tangent plane's.  Regions whose
// surfaces are all planes (FLAT_REGION_STYLES) have dn = 0 exactly, without probing.
void FixVoronoiTrack::region_wall_dn(int i, int w, int sub, double dn[9])
{
  Region *reg = regions[w];
  for (const char *flat : FLAT_REGION_STYLES)
    if (std::strcmp(reg->style, flat) == 0) return;
  const double *xi = atom->x[i];
  const double ai = atom->radius[i];
  const double length =
      ai > 0.0 ? ai : std::max({domain->prd[0], domain->prd[1], domain->prd[2]});
  const double h = WALL_CURVATURE_PROBE * length;
  const double reach = (neighbor_mode == CONTACT ? ai : security_radius(ai)) + 2.0 * h;
  auto normal_at = [&](const double q[3], double nq[3]) {
    const int nc = reg->surface(q[0], q[1], q[2], reach);
    for (int c = 0; c < nc; c++) {
      const auto &ct = reg->contact[c];
      if (ct.iwall != sub || !(ct.r > 0.0)) continue;
      nq[0] = -ct.delx / ct.r;
      nq[1] = -ct.dely / ct.r;
      nq[2] = -ct.delz / ct.r;
      return true;
    }
    return false;
  };
  for (int l = 0; l < 3; l++) {
    double qp[3] = {xi[0], xi[1], xi[2]}, qm[3] = {xi[0], xi[1], xi[2]};
    qp[l] += h;
    qm[l] -= h;
    double np[3], nm[3];
    if (!normal_at(qp, np) || !normal_at(qm, nm)) continue;
    for (int k = 0; k < 3; k++) dn[3 * k + l] = (np[k] - nm[k]) / (2.0 * h);
  }
}

/* ----------------------------------------------------------------------
   reverse communication of the forces on ghost atoms (3 per atom, summed into owners: a
   local atom's into atom->f, a ghost's, when a swap passes it on, into pressure_f).  Every
   ghost is packed once, after any swap that adds to it: packing zeroes it.
------------------------------------------------------------------------- */

int FixVoronoiTrack::pack_pressure_reverse(int n, int first, double *buf)
{
  const int nlocal = atom->nlocal;
  int m = 0;
  for (int g = first; g < first + n; g++)
    for (int l = 0; l < 3; l++) {
      double &Fg = pressure_f[3 * static_cast<size_t>(g - nlocal) + l];
      buf[m++] = Fg;
      Fg = 0.0;    // zero for the next step (compute_pressure)
    }
  return m;
}

void FixVoronoiTrack::unpack_pressure_reverse(int n, int *list_in, double *buf)
{
  const int nlocal = atom->nlocal;
  double **f = atom->f;
  int m = 0;
  for (int k = 0; k < n; k++) {
    const int j = list_in[k];
    double *fj = j < nlocal ? f[j] : pressure_f.data() + 3 * static_cast<size_t>(j - nlocal);
    for (int l = 0; l < 3; l++) fj[l] += buf[m++];
  }
}

/* ----------------------------------------------------------------------
   after every evaluation (post_force, setup, min_post_force): the per-atom columns, and with
   the keyword this step's forces computed and added to atom->f (compute_pressure, the
   virial only when LAMMPS asks for it at this step: vflag), the virial to the fix's
------------------------------------------------------------------------- */

void FixVoronoiTrack::apply_pressure(int vflag)
{
  if (!pressure_flag) {
    for (int i = 0; i < atom->nlocal; i++) array_atom[i][PRESSURE] = array_atom[i][PRESSURE_ENERGY] = 0.0;
    return;
  }
  v_init(vflag);
  compute_pressure(vflag_global != 0);
  if (vflag_global)
    for (int k = 0; k < 6; k++) virial[k] += pressure_virial[k];
}

/* ----------------------------------------------------------------------
   global outputs: the energy (fix_modify energy yes), the counts and the wall reactions
------------------------------------------------------------------------- */

void FixVoronoiTrack::reduce_pressure()
{
  if (pressure_global_step == update->ntimestep) return;
  std::vector<double> local(pressure_global.size(), 0.0);
  local[0] = pressure_energy;
  local[1] = static_cast<double>(pressure_now[0]);
  local[2] = static_cast<double>(pressure_now[1]);
  std::copy(wall_reaction.begin(), wall_reaction.end(), local.begin() + PRESSURE_HEAD);
  MPI_Allreduce(local.data(), pressure_global.data(), static_cast<int>(local.size()), MPI_DOUBLE,
                MPI_SUM, world);
  pressure_global_step = update->ntimestep;
}

double FixVoronoiTrack::compute_scalar()
{
  if (!pressure_flag) return 0.0;
  reduce_pressure();
  return pressure_global[0];
}

// global-vector entry n (0-based) of keyword pressure
double FixVoronoiTrack::pressure_vector(int n)
{
  if (!pressure_flag) return 0.0;
  reduce_pressure();
  if (n == PRESSURE_ENERGY_SUM) return pressure_global[0];
  if (n == PRESSURE_CELLS) return pressure_global[1];
  if (n == NO_PRESSURE_CELLS) return pressure_global[2];
  const int k = n - NUM_GLOBAL;
  if (k >= 0 && k < static_cast<int>(wall_reaction.size())) return pressure_global[PRESSURE_HEAD + k];
  return 0.0;
}
