// vorotrack — every geometric tolerance of the core, in one place.  SPEC §3.8.
//
// All zero tests in the engines are *relative*: a quantity x formed by subtracting
// terms of size s is taken as zero when |x| <= tau * s.  Before any test the cell is
// normalised (unit row normals, offsets divided by the cell length scale
// L = max_k |f_k| / |r_k|), so lengths are compared against tau * 1 and angles
// (sines of angles between unit normals) against tau.
//
// Why 1e-9: exactly degenerate inputs (lattice cells) in a rotated frame carry
// rounding noise of a few ulps times the condition number; tau must sit well above
// that noise (~1e-15) to snap them, and well below the perturbations a DEM code
// actually makes (>= 1e-7 of a diameter).  With tau ~ 1e-9 the worst volume error
// near the snapping threshold is ~1e-8 relative (SPEC §3.8, §8).
#pragma once

#include <cmath>

namespace vorotrack {

// The one geometric tolerance of the core (SPEC §3.8).
inline constexpr double tolerance = 1e-9;

// |x| <= tolerance * scale: "x is zero" for a quantity built from terms of size `scale`.
inline bool is_zero(double x, double scale = 1.0) noexcept {
    return std::fabs(x) <= tolerance * scale;
}

// A face whose area is at most this, in units of the squared cell length scale, is not a
// face: planes touching the cell at a vertex or along an edge leave areas of rounding size
// (~1e-16), and a centroid of such an area is noise.  Its area, centroid and gradient row
// are reported as 0; the volume is unaffected (< 1e-9 relative).
inline constexpr double face_area_tolerance = tolerance;

inline bool is_face(double normalised_area) noexcept { return normalised_area > face_area_tolerance; }

// Range (SPEC §3.8).  Rows are scaled by exact powers of two before squaring, so that no
// input the double range holds overflows or underflows on the way; rows whose largest
// component lies within 2^(+-safe_row_exponent), and offsets f within the same range, need
// no scaling (their squares and quotients stay normal), which is the common case.
inline constexpr int safe_row_exponent = 480;

// The length scale is at least 2^-length_scale_floor_exponent times the fourth smallest
// plane distance (a lower bound on the size of any bounded cell around the origin, which
// needs four faces): a very short row (a centre almost on a face) must not put the rest
// of the cell at an astronomical normalised distance, while thin slabs keep a scale of
// their thickness up to aspect ratios 2^64 / tolerance.
inline constexpr int length_scale_floor_exponent = 64;

// A slab (two antiparallel rows) thinner than 1/8 of the farthest plane is computed in a
// frame where its normal is an axis (cell.hpp, align_thin_slab): in a general frame its
// width carries the rounding of the cell's coordinates, u * 8 relative at this aspect.
inline constexpr double slab_alignment_aspect = 8.0;

// Normalised plane distances are clamped to this, so that squares of coordinates stay
// finite; only a cell reaching beyond 2^500 of its own length scales (an aspect ratio no
// double computation resolves) could tell the difference.
inline constexpr double max_normalised_offset = 0x1p500;

}  // namespace vorotrack
