/* -*- c++ -*- ----------------------------------------------------------
   fix voronoi/track - the names of its outputs.

   Part of the vorotrack LAMMPS plugin.  This file is a derived work of LAMMPS and is
   licensed under the GNU General Public License version 2 (see LICENSE in this folder).

   One table for the per-atom array and one for the global vector: LAMMPS index (1-based,
   f_ID[k]), name, one-line meaning.  The fix writes every output through these names;
   README.md's tables and the Python names (vorotrack_lammps.PER_ATOM_COLUMNS,
   vorotrack_lammps.GLOBAL_VECTOR) are tested against these tables, which must keep the
   one-entry-per-line layout below.
------------------------------------------------------------------------- */

#ifndef LMP_FIX_VORONOI_TRACK_COLUMNS_H
#define LMP_FIX_VORONOI_TRACK_COLUMNS_H

namespace LAMMPS_NS {
namespace VoronoiTrackColumns {

struct Column {
  int index;    // 1-based, as in f_ID[index]
  const char *name;
  const char *meaning;
};

// per-atom array: 0-based positions of the columns in array_atom
enum PerAtom : int {
  VOLUME,
  STATUS,
  ROWS,
  SOLID_FRACTION,
  FACE_AREA_PARTICLES,
  FACE_AREA_WALLS,
  EVALUATION,
  VERTEX_RADIUS,
  WALL_ROWS,
  THRESHOLD,
  PRESSURE,
  PRESSURE_ENERGY,
  NUM_PER_ATOM
};

inline constexpr Column PER_ATOM_COLUMNS[NUM_PER_ATOM] = {
    {1, "volume", "volume of the cell at this step"},
    {2, "status", "status code of the cell (bounded, open, empty, ...)"},
    {3, "rows", "number of rows (particles + walls)"},
    {4, "solid_fraction", "local solid fraction (4/3) pi a^3 / V"},
    {5, "face_area_particles", "face area shared with particles, at the last exact update"},
    {6, "face_area_walls", "face area on walls, at the last exact update"},
    {7, "evaluation", "how the cell was evaluated at this step (approximate or exact, and why)"},
    {8, "vertex_radius", "largest vertex distance of the cell at its last exact update"},
    {9, "wall_rows", "number of wall rows"},
    {10, "threshold", "the cell's update threshold after this step"},
    {11, "pressure", "cell pressure p = K (phi - phi_c) at this step (keyword pressure; else 0)"},
    {12, "pressure_energy", "cell-pressure energy E of the cell at this step (keyword pressure)"},
};

// the status column's codes (README.md)
namespace StatusCodes {
enum : int {
  ST_NOT_IN_GROUP = -1,
  ST_BOUNDED = 0,
  ST_UNBOUNDED = 1,
  ST_EMPTY = 2,
  ST_TOO_MANY_ROWS = 3,
  ST_INVALID = 4,
  ST_INCOMPLETE = 5,
  ST_UNDERFLOW = 6,  // bounded, its volume below the normal doubles (0 or subnormal)
  ST_OVERFLOW = 7,   // bounded, its volume beyond the largest double (inf)
};
}    // namespace StatusCodes

// global vector: 0-based positions
enum Global : int {
  EXACT_UPDATES,
  NEW_CELL,
  CONTACT_CHANGE,
  THRESHOLD_UPDATES,
  OPEN_REFERENCE,
  MODE_EXACT,
  APPROXIMATE,
  OPEN_CELLS,
  OPEN_CELL_STEPS,
  EPS_DELTA_MAX,
  EPS_DELTA_MEAN,
  INCOMPLETE_CELLS,
  INVALID_CELL_STEPS,
  UNTIED,
  CELLS,
  STEPS,
  CHECK_MAX_EPS_V,
  CHECK_MEAN_EPS_V,
  CHECK_CELL_STEPS,
  CHECK_COMPACT_MAX_EPS_V,
  CHECK_COMPACT_MEAN_EPS_V,
  CHECK_COMPACT_CELL_STEPS,
  COINCIDENT_CELLS,
  SELECTIONS,
  FIX_TIME,
  PRESSURE_ENERGY_SUM,
  PRESSURE_CELLS,
  NO_PRESSURE_CELLS,
  CANDIDATE_FACES,
  NUM_GLOBAL
};

inline constexpr Column GLOBAL_VECTOR[NUM_GLOBAL] = {
    {1, "exact_updates", "exact updates so far, all causes"},
    {2, "new_cell", "exact updates so far: new cell"},
    {3, "contact_change", "exact updates so far: contact change"},
    {4, "threshold_updates", "exact updates so far: threshold"},
    {5, "open_reference", "exact updates so far: the reference cell was open"},
    {6, "mode_exact", "exact updates so far: mode exact"},
    {7, "approximate", "approximate evaluations so far"},
    {8, "open_cells", "open (unbounded) cells at this step"},
    {9, "open_cell_steps", "open cell-steps so far"},
    {10, "eps_delta_max", "max |eps_Delta| so far over the threshold updates"},
    {11, "eps_delta_mean", "mean |eps_Delta| so far over the threshold updates"},
    {12, "incomplete_cells", "incomplete cells at this step (cutoff mode)"},
    {13, "invalid_cell_steps", "invalid cell-steps so far"},
    {14, "untied", "cell-steps so far of cells with an untied row (tracked in untied form)"},
    {15, "cells", "cells evaluated at this step"},
    {16, "steps", "steps evaluated so far"},
    {17, "check_max_eps_v", "check N: max |eps_V| so far"},
    {18, "check_mean_eps_v", "check N: mean |eps_V| so far"},
    {19, "check_cell_steps", "check N: checked cell-steps so far"},
    {20, "check_compact_max_eps_v", "check N, compact cells: max |eps_V| so far"},
    {21, "check_compact_mean_eps_v", "check N, compact cells: mean |eps_V| so far"},
    {22, "check_compact_cell_steps", "check N, compact cells: checked cell-steps so far"},
    {23, "coincident_cells", "cells at this step whose centre coincides with a neighbour's"},
    {24, "selections", "cutoff mode: tracked cells whose rows the cell search chose again so far"},
    {25, "fix_time", "wall time in seconds spent in the fix so far (the largest over ranks)"},
    {26, "pressure_energy_sum", "keyword pressure: sum of the cells' energies E at this step"},
    {27, "pressure_cells", "keyword pressure: cells with p > 0 at this step"},
    {28, "no_pressure_cells", "keyword pressure: cells at this step not bounded (open, empty, ...)"},
    {29, "candidate_faces", "cutoff mode: selections so far at which a candidate joined the tracked rows"},
};
// keyword pressure: after the table, 3 entries per wall (regions, then wall fixes, in the
// order given): the x, y, z components of the cells' reaction force on that wall
inline constexpr int WALL_REACTION_COMPONENTS = 3;

// every table lists its entries in index order
constexpr bool in_index_order(const Column *table, int n)
{
  for (int k = 0; k < n; k++)
    if (table[k].index != k + 1) return false;
  return true;
}
static_assert(in_index_order(PER_ATOM_COLUMNS, NUM_PER_ATOM), "per-atom table out of order");
static_assert(in_index_order(GLOBAL_VECTOR, NUM_GLOBAL), "global-vector table out of order");

}    // namespace VoronoiTrackColumns
}    // namespace LAMMPS_NS

#endif
