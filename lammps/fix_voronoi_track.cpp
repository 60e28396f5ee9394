/* ----------------------------------------------------------------------
   fix voronoi/track - tracked Voronoi-cell volumes for DEM particles.

   Part of the vorotrack LAMMPS plugin.  This file is a derived work of LAMMPS and is
   licensed under the GNU General Public License version 2 (see LICENSE in this folder).

   The fix is a thin layer over the vorotrack core (../include/vorotrack, BSD-3-Clause):
   it turns LAMMPS neighbours and walls into cell rows with the core's row policy
   (vorotrack/particle_rows.hpp) -- in neighbors cutoff mode through the core's cell search
   (vorotrack/cell_search.hpp), which keeps only the planes that cut the cell -- hands them
   to vorotrack::VolumeTracker (SPEC section 5) and publishes the results.  It computes no
   cell geometry of its own.  See README.md in this folder for the syntax and the outputs.
------------------------------------------------------------------------- */

#include "fix_voronoi_track.h"
#include "fix_voronoi_track_columns.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "region.h"
#include "update.h"
#include "utils.h"

#include <vorotrack/vorotrack.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

// The wheel ships no neigh_request.h.  NeighRequest::set_cutoff(double) is an exported,
// out-of-line member function of liblammps; this declaration only names it (no data member
// or layout of the class is used), so the call binds to the library's own definition.
namespace LAMMPS_NS {
class NeighRequest {
 public:
  void set_cutoff(double);
};
}    // namespace LAMMPS_NS

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

constexpr int NCOLS = VoronoiTrackColumns::NUM_PER_ATOM;
constexpr int NVECTOR = VoronoiTrackColumns::NUM_GLOBAL;
static_assert(NVECTOR <= 32, "vector_cache (fix_voronoi_track.h) holds the global vector");
constexpr int PERATOM_EXTRA = 3;  // face_particles, face_walls, state size
constexpr double RESTART_MAGIC = 7305866.0;
constexpr int RESTART_FORMAT = 2;           // 1: 16 values, cell states of 4 + 7n (no threshold)
constexpr double CHECK_COMPACT = 5.0;   // check: compact cells have V <= 5 (4/3) pi a^3
constexpr int RECORD_FLUSH_EVERY = 1000;    // steps between collective flushes of records
// Probing the normal of a region wall through a particle's centre: probe points at this
// fraction of the radius, far above the rounding of coordinates and far below a wall's
// curvature radius; after this many refinements a curved wall's normal is exact to rounding.
constexpr double WALL_PROBE_DISTANCE = 1e-6;
constexpr int WALL_PROBE_ROUNDS = 3;
// cutoff mode: the cell search's first shell holds about this many candidates (as
// ParticleCells' initial_neighbors; shells only group candidates, the cell is the same);
// the core's, shared with the Python TrackedParticles (vorotrack/tracked_particles.hpp)
constexpr double FIRST_SHELL_NEIGHBORS = vorotrack::cutoff_first_shell_neighbors;
// cutoff mode, tracked cells (README.md, "Tracking true Voronoi cells"): a candidate that
// is no tracked row forces a new selection once its plane comes within the reference's
// farthest vertex plus CUTOFF_REACH_MARGIN row-motion bounds (the margin completeness uses);
// a selection keeps every candidate within CUTOFF_KEEP_MARGIN bounds as a tracked row, so
// that a candidate just outside does not force the next selection at once.  The core's
// margins, which the Python TrackedParticles uses too (vorotrack/tracked_particles.hpp)
constexpr double CUTOFF_REACH_MARGIN = vorotrack::cutoff_reach_margin;
constexpr double CUTOFF_KEEP_MARGIN = vorotrack::cutoff_keep_margin;
// cutoff mode: each cell's candidates are kept in two groups, closer and farther than this
// many mean spacings, so that the search's first shell (which usually settles a cell: it
// stops at about twice the farthest vertex, ~2 spacings) scans the near group only
constexpr double NEAR_CANDIDATE_SPACINGS = 2.5;

// status column (README.md): the codes of fix_voronoi_track_columns.h
using namespace VoronoiTrackColumns::StatusCodes;
// evaluation column: vorotrack::Evaluation codes, plus these
constexpr int EV_UNTIED = 6;          // exact, no tracking: an untied row (radical or wall)
constexpr int EV_NOT_COMPUTED = -2;   // atom not in the fix group

// how a cell's rows came out
enum : int {
  CELL_UNTIED = 1,          // an untied row: the cell is computed exactly, outside the tracker
  CELL_COINCIDENT = 2,      // a neighbour at the centre: no normal cell
  CELL_WALL_UNKNOWN = 4,    // a wall-fix contact point at the centre: a wall without direction
};

}    // namespace

// cutoff mode: one cell's candidates (from the neighbour list and the reverse-comm
// entries) and walls, as the core's cell search takes them, and its scratch
struct FixVoronoiTrack::CutoffSearch {
  vorotrack::CellSearch search;
  // A candidate is named by j: an atom index (j < nall, a neighbour-list entry) or nall + k
  // (the cell's k-th reverse-comm entry); radius[j] its radius (the atoms' radii, then the
  // cell's entries)
  int nall = 0;
  std::vector<double> radius;
  int ncand = 0;                             // candidates of the cell
  std::vector<vorotrack::Wall> walls;        // tangent planes of the walls near the centre
  std::vector<vorotrack::WallCandidate> wall_cands;    // the same, sorted by gap
  double area[vorotrack::max_rows];          // face areas of the search's rows
  double grad_R[3 * vorotrack::max_rows], grad_f[vorotrack::max_rows];    // keyword pressure
  std::vector<int64_t> rows_j;               // select_rows: candidates among the search's rows
  std::vector<char> wall_used;               // select_rows: walls among them
  std::vector<std::pair<int64_t, int>> ref_keys;    // reference keys (sorted), their slots
  std::vector<char> filled;
};

/* ---------------------------------------------------------------------- */

FixVoronoiTrack::FixVoronoiTrack(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), list(nullptr), face_particles(nullptr),
    face_walls(nullptr), pressure_flag(0), pressure_K(0.0), pressure_phi_c(0.0), reverse_forces(0),
    warned_pressure(0), pressure_energy(0.0), pressure_virial{0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
    pressure_now{0, 0}, pressure_global_step(-1)
{
  if (!atom->radius_flag)
    error->all(FLERR,
               "Fix voronoi/track requires atom attribute radius (use e.g. atom_style sphere)");
  if (domain->dimension != 3) error->all(FLERR, "Fix voronoi/track requires a 3d simulation");

  epsilon = 1.0e-3;
  epsilon_given = 0;
  rule_tolerance = 0;
  tol = 0.0;
  check_every = 0;
  r0_value = 0.0;
  exact_mode = 0;
  neighbor_mode = CONTACT;
  cutoff = 0.0;
  radical = 1;
  unbounded_policy = UNB_ZERO;
  faces = 1;

  int iarg = 3;
  while (iarg < narg) {
    const std::string kw = arg[iarg];
    auto need = [&](int n) {
      if (iarg + n >= narg)
        error->all(FLERR, "Fix voronoi/track keyword {} needs {} value(s)", kw, n);
    };
    if (kw == "epsilon") {
      need(1);
      epsilon = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (!(epsilon > 0.0))
        error->all(FLERR, "Fix voronoi/track epsilon must be > 0, got {}", arg[iarg + 1]);
      epsilon_given = 1;
      iarg += 2;
    } else if (kw == "rule") {
      need(1);
      if (strcmp(arg[iarg + 1], "paper") == 0) {
        rule_tolerance = 0;
        iarg += 2;
      } else if (strcmp(arg[iarg + 1], "tolerance") == 0) {
        if (iarg + 2 >= narg)
          error->all(FLERR, "Fix voronoi/track rule tolerance needs a value TOL (0 < TOL < 1)");
        tol = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
        if (!(tol > 0.0 && tol < 1.0))
          error->all(FLERR, "Fix voronoi/track rule tolerance TOL must be > 0 and < 1, got {}",
                     arg[iarg + 2]);
        rule_tolerance = 1;
        iarg += 3;
      } else
        error->all(FLERR, "Fix voronoi/track rule must be paper or tolerance TOL, got {}",
                   arg[iarg + 1]);
    } else if (kw == "check") {
      need(1);
      check_every = utils::bnumeric(FLERR, arg[iarg + 1], false, lmp);
      if (check_every < 0)
        error->all(FLERR, "Fix voronoi/track check must be >= 0 (steps between checks, 0: off), "
                          "got {}", arg[iarg + 1]);
      iarg += 2;
    } else if (kw == "r0") {
      need(1);
      if (strcmp(arg[iarg + 1], "radius") == 0)
        r0_value = 0.0;
      else {
        r0_value = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        if (!(r0_value > 0.0))
          error->all(FLERR, "Fix voronoi/track r0 must be > 0 or 'radius', got {}", arg[iarg + 1]);
      }
      iarg += 2;
    } else if (kw == "mode") {
      need(1);
      if (strcmp(arg[iarg + 1], "approx") == 0)
        exact_mode = 0;
      else if (strcmp(arg[iarg + 1], "exact") == 0)
        exact_mode = 1;
      else
        error->all(FLERR, "Fix voronoi/track mode must be approx or exact, got {}", arg[iarg + 1]);
      iarg += 2;
    } else if (kw == "neighbors") {
      need(1);
      if (strcmp(arg[iarg + 1], "contact") == 0) {
        neighbor_mode = CONTACT;
        iarg += 2;
      } else if (strcmp(arg[iarg + 1], "cutoff") == 0) {
        need(2);
        neighbor_mode = CUTOFF;
        cutoff = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
        if (!(cutoff > 0.0))
          error->all(FLERR, "Fix voronoi/track neighbors cutoff must be > 0, got {}", arg[iarg + 2]);
        iarg += 3;
      } else
        error->all(FLERR, "Fix voronoi/track neighbors must be contact or cutoff D, got {}",
                   arg[iarg + 1]);
    } else if (kw == "wall") {
      need(2);
      if (strcmp(arg[iarg + 1], "region") == 0) {
        if (!domain->get_region_by_id(arg[iarg + 2]))
          error->all(FLERR, "Region {} for fix voronoi/track wall does not exist", arg[iarg + 2]);
        region_ids.emplace_back(arg[iarg + 2]);
      } else if (strcmp(arg[iarg + 1], "fix") == 0) {
        wallfix_ids.emplace_back(arg[iarg + 2]);
      } else
        error->all(FLERR, "Fix voronoi/track wall must be 'region ID' or 'fix ID', got {}",
                   arg[iarg + 1]);
      iarg += 3;
    } else if (kw == "records") {
      need(1);
      records.name = arg[iarg + 1];
      iarg += 2;
    } else if (kw == "cell_rows") {
      need(1);
      cell_rows.name = arg[iarg + 1];
      iarg += 2;
    } else if (kw == "radical") {
      need(1);
      radical = utils::logical(FLERR, arg[iarg + 1], false, lmp);
      iarg += 2;
    } else if (kw == "unbounded") {
      need(1);
      if (strcmp(arg[iarg + 1], "zero") == 0)
        unbounded_policy = UNB_ZERO;
      else if (strcmp(arg[iarg + 1], "inf") == 0)
        unbounded_policy = UNB_INF;
      else if (strcmp(arg[iarg + 1], "nan") == 0)
        unbounded_policy = UNB_NAN;
      else
        error->all(FLERR, "Fix voronoi/track unbounded must be zero, inf or nan, got {}",
                   arg[iarg + 1]);
      iarg += 2;
    } else if (kw == "faces") {
      need(1);
      faces = utils::logical(FLERR, arg[iarg + 1], false, lmp);
      iarg += 2;
    } else if (kw == "pressure") {
      iarg = parse_pressure(iarg, narg, arg);    // fix_voronoi_track_pressure.cpp
    } else
      error->all(FLERR, "Unknown fix voronoi/track keyword: {}", kw);
  }
  if (rule_tolerance && epsilon_given)
    error->all(FLERR, "Fix voronoi/track: epsilon {} cannot be given with rule tolerance {} "
                      "(epsilon is the threshold of rule paper; rule tolerance sets each cell's "
                      "threshold from TOL)", epsilon, tol);
  if (region_ids.size() + wallfix_ids.size() > 1000)
    error->all(FLERR, "Fix voronoi/track supports at most 1000 walls");

  resolve_walls();

  nevery = 1;
  peratom_flag = 1;
  size_peratom_cols = NCOLS;
  peratom_freq = 1;
  vector_flag = 1;
  size_vector = NVECTOR;
  global_freq = 1;
  extvector = 0;
  restart_global = 1;
  restart_peratom = 1;
  create_attribute = 1;
  maxexchange = PERATOM_EXTRA + vorotrack::VolumeTracker::state_size(vorotrack::max_rows);
  setup_pressure();    // keyword pressure: energy, virial, forces' reverse comm, wall entries

  tracker = std::make_unique<vorotrack::VolumeTracker>(
      epsilon, 1.0, exact_mode ? vorotrack::TrackMode::exact : vorotrack::TrackMode::approx,
      vorotrack::Engine::automatic,
      rule_tolerance ? vorotrack::UpdateRule::tolerance : vorotrack::UpdateRule::paper,
      rule_tolerance ? tol : 1.0e-5);

  if (neighbor_mode == CUTOFF) search = std::make_unique<CutoffSearch>();

  last_eval_step = -1;
  image_keys = 0;
  newton_list = 0;
  warned_incomplete = warned_fixwall_cutoff = warned_coincident = warned_wall_unknown = 0;
  amax = mean_spacing = coincident_distance2 = 0.0;
  near_distance2 = std::numeric_limits<double>::infinity();
  now_overflow = now_coincident = now_wall_unknown = 0;
  coincident_tag = 0;
  eps_sum = eps_max = 0.0;
  eps_count = 0;
  untied_evals = invalid_evals = steps_evaluated = 0;
  candidate_selections = 0;
  fix_time = 0.0;
  now_cells = now_unbounded = now_incomplete = 0;
  check_sum[0] = check_sum[1] = check_max[0] = check_max[1] = 0.0;
  check_count[0] = check_count[1] = 0;
  vector_step = -1;
  for (double &v : vector_cache) v = 0.0;

  array_atom = nullptr;
  FixVoronoiTrack::grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
  for (int i = 0; i < atom->nlocal; i++) FixVoronoiTrack::set_arrays(i);

  open_gathered(records, "records", "threshold-update records\n# step id V0 V_exact V_approx");
  open_gathered(cell_rows, "cell_rows",
                "rows of every cell\n# step id key r_x r_y r_z f tied face_area");
}

/* ---------------------------------------------------------------------- */

FixVoronoiTrack::~FixVoronoiTrack()
{
  if (copymode) return;
  // the files are flushed collectively at the end of each run; a lone rank may flush here
  for (GatheredFile *file : {&records, &cell_rows}) {
    if (comm->nprocs == 1) flush_gathered(*file);
    if (file->fp) fclose(file->fp);
  }
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(array_atom);
  memory->destroy(face_particles);
  memory->destroy(face_walls);
}

/* ---------------------------------------------------------------------- */

int FixVoronoiTrack::setmask()
{
  // post_force: positions, ghost atoms and the box agree there (they do not at end_of_step
  // after fix deform ... remap x), and a force term needs the cells there
  int mask = 0;
  mask |= POST_FORCE;
  mask |= MIN_POST_FORCE;
  return mask;
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::resolve_walls()
{
  regions.clear();
  for (const auto &rid : region_ids) {
    Region *r = domain->get_region_by_id(rid);
    if (!r) error->all(FLERR, "Region {} for fix voronoi/track wall does not exist", rid);
    regions.push_back(r);
  }
  wallfixes.clear();
  for (const auto &fid : wallfix_ids) {
    Fix *f = modify->get_fix_by_id(fid);
    if (!f)
      error->all(FLERR, "Fix {} for fix voronoi/track wall does not exist (define it before fix {})",
                 fid, id);
    if (!utils::strmatch(f->style, "^wall/gran"))
      error->all(FLERR, "Fix {} for fix voronoi/track wall must be a fix wall/gran or "
                        "wall/gran/region, not {}", fid, f->style);
    if (!f->peratom_flag || f->size_peratom_cols < 8)
      error->all(FLERR, "Fix {} for fix voronoi/track wall must be given the 'contacts' keyword",
                 fid);
    wallfixes.push_back(f);
  }
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::init()
{
  if (!atom->radius_flag)
    error->all(FLERR, "Fix voronoi/track requires atom attribute radius (use e.g. atom_style sphere)");
  resolve_walls();
  if (utils::strmatch(update->integrate_style, "^respa"))
    error->all(FLERR, "Fix voronoi/track does not support run_style {}: it is evaluated in "
                      "post_force, which rRESPA replaces by per-level calls", update->integrate_style);

  // wall fixes fill their contact arrays in post_force(); in setup() they must come first
  int me_index = modify->find_fix(id);
  for (const auto &fid : wallfix_ids)
    if (modify->find_fix(fid) > me_index)
      error->all(FLERR, "Fix {} (wall of fix voronoi/track {}) must be defined before it", fid, id);

  if (neighbor_mode == CUTOFF && !wallfixes.empty() && !warned_fixwall_cutoff && comm->me == 0) {
    error->warning(FLERR, "Fix voronoi/track: walls given by 'wall fix' bound a cell only while "
                          "the particle touches them; in neighbors cutoff mode use 'wall region'");
    warned_fixwall_cutoff = 1;
  }

  if (neighbor_mode == CONTACT) {
    // size-based half list: the same request as the granular pair styles make (with the
    // history flag when they keep contact history), so LAMMPS can copy their list
    int flags = NeighConst::REQ_SIZE;
    for (Fix *f : modify->get_fix_list())
      if (strcmp(f->style, "NEIGH_HISTORY") == 0) flags |= NeighConst::REQ_HISTORY;
    neighbor->add_request(this, flags);
  } else {
    // the list holds all pairs closer than D + skin; LAMMPS itself demands that the ghost
    // cutoff covers the custom list cutoff plus the skin, so check that here, with a hint
    const double skin = neighbor->skin;
    double ghost = comm->cutghostuser;
    if (force->pair) ghost = std::max(ghost, force->pair->cutforce + skin);
    if (cutoff + 2.0 * skin > ghost * (1.0 + 1e-12))
      error->all(FLERR, "Fix voronoi/track neighbors cutoff {} needs ghost atoms up to {} "
                        "(cutoff + 2 x skin {}), but the ghost-atom cutoff is {}: "
                        "use comm_modify cutoff {}", cutoff, cutoff + 2.0 * skin, skin, ghost,
                 cutoff + 2.0 * skin);
    neighbor->add_request(this, NeighConst::REQ_DEFAULT)->set_cutoff(cutoff + skin);
  }
  newton_list = force->newton_pair ? 1 : 0;
  if (pressure_flag && newton_list && atom->map_style == Atom::MAP_NONE)
    error->all(FLERR, "Fix voronoi/track pressure with newton pair on needs an atom map (the "
                      "forces on neighbours known only by their ID): use atom_modify map array");
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::init_list(int /*id*/, NeighList *ptr)
{
  list = ptr;
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::setup(int vflag)
{
  const double listcut =
      neighbor_mode == CUTOFF ? cutoff + neighbor->skin : neighbor->cutneighmax;
  image_keys = 0;
  for (int d = 0; d < 3; d++)
    if (domain->periodicity[d] && domain->prd[d] < 2.0 * listcut) image_keys = 1;
  if (image_keys && domain->triclinic)
    error->all(FLERR, "Fix voronoi/track: a periodic triclinic box smaller than twice the "
                      "neighbour cutoff is not supported");

  const double start = MPI_Wtime();
  remove_departed();
  // a step already evaluated (a second run, a restart, a rerun snapshot) is evaluated again
  // for the per-atom outputs, but not counted
  evaluate(update->ntimestep == last_eval_step);
  apply_pressure(vflag);
  fix_time += MPI_Wtime() - start;
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::post_force(int vflag)
{
  const double start = MPI_Wtime();
  if (update->ntimestep == last_eval_step) {
    // evaluated before at this step: the outputs stand; forces are owed at every call
    if (pressure_flag) {
      evaluate(true);
      apply_pressure(vflag);
    }
    fix_time += MPI_Wtime() - start;
    return;
  }
  if (neighbor->ago == 0) remove_departed();
  evaluate(false);
  apply_pressure(vflag);
  if (steps_evaluated % RECORD_FLUSH_EVERY == 0) {
    flush_gathered(records);
    flush_gathered(cell_rows);
  }
  fix_time += MPI_Wtime() - start;
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::min_setup(int vflag)
{
  setup(vflag);
}

// The minimizer evaluates several configurations per iteration (its line search), all at
// one step: each is evaluated, so the outputs belong to the last one, counted once per step.
void FixVoronoiTrack::min_post_force(int vflag)
{
  const double start = MPI_Wtime();
  if (neighbor->ago == 0) remove_departed();
  evaluate(update->ntimestep == last_eval_step);
  apply_pressure(vflag);
  fix_time += MPI_Wtime() - start;
}

/* ---------------------------------------------------------------------- */

void FixVoronoiTrack::post_run()
{
  flush_gathered(records);
  flush_gathered(cell_rows);
}

/* ----------------------------------------------------------------------
   forget the cells of atoms that are no longer owned here or left the group
------------------------------------------------------------------------- */

void FixVoronoiTrack::remove_departed()
{
  std::vector<int64_t> mine;
  mine.reserve(atom->nlocal);
  for (int i = 0; i < atom->nlocal; i++)
    if (atom->mask[i] & groupbit) mine.push_back(atom->tag[i]);
  std::sort(mine.begin(), mine.end());
  std::vector<int64_t> gone;
  for (int64_t cid : tracker->cell_ids())
    if (!std::binary_search(mine.begin(), mine.end(), cid)) gone.push_back(cid);
  if (!gone.empty()) tracker->remove(gone.data(), static_cast<int64_t>(gone.size()));
}

/* ----------------------------------------------------------------------
   neighbours of every local atom of the group, from the half list, as a CSR of atom
   indices; with newton on, the partners of ghost atoms go to their owners by reverse
   comm (displacement, radius, ID), into `remote`
------------------------------------------------------------------------- */

void FixVoronoiTrack::build_entries()
{
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  if (static_cast<int>(remote.size()) < nall) {
    remote.resize(nall);
    remote_near.resize(nall, 0);
  }
  for (int k : touched) {
    remote[k].clear();
    remote_near[k] = 0;
  }
  touched.clear();

  double **x = atom->x;
  const double *radius = atom->radius;
  const int *mask = atom->mask;
  const double cutsq = cutoff * cutoff;
  const bool contact = neighbor_mode == CONTACT;

  // cutoff mode: near and far candidates (NEAR_CANDIDATE_SPACINGS), near first in the CSR
  near_distance2 = contact ? std::numeric_limits<double>::infinity()
                           : std::pow(NEAR_CANDIDATE_SPACINGS * mean_spacing, 2);
  nbr_first.assign(nall + 1, 0);
  int *count = nbr_first.data() + 1;
  near_count.assign(nall, 0);
  pairs.clear();
  far_pairs.clear();
  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    if (!(mask[i] & groupbit)) continue;
    const double xi = x[i][0], yi = x[i][1], zi = x[i][2], ri = radius[i];
    const int *jlist = firstneigh[i];
    const int jnum = numneigh[i];
    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      if (!(mask[j] & groupbit)) continue;
      const double dx = x[j][0] - xi, dy = x[j][1] - yi, dz = x[j][2] - zi;
      const double rsq = dx * dx + dy * dy + dz * dz;
      if (contact) {
        const double radsum = ri + radius[j];
        if (rsq > radsum * radsum) continue;    // rows from contacts: overlap >= 0
      } else if (!(rsq < cutsq))
        continue;
      const bool both = j < nlocal || newton_list;
      count[i]++;
      if (both) count[j]++;
      if (rsq < near_distance2) {
        pairs.emplace_back(i, j);
        near_count[i]++;
        if (both) near_count[j]++;
      } else
        far_pairs.emplace_back(i, j);
    }
  }
  for (int k = 0; k < nall; k++) nbr_first[k + 1] += nbr_first[k];
  nbr_index.resize(nbr_first[nall]);
  nbr_fill.assign(nbr_first.begin(), nbr_first.end() - 1);
  for (const auto &pr : pairs) {
    nbr_index[nbr_fill[pr.first]++] = pr.second;
    if (pr.second < nlocal || newton_list) nbr_index[nbr_fill[pr.second]++] = pr.first;
  }
  for (const auto &pr : far_pairs) {
    nbr_index[nbr_fill[pr.first]++] = pr.second;
    if (pr.second < nlocal || newton_list) nbr_index[nbr_fill[pr.second]++] = pr.first;
  }
  nbr_near_end.resize(nall);
  for (int k = 0; k < nall; k++) nbr_near_end[k] = nbr_first[k] + near_count[k];
  if (newton_list) comm->reverse_comm_variable(this);
  // the received entries of each atom: near ones first, as in the CSR
  for (int k : touched) {
    auto mid = std::partition(remote[k].begin(), remote[k].end(), [&](const Entry &e) {
      return e.d[0] * e.d[0] + e.d[1] * e.d[1] + e.d[2] * e.d[2] < near_distance2;
    });
    remote_near[k] = static_cast<int>(mid - remote[k].begin());
  }
}

/* ---------------------------------------------------------------------- */

int FixVoronoiTrack::pack_reverse_comm_size(int n, int first)
{
  int m = 0;
  for (int i = first; i < first + n; i++)
    m += 1 + 5 * (nbr_first[i + 1] - nbr_first[i] + static_cast<int>(remote[i].size()));
  return m;
}

int FixVoronoiTrack::pack_reverse_comm(int n, int first, double *buf)
{
  if (reverse_forces) return pack_pressure_reverse(n, first, buf);
  double **x = atom->x;
  const double *radius = atom->radius;
  const tagint *tag = atom->tag;
  int m = 0;
  for (int g = first; g < first + n; g++) {
    const int own = nbr_first[g + 1] - nbr_first[g];
    buf[m++] = static_cast<double>(own + remote[g].size());
    for (int k = nbr_first[g]; k < nbr_first[g + 1]; k++) {
      const int j = nbr_index[k];
      buf[m++] = x[j][0] - x[g][0];
      buf[m++] = x[j][1] - x[g][1];
      buf[m++] = x[j][2] - x[g][2];
      buf[m++] = radius[j];
      buf[m++] = ubuf(tag[j]).d;
    }
    for (const Entry &e : remote[g]) {
      buf[m++] = e.d[0];
      buf[m++] = e.d[1];
      buf[m++] = e.d[2];
      buf[m++] = e.radius;
      buf[m++] = ubuf(e.tag).d;
    }
  }
  return m;
}

void FixVoronoiTrack::unpack_reverse_comm(int n, int *list_in, double *buf)
{
  if (reverse_forces) {
    unpack_pressure_reverse(n, list_in, buf);
    return;
  }
  int m = 0;
  for (int k = 0; k < n; k++) {
    const int j = list_in[k];
    const int cnt = static_cast<int>(buf[m++]);
    if (cnt > 0 && remote[j].empty()) touched.push_back(j);
    for (int c = 0; c < cnt; c++) {
      Entry e;
      e.d[0] = buf[m];
      e.d[1] = buf[m + 1];
      e.d[2] = buf[m + 2];
      e.radius = buf[m + 3];
      e.tag = static_cast<tagint>(ubuf(buf[m + 4]).i);
      m += 5;
      remote[j].push_back(e);
    }
  }
}

/* ----------------------------------------------------------------------
   one evaluation of every cell of the group (SPEC section 5 through the tracker): build
   the rows, step the tracker, publish the per-atom outputs, then the accounting.  A silent
   evaluation (of a step evaluated before) refreshes the per-atom outputs only.
------------------------------------------------------------------------- */

void FixVoronoiTrack::evaluate(bool silent)
{
  const vorotrack::TrackerCounters saved = tracker->counters();
  const bigint saved_selections = candidate_selections;
  group_scales();
  build_entries();
  build_rows();
  step_tracker();
  publish_tracked(silent);
  publish_direct(silent);
  if (silent) {
    tracker->set_counters(saved);
    candidate_selections = saved_selections;
    tracker->clear_records();
  } else
    account();
  report_problems();
  if (!silent) steps_evaluated++;
  last_eval_step = update->ntimestep;
  vector_step = -1;
}

/* ----------------------------------------------------------------------
   building rows: every local atom of the group gets its cell's rows (particles, then
   walls); tracked cells go to the CSR rows_* / offsets / cell_*, cells the fix evaluates
   itself (an untied row; cutoff mode exact) to direct_*, invalid cells and cells over the
   core's capacity are published at once.  Contact mode: a row per contact and per wall
   contact.  Cutoff mode: the core's cell search over the candidates (cutoff_cell).
------------------------------------------------------------------------- */

void FixVoronoiTrack::build_rows()
{
  for (Region *r : regions) r->prematch();
  if (neighbor_mode == CUTOFF) {
    // the candidates' radii: every atom's, then per cell its reverse-comm entries'
    search->nall = atom->nlocal + atom->nghost;
    search->radius.assign(atom->radius, atom->radius + search->nall);
  }

  // an upper bound of this step's rows (neighbours, remote entries, wall contacts), so
  // that appending a row never reallocates
  size_t bound = nbr_index.size();
  for (int k : touched) bound += remote[k].size();
  size_t walls_per_atom = wallfixes.size();
  for (Region *r : regions) walls_per_atom += std::max(r->cmax, 1);
  bound += walls_per_atom * static_cast<size_t>(atom->nlocal);
  rows_R.clear();
  rows_f.clear();
  rows_key.clear();
  rows_cand.clear();
  rows_R.reserve(3 * bound);
  rows_f.reserve(bound);
  rows_key.reserve(bound);
  rows_cand.reserve(bound);
  offsets.assign(1, 0);
  cell_ids.clear();
  cell_r0.clear();
  cell_atom.clear();
  cell_walls.clear();
  direct_atoms.clear();
  direct_first.assign(1, 0);
  direct_walls.clear();
  direct_eval.clear();
  direct_R.clear();
  direct_f.clear();
  direct_key.clear();
  direct_cand.clear();
  direct_GR.clear();
  direct_Gf.clear();
  direct_area.clear();
  direct_volume.clear();
  direct_vradius.clear();
  leaving_ids.clear();
  now_overflow = now_coincident = now_wall_unknown = 0;
  coincident_tag = 0;

  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) {
      publish_not_in_group(i);
      continue;
    }
    if (neighbor_mode == CUTOFF) {
      cutoff_cell(i);
      continue;
    }
    const size_t start = rows_key.size();
    int flags = particle_rows(i);
    int nwall = 0;
    flags |= region_wall_rows(i, nwall);
    flags |= wallfix_rows(i, nwall);
    file_cell(i, start, nwall, flags);
  }
}

// Over all ranks: the largest radius of the group (the security radius of radical rows),
// and the coincidence distance of ParticleCells, coincident_tolerance times the system's
// mean spacing (the cube root of the box volume per atom of the group; not the radii,
// which may be huge).
void FixVoronoiTrack::group_scales()
{
  double local[2] = {0.0, 0.0}, global[2];
  for (int i = 0; i < atom->nlocal; i++)
    if (atom->mask[i] & groupbit) {
      local[0] = std::max(local[0], atom->radius[i]);
      local[1] += 1.0;
    }
  MPI_Allreduce(&local[0], &global[0], 1, MPI_DOUBLE, MPI_MAX, world);
  MPI_Allreduce(&local[1], &global[1], 1, MPI_DOUBLE, MPI_SUM, world);
  amax = (neighbor_mode == CUTOFF && radical) ? global[0] : 0.0;
  mean_spacing = std::cbrt(domain->xprd * domain->yprd * domain->zprd / std::max(global[1], 1.0));
  const double near = vorotrack::coincident_tolerance * mean_spacing;
  coincident_distance2 = near * near;
}

// cutoff mode: a neighbour beyond the cutoff has its plane at least this far from the
// centre (the row policy's security bound), so a cell within this radius is complete
double FixVoronoiTrack::security_radius(double ai) const
{
  return vorotrack::plane_distance_bound(cutoff, ai, amax, radical != 0);
}

void FixVoronoiTrack::put_row(const vorotrack::Row &row, int64_t key, int cand)
{
  rows_R.insert(rows_R.end(), row.r, row.r + 3);
  rows_f.push_back(row.f);
  rows_key.push_back(key);
  rows_cand.push_back(cand);
}

// the tracker's key of a neighbour (the row policy's scheme): its ID, plus the code of its
// periodic image relative to the minimum image when one atom can appear with several images
int64_t FixVoronoiTrack::neighbor_key(const double *d, tagint id) const
{
  int32_t image[3] = {0, 0, 0};
  if (image_keys) {
    double dm[3] = {d[0], d[1], d[2]};
    domain->minimum_image(FLERR, dm);
    for (int k = 0; k < 3; k++)
      if (domain->periodicity[k])
        image[k] = static_cast<int32_t>(std::lround((d[k] - dm[k]) / domain->prd[k]));
  }
  int64_t key = 0;
  if (!vorotrack::neighbor_key(static_cast<int64_t>(id), image, key))
    error->one(FLERR, "Fix voronoi/track: no key for neighbour atom {}: IDs must be below 2^32 "
                      "and a neighbour at most {} periodic images away (periodic box too small "
                      "for the neighbour cutoff)", id, vorotrack::image_key_range);
  return key;
}

// rows of atom i's neighbours (the row policy: bisectors, or radical planes for unequal
// radii); flags the cell untied (a row in untied form) or coincident (a neighbour at its
// centre, which has no plane)
int FixVoronoiTrack::particle_rows(int i)
{
  double **x = atom->x;
  const double *radius = atom->radius;
  const tagint *tag = atom->tag;
  const double ai = radius[i];
  const double xi[3] = {x[i][0], x[i][1], x[i][2]};
  int flags = 0;
  auto add = [&](const double *d, double aj, tagint tj, int cand) {
    vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};    // stays zero for a coincident neighbour
    const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (vorotrack::neighbor_row(d, ai, aj, radical != 0, row) == vorotrack::RowStatus::coincident ||
        dd <= coincident_distance2)
      flags |= CELL_COINCIDENT;
    if (!row.tied) flags |= CELL_UNTIED;
    put_row(row, neighbor_key(d, tj), cand);
  };
  for (int k = nbr_first[i]; k < nbr_first[i + 1]; k++) {
    const int j = nbr_index[k];
    const double d[3] = {x[j][0] - xi[0], x[j][1] - xi[1], x[j][2] - xi[2]};
    add(d, radius[j], tag[j], j);
  }
  const int nall = atom->nlocal + atom->nghost;    // candidates' names as in CutoffSearch
  for (size_t k = 0; k < remote[i].size(); k++) {
    const Entry &e = remote[i][k];
    add(e.d, e.radius, e.tag, nall + static_cast<int>(k));
  }
  return flags;
}

// one wall row of atom i (the row policy: tied, or untied near the centre) from the wall's
// tangent plane at its closest point p with outward normal n; in cutoff mode the plane
// becomes a candidate of the cell search instead (named by its key)
int FixVoronoiTrack::put_wall_row(int i, const double p[3], const double n[3], int64_t key)
{
  if (neighbor_mode == CUTOFF) {
    search->walls.push_back(vorotrack::Wall::tangent_plane(p, n, static_cast<int>(key)));
    return 0;
  }
  const vorotrack::Wall wall = vorotrack::Wall::tangent_plane(p, n, -1);
  vorotrack::Row row;
  vorotrack::wall_row(wall, atom->x[i], atom->radius[i], row);    // SPEC E44, E44a, section 3.6
  put_row(row, key, NO_CANDIDATE);
  return row.tied ? 0 : CELL_UNTIED;
}

// rows of the region walls near atom i: the tangent plane at each closest surface point;
// a wall through the centre (LAMMPS: distance 0, no direction) gets its normal by probing
int FixVoronoiTrack::region_wall_rows(int i, int &nwall)
{
  if (regions.empty()) return 0;
  const double *xi = atom->x[i];
  const double ai = atom->radius[i];
  const double wall_cut = neighbor_mode == CONTACT ? ai : security_radius(ai);
  int flags = 0;
  for (int w = 0; w < static_cast<int>(regions.size()); w++) {
    Region *reg = regions[w];
    // a centre on the surface of a 'side out' region is not matched: look for it too
    const bool inside = reg->match(xi[0], xi[1], xi[2]) != 0;
    const int nc = reg->surface(xi[0], xi[1], xi[2], wall_cut);
    region_contacts.clear();
    for (int c = 0; c < nc; c++) {
      const auto &ct = reg->contact[c];
      region_contacts.push_back({ct.r, {ct.delx, ct.dely, ct.delz}, ct.iwall});
    }
    for (const RegionContact &ct : region_contacts) {
      if (ct.r > 0.0 && !inside) continue;
      // LAMMPS gives del = x - p for the closest surface point p
      const double p[3] = {xi[0] - ct.del[0], xi[1] - ct.del[1], xi[2] - ct.del[2]};
      double n[3] = {-ct.del[0] / ct.r, -ct.del[1] / ct.r, -ct.del[2] / ct.r};
      if (!(ct.r > 0.0) && !region_normal_on_surface(reg, ct.iwall, xi, ai, n))
        error->one(FLERR, "Fix voronoi/track: the centre of atom {} lies on the surface of "
                          "region {}, whose outward normal there cannot be determined",
                   atom->tag[i], reg->id);
      flags |= put_wall_row(i, p, n, vorotrack::wall_key(w, ct.iwall));
      nwall++;
    }
  }
  return flags;
}

// The outward unit normal of wall iwall of a region at a point xi on its surface, where
// LAMMPS reports the contact without a direction (del = 0).  A probe point just inside
// the region has its closest surface point at a distance > 0 and gives the normal there;
// moving the probe inward along the estimate makes it exact for planes and converges
// quadratically (error ~ (h / curvature radius)^2 per round) for curved walls.
bool FixVoronoiTrack::region_normal_on_surface(Region *reg, int iwall, const double *xi, double ai,
                                               double n[3])
{
  const double length = ai > 0.0 ? ai : std::max({domain->prd[0], domain->prd[1], domain->prd[2]});
  const double h = WALL_PROBE_DISTANCE * length;
  auto probe = [&](const double dir[3]) {
    const double q[3] = {xi[0] + h * dir[0], xi[1] + h * dir[1], xi[2] + h * dir[2]};
    if (!reg->match(q[0], q[1], q[2])) return false;
    const int nc = reg->surface(q[0], q[1], q[2], 2.0 * h);
    for (int c = 0; c < nc; c++) {
      const auto &ct = reg->contact[c];
      if (ct.iwall != iwall || !(ct.r > 0.0)) continue;
      n[0] = -ct.delx / ct.r;
      n[1] = -ct.dely / ct.r;
      n[2] = -ct.delz / ct.r;
      return true;
    }
    return false;
  };
  bool found = false;
  for (int k = 0; k < 6 && !found; k++) {
    double dir[3] = {0.0, 0.0, 0.0};
    dir[k / 2] = k % 2 ? -1.0 : 1.0;
    found = probe(dir);
  }
  for (int round = 0; found && round < WALL_PROBE_ROUNDS; round++) {
    const double inward[3] = {-n[0], -n[1], -n[2]};
    if (!probe(inward)) break;
  }
  return found;
}

// rows of the wall fixes (fix wall/gran ... contacts) touching atom i: the tangent plane at
// the contact point p, normal along p - x; a contact point at the centre gives no normal,
// the cell is invalid
int FixVoronoiTrack::wallfix_rows(int i, int &nwall)
{
  const double *xi = atom->x[i];
  const int nregions = static_cast<int>(regions.size());
  int flags = 0;
  for (int w = 0; w < static_cast<int>(wallfixes.size()); w++) {
    double **a = wallfixes[w]->array_atom;
    if (!a || a[i][0] == 0.0) continue;
    const double p[3] = {a[i][4], a[i][5], a[i][6]};    // the contact point of fix wall/gran
    const double r[3] = {p[0] - xi[0], p[1] - xi[1], p[2] - xi[2]};
    const double gap = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    const int64_t key = vorotrack::wall_key(nregions + w, 0);
    if (gap > 0.0) {
      const double n[3] = {r[0] / gap, r[1] / gap, r[2] / gap};
      flags |= put_wall_row(i, p, n, key);
    } else {
      flags |= CELL_WALL_UNKNOWN;
      if (neighbor_mode == CONTACT)
        put_row(vorotrack::Row{{0.0, 0.0, 0.0}, 0.0, true}, key, NO_CANDIDATE);
    }
    nwall++;
  }
  return flags;
}

// the rows of atom i (from `start` on) make a tracked cell, an untied cell, or an invalid
// one (published here)
void FixVoronoiTrack::file_cell(int i, size_t start, int nwall, int flags)
{
  const int n = static_cast<int>(rows_key.size() - start);
  const int64_t id = static_cast<int64_t>(atom->tag[i]);
  auto drop_rows = [&]() {
    rows_R.resize(3 * start);
    rows_f.resize(start);
    rows_key.resize(start);
    rows_cand.resize(start);
  };
  if (flags & (CELL_COINCIDENT | CELL_WALL_UNKNOWN)) {
    // no normal cell: a neighbour's row (or a wall's) would be zero and dropped
    if (flags & CELL_COINCIDENT) {
      now_coincident++;
      if (!coincident_tag || atom->tag[i] < coincident_tag) coincident_tag = atom->tag[i];
    } else
      now_wall_unknown++;
    drop_rows();
    leaving_ids.push_back(id);
    publish_unevaluated(i, ST_INVALID, n, nwall);
    return;
  }
  if (n > vorotrack::max_rows) {
    now_overflow++;
    drop_rows();
    publish_unevaluated(i, ST_TOO_MANY_ROWS, n, nwall);
    return;
  }
  if (flags & CELL_UNTIED) {
    // the cell leaves the tracker: it has an untied row (SPEC E48, section 3.6); the fix
    // computes it exactly, every step
    const size_t first = direct_key.size();
    direct_R.insert(direct_R.end(), rows_R.begin() + 3 * start, rows_R.end());
    direct_f.insert(direct_f.end(), rows_f.begin() + start, rows_f.end());
    direct_key.insert(direct_key.end(), rows_key.begin() + start, rows_key.end());
    direct_cand.insert(direct_cand.end(), rows_cand.begin() + start, rows_cand.end());
    direct_area.resize(direct_key.size());
    face_area_scratch.resize(3 * static_cast<size_t>(std::max(n, 1)));
    vorotrack::CellOutputs co;
    co.face_areas = direct_area.data() + first;
    co.face_centroids = face_area_scratch.data();
    direct_gradients(first, co);    // keyword pressure: dV/dR, dV/df of these rows
    const vorotrack::CellSummary cs = vorotrack::compute_cell(
        vorotrack::Engine::automatic, direct_R.data() + 3 * first, direct_f.data() + first, n, co);
    add_direct(i, nwall, cs.volume, cs.max_vertex_distance, EV_UNTIED);
    drop_rows();
    leaving_ids.push_back(id);
    return;
  }
  offsets.push_back(static_cast<int64_t>(rows_key.size()));
  cell_ids.push_back(id);
  cell_r0.push_back(r0_value > 0.0 ? r0_value : atom->radius[i]);
  cell_atom.push_back(i);
  cell_walls.push_back(nwall);
}

// closes the direct cell of atom i whose rows were just appended to direct_*
void FixVoronoiTrack::add_direct(int i, int nwall, double V, double vr, int ev)
{
  direct_atoms.push_back(i);
  direct_walls.push_back(nwall);
  direct_first.push_back(static_cast<int>(direct_key.size()));
  direct_volume.push_back(V);
  direct_vradius.push_back(vr);
  direct_eval.push_back(ev);
}

/* ----------------------------------------------------------------------
   cutoff mode: the cell of atom i from its candidates (every neighbour closer than D and
   the walls within the security radius) by the core's cell search, which clips them in
   order of distance and keeps only the planes that cut (vorotrack/cell_search.hpp; D only
   sets how far LAMMPS provides neighbours and ghosts).  Mode exact: the search's cell is
   published as it is (direct).  Tracked: the reference's rows while they still hold the
   cell (tracked_rows), else a new selection (select_rows).
------------------------------------------------------------------------- */

void FixVoronoiTrack::cutoff_cell(int i)
{
  const int flags = gather_candidates(i);
  const int ncand = search->ncand + static_cast<int>(search->walls.size());
  const int nwall_cand = static_cast<int>(search->walls.size());
  const int64_t id = static_cast<int64_t>(atom->tag[i]);
  auto leave = [&]() {
    if (!exact_mode) leaving_ids.push_back(id);
  };
  if (flags & CELL_WALL_UNKNOWN) {
    now_wall_unknown++;
    leave();
    publish_unevaluated(i, ST_INVALID, ncand, nwall_cand);
    return;
  }
  if (!exact_mode && tracked_rows(i)) return;
  const vorotrack::CellSearchResult res = run_search(i, exact_mode && faces);
  if (res.error == vorotrack::ParticleError::coincident) {
    now_coincident++;
    if (!coincident_tag || atom->tag[i] < coincident_tag) coincident_tag = atom->tag[i];
    leave();
    publish_unevaluated(i, ST_INVALID, ncand, nwall_cand);
    return;
  }
  if (res.error != vorotrack::ParticleError::none) {    // more cutting rows than max_rows
    now_overflow++;
    leave();
    publish_unevaluated(i, ST_TOO_MANY_ROWS, res.n_rows, nwall_cand);
    return;
  }
  const vorotrack::RowSource *src = search->search.sources();
  bool untied = false;
  for (int k = 0; k < res.n_rows; k++) untied = untied || !src[k].tied;
  if (exact_mode || untied) {
    file_direct(i, res, untied ? EV_UNTIED : static_cast<int>(vorotrack::Evaluation::every_step));
    leave();
  } else
    select_rows(i, res);
}

// every candidate of atom i's cell (with reach2 at most near_distance2: at least the
// candidates closer than sqrt(reach2), the near group), in list order: f(d, |d|^2, j) with
// j as in CutoffSearch; stops when f returns false
template <class F> void FixVoronoiTrack::for_each_candidate(int i, F &&f, double reach2) const
{
  double **x = atom->x;
  const double xi[3] = {x[i][0], x[i][1], x[i][2]};
  const bool all = reach2 >= near_distance2;
  const int end = all ? nbr_first[i + 1] : nbr_near_end[i];
  for (int k = nbr_first[i]; k < end; k++) {
    const int j = nbr_index[k];
    const double d[3] = {x[j][0] - xi[0], x[j][1] - xi[1], x[j][2] - xi[2]};
    if (!f(d, d[0] * d[0] + d[1] * d[1] + d[2] * d[2], static_cast<int64_t>(j))) return;
  }
  const int64_t nall = search->nall;
  const size_t nremote = all ? remote[i].size() : static_cast<size_t>(remote_near[i]);
  for (size_t k = 0; k < nremote; k++) {
    const double *d = remote[i][k].d;
    if (!f(d, d[0] * d[0] + d[1] * d[1] + d[2] * d[2], nall + static_cast<int64_t>(k))) return;
  }
}

// the atom ID of candidate j of atom i's cell
tagint FixVoronoiTrack::candidate_tag(int i, int64_t j) const
{
  return j < search->nall ? atom->tag[j] : remote[i][static_cast<size_t>(j - search->nall)].tag;
}

// atom i's cell: the radii of its reverse-comm candidates (search->radius), its walls
// (search->walls, ->wall_cands); flags a wall fix contact at the centre (CELL_WALL_UNKNOWN)
int FixVoronoiTrack::gather_candidates(int i)
{
  CutoffSearch &s = *search;
  const double *xi = atom->x[i];
  s.ncand = nbr_first[i + 1] - nbr_first[i] + static_cast<int>(remote[i].size());
  s.radius.resize(static_cast<size_t>(s.nall) + remote[i].size());
  for (size_t k = 0; k < remote[i].size(); k++) s.radius[s.nall + k] = remote[i][k].radius;
  s.walls.clear();
  int nwall = 0;
  const int flags = region_wall_rows(i, nwall) | wallfix_rows(i, nwall);
  s.wall_cands.clear();
  for (const vorotrack::Wall &w : s.walls) {
    const vorotrack::WallContact c = vorotrack::wall_contact(w, xi);
    vorotrack::WallCandidate wc;
    wc.gap = std::max(0.0, c.gap);
    for (int l = 0; l < 3; l++) wc.normal[l] = c.normal[l];
    wc.wall = &w;
    s.wall_cands.push_back(wc);
  }
  std::stable_sort(s.wall_cands.begin(), s.wall_cands.end(),
                   [](const vorotrack::WallCandidate &a, const vorotrack::WallCandidate &b) {
                     return a.gap < b.gap;
                   });
  return flags;
}

// the true cell of atom i from its gathered candidates (face areas of its rows into
// search->area when asked for)
vorotrack::CellSearchResult FixVoronoiTrack::run_search(int i, bool want_areas)
{
  CutoffSearch &s = *search;
  vorotrack::CellSearchParams p;
  p.x_i = atom->x[i];
  p.a_i = atom->radius[i];
  p.a_max = amax;
  p.radical = radical != 0;
  p.radius = cutoff;
  p.first_shell = std::min(cutoff, mean_spacing * std::cbrt(3.0 * FIRST_SHELL_NEIGHBORS / (4.0 * M_PI)));
  p.coincident_scale = mean_spacing;
  vorotrack::CellOutputs co;
  if (want_areas) co.face_areas = s.area;
  if (pressure_flag && exact_mode) {    // keyword pressure: the gradients (file_direct)
    co.gradient_R = s.grad_R;
    co.gradient_f = s.grad_f;
  }
  auto fetch = [&](double inner, double outer, std::vector<vorotrack::Neighbor> &into) {
    const double in2 = inner < 0.0 ? -1.0 : inner * inner, out2 = outer * outer;
    for_each_candidate(
        i,
        [&](const double *d, double dd, int64_t j) {
          if (dd > in2 && dd <= out2) {
            vorotrack::Neighbor nb;
            nb.j = j;
            nb.image[0] = nb.image[1] = nb.image[2] = 0;
            for (int l = 0; l < 3; l++) nb.d[l] = d[l];
            nb.dist2 = dd;
            into.push_back(nb);
          }
          return true;
        },
        out2);
  };
  return s.search.run(p, s.radius.data(), fetch, s.wall_cands, co);
}

// the key of row k of the last search, for atom i's cell (neighbour: the row policy's key
// of its image; wall: the wall's key, which named its plane)
int64_t FixVoronoiTrack::search_row_key(int i, int k) const
{
  const vorotrack::RowSource &src = search->search.sources()[k];
  if (src.origin == vorotrack::RowOrigin::wall) return static_cast<int64_t>(src.neighbor);
  return neighbor_key(src.d, candidate_tag(i, src.neighbor));
}

// the search's cell of atom i, published as it is (mode exact, or an untied row)
void FixVoronoiTrack::file_direct(int i, const vorotrack::CellSearchResult &res, int ev)
{
  const int n = res.n_rows;
  const double *R = search->search.R();
  const double *f = search->search.f();
  const vorotrack::RowSource *src = search->search.sources();
  const size_t first = direct_key.size();
  int nwall = 0;
  for (int k = 0; k < n; k++) {
    direct_R.insert(direct_R.end(), R + 3 * k, R + 3 * k + 3);
    direct_f.push_back(f[k]);
    direct_key.push_back(search_row_key(i, k));
    const bool wall = src[k].origin == vorotrack::RowOrigin::wall;
    direct_cand.push_back(wall ? NO_CANDIDATE : static_cast<int>(src[k].neighbor));
    direct_area.push_back(exact_mode && faces ? search->area[k] : 0.0);
    if (wall) nwall++;
  }
  vorotrack::CellOutputs co;
  direct_gradients(first, co);    // keyword pressure: dV/dR, dV/df of these rows
  if (!(exact_mode && faces) && ev == EV_UNTIED) {
    // the face areas of an untied tracked-mode cell (the search was run without them)
    co.face_areas = direct_area.data() + first;
    vorotrack::compute_cell(vorotrack::Engine::automatic, R, f, n, co);
  } else if (co.gradient_R)
    search_gradients(search->search.outputs(), n, co);    // mode exact: the search had them
  add_direct(i, nwall, res.cell.volume, res.cell.max_vertex_distance, ev);
}

// The rule's bound on how far any one row moves between exact updates: paper, every
// component of dR within eps r0, so |dr| <= sqrt(3) eps r0; tolerance, ||dR||_F <= Delta
// bounds every row's |dr| (threshold: the cell's Delta; <= 0: the rule's first one)
double FixVoronoiTrack::row_motion_bound(double ai, double threshold) const
{
  const double r0i = r0_value > 0.0 ? r0_value : ai;
  return vorotrack::cutoff_row_motion_bound(rule_tolerance != 0, epsilon, tol, r0i, threshold);
}

// Tracked cutoff cell, between selections: the rows of the reference's keys, in its order,
// while no other candidate's plane comes within the reference's farthest vertex plus
// CUTOFF_REACH_MARGIN row-motion bounds (README.md, "Tracking true Voronoi cells").  False
// (nothing appended) when the cell needs a new selection: no bounded reference, a
// reference key no longer a candidate, a row no longer tied, or a candidate that may cut.
bool FixVoronoiTrack::tracked_rows(int i)
{
  const auto ref = tracker->reference(static_cast<int64_t>(atom->tag[i]));
  if (!ref.keys || ref.status != static_cast<int32_t>(vorotrack::Status::bounded) ||
      !std::isfinite(ref.vertex_radius))
    return false;
  CutoffSearch &s = *search;
  const double *xi = atom->x[i];
  const double ai = atom->radius[i];
  const double reach = ref.vertex_radius + CUTOFF_REACH_MARGIN * row_motion_bound(ai, ref.threshold);
  // candidates farther than this have their planes beyond `reach` (the row policy's bound)
  const double far = vorotrack::needed_distance(reach, ai, amax, radical != 0);
  const double far2 = far * far;
  const int n = ref.n;
  s.ref_keys.resize(n);
  for (int k = 0; k < n; k++) s.ref_keys[k] = {ref.keys[k], k};
  std::sort(s.ref_keys.begin(), s.ref_keys.end());
  s.filled.assign(n, 0);
  const size_t start = rows_key.size();
  rows_R.resize(3 * (start + n));
  rows_f.resize(start + n);
  rows_key.resize(start + n);
  rows_cand.resize(start + n);
  auto fail = [&]() {
    rows_R.resize(3 * start);
    rows_f.resize(start);
    rows_key.resize(start);
    rows_cand.resize(start);
    return false;
  };
  // the reference slot of a key, -1 for a candidate that is no tracked row
  auto slot_of = [&](int64_t key) {
    auto it = std::lower_bound(s.ref_keys.begin(), s.ref_keys.end(), std::make_pair(key, -1));
    return (it == s.ref_keys.end() || it->first != key) ? -1 : it->second;
  };
  auto store = [&](int slot, const vorotrack::Row &row, int64_t key, int cand) {
    const size_t r = start + static_cast<size_t>(slot);
    for (int l = 0; l < 3; l++) rows_R[3 * r + l] = row.r[l];
    rows_f[r] = row.f;
    rows_key[r] = key;
    rows_cand[r] = cand;
    s.filled[slot] = 1;
  };
  bool holds = true;
  for_each_candidate(i, [&](const double *d, double dd, int64_t j) {
    const double aj = s.radius[static_cast<size_t>(j)];
    if (dd <= coincident_distance2) return holds = false;    // the search reports it
    const int64_t key = neighbor_key(d, candidate_tag(i, j));
    const int slot = slot_of(key);
    if (slot < 0) {
      // not a tracked row: may its plane reach the cell?
      holds = !(dd < far2 && vorotrack::row_lambda(d, ai, aj, radical != 0) * std::sqrt(dd) < reach);
      return holds;
    }
    vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};
    vorotrack::neighbor_row(d, ai, aj, radical != 0, row);
    if (!row.tied) return holds = false;
    store(slot, row, key, static_cast<int>(j));
    return true;
  });
  if (!holds) return fail();
  int nwall = 0;
  for (const vorotrack::Wall &w : s.walls) {
    const int64_t key = static_cast<int64_t>(w.id);
    const int slot = slot_of(key);
    if (slot < 0) {
      if (vorotrack::wall_contact(w, xi).gap < reach) return fail();
      continue;
    }
    vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};
    vorotrack::wall_row(w, xi, ai, row);
    if (!row.tied) return fail();
    store(slot, row, key, NO_CANDIDATE);
  }
  for (int k = 0; k < n; k++) {
    if (!s.filled[k]) return fail();
    if (ref.keys[k] < 0) nwall++;
  }
  file_cell(i, start, nwall, 0);
  return true;
}

// A new selection of a tracked cutoff cell: the search's rows, plus every other candidate
// whose plane lies within the cell's farthest vertex plus CUTOFF_KEEP_MARGIN row-motion
// bounds (tracked rows with zero gradient until they cut).  A cell that is not bounded
// and complete, or that would exceed max_rows, keeps the search's rows only (an open one
// is selected again at every step: tracked_rows needs a bounded reference).
void FixVoronoiTrack::select_rows(int i, const vorotrack::CellSearchResult &res)
{
  CutoffSearch &s = *search;
  const double *xi = atom->x[i];
  const double ai = atom->radius[i];
  const int n = res.n_rows;
  const double *R = s.search.R();
  const vorotrack::RowSource *src = s.search.sources();
  const size_t start = rows_key.size();
  s.rows_j.clear();
  s.wall_used.assign(s.walls.size(), 0);
  int nwall = 0;
  for (int k = 0; k < n; k++) {
    const bool wall = src[k].origin == vorotrack::RowOrigin::wall;
    put_row(vorotrack::Row{{R[3 * k], R[3 * k + 1], R[3 * k + 2]}, s.search.f()[k], true},
            search_row_key(i, k), wall ? NO_CANDIDATE : static_cast<int>(src[k].neighbor));
    if (wall) {
      s.wall_used[static_cast<size_t>(src[k].wall - s.walls.data())] = 1;
      nwall++;
    } else
      s.rows_j.push_back(src[k].neighbor);
  }
  std::sort(s.rows_j.begin(), s.rows_j.end());
  candidate_selections++;
  const double rho = res.cell.max_vertex_distance;
  if (res.cell.status == vorotrack::Status::bounded && res.complete && std::isfinite(rho)) {
    const double keep = rho + CUTOFF_KEEP_MARGIN * row_motion_bound(ai, 0.0);
    const double far = vorotrack::needed_distance(keep, ai, amax, radical != 0);
    int extra_walls = 0;
    for_each_candidate(i, [&](const double *d, double dd, int64_t j) {
      const double aj = s.radius[static_cast<size_t>(j)];
      if (!(dd < far * far) || std::binary_search(s.rows_j.begin(), s.rows_j.end(), j) ||
          vorotrack::row_lambda(d, ai, aj, radical != 0) * std::sqrt(dd) >= keep)
        return true;
      vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};
      vorotrack::neighbor_row(d, ai, aj, radical != 0, row);
      if (row.tied) put_row(row, neighbor_key(d, candidate_tag(i, j)), static_cast<int>(j));
      return true;
    });
    for (size_t w = 0; w < s.walls.size(); w++) {
      if (s.wall_used[w] || !(vorotrack::wall_contact(s.walls[w], xi).gap < keep)) continue;
      vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};
      vorotrack::wall_row(s.walls[w], xi, ai, row);
      if (row.tied) {
        put_row(row, static_cast<int64_t>(s.walls[w].id), NO_CANDIDATE);
        extra_walls++;
      }
    }
    if (rows_key.size() - start > static_cast<size_t>(vorotrack::max_rows)) {
      rows_R.resize(3 * (start + n));
      rows_f.resize(start + n);
      rows_key.resize(start + n);
      rows_cand.resize(start + n);
    } else
      nwall += extra_walls;
  }
  file_cell(i, start, nwall, 0);
}

/* ----------------------------------------------------------------------
   stepping the tracker: the tracked cells, in one call
------------------------------------------------------------------------- */

void FixVoronoiTrack::step_tracker()
{
  if (!leaving_ids.empty())
    tracker->remove(leaving_ids.data(), static_cast<int64_t>(leaving_ids.size()));
  const int64_t m = static_cast<int64_t>(cell_ids.size());
  out_volume.resize(m);
  out_eval.resize(m);
  out_vradius.resize(m);
  out_threshold.resize(m);
  vorotrack::StepOutputs outs;
  outs.update_threshold = out_threshold.data();
  outs.volumes = out_volume.data();
  outs.evaluations = out_eval.data();
  outs.vertex_radius = out_vradius.data();
  if (faces) {
    out_face_area.resize(static_cast<size_t>(offsets[m]));
    outs.face_areas = out_face_area.data();    // written for the cells updated exactly
  }
  tracker->step(rows_R.data(), rows_key.data(), offsets.data(), m, cell_ids.data(), cell_r0.data(),
                outs, 1, static_cast<int64_t>(update->ntimestep));
  now_cells = static_cast<int>(m + direct_atoms.size());
  now_unbounded = now_incomplete = 0;
}

/* ----------------------------------------------------------------------
   publishing the per-atom outputs
------------------------------------------------------------------------- */

void FixVoronoiTrack::publish_tracked(bool silent)
{
  using vorotrack::Evaluation;
  const int64_t m = static_cast<int64_t>(cell_ids.size());
  for (int64_t c = 0; c < m; c++) {
    const int i = cell_atom[c];
    const int ev = out_eval[c];
    const int n = static_cast<int>(offsets[c + 1] - offsets[c]);
    const bool exact_now = ev != static_cast<int>(Evaluation::approximate) &&
        ev != static_cast<int>(Evaluation::invalid);
    // face areas from the tracker's exact update; an open (or invalid) cell has no faces
    if (exact_now && faces)
      store_face_areas(i, rows_key.data() + offsets[c], out_face_area.data() + offsets[c], n,
                       std::isfinite(out_volume[c]));
    // the cell's threshold (0 when not tracked: invalid, or mode exact)
    const double thr = (exact_mode || !std::isfinite(out_threshold[c])) ? 0.0 : out_threshold[c];
    publish(i, out_volume[c], ev, out_vradius[c], n, cell_walls[c], exact_now, thr, silent);
  }
}

// the cells the fix evaluated itself (computed while building rows): exact, every step
void FixVoronoiTrack::publish_direct(bool silent)
{
  int64_t search_exact = 0;    // mode exact: counted as the tracker's mode-exact updates
  for (size_t u = 0; u < direct_atoms.size(); u++) {
    const int i = direct_atoms[u];
    const int first = direct_first[u], n = direct_first[u + 1] - first;
    const double V = direct_volume[u];
    store_face_areas(i, direct_key.data() + first, direct_area.data() + first, n,
                     std::isfinite(V) && V > 0.0);
    if (direct_eval[u] == EV_UNTIED) {
      if (!silent) untied_evals++;
    } else
      search_exact++;
    publish(i, V, direct_eval[u], direct_vradius[u], n, direct_walls[u], true, 0.0, silent);
  }
  if (search_exact > 0) {
    vorotrack::TrackerCounters c = tracker->counters();
    c.every_step += search_exact;
    tracker->set_counters(c);
  }
}

// the face areas of atom i's cell, split into faces shared with particles and wall faces
// (negative keys); none when the cell has no faces
void FixVoronoiTrack::store_face_areas(int i, const int64_t *keys, const double *areas, int n,
                                       bool has_faces)
{
  double fp = 0.0, fw = 0.0;
  if (has_faces)
    for (int k = 0; k < n; k++) (keys[k] < 0 ? fw : fp) += areas[k];
  face_particles[i] = fp;
  face_walls[i] = fw;
}

void FixVoronoiTrack::publish(int i, double V, int ev, double vr, int n, int nwall, bool exact_now,
                              double thr, bool silent)
{
  using namespace VoronoiTrackColumns;
  const double ai = atom->radius[i];
  int status;
  if (ev == static_cast<int>(vorotrack::Evaluation::invalid)) {
    status = ST_INVALID;
    if (!silent) invalid_evals++;
  } else if (std::isnan(V))
    status = ST_INVALID;
  else if (std::isinf(V))  // the core's overflow keeps its vertex radius finite; an open cell's is inf
    status = std::isfinite(vr) ? ST_OVERFLOW : ST_UNBOUNDED;
  else if (V < std::numeric_limits<double>::min() && vr > 0.0)  // the core's underflow: a cell with vertices
    status = ST_UNDERFLOW;
  else if (V == 0.0)
    status = ST_EMPTY;
  else
    status = ST_BOUNDED;
  if (status == ST_UNBOUNDED) now_unbounded++;
  if (neighbor_mode == CUTOFF && status == ST_BOUNDED && !complete(ai, vr, exact_now, thr)) {
    status = ST_INCOMPLETE;
    now_incomplete++;
  }
  double Vrep = V;
  if (status == ST_UNBOUNDED)
    Vrep = unbounded_policy == UNB_ZERO ? 0.0
        : unbounded_policy == UNB_INF   ? std::numeric_limits<double>::infinity()
                                        : std::numeric_limits<double>::quiet_NaN();
  double *out = array_atom[i];
  out[VOLUME] = Vrep;
  out[STATUS] = status;
  out[ROWS] = n;
  out[SOLID_FRACTION] = (std::isfinite(V) && V > 0.0) ? (4.0 * M_PI / 3.0) * ai * ai * ai / V : 0.0;
  out[FACE_AREA_PARTICLES] = face_particles[i];
  out[FACE_AREA_WALLS] = face_walls[i];
  out[EVALUATION] = ev;
  out[VERTEX_RADIUS] = vr;
  out[WALL_ROWS] = nwall;
  out[THRESHOLD] = thr;
}

// Completeness (cutoff mode): every vertex within the security radius, with a margin
// between exact updates of twice the rule's bound on any row's displacement: 2 sqrt(3)
// eps r0 (paper: each component <= eps r0) or 2 Delta (tolerance: ||dR||_F <= Delta
// bounds every row's |dr|)
bool FixVoronoiTrack::complete(double ai, double vr, bool exact_now, double thr) const
{
  const double r0i = r0_value > 0.0 ? r0_value : ai;
  const double bound = rule_tolerance ? 2.0 * thr : 2.0 * std::sqrt(3.0) * epsilon * r0i;
  const double margin = (exact_mode || exact_now) ? 0.0 : bound;
  return vr + margin <= security_radius(ai);
}

void FixVoronoiTrack::publish_not_in_group(int i)
{
  using namespace VoronoiTrackColumns;
  double *out = array_atom[i];
  for (int k = 0; k < NUM_PER_ATOM; k++) out[k] = 0.0;
  out[STATUS] = ST_NOT_IN_GROUP;
  out[EVALUATION] = EV_NOT_COMPUTED;
}

// a cell that is not computed: invalid input, or more rows than the core's capacity
void FixVoronoiTrack::publish_unevaluated(int i, int status, int n, int nwall)
{
  using namespace VoronoiTrackColumns;
  double *out = array_atom[i];
  out[VOLUME] = std::numeric_limits<double>::quiet_NaN();
  out[STATUS] = status;
  out[ROWS] = n;
  out[SOLID_FRACTION] = 0.0;
  out[EVALUATION] = static_cast<int>(vorotrack::Evaluation::invalid);
  out[VERTEX_RADIUS] = 0.0;
  out[WALL_ROWS] = nwall;
  out[THRESHOLD] = 0.0;
}

/* ----------------------------------------------------------------------
   accounting: check N, the threshold-update records and |eps_Delta| (SPEC E35)
------------------------------------------------------------------------- */

void FixVoronoiTrack::account()
{
  invalid_evals += now_coincident + now_wall_unknown;
  // measured |eps_V| against exact volumes (check N): a measurement, outside every counter
  if (check_every > 0 && update->ntimestep % check_every == 0) check_volumes();
  for (const auto &rec : tracker->records()) {
    const double dV = rec.V_exact - rec.V0;
    if (dV != 0.0 && std::isfinite(dV) && std::isfinite(rec.V_approx)) {
      const double e = std::fabs((rec.V_approx - rec.V_exact) / dV);
      eps_sum += e;
      eps_max = std::max(eps_max, e);
      eps_count++;
    }
    if (!records.name.empty())
      records.buffer.insert(records.buffer.end(),
                            {static_cast<double>(rec.step), static_cast<double>(rec.cell_id), rec.V0,
                             rec.V_exact, rec.V_approx});
  }
  tracker->clear_records();
  if (!cell_rows.name.empty()) collect_cell_rows();
}

// every rank learns of a problem anywhere: too many rows stops the run (error->all),
// incomplete and invalid cells are warned about once
void FixVoronoiTrack::report_problems()
{
  int flags[4] = {now_overflow, now_incomplete, now_coincident, now_wall_unknown};
  if (comm->nprocs > 1) MPI_Allreduce(MPI_IN_PLACE, flags, 4, MPI_INT, MPI_SUM, world);
  if (flags[0] > 0)
    error->all(FLERR, "Fix voronoi/track: {} cell(s) have more than {} rows, the capacity of the "
                      "vorotrack core (vorotrack::max_rows): {}", flags[0], vorotrack::max_rows,
               neighbor_mode == CONTACT ? "more contacts and wall contacts than that"
                                        : "more planes that cut the cell than that");
  if (flags[1] > 0 && !warned_incomplete) {
    if (comm->me == 0)
      error->warning(FLERR, "Fix voronoi/track: {} cell(s) at step {} are not complete within the "
                            "security radius of neighbors cutoff {} (status 5): increase the cutoff",
                     flags[1], update->ntimestep, cutoff);
    warned_incomplete = 1;
  }
  if (flags[2] > 0 && !warned_coincident) {
    tagint first = coincident_tag ? coincident_tag : MAXTAGINT;
    if (comm->nprocs > 1) MPI_Allreduce(MPI_IN_PLACE, &first, 1, MPI_LMP_TAGINT, MPI_MIN, world);
    if (comm->me == 0)
      error->warning(FLERR, "Fix voronoi/track: {} cell(s) at step {} have a neighbour at the same "
                            "position (first: atom {}): such cells get status 4 (invalid) and "
                            "volume NaN while the atoms coincide", flags[2], update->ntimestep,
                     first);
    warned_coincident = 1;
  }
  if (flags[3] > 0 && !warned_wall_unknown) {
    if (comm->me == 0)
      error->warning(FLERR, "Fix voronoi/track: {} cell(s) at step {} have a wall-fix contact point "
                            "at their centre, which gives the wall no direction: such cells get "
                            "status 4 (invalid) and volume NaN (use 'wall region' for this wall)",
                     flags[3], update->ntimestep);
    warned_wall_unknown = 1;
  }
}
/* ----------------------------------------------------------------------
   check N: |eps_V| = |V_tracked - V_exact| / V_exact of this step's tracked cells.  The
   exact volume is the cell the fix would compute in mode exact: in contact mode from the
   same rows as the tracker's, in cutoff mode the complete cell rebuilt by the cell search
   from every candidate (so a candidate the tracked rows miss shows); the tracker state is
   not touched.  Cells updated exactly at this step have error 0 and count; only cells
   bounded (finite V > 0) both tracked and exact count.  Cells the fix evaluates itself
   (direct) are exact every step and count with error 0.
------------------------------------------------------------------------- */

void FixVoronoiTrack::check_volumes()
{
  const int64_t m = static_cast<int64_t>(cell_ids.size());
  const double *RR = rows_R.data();
  const double *radius = atom->radius;
  auto add = [&](int i, double Vexact, double e) {
    const double ai = radius[i];
    const int compact = Vexact <= CHECK_COMPACT * (4.0 * M_PI / 3.0) * ai * ai * ai ? 1 : 0;
    for (int k = 0; k <= compact; k++) {
      check_sum[k] += e;
      check_max[k] = std::max(check_max[k], e);
      check_count[k]++;
    }
  };
  for (int64_t c = 0; c < m; c++) {
    const double V = out_volume[c];
    if (!(std::isfinite(V) && V > 0.0)) continue;
    const int ev = out_eval[c];
    if (ev == static_cast<int>(vorotrack::Evaluation::approximate)) {
      vorotrack::CellSummary cs;
      if (neighbor_mode == CUTOFF) {
        gather_candidates(cell_atom[c]);
        const vorotrack::CellSearchResult res = run_search(cell_atom[c], false);
        if (res.error != vorotrack::ParticleError::none) continue;
        cs = res.cell;
      } else {
        const int n = static_cast<int>(offsets[c + 1] - offsets[c]);
        cs = vorotrack::compute_cell(vorotrack::Engine::automatic, RR + 3 * offsets[c], nullptr, n,
                                     vorotrack::CellOutputs{});
      }
      if (!(cs.status == vorotrack::Status::bounded && std::isfinite(cs.volume) && cs.volume > 0.0))
        continue;
      add(cell_atom[c], cs.volume, std::fabs(V - cs.volume) / cs.volume);
    } else if (ev > 0) {
      add(cell_atom[c], V, 0.0);    // exact at this step: error 0
    }
  }
  for (int i : direct_atoms) {
    const double V = array_atom[i][VoronoiTrackColumns::VOLUME];
    if (std::isfinite(V) && V > 0.0 && array_atom[i][VoronoiTrackColumns::STATUS] == ST_BOUNDED)
      add(i, V, 0.0);
  }
}

/* ----------------------------------------------------------------------
   global vector, summed over ranks once per step
------------------------------------------------------------------------- */

void FixVoronoiTrack::reduce_vector()
{
  static_assert(sizeof(vector_cache) / sizeof(vector_cache[0]) >= NVECTOR,
                "vector_cache holds the global vector");
  using namespace VoronoiTrackColumns;
  const auto &c = tracker->counters();
  // summed over ranks
  enum { NEW, CONTACT, THRESH, OPEN_REF, EXACT, APPROX, OPEN_NOW, OPEN_STEPS, INCOMPLETE, INVALID,
         UNTIED_EVALS, CELLS_NOW, COINCIDENT_NOW, EPS_SUM, EPS_COUNT, CHECK_SUM, CHECK_COUNT,
         CHECK_COMPACT_SUM, CHECK_COMPACT_COUNT, SELECTED, NSUM };
  double loc[NSUM] = {static_cast<double>(c.new_cell),
                      static_cast<double>(c.contact_change),
                      static_cast<double>(c.threshold),
                      static_cast<double>(c.unbounded_reference),
                      static_cast<double>(c.every_step),
                      static_cast<double>(c.approximate),
                      static_cast<double>(now_unbounded),
                      static_cast<double>(c.unbounded),
                      static_cast<double>(now_incomplete),
                      static_cast<double>(invalid_evals),
                      static_cast<double>(untied_evals),
                      static_cast<double>(now_cells),
                      static_cast<double>(now_coincident),
                      eps_sum,
                      static_cast<double>(eps_count),
                      check_sum[0],
                      static_cast<double>(check_count[0]),
                      check_sum[1],
                      static_cast<double>(check_count[1]),
                      static_cast<double>(candidate_selections)};
  double sum[NSUM];
  MPI_Allreduce(loc, sum, NSUM, MPI_DOUBLE, MPI_SUM, world);
  double max_loc[4] = {eps_max, check_max[0], check_max[1], fix_time}, maxes[4];
  MPI_Allreduce(max_loc, maxes, 4, MPI_DOUBLE, MPI_MAX, world);
  auto mean = [](double total, double count) { return count > 0.0 ? total / count : 0.0; };
  double *v = vector_cache;
  v[NEW_CELL] = sum[NEW];
  v[CONTACT_CHANGE] = sum[CONTACT];
  v[THRESHOLD_UPDATES] = sum[THRESH];
  v[OPEN_REFERENCE] = sum[OPEN_REF];
  v[MODE_EXACT] = sum[EXACT];
  v[EXACT_UPDATES] = sum[NEW] + sum[CONTACT] + sum[THRESH] + sum[OPEN_REF] + sum[EXACT] +
      sum[UNTIED_EVALS];
  v[APPROXIMATE] = sum[APPROX];
  v[OPEN_CELLS] = sum[OPEN_NOW];
  v[OPEN_CELL_STEPS] = sum[OPEN_STEPS];
  v[EPS_DELTA_MAX] = maxes[0];
  v[EPS_DELTA_MEAN] = mean(sum[EPS_SUM], sum[EPS_COUNT]);
  v[INCOMPLETE_CELLS] = sum[INCOMPLETE];
  v[INVALID_CELL_STEPS] = sum[INVALID];
  v[UNTIED] = sum[UNTIED_EVALS];
  v[CELLS] = sum[CELLS_NOW];
  v[STEPS] = static_cast<double>(steps_evaluated);
  v[CHECK_MAX_EPS_V] = maxes[1];
  v[CHECK_MEAN_EPS_V] = mean(sum[CHECK_SUM], sum[CHECK_COUNT]);
  v[CHECK_CELL_STEPS] = sum[CHECK_COUNT];
  v[CHECK_COMPACT_MAX_EPS_V] = maxes[2];
  v[CHECK_COMPACT_MEAN_EPS_V] = mean(sum[CHECK_COMPACT_SUM], sum[CHECK_COMPACT_COUNT]);
  v[CHECK_COMPACT_CELL_STEPS] = sum[CHECK_COMPACT_COUNT];
  v[COINCIDENT_CELLS] = sum[COINCIDENT_NOW];
  v[SELECTIONS] = sum[SELECTED];
  v[FIX_TIME] = maxes[3];
  vector_step = update->ntimestep;
}

double FixVoronoiTrack::compute_vector(int n)
{
  // keyword pressure's entries (and the wall reactions after the table)
  if (n >= VoronoiTrackColumns::PRESSURE_ENERGY_SUM) return pressure_vector(n);
  if (vector_step != update->ntimestep || last_eval_step != vector_step) reduce_vector();
  if (n < 0 || n >= NVECTOR) return 0.0;
  return vector_cache[n];
}

/* ----------------------------------------------------------------------
   files written on rank 0 (records, cell_rows): lines of `width` values gathered from every
   rank, sorted by (step, atom ID), each cell's lines in their order
------------------------------------------------------------------------- */

void FixVoronoiTrack::open_gathered(GatheredFile &file, const char *keyword, const char *header)
{
  if (file.name.empty()) return;
  int ok = 1;
  if (comm->me == 0) {
    file.fp = fopen(file.name.c_str(), "w");
    if (!file.fp)
      ok = 0;
    else
      fprintf(file.fp, "# fix voronoi/track %s %s\n", id, header);
  }
  MPI_Bcast(&ok, 1, MPI_INT, 0, world);
  if (!ok)
    error->all(FLERR, "Fix voronoi/track cannot open {} file {}: {}", keyword, file.name,
               utils::getsyserror());
}

void FixVoronoiTrack::flush_gathered(GatheredFile &file)
{
  if (file.name.empty()) return;
  const int width = static_cast<int>(file.columns.size());
  int nloc = static_cast<int>(file.buffer.size());
  const int nprocs = comm->nprocs;
  std::vector<int> counts(nprocs, 0), displs(nprocs, 0);
  MPI_Gather(&nloc, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world);
  std::vector<double> all;
  if (comm->me == 0) {
    int total = 0;
    for (int p = 0; p < nprocs; p++) {
      displs[p] = total;
      total += counts[p];
    }
    all.resize(std::max(total, 1));
  }
  MPI_Gatherv(file.buffer.data(), nloc, MPI_DOUBLE, all.data(), counts.data(), displs.data(),
              MPI_DOUBLE, 0, world);
  file.buffer.clear();
  if (comm->me == 0 && file.fp) {
    const size_t nline = (displs[nprocs - 1] + counts[nprocs - 1]) / width;
    std::vector<size_t> order(nline);
    for (size_t k = 0; k < nline; k++) order[k] = k;
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      if (all[width * a] != all[width * b]) return all[width * a] < all[width * b];
      return all[width * a + 1] < all[width * b + 1];
    });
    for (size_t k : order)
      for (int c = 0; c < width; c++)
        fprintf(file.fp, file.columns[c] == 'i' ? "%.0f%c" : "%.17g%c", all[width * k + c],
                c + 1 < width ? ' ' : '\n');
    fflush(file.fp);
  }
}

// cell_rows: every cell's rows at this step with their face areas, from the core on the
// rows as they are (a verification output: one exact evaluation per cell)
void FixVoronoiTrack::collect_cell_rows()
{
  const double step = static_cast<double>(update->ntimestep);
  auto add_cell = [&](int i, const double *R, const double *f, const int64_t *key, int n) {
    face_area_scratch.resize(static_cast<size_t>(std::max(n, 1)));
    vorotrack::CellOutputs co;
    co.face_areas = face_area_scratch.data();
    vorotrack::compute_cell(vorotrack::Engine::automatic, R, f, n, co);
    for (int k = 0; k < n; k++) {
      const double *r = R + 3 * k;
      const double rr = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
      const double fk = f ? f[k] : rr;
      cell_rows.buffer.insert(cell_rows.buffer.end(),
                              {step, static_cast<double>(atom->tag[i]), static_cast<double>(key[k]),
                               r[0], r[1], r[2], fk, fk == rr ? 1.0 : 0.0, face_area_scratch[k]});
    }
  };
  for (size_t c = 0; c + 1 < offsets.size(); c++)
    add_cell(cell_atom[c], rows_R.data() + 3 * offsets[c], nullptr, rows_key.data() + offsets[c],
             static_cast<int>(offsets[c + 1] - offsets[c]));
  for (size_t u = 0; u < direct_atoms.size(); u++) {
    const int first = direct_first[u];
    add_cell(direct_atoms[u], direct_R.data() + 3 * first, direct_f.data() + first,
             direct_key.data() + first, direct_first[u + 1] - first);
  }
}

/* ----------------------------------------------------------------------
   per-atom arrays
------------------------------------------------------------------------- */

double FixVoronoiTrack::memory_usage()
{
  double bytes = static_cast<double>(atom->nmax) * (NCOLS + 2) * sizeof(double);
  for (const auto &e : remote) bytes += e.capacity() * sizeof(Entry);
  bytes += static_cast<double>(nbr_index.capacity() + nbr_first.capacity()) * sizeof(int);
  bytes += static_cast<double>(rows_R.capacity()) * sizeof(double);
  bytes += static_cast<double>(rows_key.capacity()) * sizeof(int64_t);
  return bytes;
}

void FixVoronoiTrack::grow_arrays(int nmax)
{
  memory->grow(array_atom, nmax, NCOLS, "voronoi/track:array_atom");
  memory->grow(face_particles, nmax, "voronoi/track:face_particles");
  memory->grow(face_walls, nmax, "voronoi/track:face_walls");
}

void FixVoronoiTrack::copy_arrays(int i, int j, int /*delflag*/)
{
  for (int k = 0; k < NCOLS; k++) array_atom[j][k] = array_atom[i][k];
  face_particles[j] = face_particles[i];
  face_walls[j] = face_walls[i];
}

void FixVoronoiTrack::set_arrays(int i)
{
  publish_not_in_group(i);
  face_particles[i] = face_walls[i] = 0.0;
}

/* ----------------------------------------------------------------------
   migration: the tracker state of the atom's cell travels with it
------------------------------------------------------------------------- */

int FixVoronoiTrack::pack_exchange(int i, double *buf)
{
  const int64_t cid = static_cast<int64_t>(atom->tag[i]);
  const std::vector<double> state = tracker->export_cell(cid);
  int n = 0;
  buf[n++] = face_particles[i];
  buf[n++] = face_walls[i];
  buf[n++] = static_cast<double>(state.size());
  for (double v : state) buf[n++] = v;
  if (!state.empty()) tracker->remove(&cid, 1);
  return n;
}

int FixVoronoiTrack::unpack_exchange(int nlocal, double *buf)
{
  int n = 0;
  face_particles[nlocal] = buf[n++];
  face_walls[nlocal] = buf[n++];
  const int size = static_cast<int>(buf[n++]);
  for (int k = 0; k < NCOLS; k++) array_atom[nlocal][k] = 0.0;
  if (size > 0) {
    if (!tracker->import_cell(static_cast<int64_t>(atom->tag[nlocal]), buf + n, size))
      error->one(FLERR, "Fix voronoi/track: corrupt cell state in exchange of atom {}",
                 atom->tag[nlocal]);
  }
  return n + size;
}

/* ----------------------------------------------------------------------
   restart files: per-atom cell states and global counters
------------------------------------------------------------------------- */

int FixVoronoiTrack::state_size_of(tagint t) const
{
  return static_cast<int>(tracker->export_cell(static_cast<int64_t>(t)).size());
}

int FixVoronoiTrack::pack_restart(int i, double *buf)
{
  const std::vector<double> state = tracker->export_cell(static_cast<int64_t>(atom->tag[i]));
  int n = 1;
  buf[n++] = face_particles[i];
  buf[n++] = face_walls[i];
  buf[n++] = static_cast<double>(state.size());
  for (double v : state) buf[n++] = v;
  buf[0] = n;    // LAMMPS convention: first value = length of this fix's data
  return n;
}

void FixVoronoiTrack::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  face_particles[nlocal] = extra[nlocal][m++];
  face_walls[nlocal] = extra[nlocal][m++];
  const int size = static_cast<int>(extra[nlocal][m++]);
  if (size <= 0) return;
  const double *state = &extra[nlocal][m];
  const int64_t cid = static_cast<int64_t>(atom->tag[nlocal]);
  // restart format 1 (fix data without update thresholds) stored cell states of 4 + 7n values,
  // format 2 stores 5 + 7n; the core's converter recognises the old layout by its size
  const std::vector<double> converted = vorotrack::VolumeTracker::state_from_format2(state, size);
  const bool ok = converted.empty()
      ? tracker->import_cell(cid, state, size)
      : tracker->import_cell(cid, converted.data(), static_cast<int64_t>(converted.size()));
  if (!ok)
    error->one(FLERR, "Fix voronoi/track: corrupt cell state in restart file for atom {}",
               atom->tag[nlocal]);
}

int FixVoronoiTrack::size_restart(int nlocal)
{
  return 1 + PERATOM_EXTRA + state_size_of(atom->tag[nlocal]);
}

int FixVoronoiTrack::maxsize_restart()
{
  return 1 + PERATOM_EXTRA + vorotrack::VolumeTracker::state_size(vorotrack::max_rows);
}

void FixVoronoiTrack::write_restart(FILE *fp)
{
  const auto &c = tracker->counters();
  double loc[15] = {static_cast<double>(c.new_cell),    static_cast<double>(c.contact_change),
                    static_cast<double>(c.threshold),   static_cast<double>(c.unbounded_reference),
                    static_cast<double>(c.every_step),  static_cast<double>(c.approximate),
                    static_cast<double>(c.unbounded),   eps_sum,
                    static_cast<double>(eps_count),     static_cast<double>(untied_evals),
                    static_cast<double>(invalid_evals), check_sum[0],
                    static_cast<double>(check_count[0]), check_sum[1],
                    static_cast<double>(check_count[1])};
  double glob[15];
  MPI_Allreduce(loc, glob, 15, MPI_DOUBLE, MPI_SUM, world);
  double max_loc[3] = {eps_max, check_max[0], check_max[1]}, maxes[3];
  MPI_Allreduce(max_loc, maxes, 3, MPI_DOUBLE, MPI_MAX, world);
  if (comm->me == 0) {
    // format 2: [magic, 2, last step, steps, 11 sums, max |eps_Delta|, then for every bounded
    // cell and for compact cells: check sum, check count, check max] (format 1 ended after
    // max |eps_Delta|)
    double out[22];
    out[0] = RESTART_MAGIC;
    out[1] = RESTART_FORMAT;
    out[2] = static_cast<double>(last_eval_step);
    out[3] = static_cast<double>(steps_evaluated);
    for (int k = 0; k < 11; k++) out[4 + k] = glob[k];
    out[15] = maxes[0];
    for (int k = 0; k < 2; k++) {
      out[16 + 3 * k] = glob[11 + 2 * k];
      out[17 + 3 * k] = glob[12 + 2 * k];
      out[18 + 3 * k] = maxes[1 + k];
    }
    int size = 22 * sizeof(double);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(out, sizeof(double), 22, fp);
  }
}

void FixVoronoiTrack::restart(char *buf)
{
  const auto *in = reinterpret_cast<const double *>(buf);
  if (in[0] != RESTART_MAGIC || (in[1] != 1.0 && in[1] != 2.0))
    error->all(FLERR, "Fix voronoi/track: restart data of fix {} has an unknown format", id);
  const bool format2 = in[1] == 2.0;
  last_eval_step = static_cast<bigint>(in[2]);
  steps_evaluated = static_cast<bigint>(in[3]);
  vorotrack::TrackerCounters c;
  if (comm->me == 0) {
    c.new_cell = static_cast<int64_t>(in[4]);
    c.contact_change = static_cast<int64_t>(in[5]);
    c.threshold = static_cast<int64_t>(in[6]);
    c.unbounded_reference = static_cast<int64_t>(in[7]);
    c.every_step = static_cast<int64_t>(in[8]);
    c.approximate = static_cast<int64_t>(in[9]);
    c.unbounded = static_cast<int64_t>(in[10]);
    eps_sum = in[11];
    eps_count = static_cast<bigint>(in[12]);
    untied_evals = static_cast<bigint>(in[13]);
    invalid_evals = static_cast<bigint>(in[14]);
    if (format2)
      for (int k = 0; k < 2; k++) {
        check_sum[k] = in[16 + 3 * k];
        check_count[k] = static_cast<bigint>(in[17 + 3 * k]);
      }
  }
  if (format2)
    for (int k = 0; k < 2; k++) check_max[k] = in[18 + 3 * k];
  c.steps = static_cast<int64_t>(steps_evaluated);
  tracker->set_counters(c);
  eps_max = in[15];
}
