// vorotrack._core — bindings for tracked particles (tracked_particles.hpp).  No geometry,
// no tracking logic and no validation of shapes here: _tracked.py validates and names the
// bad particle or option; this converts arrays, releases the GIL and hands the per-cell
// outputs back as numpy arrays.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>

#include <cstdint>
#include <string>
#include <vector>

#include <vorotrack/tracked_particles.hpp>

#include "_bind_common.hpp"

namespace nb = nanobind;
using namespace vorotrack;
using vorotrack_bind::vec_to_numpy;
using vorotrack_bind::update_records;

namespace {

using InRows = nb::ndarray<const double, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using InIds = nb::ndarray<const int64_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using vorotrack_bind::InFlags;
using vorotrack_bind::InInts;
using vorotrack_bind::InTable;
using vorotrack_bind::InVec;

nb::dict tracked_step(TrackedParticles& t, InRows positions, InVec radii, InIds ids, bool has_box, InVec lo, InVec H,
                      InFlags periodic, InTable planes, InInts plane_ids, InTable cylinders, InInts cylinder_ids,
                      int64_t step_number) {
    const int64_t n = static_cast<int64_t>(positions.shape(0));
    const ParticleDomain dom =
        vorotrack_bind::make_domain(has_box, lo, H, periodic, planes, plane_ids, cylinders, cylinder_ids);
    std::vector<double> wrapped(static_cast<size_t>(3 * n));
    std::vector<CellOutput> out(static_cast<size_t>(n));
    TrackedStepCheck check;
    {
        nb::gil_scoped_release release;
        check = t.step(positions.data(), radii.data(), ids.data(), n, dom, step_number, wrapped.data(), out.data());
    }
    nb::dict d;
    d["error"] = static_cast<int>(check.input.error);
    d["error_particle"] = check.input.particle;
    d["error_wall"] = check.input.wall;
    d["error_axis"] = check.input.axis;
    d["no_key"] = check.no_key;
    d["too_many_rows"] = check.too_many_rows;
    d["rows_of_too_many"] = check.rows_of_too_many;
    if (check.input.error != ParticleError::none || check.no_key >= 0 || check.too_many_rows >= 0) return d;
    const size_t m = out.size();
    std::vector<double> volume(m), solid(m), fp(m), fw(m), vr(m), thr(m), pr(m), pe(m);
    std::vector<int32_t> status(m), rows(m), ev(m), walls(m);
    for (size_t i = 0; i < m; ++i) {
        const CellOutput& o = out[i];
        volume[i] = o.volume;
        status[i] = o.status;
        rows[i] = o.rows;
        solid[i] = o.solid_fraction;
        fp[i] = o.face_area_particles;
        fw[i] = o.face_area_walls;
        ev[i] = o.evaluation;
        vr[i] = o.vertex_radius;
        walls[i] = o.wall_rows;
        thr[i] = o.threshold;
        pr[i] = o.pressure;
        pe[i] = o.pressure_energy;
    }
    d["wrapped"] = vec_to_numpy(std::move(wrapped), 3);
    d["volume"] = vec_to_numpy(std::move(volume));
    d["status"] = vec_to_numpy(std::move(status));
    d["rows"] = vec_to_numpy(std::move(rows));
    d["solid_fraction"] = vec_to_numpy(std::move(solid));
    d["face_area_particles"] = vec_to_numpy(std::move(fp));
    d["face_area_walls"] = vec_to_numpy(std::move(fw));
    d["evaluation"] = vec_to_numpy(std::move(ev));
    d["vertex_radius"] = vec_to_numpy(std::move(vr));
    d["wall_rows"] = vec_to_numpy(std::move(walls));
    d["threshold"] = vec_to_numpy(std::move(thr));
    d["pressure"] = vec_to_numpy(std::move(pr));
    d["pressure_energy"] = vec_to_numpy(std::move(pe));
    return d;
}

nb::object tracked_global(const TrackedParticles& t) {
    std::vector<double> v(global_entries);
    t.cells().global(v.data());
    return vec_to_numpy(std::move(v));
}

nb::tuple tracked_records(const TrackedParticles& t) { return update_records(t.cells().records()); }

}  // namespace

void bind_tracked(nb::module_& m) {
    nb::class_<TrackedParticles>(m, "TrackedParticles")
        .def("__init__",
             [](TrackedParticles* t, double epsilon, int rule, double tol, int mode, int engine, bool cutoff_mode,
                double cutoff, bool radical, double r0, int open_volume, bool faces, int64_t check_every, bool pressure, double pressure_K,
                double pressure_phi_c) {
                 TrackedCellsOptions o;
                 o.epsilon = epsilon;
                 o.rule = static_cast<UpdateRule>(rule);
                 o.tol = tol;
                 o.mode = static_cast<TrackMode>(mode);
                 o.engine = static_cast<Engine>(engine);
                 o.cutoff_mode = cutoff_mode;
                 o.cutoff = cutoff;
                 o.radical = radical;
                 o.r0 = r0;
                 o.open_volume = static_cast<OpenVolume>(open_volume);
                 o.faces = faces;
                 o.check_every = check_every;
                 o.pressure = pressure;
                 o.pressure_K = pressure_K;
                 o.pressure_phi_c = pressure_phi_c;
                 new (t) TrackedParticles(o);
             },
             nb::arg("epsilon"), nb::arg("rule"), nb::arg("tol"), nb::arg("mode"), nb::arg("engine"),
             nb::arg("cutoff_mode"), nb::arg("cutoff"), nb::arg("radical"), nb::arg("r0"), nb::arg("open_volume"),
             nb::arg("faces"), nb::arg("check_every"), nb::arg("pressure"), nb::arg("pressure_K"),
             nb::arg("pressure_phi_c"))
        .def("step", &tracked_step, nb::arg("positions"), nb::arg("radii"), nb::arg("ids"), nb::arg("has_box"),
             nb::arg("lo"), nb::arg("H"), nb::arg("periodic"), nb::arg("planes"), nb::arg("plane_ids"),
             nb::arg("cylinders"), nb::arg("cylinder_ids"), nb::arg("step_number"))
        .def("global_vector", &tracked_global)
        .def("records", &tracked_records)
        .def("tracked_ids", [](const TrackedParticles& t) { return vec_to_numpy(t.cells().tracker().cell_ids()); })
        .def("last_step", [](const TrackedParticles& t) { return t.cells().last_step(); })
        .def("save", [](const TrackedParticles& t) { return vec_to_numpy(t.cells().save()); })
        .def("restore", [](TrackedParticles& t, InVec data) {
            std::string why;
            t.cells().restore(data.data(), static_cast<int64_t>(data.shape(0)), &why);
            return why;
        });
    nb::list names;
    for (const char* name : global_entry_names) names.append(name);
    m.attr("TRACKED_GLOBAL_NAMES") = nb::tuple(names);
}
