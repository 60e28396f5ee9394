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
class TrackedCells;
class StepRows;
struct CellOutput;
struct Row;
struct TrackedCellsOptions;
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
  // the core's per-step logic (vorotrack/tracked_particles.hpp): the tracker, the filing of
  // cells, the status and evaluation codes, the outputs, the counters and the global vector
  std::unique_ptr<vorotrack::TrackedCellsOptions> options;
  std::unique_ptr<vorotrack::TrackedCells> cells;
  std::unique_ptr<vorotrack::StepRows> rows;     // this step's rows of every cell
  std::vector<vorotrack::CellOutput> outs;       // this step's outputs, per local atom
  // cutoff mode: one cell's candidates as the core's cutoff_cell_rows takes them, and its
  // scratch (defined in the .cpp)
  struct CutoffSearch;
  std::unique_ptr<CutoffSearch> search;

  // per-step work arrays
  std::vector<int> nbr_first, nbr_index;      // CSR over local+ghost atoms: neighbour indices
  std::vector<int> nbr_fill;
  std::vector<std::pair<int, int>> pairs;     // accepted pairs of the half list
  std::vector<std::vector<Entry>> remote;     // entries received by reverse comm, per atom
  std::vector<int> touched;                   // atoms with remote entries
  std::vector<double> face_area_scratch;

  // bookkeeping
  bigint last_eval_step;
  int image_keys;      // 1 if a neighbour may appear with several periodic images
  int newton_list;     // 1 if the half list stores a local-ghost pair on one proc only
  int warned_incomplete, warned_fixwall_cutoff, warned_coincident, warned_wall_unknown;

  // this step's evaluation
  double amax;                             // largest radius of the group (cutoff mode)
  double group_count;                      // atoms in the group (all ranks); < 0: not counted
  double mean_spacing;                     // cube root of the box volume per atom of the group
  double coincident_distance2;             // neighbours closer than its root coincide
  struct RegionContact {
    double r, del[3];
    int iwall;
  };
  std::vector<RegionContact> region_contacts;    // copied: probing overwrites Region::contact
  int now_incomplete;

  // cached global vector
  bigint vector_step;
  double vector_cache[32];    // >= VoronoiTrackColumns::NUM_GLOBAL (checked in the .cpp)

  // one step's evaluation (evaluate), in its stages
  void evaluate(bool silent);
  // gathering the rows: LAMMPS neighbours, ghosts and walls into the core's StepRows
  void build_rows();
  void group_scales();
  double security_radius(double ai) const;
  int64_t neighbor_key(const double *d, tagint id) const;
  int particle_rows(int i);
  int put_wall_row(int i, const double p[3], const double n[3], int64_t key);
  int region_wall_rows(int i, int &nwall);
  bool region_normal_on_surface(class Region *reg, int iwall, const double *xi, double ai,
                                double n[3]);
  int wallfix_rows(int i, int &nwall);
  void cutoff_candidates(int i);
  // publishing the core's outputs, and the fix's own accounting
  void publish(int i, const vorotrack::CellOutput &o);
  void publish_not_in_group(int i);
  void report_problems();
  void build_entries();
  void remove_departed();
  void reduce_vector();
  void open_gathered(GatheredFile &file, const char *keyword, const char *header);
  void flush_gathered(GatheredFile &file);
  void collect_records();
  void collect_cell_rows();
  void resolve_walls();
  // a cell's record for exchange and restart files (see PERATOM_EXTRA)
  int pack_cell(int64_t cid, double *buf) const;
  int cell_record_size(int64_t cid) const;
  void unpack_certificates(int64_t cid, const double *buf, const char *where);
  void update_maxexchange(int64_t certificate_values);
  void add_time(double seconds);

  // ---- cell pressure (keyword pressure K phi_c; fix_voronoi_track_pressure.cpp) ---------
 public:
  double compute_scalar() override;    // sum of the cells' pressure energies E_i

 private:
  int pressure_flag;              // 1: the cell-pressure term is on
  double pressure_K, pressure_phi_c;
  int reverse_forces;             // 1 while pack/unpack_reverse_comm carry pressure forces
  int pressure_f_pending;         // 1 from a pass's first ghost force until its reverse communication
  int warned_pressure;            // a cell without pressure (open, empty, ...) was warned of
  std::vector<double> pressure_f;         // 3 x ghost atoms: this step's forces on them
  std::vector<double> wall_reaction;      // 3 per wall: this rank's reaction on each wall
  double pressure_energy;                 // this rank's sum of E_i
  double pressure_virial[6];              // this rank's virial of the term
  bigint pressure_now[2];                 // cells with pressure; cells without (not bounded)
  std::vector<double> pressure_global;    // [energy, counts, wall reactions] over all ranks
  bigint pressure_global_step;
  int parse_pressure(int iarg, int narg, char **arg);
  void setup_pressure();
  void compute_pressure(bool want_virial);    // after an evaluation: forces, energy (virial)
  void apply_pressure(int vflag);    // computes and adds this step's forces (and virial)
  template <bool VIRIAL, bool TRACKED>
  void pressure_cell(int i, const double *R, const double *f, const int64_t *key,
                     const int64_t *src, int n, const double *G, const double *G_f, double p,
                     bool equal_radii);
  void region_wall_dn(int i, int w, int sub, double dn[9]);
  int pack_pressure_reverse(int n, int first, double *buf);
  void unpack_pressure_reverse(int n, int *list, double *buf);
  void reduce_pressure();
  double pressure_vector(int n);
  // ---- end of cell pressure ---------------------------------------------------------------
};

}    // namespace LAMMPS_NS

#endif
