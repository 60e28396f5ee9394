/* -*- c++ -*- ----------------------------------------------------------
   fix voronoi/track - tracked Voronoi-cell volumes for DEM particles.

   Part of the vorotrack LAMMPS plugin.  This file is a derived work of LAMMPS and is
   licensed under the GNU General Public License version 2 (see LICENSE in this folder).
   The vorotrack core it calls (../include/vorotrack, BSD-3-Clause) provides all geometry.
------------------------------------------------------------------------- */

#ifndef LMP_FIX_VORONOI_TRACK_H
#define LMP_FIX_VORONOI_TRACK_H

#include "fix.h"

#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace vorotrack {
class VolumeTracker;
struct Row;
struct CellSearchResult;
struct CellOutputs;
}

namespace LAMMPS_NS {

class FixVoronoiTrack : public Fix {
 public:
  FixVoronoiTrack(class LAMMPS *, int, char **);
  ~FixVoronoiTrack() override;
  int setmask() override;
  void init() override;
  void init_list(int, class NeighList *) override;
  void setup(int) override;
  void post_force(int) override;
  void min_setup(int) override;
  void min_post_force(int) override;
  void post_run() override;
  double compute_vector(int) override;
  double memory_usage() override;

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;
  void write_restart(FILE *) override;
  void restart(char *) override;

  int pack_reverse_comm_size(int, int) override;
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;

  // one neighbour entry of a cell: displacement to the neighbour, its radius and tag
  struct Entry {
    double d[3];
    double radius;
    tagint tag;
  };

 private:
  enum NeighborMode { CONTACT = 0, CUTOFF = 1 };
  enum UnboundedPolicy { UNB_ZERO = 0, UNB_INF = 1, UNB_NAN = 2 };

  // settings
  double epsilon;
  int epsilon_given;  // 1 if the epsilon keyword was given
  int rule_tolerance; // 0: the paper's rule (E34); 1: rule tolerance TOL
  double tol;         // rule tolerance: the volume tolerance
  bigint check_every; // > 0: measure |eps_V| against exact volumes every check_every steps
  double r0_value;    // > 0: fixed length scale; <= 0: the atom radius
  int exact_mode;
  int neighbor_mode;
  double cutoff;      // neighbors cutoff D
  int radical;        // 1: radical (power) planes, 0: bisectors
  int unbounded_policy;
  int faces;          // 1: face areas at exact updates
  std::vector<std::string> region_ids, wallfix_ids;
  std::vector<class Region *> regions;
  std::vector<class Fix *> wallfixes;
  // a text file written on rank 0; columns: 'i' an integer, 'g' a double to full precision
  struct GatheredFile {
    explicit GatheredFile(const char *kinds) : columns(kinds) {}
    std::string columns;
    std::string name;    // empty: not written
    FILE *fp = nullptr;
    std::vector<double> buffer;
  };
  GatheredFile records{"iiggg"};          // step, id, V0, V_exact, V_approx
  GatheredFile cell_rows{"iiiggggig"};    // step, id, key, r (3), f, tied, face area

  class NeighList *list;
  std::unique_ptr<vorotrack::VolumeTracker> tracker;
  // cutoff mode: one cell's candidates and the core's cell search (defined in the .cpp)
  struct CutoffSearch;
  std::unique_ptr<CutoffSearch> search;

  // per-atom persistent data (moves with atoms, goes into restart files)
  double *face_particles, *face_walls;    // at the last exact update

  // per-step work arrays
  std::vector<int> nbr_first, nbr_index;      // CSR over local+ghost atoms: neighbour indices
  std::vector<int> nbr_fill;
  std::vector<std::pair<int, int>> pairs, far_pairs;    // accepted pairs of the half list
  // near candidates (cutoff mode: closer than sqrt(near_distance2)) come first: atom k's
  // CSR entries nbr_first[k] .. nbr_near_end[k] - 1 and remote[k][0 .. remote_near[k] - 1]
  std::vector<int> near_count, nbr_near_end, remote_near;
  double near_distance2;
  std::vector<std::vector<Entry>> remote;     // entries received by reverse comm, per atom
  std::vector<int> touched;                   // atoms with remote entries
  std::vector<double> rows_R, rows_f;
  std::vector<int64_t> rows_key, offsets, cell_ids;
  std::vector<double> cell_r0, out_volume, out_vradius, out_face_area, out_threshold;
  std::vector<int32_t> out_eval;
  std::vector<int> cell_atom, cell_walls;
  // cells the fix evaluates exactly itself, outside the tracker: cells with an untied row,
  // and every cell of cutoff mode exact (the core's cell search computes it)
  std::vector<int> direct_atoms, direct_first, direct_walls, direct_eval;
  std::vector<double> direct_R, direct_f, direct_area, direct_volume, direct_vradius;
  std::vector<int64_t> direct_key;
  std::vector<double> face_area_scratch;

  // bookkeeping
  bigint last_eval_step;
  int image_keys;      // 1 if a neighbour may appear with several periodic images
  int newton_list;     // 1 if the half list stores a local-ghost pair on one proc only
  int warned_incomplete, warned_fixwall_cutoff, warned_coincident, warned_wall_unknown;

  // this step's evaluation
  double amax;                             // largest radius of the group (radical rows)
  double mean_spacing;                     // cube root of the box volume per atom of the group
  double coincident_distance2;             // neighbours closer than its root coincide
  std::vector<int64_t> leaving_ids;        // cells taken out of the tracker (untied, invalid)
  struct RegionContact {
    double r, del[3];
    int iwall;
  };
  std::vector<RegionContact> region_contacts;    // copied: probing overwrites Region::contact
  int now_overflow, now_coincident, now_wall_unknown;
  tagint coincident_tag;                   // smallest ID of a cell with a coincident neighbour

  // global counters (besides the tracker's own), local to this rank
  double eps_sum, eps_max;
  bigint eps_count;
  bigint untied_evals, invalid_evals, steps_evaluated;
  bigint candidate_selections;             // cutoff mode approx: rows chosen by the cell search
  double fix_time;                         // wall time spent in the fix so far (this rank)
  int now_cells, now_unbounded, now_incomplete;
  // |eps_V| at check steps (check N): [0] every bounded cell, [1] compact cells only (at most
  // check_compact_volumes particle volumes)
  double check_sum[2], check_max[2];
  bigint check_count[2];

  // cached global vector
  bigint vector_step;
  double vector_cache[32];    // >= VoronoiTrackColumns::NUM_GLOBAL (checked in the .cpp)

  // one step's evaluation (evaluate), in its stages
  void evaluate(bool silent);
  // building rows
  void build_rows();
  void group_scales();
  double security_radius(double ai) const;
  void put_row(const vorotrack::Row &row, int64_t key, int cand);    // cand: see rows_cand
  int64_t neighbor_key(const double *d, tagint id) const;
  int particle_rows(int i);
  int put_wall_row(int i, const double p[3], const double n[3], int64_t key);
  int region_wall_rows(int i, int &nwall);
  bool region_normal_on_surface(class Region *reg, int iwall, const double *xi, double ai,
                                double n[3]);
  int wallfix_rows(int i, int &nwall);
  void file_cell(int i, size_t start, int nwall, int flags);
  void cutoff_cell(int i);
  int gather_candidates(int i);
  vorotrack::CellSearchResult run_search(int i, bool want_areas);
  int64_t search_row_key(int i, int k) const;
  template <class F>
  void for_each_candidate(int i, F &&f,
                          double reach2 = std::numeric_limits<double>::infinity()) const;
  tagint candidate_tag(int i, int64_t j) const;
  void add_direct(int i, int nwall, double V, double vr, int ev);
  bool tracked_rows(int i);
  void select_rows(int i, const vorotrack::CellSearchResult &res);
  void file_direct(int i, const vorotrack::CellSearchResult &res, int ev);
  double row_motion_bound(double ai, double threshold) const;
  // stepping the tracker
  void step_tracker();
  // publishing the per-atom outputs
  void publish_tracked(bool silent);
  void publish_direct(bool silent);
  void store_face_areas(int i, const int64_t *keys, const double *areas, int n, bool has_faces);
  void publish(int i, double V, int ev, double vr, int n, int nwall, bool exact_now, double thr,
               bool silent);
  bool complete(double ai, double vr, bool exact_now, double thr) const;
  void publish_not_in_group(int i);
  void publish_unevaluated(int i, int status, int n, int nwall);
  // accounting
  void account();
  void report_problems();
  void check_volumes();
  void build_entries();
  void remove_departed();
  void reduce_vector();
  void open_gathered(GatheredFile &file, const char *keyword, const char *header);
  void flush_gathered(GatheredFile &file);
  void collect_cell_rows();
  void resolve_walls();
  int state_size_of(tagint) const;

  // ---- cell pressure (keyword pressure K phi_c; fix_voronoi_track_pressure.cpp) ---------
 public:
  double compute_scalar() override;    // sum of the cells' pressure energies E_i

 private:
  int pressure_flag;              // 1: the cell-pressure term is on
  double pressure_K, pressure_phi_c;
  int reverse_forces;             // 1 while pack/unpack_reverse_comm carry pressure forces
  int warned_pressure;            // a cell without pressure (open, empty, ...) was warned of
  std::vector<double> pressure_f;         // 3 x (local + ghost): this step's forces
  std::vector<double> wall_reaction;      // 3 per wall: this rank's reaction on each wall
  double pressure_energy;                 // this rank's sum of E_i
  double pressure_virial[6];              // this rank's virial of the term
  bigint pressure_now[2];                 // cells with pressure; cells without (not bounded)
  std::vector<double> pressure_global;    // [energy, counts, wall reactions] over all ranks
  bigint pressure_global_step;
  // The candidate each row was built from, parallel to rows_key and direct_key (filled while
  // the rows are built): an atom index j < nlocal + nghost (a neighbour-list entry),
  // nlocal + nghost + k (the cell's k-th received entry, remote[i][k]), or NO_CANDIDATE (a
  // wall).  The forces of a row go to its candidate without searching for it.
  static constexpr int NO_CANDIDATE = -1;
  std::vector<int> rows_cand, direct_cand;
  // keyword pressure: dV/dR at fixed f and dV/df at fixed R of the direct cells, parallel
  // to direct_R and direct_f, from the cell's own evaluation (empty without the keyword)
  std::vector<double> direct_GR, direct_Gf;
  int parse_pressure(int iarg, int narg, char **arg);
  void setup_pressure();
  void compute_pressure(bool want_virial);    // after an evaluation: forces, energy (virial)
  void apply_pressure(int vflag);         // computes and adds this step's forces (and virial)
  void direct_gradients(size_t first, vorotrack::CellOutputs &co);
  void search_gradients(const vorotrack::CellOutputs &so, int n, vorotrack::CellOutputs &co);
  template <bool VIRIAL, bool TRACKED>
  void pressure_cell(int i, const double *R, const double *f, const int64_t *key, const int *cand,
                     int n, const double *G, const double *G_f, double p, bool equal_radii);
  void region_wall_dn(int i, int w, int sub, double dn[9]);
  int pack_pressure_reverse(int n, int first, double *buf);
  void unpack_pressure_reverse(int n, int *list, double *buf);
  void reduce_pressure();
  double pressure_vector(int n);
  // ---- end of cell pressure ---------------------------------------------------------------
};

}    // namespace LAMMPS_NS

#endif
