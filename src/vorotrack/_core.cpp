// vorotrack._core — thin nanobind shell over the C++ core.  No geometry and no
// validation here: the Python layer (_cells.py) validates and allocates; this converts
// arrays and releases the GIL.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstdint>
#include <optional>
#include <string>

#include <vorotrack/vorotrack.hpp>

#include "_bind_common.hpp"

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

// Returns the first cell whose input the core refused (non_finite, too_many_rows: its
// bad_row says where), or -1: one pass over status here instead of three array passes in
// Python.
static int64_t compute_cells_py(InRows R, std::optional<InVec> f, InOffsets offsets, int engine,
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
    return first_refused_cell(out.status, m);
}

using InKeys = nb::ndarray<const int64_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Array1 = nb::ndarray<nb::numpy, double, nb::shape<-1>>;

template <class T>
static nb::ndarray<nb::numpy, T, nb::shape<-1>> to_numpy(std::vector<T>&& v) {
    auto* heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    return nb::ndarray<nb::numpy, T, nb::shape<-1>>(heap->data(), {heap->size()}, owner);
}

using InFlags = nb::ndarray<const uint8_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;

static void tracker_step(VolumeTracker& t, InRows R, InKeys keys, InOffsets offsets,
                         std::optional<InKeys> cell_ids, std::optional<InVec> r0, OutVec volumes,
                         OutInt evaluations, OutVec vertex_radius, OutVec update_threshold, int threads,
                         int64_t step_number, std::optional<InVec> f, std::optional<InFlags> untied) {
    const int64_t m = static_cast<int64_t>(offsets.shape(0)) - 1;
    const int64_t* ids = cell_ids ? cell_ids->data() : nullptr;
    const double* r0p = r0 ? r0->data() : nullptr;
    const double* fp = f ? f->data() : nullptr;
    const uint8_t* up = untied ? untied->data() : nullptr;
    nb::gil_scoped_release release;
    StepOutputs out;
    out.volumes = volumes.data();
    out.evaluations = evaluations.data();
    out.vertex_radius = vertex_radius.data();
    out.update_threshold = update_threshold.data();
    t.step(R.data(), keys.data(), offsets.data(), m, ids, r0p, out, threads, step_number, fp, up);
}

static nb::dict tracker_counters(const VolumeTracker& t) {
    const TrackerCounters& c = t.counters();
    nb::dict d;
    d["new_cell"] = c.new_cell;
    d["contact_change"] = c.contact_change;
    d["threshold"] = c.threshold;
    d["unbounded_reference"] = c.unbounded_reference;
    d["every_step"] = c.every_step;
    d["exact"] = c.exact();
    d["approximate"] = c.approximate;
    d["unbounded"] = c.unbounded;
    d["steps"] = c.steps;
    return d;
}

static nb::tuple tracker_records(const VolumeTracker& t) { return vorotrack_bind::update_records(t.records()); }

// The cell-pressure term of every cell (cell_pressure.hpp): p and E from V and V_s.
static void cell_pressure_py(InVec V, InVec V_s, double K, double phi_c, OutVec pressure, OutVec energy) {
    const size_t n = V.shape(0);
    for (size_t i = 0; i < n; ++i) {
        const CellPressure c = cell_pressure(V(i), V_s(i), K, phi_c);
        pressure(i) = c.pressure;
        energy(i) = c.energy;
    }
}

void bind_particles(nb::module_& m);  // _particles_bind.cpp
void bind_names(nb::module_& m);      // _names_bind.cpp
void bind_tracked(nb::module_& m);    // _tracked_bind.cpp

NB_MODULE(_core, m) {
    m.doc() = "vorotrack C++ core (internal; use the vorotrack package)";
    m.attr("MAX_ROWS") = max_rows;
    m.attr("TOLERANCE") = tolerance;
    m.def("compute_cells", &compute_cells_py, nb::arg("R"), nb::arg("f").none(), nb::arg("offsets"),
          nb::arg("engine"), nb::arg("threads"), nb::arg("volumes"), nb::arg("status"),
          nb::arg("n_faces"), nb::arg("bad_row"), nb::arg("face_areas").none(),
          nb::arg("face_centroids").none(), nb::arg("gradient").none(),
          nb::arg("gradient_R").none(), nb::arg("gradient_f").none());

    m.def("cell_pressure", &cell_pressure_py, nb::arg("V"), nb::arg("V_s"), nb::arg("K"), nb::arg("phi_c"),
          nb::arg("pressure"), nb::arg("energy"));

    nb::class_<VolumeTracker>(m, "Tracker")
        .def("__init__",
             [](VolumeTracker* t, double epsilon, double r0, int mode, int engine, int rule, double tol) {
                 new (t) VolumeTracker(epsilon, r0, static_cast<TrackMode>(mode), static_cast<Engine>(engine),
                                       static_cast<UpdateRule>(rule), tol);
             },
             nb::arg("epsilon"), nb::arg("r0"), nb::arg("mode"), nb::arg("engine"), nb::arg("rule"), nb::arg("tol"))
        .def("step", &tracker_step, nb::arg("R"), nb::arg("keys"), nb::arg("offsets"),
             nb::arg("cell_ids").none(), nb::arg("r0").none(), nb::arg("volumes"),
             nb::arg("evaluations"), nb::arg("vertex_radius"), nb::arg("update_threshold"), nb::arg("threads"),
             nb::arg("step_number"), nb::arg("f").none(), nb::arg("untied").none())
        .def("counters", &tracker_counters)
        .def("records", &tracker_records)
        .def("clear_records", &VolumeTracker::clear_records)
        .def("size", &VolumeTracker::size)
        .def("contains", &VolumeTracker::contains)
        .def("cell_ids", [](const VolumeTracker& t) { return to_numpy(t.cell_ids()); })
        .def("remove", [](VolumeTracker& t, InKeys ids) { return t.remove(ids.data(), static_cast<int64_t>(ids.shape(0))); })
        .def("export_cell", [](const VolumeTracker& t, int64_t id) { return to_numpy(t.export_cell(id)); })
        // import_cell and restore return why the buffer was refused ("" when it was taken).
        .def("import_cell", [](VolumeTracker& t, int64_t id, InVec state) {
            std::string why;
            t.import_cell(id, state.data(), static_cast<int64_t>(state.shape(0)), &why);
            return why;
        })
        .def("save", [](const VolumeTracker& t) { return to_numpy(t.save()); })
        .def("restore", [](VolumeTracker& t, InVec data) {
            std::string why;
            t.restore(data.data(), static_cast<int64_t>(data.shape(0)), &why);
            return why;
        });
    bind_particles(m);
    bind_names(m);
    bind_tracked(m);
}
