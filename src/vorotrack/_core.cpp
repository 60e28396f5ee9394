// vorotrack._core — thin nanobind shell over the C++ core.  No geometry and no
// validation here: the Python layer (_cells.py) validates and allocates; this converts
// arrays and releases the GIL.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>

#include <cstdint>
#include <optional>

#include <vorotrack/vorotrack.hpp>

namespace nb = nanobind;
using namespace vorotrack;

using InRows = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using InVec = nb::ndarray<const double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using InOffsets = nb::ndarray<const int64_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using OutRows = nb::ndarray<double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using OutVec = nb::ndarray<double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using OutInt = nb::ndarray<int32_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;

template <class A>
auto* data_or_null(std::optional<A>& a) {
    return a ? a->data() : nullptr;
}

static void compute_cells_py(InRows R, std::optional<InVec> f, InOffsets offsets, int engine,
                             int threads, OutVec volumes, OutInt status, OutInt n_faces,
                             OutInt bad_row, std::optional<OutVec> face_areas,
                             std::optional<OutRows> face_centroids, std::optional<OutRows> gradient,
                             std::optional<OutRows> gradient_R, std::optional<OutVec> gradient_f) {
    BatchOutputs out;
    out.volumes = volumes.data();
    out.status = status.data();
    out.n_faces = n_faces.data();
    out.bad_row = bad_row.data();
    out.rows.face_areas = data_or_null(face_areas);
    out.rows.face_centroids = data_or_null(face_centroids);
    out.rows.gradient = data_or_null(gradient);
    out.rows.gradient_R = data_or_null(gradient_R);
    out.rows.gradient_f = data_or_null(gradient_f);
    const double* fp = f ? f->data() : nullptr;
    const int64_t m = static_cast<int64_t>(offsets.shape(0)) - 1;
    nb::gil_scoped_release release;
    compute_cells(static_cast<Engine>(engine), R.data(), fp, offsets.data(), m, out, threads);
}

NB_MODULE(_core, m) {
    m.doc() = "vorotrack C++ core (internal; use the vorotrack package)";
    m.attr("MAX_ROWS") = max_rows;
    m.attr("TOLERANCE") = tolerance;
    m.def("compute_cells", &compute_cells_py, nb::arg("R"), nb::arg("f").none(), nb::arg("offsets"),
          nb::arg("engine"), nb::arg("threads"), nb::arg("volumes"), nb::arg("status"),
          nb::arg("n_faces"), nb::arg("bad_row"), nb::arg("face_areas").none(),
          nb::arg("face_centroids").none(), nb::arg("gradient").none(),
          nb::arg("gradient_R").none(), nb::arg("gradient_f").none());
}
