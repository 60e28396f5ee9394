// vorotrack — every geometric tolerance and numerical constant of the core, in one place.
// SPEC §3.8.  The Python package reads them from here (vorotrack._core.TOLERANCES), and
// tests/test_named_constants.py fails on a bare floating-point literal in the headers
// that use them (cell, lasserre, chebyshev, domain, clip).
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

// 2^k as a compile-time constant (exact for |k| <= 1022).
constexpr double exact_pow2(int k) noexcept {
    double x = 1.0;
    for (; k > 0; --k) x *= 2.0;
    for (; k < 0; ++k) x *= 0.5;
    return x;
}

// The range that needs no scaling: [2^-safe_row_exponent, 2^safe_row_exponent].
inline constexpr double safe_range_min = exact_pow2(-safe_row_exponent);
inline constexpr double safe_range_max = exact_pow2(safe_row_exponent);

// Normalised plane distances are clamped to this, so that squares of coordinates stay
// finite; only a cell reaching beyond 2^500 of its own length scales (an aspect ratio no
// double computation resolves) could tell the difference.
inline constexpr double max_normalised_offset = 0x1p500;

// Two unit normals with |cos| below this are far from parallel (sine > 0.14, ~1e8
// tolerances), so merge_dependent_rows skips their cross product; a cheap, predictable
// pre-filter that never decides a pair near the `tolerance` boundary.
inline constexpr double parallel_prefilter_cosine = 0.99;

// Relative ridge of the least-squares centre (cell.hpp, least_squares_point): added to the
// normal matrix times its trace, it keeps directions without normals (a slab) at 0 while
// moving a well-posed solution by ~1e-12 relative, far below `tolerance`.
inline constexpr double least_squares_ridge = 1e-12;

// The Chebyshev-centre simplex (chebyshev.hpp), on normalised rows whose entries are O(1):
//   reduced costs above -chebyshev_cost_tolerance (1 + |c_j|) are rounding, not descent;
//   entries of B^-1 a_q at most chebyshev_pivot_tolerance are zero (no pivot on noise);
//   artificials left above chebyshev_phase1_residual after phase 1: infeasible (= an open
//   cell), a residual of `tolerance` size being the same zero test as everywhere else.
inline constexpr double chebyshev_cost_tolerance = 1e-12;
inline constexpr double chebyshev_pivot_tolerance = 1e-11;
inline constexpr double chebyshev_phase1_residual = tolerance;
// Bland's rule terminates; this cap (steps per row, plus a base) only guards rounding.
inline constexpr int chebyshev_steps_per_row = 50;
inline constexpr int chebyshev_steps_base = 100;

namespace detail {

// The clipping engines (clip.hpp, convex_cell.hpp), in normalised units.
//
// Half-width of the initial box (every plane passes within distance 1 of the origin).
// Vertices cut from the box's edges carry rounding ~ u * box, which later vertices inherit
// (and cuts nearly parallel to a face amplify by 1 / angle), so the first box is tight: it
// holds every cell whose vertices are within 4 of the origin (a cube of in-radius 1 has
// its corners at sqrt 3; SPEC §6 cells, n = 6..14, reach 3.6 at most in 27,000 samples).
// A cell that reaches it is built again in the large box (16x: rounding still ~1e-14),
// and only if it reaches that one too does it go to Lasserre.
inline constexpr double clip_box = 4.0;
inline constexpr double clip_box_retry = 64.0;

// Vertices within this distance of a cut plane are on it: neither removed nor moved
// (a new vertex next to one is a copy of it).  Exactly degenerate inputs (lattice cells
// in a rotated frame) need such a band to be decided consistently; the rounding noise of
// a stored vertex is ~ u * box, 1e-15 in the tight box and 3e-14 in the large one.  The
// band must stay far below `tolerance`: a plane at angle theta to a face moves its edge
// on that face by band / theta, so a 1e-9 band would misplace the boundary between faces
// of rows that are only a little more than `tolerance` from parallel (which Lasserre
// computes exactly) by ~ 1e-9 / theta.
inline constexpr double clip_snap_tolerance = 1e-13;

// A cut that leaves every kept vertex within this distance of its plane has made the
// cell flat or empty.  Lasserre calls such a cell empty when two rows are antiparallel
// within `tolerance` in angle and offset; the slab they leave is then up to ~ tolerance *
// (cell diameter <= 2 sqrt(3) clip_box_retry) thick.  This threshold sits far above that,
// so every such cell goes to Lasserre and both engines give the same status; no usable
// cell is this thin.
inline constexpr double clip_flat_tolerance = 1e-6;

// Rows within `tolerance` of parallel are settled by Lasserre's plane-level rule (SPEC
// §3.2), not by vertex distances, so that both engines give a duplicated face to the
// same row.  Such a pair can matter only when the new plane passes within ~ tolerance *
// (1 + cell diameter <= 2 sqrt(3) clip_box_retry) of every vertex of the earlier face;
// vertices this close to a cut send it down the slow path that looks for the pair (and
// checks the disk more carefully); generic cells never take it.
inline constexpr double clip_near_tolerance = 1e-6;

// A convex polygon inside the box [-B, B]^3 has perimeter <= pi * 2 sqrt(3) B < 11 B:
// faces of area below tolerance * 11 B are candidates for the sliver test.
inline constexpr double clip_perimeter_per_box = 11.0;

}  // namespace detail

// The heap path (cells with more rows than max_rows, clip.hpp's heap_clip_cell): a
// polygon vertex within this fraction of the box of a plane lies on it, the clip engine's
// own snap band (clip_snap_tolerance): both engines decide touching planes alike.
inline constexpr double heap_clip_snap = detail::clip_snap_tolerance;

// A frame (e1, e2) in the plane of a unit normal u starts from the x axis unless u is
// within ~26 degrees of it (|u_x| >= this), then from y: the cross product is then
// never shorter than ~0.44, so the frame is well conditioned.
inline constexpr double frame_axis_switch = 0.9;

}  // namespace vorotrack
