// vorotrack._core — what the bindings share: the domain (box, plane and cylinder walls)
// from the arrays the Python layer passes, vectors handed to numpy, and the tracker's
// threshold-update records as arrays.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cstdint>
#include <utility>
#include <vector>

#include <vorotrack/domain.hpp>
#include <vorotrack/tracker.hpp>

namespace vorotrack_bind {

namespace nb = nanobind;
using InVec = nb::ndarray<const double, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using InInts = nb::ndarray<const int32_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using InTable = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using InFlags = nb::ndarray<const bool, nb::shape<3>, nb::c_contig, nb::device::cpu>;

// planes: rows (n_x, n_y, n_z, offset); cylinders: rows (point, axis, radius).
inline vorotrack::ParticleDomain make_domain(bool has_box, InVec lo, InVec H, InFlags periodic, InTable planes,
                                             InInts plane_ids, InTable cylinders, InInts cylinder_ids) {
    using vorotrack::Wall;
    vorotrack::ParticleDomain dom;
    dom.has_box = has_box;
    for (int l = 0; l < 3; ++l) {
        dom.lo[l] = lo.data()[l];
        dom.periodic[l] = periodic.data()[l];
    }
    for (int k = 0; k < 9; ++k) dom.H[k] = H.data()[k];
    for (size_t w = 0; w < planes.shape(0); ++w) {
        const double* p = planes.data() + 4 * w;
        dom.walls.push_back(Wall::plane(p, p[3], plane_ids.data()[w]));
    }
    for (size_t w = 0; w < cylinders.shape(0); ++w) {
        const double* c = cylinders.data() + 7 * w;
        dom.walls.push_back(Wall::cylinder(c, c + 3, c[6], cylinder_ids.data()[w]));
    }
    return dom;
}

// A vector handed to numpy without a copy (1-D, or rows of `cols` values).
template <class T>
nb::object vec_to_numpy(std::vector<T>&& v, size_t cols = 1) {
    auto* heap = new std::vector<T>(std::move(v));
    nb::capsule owner(heap, [](void* p) noexcept { delete static_cast<std::vector<T>*>(p); });
    if (cols == 1) {
        size_t shape[1] = {heap->size()};
        return nb::cast(nb::ndarray<nb::numpy, T>(heap->data(), 1, shape, owner));
    }
    size_t shape[2] = {heap->size() / cols, cols};
    return nb::cast(nb::ndarray<nb::numpy, T>(heap->data(), 2, shape, owner));
}

// Threshold-update records as (step, cell id, V0, V_exact, V_approx) arrays.
inline nb::tuple update_records(const std::vector<vorotrack::UpdateRecord>& r) {
    std::vector<int64_t> step(r.size()), cell(r.size());
    std::vector<double> V0(r.size()), Ve(r.size()), Va(r.size());
    for (size_t i = 0; i < r.size(); ++i) {
        step[i] = r[i].step;
        cell[i] = r[i].cell_id;
        V0[i] = r[i].V0;
        Ve[i] = r[i].V_exact;
        Va[i] = r[i].V_approx;
    }
    return nb::make_tuple(vec_to_numpy(std::move(step)), vec_to_numpy(std::move(cell)), vec_to_numpy(std::move(V0)),
                          vec_to_numpy(std::move(Ve)), vec_to_numpy(std::move(Va)));
}

}  // namespace vorotrack_bind
