/* ----------------------------------------------------------------------
   fix voronoi/track - tracked Voronoi-cell volumes for DEM particles.

   Part of the vorotrack LAMMPS plugin.  This file is a derived work of LAMMPS and is
   licensed under the GNU General Public License version 2 (see LICENSE in this folder).

   The fix is a thin layer over the vorotrack core (../include/vorotrack, BSD-3-Clause):
   it gathers LAMMPS data -- positions, radii, IDs, its neighbour list and ghosts, region
   and wall-fix surfaces -- into the core's StepRows, through the core's row policy
   (vorotrack/particle_rows.hpp) and in neighbors cutoff mode the core's cutoff rows
   (vorotrack::cutoff_cell_rows: the cell search and the tracked-row selection), and calls
   vorotrack::TrackedCells::step (vorotrack/tracked_particles.hpp), which the Python
   vorotrack.TrackedParticles calls too: the tracker (SPEC section 5), untied cells,
   status and evaluation codes, outputs, counters and the global vector.  It computes no
   cell geometry and keeps no per-step logic of its own.  See README.md in this folder.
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
// one table of global entries: the fix's names (fix_voronoi_track_columns.h) are the core's
static_assert(NVECTOR == vorotrack::global_entries, "the global vector is the core's");
static_assert(VoronoiTrackColumns::FIX_TIME == static_cast<int>(vorotrack::GlobalEntry::fix_time) &&
                  VoronoiTrackColumns::UNTIED == static_cast<int>(vorotrack::GlobalEntry::untied) &&
                  VoronoiTrackColumns::SELECTIONS == static_cast<int>(vorotrack::GlobalEntry::selections) &&
                  VoronoiTrackColumns::PRESSURE_ENERGY_SUM ==
                      static_cast<int>(vorotrack::GlobalEntry::pressure_energy_sum),
              "the global vector's order is the core's (vorotrack::GlobalEntry)");
// a cell's record (exchange; restart after its length): face_particles, face_walls,
// state size, state, certificates' size, certificates (cutoff mode; 0 otherwise)
// (restart files before the certificates: the record ends at the state)
constexpr int PERATOM_EXTRA = 4;
constexpr double RESTART_MAGIC = 7305866.0;
constexpr int RESTART_FORMAT = 2;           // 1: 16 values, cell states of 4 + 7n (no threshold)
constexpr int RECORD_FLUSH_EVERY = 1000;    // steps between collective flushes of records
// Probing the normal of a region wall through a particle's centre: probe points at this
// fraction of the radius, far above the rounding of coordinates and far below a wall's
// curvature radius; after this many refinements a curved wall's normal is exact to rounding.
constexpr double WALL_PROBE_DISTANCE = 1e-6;
constexpr int WALL_PROBE_ROUNDS = 3;

// status column (README.md): the codes of fix_voronoi_track_columns.h, which are the core's
using namespace VoronoiTrackColumns::StatusCodes;
static_assert(ST_INCOMPLETE == static_cast<int>(vorotrack::CellState::incomplete) &&
                  ST_INVALID == static_cast<int>(vorotrack::CellState::invalid) &&
                  ST_OVERFLOW == static_cast<int>(vorotrack::CellState::overflow) &&
                  ST_NOT_IN_GROUP == static_cast<int>(vorotrack::CellState::not_in_group),
              "the status codes are the core's (vorotrack::CellState)");

}    // namespace

// cutoff mode: one cell's candidates (from the neighbour list and the reverse-comm
// entries) and walls, as the core's cutoff_cell_rows takes them, and its scratch
struct FixVoronoiTrack::CutoffSearch {
  vorotrack::CutoffScratch scratch;
  std::vector<vorotrack::CutoffCandidate> cands;    // nb.j: the candidate's index
  std::vector<double> radius;                       // the candidates' radii
  std::vector<vorotrack::Wall> walls;               // tangent planes of the walls near the centre
  std::vector<const vorotrack::Wall *> wall_of;     // the same, as the core takes them
  vorotrack::CutoffCellInput input;
};

/* ---------------------------------------------------------------------- */

FixVoronoiTrack::FixVoronoiTrack(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), list(nullptr), pressure_flag(0), pressure_K(0.0), pressure_phi_c(0.0), reverse_forces(0), pressure_f_pending(0),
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
  // the longest cell state: untied cells carry their offsets (f0, G^f0) too; cutoff mode:
  // plus the cell's certificates, whose size changes with its rows (update_maxexchange)
  maxexchange = PERATOM_EXTRA + vorotrack::VolumeTracker::max_state_size;
  if (neighbor_mode == CUTOFF) maxexchange_dynamic = 1;
  setup_pressure();    // keyword pressure: energy, virial, forces' reverse comm, wall entries

  options = std::make_unique<vorotrack::TrackedCellsOptions>();
  vorotrack::TrackedCellsOptions &o = *options;
  o.epsilon = epsilon;
  o.rule = rule_tolerance ? vorotrack::UpdateRule::tolerance : vorotrack::UpdateRule::paper;
  o.tol = rule_tolerance ? tol : 1.0e-5;
  o.mode = exact_mode ? vorotrack::TrackMode::exact : vorotrack::TrackMode::approx;
  o.engine = vorotrack::Engine::automatic;
  o.cutoff_mode = neighbor_mode == CUTOFF;
  o.cutoff = cutoff;
  o.radical = radical != 0;
  o.r0 = r0_value;
  o.open_volume = unbounded_policy == UNB_ZERO ? vorotrack::OpenVolume::zero
      : unbounded_policy == UNB_INF            ? vorotrack::OpenVolume::inf
                                               : vorotrack::OpenVolume::nan;
  o.faces = faces != 0;
  o.check_every = static_cast<int64_t>(check_every);
  o.pressure = false;    // the fix's own force path (fix_voronoi_track_pressure.cpp)
  o.forces_from_volumes = pressure_flag != 0;    // the paper rule's volume guard with them
  cells = std::make_unique<vorotrack::TrackedCells>(o);
  rows = std::make_unique<vorotrack::StepRows>();
  // keyword pressure: each row's candidate (StepRows::source; see pressure_cell)
  rows->with_sources = pressure_flag != 0;

  if (neighbor_mode == CUTOFF) search = std::make_unique<CutoffSearch>();

  last_eval_step = -1;
  image_keys = 0;
  newton_list = 0;
  warned_incomplete = warned_fixwall_cutoff = warned_coincident = warned_wall_unknown = 0;
  amax = mean_spacing = coincident_distance2 = 0.0;
  group_count = -1.0;
  now_incomplete = 0;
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
  group_count = -1.0;    // counted again: the group or the atoms may have changed between runs
  remove_departed();
  // a step already evaluated (a second run, a restart, a rerun snapshot) is evaluated again
  // for the per-atom outputs, but not counted
  evaluate(update->ntimestep == last_eval_step);
  apply_pressure(vflag);
  add_time(MPI_Wtime() - start);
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
    add_time(MPI_Wtime() - start);
    return;
  }
  if (neighbor->ago == 0) remove_departed();
  evaluate(false);
  apply_pressure(vflag);
  if (cells->steps_evaluated() % RECORD_FLUSH_EVERY == 0) {
    flush_gathered(records);
    flush_gathered(cell_rows);
  }
  add_time(MPI_Wtime() - start);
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
  add_time(MPI_Wtime() - start);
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
  cells->keep_only(mine);
}

// the fix's own wall time so far (global entry fix_time: its maximum over ranks)
void FixVoronoiTrack::add_time(double seconds)
{
  cells->add_time(seconds);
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
  if (static_cast<int>(remote.size()) < nall) remote.resize(nall);
  for (int k : touched) remote[k].clear();
  touched.clear();

  double **x = atom->x;
  const double *radius = atom->radius;
  const int *mask = atom->mask;
  const bool contact = neighbor_mode == CONTACT;

  nbr_first.assign(nall + 1, 0);
  int *count = nbr_first.data() + 1;
  pairs.clear();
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
      } else if (!vorotrack::cutoff_rows_rule_neighbor(rsq, cutoff))
        continue;
      count[i]++;
      if (j < nlocal || newton_list) count[j]++;
      pairs.emplace_back(i, j);
    }
  }
  for (int k = 0; k < nall; k++) nbr_first[k + 1] += nbr_first[k];
  nbr_index.resize(nbr_first[nall]);
  nbr_fill.assign(nbr_first.begin(), nbr_first.end() - 1);
  for (const auto &pr : pairs) {
    nbr_index[nbr_fill[pr.first]++] = pr.second;
    if (pr.second < nlocal || newton_list) nbr_index[nbr_fill[pr.second]++] = pr.first;
  }
  if (newton_list) comm->reverse_comm_variable(this);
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
   one evaluation of every cell of the group: gather the rows (LAMMPS data into the core's
   StepRows), then the core's TrackedCells::step (tracker, untied cells, outputs,
   accounting), then the outputs into the per-atom array.  A silent evaluation (of a step
   evaluated before) refreshes the per-atom outputs only.
------------------------------------------------------------------------- */

void FixVoronoiTrack::evaluate(bool silent)
{
  group_scales();
  build_entries();
  build_rows();
  const int nlocal = atom->nlocal;
  outs.resize(nlocal);
  // check N in cutoff mode: the exact cell is the complete one, rebuilt by the cell search
  // from every candidate (so that a candidate the tracked rows miss shows)
  vorotrack::TrackedCells::CheckCell check_cell;
  if (neighbor_mode == CUTOFF)
    check_cell = [&](int64_t c, vorotrack::CellSummary &exact) {
      cutoff_candidates(static_cast<int>(rows->index[static_cast<size_t>(c)]));
      const vorotrack::CellSearchResult res =
          vorotrack::cutoff_search(search->input, *options, search->scratch, false);
      if (res.error != vorotrack::ParticleError::none) return false;
      exact = res.cell;
      return true;
    };
  cells->step(*rows, amax, static_cast<int64_t>(update->ntimestep), silent, outs.data(), check_cell);
  if (neighbor_mode == CUTOFF) update_maxexchange(cells->certificates().max_export_size());
  now_incomplete = 0;
  const int *mask = atom->mask;
  for (int i = 0; i < nlocal; i++) {
    if (mask[i] & groupbit)
      publish(i, outs[i]);
    else
      publish_not_in_group(i);
  }
  if (!silent) {
    collect_records();
    if (!cell_rows.name.empty()) collect_cell_rows();
  }
  report_problems();
  last_eval_step = update->ntimestep;
  vector_step = -1;
}

/* ----------------------------------------------------------------------
   gathering the rows: every local atom of the group puts its cell's rows (particles, then
   walls) into the core's StepRows and files the cell (StepRows::end_cell: tracked, in
   untied form with an untied row, invalid, or over the capacity).  Contact mode: a row per
   contact and per wall contact.  Cutoff mode: the core's cutoff_cell_rows over the
   candidates (the cell search, or the reference's rows while they hold the cell).
------------------------------------------------------------------------- */

void FixVoronoiTrack::build_rows()
{
  for (Region *r : regions) r->prematch();
  rows->clear();
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const double *radius = atom->radius;
  const tagint *tag = atom->tag;
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    if (neighbor_mode == CUTOFF) {
      cutoff_candidates(i);
      vorotrack::cutoff_cell_rows(search->input, *options, &cells->certificates(), search->scratch, *rows);
      continue;
    }
    int flags = particle_rows(i);
    int nwall = 0;
    flags |= region_wall_rows(i, nwall);
    flags |= wallfix_rows(i, nwall);
    rows->end_cell(static_cast<int64_t>(tag[i]), i, radius[i], cells->r0_of(radius[i]), nwall, flags);
  }
}

// Over all ranks: the largest radius of the group (cutoff mode: the security radius of
// radical rows; the radii may change at any step), and the coincidence distance of
// ParticleCells, coincident_tolerance times the system's mean spacing (the cube root of
// the box volume, which may change at any step, per atom of the group; not the radii,
// which may be huge).  The group's atom count changes only where atoms migrate, enter or
// leave (reneighbouring steps, and a new run's setup): it is reduced there only.
void FixVoronoiTrack::group_scales()
{
  if (group_count < 0 || neighbor->ago == 0) {
    double local = 0.0;
    for (int i = 0; i < atom->nlocal; i++)
      if (atom->mask[i] & groupbit) local += 1.0;
    MPI_Allreduce(&local, &group_count, 1, MPI_DOUBLE, MPI_SUM, world);
  }
  if (neighbor_mode == CUTOFF) {
    double local = 0.0;
    for (int i = 0; i < atom->nlocal; i++)
      if (atom->mask[i] & groupbit) local = std::max(local, atom->radius[i]);
    MPI_Allreduce(&local, &amax, 1, MPI_DOUBLE, MPI_MAX, world);
  }
  mean_spacing = std::cbrt(domain->xprd * domain->yprd * domain->zprd / std::max(group_count, 1.0));
  const double near = vorotrack::coincident_tolerance * mean_spacing;
  coincident_distance2 = near * near;
}

// cutoff mode: a neighbour beyond the cutoff has its plane at least this far from the
// centre (the row policy's security bound), so a cell within this radius is complete
double FixVoronoiTrack::security_radius(double ai) const
{
  return vorotrack::security_radius(*options, ai, amax);
}

// the tracker's key of a neighbour (the row policy's scheme): its ID, plus the code of its
// periodic image relative to the minimum image when one atom can appear with several images
int64_t FixVoronoiTrack::neighbor_key(const double *d, tagint id) const
{
  // every key is the plain ID when no atom can appear with two images (the common case)
  if (!image_keys && id >= 0 && static_cast<int64_t>(id) < (int64_t(1) << 32))
    return static_cast<int64_t>(id);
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
  // the candidates are numbered as in cutoff_candidates (the list's, then the entries from
  // other ranks): the row's source (StepRows::source, keyword pressure)
  int64_t cand = 0;
  auto add = [&](const double *d, double aj, tagint tj) {
    vorotrack::Row row{{0.0, 0.0, 0.0}, 0.0, true};    // stays zero for a coincident neighbour
    const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (vorotrack::neighbor_row(d, ai, aj, radical != 0, row) == vorotrack::RowStatus::coincident ||
        dd <= coincident_distance2)
      flags |= vorotrack::rows_coincident;
    if (!row.tied) flags |= vorotrack::rows_untied;
    rows->put_row(row, neighbor_key(d, tj), cand++);
  };
  for (int k = nbr_first[i]; k < nbr_first[i + 1]; k++) {
    const int j = nbr_index[k];
    const double d[3] = {x[j][0] - xi[0], x[j][1] - xi[1], x[j][2] - xi[2]};
    add(d, radius[j], tag[j]);
  }
  for (const Entry &e : remote[i]) add(e.d, e.radius, e.tag);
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
  rows->put_row(row, key);
  return row.tied ? 0 : vorotrack::rows_untied;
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
      flags |= vorotrack::rows_wall_unknown;
      if (neighbor_mode == CONTACT) rows->put_row(vorotrack::Row{{0.0, 0.0, 0.0}, 0.0, true}, key);
    }
    nwall++;
  }
  return flags;
}

/* ----------------------------------------------------------------------
   cutoff mode: the candidates of atom i's cell (every neighbour closer than D from the
   list and the reverse-comm entries, with its key; the walls within the security radius,
   as tangent planes) into search->input, as the core's cutoff_cell_rows takes them (D
   only sets how far LAMMPS provides neighbours and ghosts)
------------------------------------------------------------------------- */

void FixVoronoiTrack::cutoff_candidates(int i)
{
  CutoffSearch &s = *search;
  double **x = atom->x;
  const double *radius = atom->radius;
  const tagint *tag = atom->tag;
  const double xi[3] = {x[i][0], x[i][1], x[i][2]};
  s.cands.clear();
  s.radius.clear();
  auto add = [&](const double *d, double aj, tagint tj) {
    vorotrack::Neighbor nb;
    nb.j = static_cast<int64_t>(s.cands.size());
    nb.image[0] = nb.image[1] = nb.image[2] = 0;
    for (int l = 0; l < 3; l++) nb.d[l] = d[l];
    nb.dist2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    nb.a_j = aj;
    s.cands.push_back({nb, neighbor_key(d, tj)});
    s.radius.push_back(aj);
  };
  for (int k = nbr_first[i]; k < nbr_first[i + 1]; k++) {
    const int j = nbr_index[k];
    const double d[3] = {x[j][0] - xi[0], x[j][1] - xi[1], x[j][2] - xi[2]};
    add(d, radius[j], tag[j]);
  }
  for (const Entry &e : remote[i]) add(e.d, e.radius, e.tag);
  s.walls.clear();
  int nwall = 0;
  const int flags = region_wall_rows(i, nwall) | wallfix_rows(i, nwall);
  s.wall_of.clear();
  for (const vorotrack::Wall &w : s.walls) s.wall_of.push_back(&w);
  vorotrack::CutoffCellInput &c = s.input;
  c.x = x[i];
  c.a = radius[i];
  c.id = static_cast<int64_t>(tag[i]);
  c.where = i;
  c.a_max = amax;
  c.spacing = mean_spacing;
  c.cands = &s.cands;
  c.radius = s.radius.data();
  c.walls = &s.wall_of;
  c.wall_unknown = (flags & vorotrack::rows_wall_unknown) != 0;
}

/* ----------------------------------------------------------------------
   publishing: the core's outputs of atom i's cell into the per-atom array
------------------------------------------------------------------------- */

void FixVoronoiTrack::publish(int i, const vorotrack::CellOutput &o)
{
  using namespace VoronoiTrackColumns;
  double *out = array_atom[i];
  out[VOLUME] = o.volume;
  out[STATUS] = o.status;
  out[ROWS] = o.rows;
  out[SOLID_FRACTION] = o.solid_fraction;
  out[FACE_AREA_PARTICLES] = o.face_area_particles;
  out[FACE_AREA_WALLS] = o.face_area_walls;
  out[EVALUATION] = o.evaluation;
  out[VERTEX_RADIUS] = o.vertex_radius;
  out[WALL_ROWS] = o.wall_rows;
  out[THRESHOLD] = o.threshold;
  if (o.status == ST_INCOMPLETE) now_incomplete++;
}

void FixVoronoiTrack::publish_not_in_group(int i)
{
  using namespace VoronoiTrackColumns;
  double *out = array_atom[i];
  for (int k = 0; k < NUM_PER_ATOM; k++) out[k] = 0.0;
  out[STATUS] = ST_NOT_IN_GROUP;
  out[EVALUATION] = vorotrack::evaluation_not_computed;
}

// the threshold-update records of this step (file records)
void FixVoronoiTrack::collect_records()
{
  if (records.name.empty()) return;
  for (const auto &rec : cells->records())
    records.buffer.insert(records.buffer.end(),
                          {static_cast<double>(rec.step), static_cast<double>(rec.cell_id), rec.V0,
                           rec.V_exact, rec.V_approx});
}

// every rank learns of a problem anywhere: too many rows stops the run (error->all),
// incomplete and invalid cells are warned about once
void FixVoronoiTrack::report_problems()
{
  int flags[4] = {static_cast<int>(rows->n_overflow), now_incomplete,
                  static_cast<int>(rows->n_coincident), static_cast<int>(rows->n_wall_unknown)};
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
    tagint first = rows->first_coincident >= 0 ? static_cast<tagint>(rows->first_coincident) : MAXTAGINT;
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
   global vector, summed over ranks once per step
------------------------------------------------------------------------- */

void FixVoronoiTrack::reduce_vector()
{
  static_assert(sizeof(vector_cache) / sizeof(vector_cache[0]) >= NVECTOR,
                "vector_cache holds the global vector");
  double sums[vorotrack::sum_entries], maxes[vorotrack::max_entries];
  cells->local_sums(sums, maxes);
  MPI_Allreduce(MPI_IN_PLACE, sums, vorotrack::sum_entries, MPI_DOUBLE, MPI_SUM, world);
  MPI_Allreduce(MPI_IN_PLACE, maxes, vorotrack::max_entries, MPI_DOUBLE, MPI_MAX, world);
  vorotrack::global_vector(sums, maxes, cells->steps_evaluated(), vector_cache);
  vector_step = update->ntimestep;
}

double FixVoronoiTrack::compute_vector(int n)
{
  // keyword pressure's entries (and the wall reactions after the table); the entries after
  // them (candidate_faces) are the core's
  using namespace VoronoiTrackColumns;
  if (n == PRESSURE_ENERGY_SUM || n == PRESSURE_CELLS || n == NO_PRESSURE_CELLS || n >= NUM_GLOBAL)
    return pressure_vector(n);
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
  const vorotrack::StepRows &r = *rows;
  for (int64_t c = 0; c < r.tracked(); c++) {
    const int64_t first = r.offsets[c];
    add_cell(static_cast<int>(r.index[c]), r.R.data() + 3 * first, r.untied[c] ? r.f.data() + first : nullptr,
             r.key.data() + first, static_cast<int>(r.offsets[c + 1] - first));
  }
  for (int64_t u = 0; u < r.direct(); u++) {
    const int64_t first = r.direct_first[u];
    add_cell(static_cast<int>(r.direct_index[u]), r.direct_R.data() + 3 * first, r.direct_f.data() + first,
             r.direct_key.data() + first, static_cast<int>(r.direct_first[u + 1] - first));
  }
}

/* ----------------------------------------------------------------------
   per-atom arrays
------------------------------------------------------------------------- */

double FixVoronoiTrack::memory_usage()
{
  double bytes = static_cast<double>(atom->nmax) * NCOLS * sizeof(double);
  for (const auto &e : remote) bytes += e.capacity() * sizeof(Entry);
  bytes += static_cast<double>(nbr_index.capacity() + nbr_first.capacity()) * sizeof(int);
  bytes += static_cast<double>(rows->R.capacity() + rows->f.capacity()) * sizeof(double);
  bytes += static_cast<double>(rows->key.capacity()) * sizeof(int64_t);
  bytes += static_cast<double>(outs.capacity()) * sizeof(vorotrack::CellOutput);
  return bytes;
}

void FixVoronoiTrack::grow_arrays(int nmax)
{
  memory->grow(array_atom, nmax, NCOLS, "voronoi/track:array_atom");
}

void FixVoronoiTrack::copy_arrays(int i, int j, int /*delflag*/)
{
  for (int k = 0; k < NCOLS; k++) array_atom[j][k] = array_atom[i][k];
}

void FixVoronoiTrack::set_arrays(int i)
{
  publish_not_in_group(i);
}

/* ----------------------------------------------------------------------
   migration: the cell's tracker state (format 4: untied cells with their offsets), face
   areas and (cutoff mode) certificates travel with the atom, so that it keeps its
   selection of rows on any rank
------------------------------------------------------------------------- */

// Comm::exchange reads maxexchange (the fixes' sum) before every exchange when a fix has
// maxexchange_dynamic set: it must cover the longest record a rank may pack
void FixVoronoiTrack::update_maxexchange(int64_t certificate_values)
{
  const int need = PERATOM_EXTRA + vorotrack::VolumeTracker::max_state_size +
      static_cast<int>(certificate_values);
  if (need > maxexchange) maxexchange = need;
}

int FixVoronoiTrack::pack_cell(int64_t cid, double *buf) const
{
  const std::vector<double> state = cells->tracker().export_cell(cid);
  const std::vector<double> certs = cells->certificates().export_cell(cid);
  const vorotrack::TrackedCells::FaceAreas fa = cells->face_areas(cid);
  int n = 0;
  buf[n++] = fa.particles;
  buf[n++] = fa.walls;
  buf[n++] = static_cast<double>(state.size());
  for (double v : state) buf[n++] = v;
  buf[n++] = static_cast<double>(certs.size());
  for (double v : certs) buf[n++] = v;
  return n;
}

int FixVoronoiTrack::cell_record_size(int64_t cid) const
{
  return PERATOM_EXTRA + static_cast<int>(cells->tracker().export_cell(cid).size()) +
      static_cast<int>(cells->certificates().export_size(cid));
}

// the certificates of a record at buf (size values and then the values), for atom cid
void FixVoronoiTrack::unpack_certificates(int64_t cid, const double *buf, const char *where)
{
  const int size = static_cast<int>(buf[0]);
  std::string why;
  if (size < 0 || !cells->certificates().import_cell(cid, buf + 1, size, &why))
    error->one(FLERR, "Fix voronoi/track: corrupt cell certificates in {} of atom {}: {}", where,
               cid, why);
  if (size > 0) update_maxexchange(size);
}

int FixVoronoiTrack::pack_exchange(int i, double *buf)
{
  const int64_t cid = static_cast<int64_t>(atom->tag[i]);
  const int n = pack_cell(cid, buf);
  cells->forget(&cid, 1);
  return n;
}

int FixVoronoiTrack::unpack_exchange(int nlocal, double *buf)
{
  const int64_t cid = static_cast<int64_t>(atom->tag[nlocal]);
  int n = 0;
  vorotrack::TrackedCells::FaceAreas fa;
  fa.particles = buf[n++];
  fa.walls = buf[n++];
  cells->set_face_areas(cid, fa);
  const int size = static_cast<int>(buf[n++]);
  for (int k = 0; k < NCOLS; k++) array_atom[nlocal][k] = 0.0;
  if (size > 0 && !cells->tracker().import_cell(cid, buf + n, size))
    error->one(FLERR, "Fix voronoi/track: corrupt cell state in exchange of atom {}",
               atom->tag[nlocal]);
  n += size;
  unpack_certificates(cid, buf + n, "exchange");
  return n + 1 + static_cast<int>(buf[n]);
}

/* ----------------------------------------------------------------------
   restart files: per-atom cell records (as in exchange, after their length) and global
   counters; a record of a file before the certificates ends at the state, and its cell
   is selected afresh at its next step
------------------------------------------------------------------------- */

int FixVoronoiTrack::pack_restart(int i, double *buf)
{
  const int n = 1 + pack_cell(static_cast<int64_t>(atom->tag[i]), buf + 1);
  buf[0] = n;    // LAMMPS convention: first value = length of this fix's data
  return n;
}

void FixVoronoiTrack::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  const int length = static_cast<int>(extra[nlocal][m]);
  const int end = m + length;
  m++;
  const int64_t cid = static_cast<int64_t>(atom->tag[nlocal]);
  vorotrack::TrackedCells::FaceAreas fa;
  fa.particles = extra[nlocal][m++];
  fa.walls = extra[nlocal][m++];
  cells->set_face_areas(cid, fa);
  const int size = static_cast<int>(extra[nlocal][m++]);
  if (size > 0) {
    const double *state = &extra[nlocal][m];
    // restart format 1 (fix data without update thresholds) stored cell states of 4 + 7n
    // values, format 2 stores 5 + 7n (tied) or 5 + 9n (untied); the core's converter
    // recognises the old layout by its size
    const std::vector<double> converted = vorotrack::VolumeTracker::state_from_format2(state, size);
    vorotrack::VolumeTracker &tracker = cells->tracker();
    const bool ok = converted.empty()
        ? tracker.import_cell(cid, state, size)
        : tracker.import_cell(cid, converted.data(), static_cast<int64_t>(converted.size()));
    if (!ok)
      error->one(FLERR, "Fix voronoi/track: corrupt cell state in restart file for atom {}",
                 atom->tag[nlocal]);
  }
  m += std::max(size, 0);
  if (m < end) unpack_certificates(cid, &extra[nlocal][m], "the restart file");
}

int FixVoronoiTrack::size_restart(int nlocal)
{
  return 1 + cell_record_size(static_cast<int64_t>(atom->tag[nlocal]));
}

int FixVoronoiTrack::maxsize_restart()
{
  return 1 + PERATOM_EXTRA + vorotrack::VolumeTracker::max_state_size +
      static_cast<int>(cells->certificates().max_export_size());
}

void FixVoronoiTrack::write_restart(FILE *fp)
{
  const auto &c = cells->tracker().counters();
  const vorotrack::TrackedCells::Accounting &acc = cells->accounting();
  double loc[15] = {static_cast<double>(c.new_cell),    static_cast<double>(c.contact_change),
                    static_cast<double>(c.threshold),   static_cast<double>(c.unbounded_reference),
                    static_cast<double>(c.every_step),  static_cast<double>(c.approximate),
                    static_cast<double>(c.unbounded),   acc.eps_sum,
                    static_cast<double>(acc.eps_count), static_cast<double>(acc.untied_evals),
                    static_cast<double>(acc.invalid_evals), acc.check_sum[0],
                    static_cast<double>(acc.check_count[0]), acc.check_sum[1],
                    static_cast<double>(acc.check_count[1])};
  double glob[15];
  MPI_Allreduce(loc, glob, 15, MPI_DOUBLE, MPI_SUM, world);
  double max_loc[3] = {acc.eps_max, acc.check_max[0], acc.check_max[1]}, maxes[3];
  MPI_Allreduce(max_loc, maxes, 3, MPI_DOUBLE, MPI_MAX, world);
  if (comm->me == 0) {
    // format 2: [magic, 2, last step, steps, 11 sums, max |eps_Delta|, then for every bounded
    // cell and for compact cells: check sum, check count, check max] (format 1 ended after
    // max |eps_Delta|)
    double out[22];
    out[0] = RESTART_MAGIC;
    out[1] = RESTART_FORMAT;
    out[2] = static_cast<double>(last_eval_step);
    out[3] = static_cast<double>(cells->steps_evaluated());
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
  const int64_t steps = static_cast<int64_t>(in[3]);
  // the sums go to rank 0 (the global vector sums over ranks), the maxima to every rank
  vorotrack::TrackerCounters c;
  vorotrack::TrackedCells::Accounting acc;
  if (comm->me == 0) {
    c.new_cell = static_cast<int64_t>(in[4]);
    c.contact_change = static_cast<int64_t>(in[5]);
    c.threshold = static_cast<int64_t>(in[6]);
    c.unbounded_reference = static_cast<int64_t>(in[7]);
    c.every_step = static_cast<int64_t>(in[8]);
    c.approximate = static_cast<int64_t>(in[9]);
    c.unbounded = static_cast<int64_t>(in[10]);
    acc.eps_sum = in[11];
    acc.eps_count = static_cast<int64_t>(in[12]);
    acc.untied_evals = static_cast<int64_t>(in[13]);
    acc.invalid_evals = static_cast<int64_t>(in[14]);
    if (format2)
      for (int k = 0; k < 2; k++) {
        acc.check_sum[k] = in[16 + 3 * k];
        acc.check_count[k] = static_cast<int64_t>(in[17 + 3 * k]);
      }
  }
  if (format2)
    for (int k = 0; k < 2; k++) acc.check_max[k] = in[18 + 3 * k];
  acc.eps_max = in[15];
  c.steps = steps;
  cells->tracker().set_counters(c);
  cells->set_accounting(acc, static_cast<int64_t>(last_eval_step), steps);
}
