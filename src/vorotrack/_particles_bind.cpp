// vorotrack._core — bindings for per-particle cells (particle_cells.hpp).  No geometry and
// no validation of shapes here: _particles.py validates and names the bad particle; this
// converts arrays, releases the GIL and hands the results back as numpy arrays.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>

#include <cstdint>
#include <optional>
#include <vector>

#include <vorotrack/vorotrack.hpp>

#include "_bind_common.hpp"

namespace nb = nanobind;
using namespace vorotrack;

namespace {

using InRows = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using InVec = nb::ndarray<const double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using InIds = nb::ndarray<const int64_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using InInts = nb::ndarray<const int32_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using InTable = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

using vorotrack_bind::vec_to_numpy;

nb::dict particle_cells_py(InRows positions, InVec radii, bool has_box, InVec lo, InVec H,
                           nb::ndarray<const bool, nb::shape<3>, nb::c_contig, nb::device::cpu> periodic,
                           InTable planes, InInts plane_ids, InTable cylinders, InInts cylinder_ids, int mode,
                           double cutoff, bool radical, bool grow, int initial_neighbors, int engine,
                           bool want_faces, bool want_derivatives, bool want_rows, std::optional<InIds> which,
                           int threads) {
    const int64_t n = static_cast<int64_t>(positions.shape(0));
    const ParticleDomain dom =
        vorotrack_bind::make_domain(has_box, lo, H, periodic, planes, plane_ids, cylinders, cylinder_ids);
    ParticleCellOptions opt;
    opt.mode = static_cast<NeighborMode>(mode);
    opt.cutoff = cutoff;
    opt.radical = radical;
    opt.grow = grow;
    opt.initial_neighbors = initial_neighbors;
    opt.engine = static_cast<Engine>(engine);
    opt.want_faces = want_faces;
    opt.want_derivatives = want_derivatives;
    opt.want_rows = want_rows;

    std::vector<double> wrapped(static_cast<size_t>(3 * n));
    ParticleCellsResult res;
    ParticleCheck check;
    {
        const int64_t* w = which ? which->data() : nullptr;
        const int64_t m = which ? static_cast<int64_t>(which->shape(0)) : n;
        nb::gil_scoped_release release;
        check = compute_particle_cells(positions.data(), radii.data(), n, dom, opt, w, m, threads, wrapped.data(), res);
    }
    nb::dict d;
    d["error"] = static_cast<int>(check.error);
    d["error_particle"] = check.particle;
    d["error_wall"] = check.wall;
    d["error_axis"] = check.axis;
    if (check.error != ParticleError::none) return d;

    const size_t m = res.cells.size();
    std::vector<double> volume(m), mvd(m), needed(m), search(m);
    std::vector<int32_t> status(m), n_faces(m), n_rows(m), error(m);
    std::vector<int64_t> n_candidates(m);
    std::vector<int8_t> complete(m);
    std::vector<int64_t> partner(m);
    for (size_t q = 0; q < m; ++q) {
        const ParticleCellSummary& s = res.cells[q];
        volume[q] = s.volume;
        mvd[q] = s.max_vertex_distance;
        needed[q] = s.needed_radius;
        search[q] = s.search_radius;
        status[q] = static_cast<int32_t>(s.status);
        n_faces[q] = s.n_faces;
        n_rows[q] = s.n_rows;
        n_candidates[q] = s.n_candidates;
        error[q] = static_cast<int32_t>(s.error);
        complete[q] = s.complete ? 1 : 0;
        partner[q] = s.partner;
    }
    d["wrapped"] = vec_to_numpy(std::move(wrapped), 3);
    d["volume"] = vec_to_numpy(std::move(volume));
    d["max_vertex_distance"] = vec_to_numpy(std::move(mvd));
    d["needed_radius"] = vec_to_numpy(std::move(needed));
    d["search_radius"] = vec_to_numpy(std::move(search));
    d["status"] = vec_to_numpy(std::move(status));
    d["n_faces"] = vec_to_numpy(std::move(n_faces));
    d["n_rows"] = vec_to_numpy(std::move(n_rows));
    d["n_candidates"] = vec_to_numpy(std::move(n_candidates));
    d["cell_error"] = vec_to_numpy(std::move(error));
    d["complete"] = vec_to_numpy(std::move(complete));
    d["partner"] = vec_to_numpy(std::move(partner));
    if (want_faces || want_derivatives) {
        d["face_offsets"] = vec_to_numpy(std::move(res.face_offsets));
        d["face_neighbor"] = vec_to_numpy(std::move(res.face_neighbor));
        d["face_image"] = vec_to_numpy(std::move(res.face_image), 3);
        d["face_area"] = vec_to_numpy(std::move(res.face_area));
        d["face_normal"] = vec_to_numpy(std::move(res.face_normal), 3);
        d["face_centroid"] = vec_to_numpy(std::move(res.face_centroid), 3);
        d["deriv_offsets"] = vec_to_numpy(std::move(res.deriv_offsets));
        d["deriv_j"] = vec_to_numpy(std::move(res.deriv_j));
        d["deriv_dx"] = vec_to_numpy(std::move(res.deriv_dx), 3);
        d["deriv_da"] = vec_to_numpy(std::move(res.deriv_da));
    }
    if (want_rows) {
        d["row_offsets"] = vec_to_numpy(std::move(res.row_offsets));
        d["row_R"] = vec_to_numpy(std::move(res.row_R), 3);
        d["row_f"] = vec_to_numpy(std::move(res.row_f));
        d["row_tied"] = vec_to_numpy(std::move(res.row_tied));
        d["row_key"] = vec_to_numpy(std::move(res.row_key));
    }
    return d;
}

}  // namespace

void bind_particles(nb::module_& m) {
    m.def("particle_cells", &particle_cells_py, nb::arg("positions"), nb::arg("radii"), nb::arg("has_box"),
          nb::arg("lo"), nb::arg("H"), nb::arg("periodic"), nb::arg("planes"), nb::arg("plane_ids"),
          nb::arg("cylinders"), nb::arg("cylinder_ids"), nb::arg("mode"), nb::arg("cutoff"), nb::arg("radical"),
          nb::arg("grow"), nb::arg("initial_neighbors"), nb::arg("engine"), nb::arg("want_faces"),
          nb::arg("want_derivatives"), nb::arg("want_rows"), nb::arg("which").none(), nb::arg("threads"));
}
