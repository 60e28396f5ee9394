// vorotrack._core — the core's names, codes and constants, exported so that the Python
// package reads them instead of keeping copies: the enums' (name, code) tables, the box
// faces' ids and walls (domain.hpp), and the tolerances of tolerance.hpp.
//
// A table is generated from the C++ name function of its enum (status_name, engine_name,
// particle_error_name) by trying every code in a range wide enough for any of them; enums
// without a name function (in tracker.hpp, particle_cells.hpp) get a list here.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include <vorotrack/vorotrack.hpp>

namespace nb = nanobind;
using namespace vorotrack;

namespace {

// The codes tried for each enum: every enum of the core numbers its values within this.
constexpr int lowest_code = -1;
constexpr int highest_code = 64;
constexpr const char* no_name = "unknown";  // what every name function returns off its enum

// The enums of tracker.hpp and particle_cells.hpp have no name function: their names are
// listed here, each beside its enumerator (tests/test_core_names.py checks each list
// against the enum in its header, so a value added there and not here fails).
template <class E>
struct Named {
    E value;
    const char* name;
};

constexpr Named<Evaluation> evaluation_names[] = {
    {Evaluation::approximate, "approximate"}, {Evaluation::new_cell, "new_cell"},
    {Evaluation::contact_change, "contact_change"}, {Evaluation::threshold, "threshold"},
    {Evaluation::unbounded, "unbounded"}, {Evaluation::every_step, "every_step"},
    {Evaluation::invalid, "invalid"}};
constexpr Named<TrackMode> track_mode_names[] = {{TrackMode::approx, "approx"}, {TrackMode::exact, "exact"}};
constexpr Named<UpdateRule> update_rule_names[] = {{UpdateRule::paper, "paper"},
                                                   {UpdateRule::tolerance, "tolerance"}};
constexpr Named<NeighborMode> neighbor_mode_names[] = {{NeighborMode::contact, "contact"},
                                                       {NeighborMode::cutoff, "cutoff"}};

// The same table from a list (codes ascending, as name_table gives them).
template <class E, std::size_t N>
nb::tuple name_table(const Named<E> (&names)[N]) {
    nb::list out;
    for (int code = lowest_code; code <= highest_code; ++code)
        for (const Named<E>& n : names)
            if (static_cast<int>(n.value) == code) out.append(nb::make_tuple(n.name, code));
    return nb::tuple(out);
}

// ((name, code), ...) in code order, for every code the name function knows.
template <class E, class Name>
nb::tuple name_table(Name name) {
    nb::list out;
    for (int code = lowest_code; code <= highest_code; ++code) {
        const char* s = name(static_cast<E>(code));
        if (std::strcmp(s, no_name) != 0) out.append(nb::make_tuple(s, code));
    }
    return nb::tuple(out);
}

constexpr const char axis_letter[3] = {'x', 'y', 'z'};

// {"x-": -1, "x+": -2, ...}: the ids of the box faces (box_face_id), named by axis and side.
nb::dict box_face_ids() {
    nb::dict d;
    for (int axis = 0; axis < 3; ++axis)
        for (bool upper : {false, true}) {
            const char name[3] = {axis_letter[axis], upper ? '+' : '-', '\0'};
            d[name] = box_face_id(axis, upper);
        }
    return d;
}

using InVec = nb::ndarray<const double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Flags = nb::ndarray<const bool, nb::shape<3>, nb::c_contig, nb::device::cpu>;

// The core's face walls of a box (box_face_walls): (planes k x 4 = normal, offset; ids k).
nb::tuple box_face_walls_py(InVec lo, InVec H, Flags periodic) {
    const std::vector<Wall> walls = box_face_walls(box_domain(lo.data(), H.data(), periodic.data()));
    auto* planes = new std::vector<double>();
    auto* ids = new std::vector<int32_t>();
    for (const Wall& w : walls) {
        planes->insert(planes->end(), {w.normal[0], w.normal[1], w.normal[2], w.offset});
        ids->push_back(w.id);
    }
    nb::capsule own_planes(planes, [](void* p) noexcept { delete static_cast<std::vector<double>*>(p); });
    nb::capsule own_ids(ids, [](void* p) noexcept { delete static_cast<std::vector<int32_t>*>(p); });
    size_t plane_shape[2] = {walls.size(), 4};
    size_t id_shape[1] = {walls.size()};
    return nb::make_tuple(nb::ndarray<nb::numpy, double>(planes->data(), 2, plane_shape, own_planes),
                          nb::ndarray<nb::numpy, int32_t>(ids->data(), 1, id_shape, own_ids));
}

}  // namespace

void bind_names(nb::module_& m) {
    m.attr("STATUS") = name_table<Status>(status_name);
    m.attr("ENGINE") = name_table<Engine>(engine_name);
    m.attr("EVALUATION") = name_table(evaluation_names);
    m.attr("TRACK_MODE") = name_table(track_mode_names);
    m.attr("UPDATE_RULE") = name_table(update_rule_names);
    m.attr("NEIGHBOR_MODE") = name_table(neighbor_mode_names);
    m.attr("PARTICLE_ERROR") = name_table<ParticleError>(particle_error_name);
    m.attr("BOX_FACE_IDS") = box_face_ids();
    // The user's walls are numbered on from the last box face: walls[k] has id FIRST_WALL_ID - k.
    m.attr("FIRST_WALL_ID") = box_face_id(2, true) - 1;
    m.def("box_face_walls", &box_face_walls_py, nb::arg("lo"), nb::arg("H"), nb::arg("periodic"),
          "The face walls of the non-periodic axes of a box (domain.hpp, box_face_walls): "
          "(planes: k x 4 rows of outward unit normal and offset, ids: k).");

    nb::dict tol;
    tol["tolerance"] = tolerance;
    tol["face_area_tolerance"] = face_area_tolerance;
    tol["safe_row_exponent"] = safe_row_exponent;
    tol["length_scale_floor_exponent"] = length_scale_floor_exponent;
    tol["slab_alignment_aspect"] = slab_alignment_aspect;
    tol["max_normalised_offset"] = max_normalised_offset;
    tol["parallel_prefilter_cosine"] = parallel_prefilter_cosine;
    tol["least_squares_ridge"] = least_squares_ridge;
    tol["chebyshev_cost_tolerance"] = chebyshev_cost_tolerance;
    tol["chebyshev_pivot_tolerance"] = chebyshev_pivot_tolerance;
    tol["chebyshev_phase1_residual"] = chebyshev_phase1_residual;
    tol["clip_box"] = detail::clip_box;
    tol["clip_box_retry"] = detail::clip_box_retry;
    tol["clip_snap_tolerance"] = detail::clip_snap_tolerance;
    tol["clip_flat_tolerance"] = detail::clip_flat_tolerance;
    tol["clip_near_tolerance"] = detail::clip_near_tolerance;
    tol["clip_perimeter_per_box"] = detail::clip_perimeter_per_box;
    tol["heap_clip_snap"] = heap_clip_snap;
    tol["frame_axis_switch"] = frame_axis_switch;
    m.attr("TOLERANCES") = tol;
}
