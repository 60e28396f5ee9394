// vorotrack — many cells in one call: rows stacked, cell c owning rows
// offsets[c] .. offsets[c+1]-1 (CSR).  Cells are split into contiguous blocks, one per
// thread; each cell is computed independently, so results do not depend on the thread
// count (bitwise).
#pragma once

#include <algorithm>
#include <cstdint>
#include <thread>
#include <vector>

#include "cell.hpp"
#include "engine.hpp"

namespace vorotrack {

// Stacked outputs: per cell (m) and per row (offsets[m]); any may be null.
struct BatchOutputs {
    double* volumes = nullptr;
    int32_t* status = nullptr;
    int32_t* n_faces = nullptr;
    int32_t* bad_row = nullptr;  // offending row within the cell, or -1
    CellOutputs rows;            // pointers to row 0 of the stacked arrays
};

inline CellOutputs rows_from(const CellOutputs& stacked, int64_t first) noexcept {
    CellOutputs o;
    if (stacked.face_areas) o.face_areas = stacked.face_areas + first;
    if (stacked.face_centroids) o.face_centroids = stacked.face_centroids + 3 * first;
    if (stacked.gradient) o.gradient = stacked.gradient + 3 * first;
    if (stacked.gradient_R) o.gradient_R = stacked.gradient_R + 3 * first;
    if (stacked.gradient_f) o.gradient_f = stacked.gradient_f + first;
    return o;
}

// Run fn(begin, end) over [0, count) in contiguous blocks on up to `threads` threads
// (threads <= 0: all hardware threads).
template <class Fn>
void parallel_blocks(int64_t count, int threads, Fn&& fn) {
    if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    const int64_t blocks = std::max<int64_t>(1, std::min<int64_t>(threads, count));
    if (blocks == 1) {
        fn(int64_t{0}, count);
        return;
    }
    std::vector<std::thread> pool;
    pool.reserve(static_cast<size_t>(blocks - 1));
    const int64_t step = (count + blocks - 1) / blocks;
    for (int64_t b = 1; b < blocks; ++b) {
        const int64_t begin = std::min(count, b * step), end = std::min(count, begin + step);
        pool.emplace_back([&fn, begin, end] { fn(begin, end); });
    }
    fn(int64_t{0}, std::min(count, step));
    for (auto& t : pool) t.join();
}

// Cells [0, m) of a CSR batch.  f may be null (tied).  Offsets must be validated by the
// caller (start at 0, non-decreasing).
inline void compute_cells(Engine engine, const double* R, const double* f, const int64_t* offsets,
                          int64_t m, const BatchOutputs& out, int threads = 0) {
    parallel_blocks(m, threads, [&](int64_t begin, int64_t end) {
        for (int64_t c = begin; c < end; ++c) {
            const int64_t first = offsets[c];
            const int64_t rows = offsets[c + 1] - first;
            const int n = rows > max_rows ? max_rows + 1 : static_cast<int>(rows);
            const CellSummary s = compute_cell(engine, R + 3 * first, f ? f + first : nullptr, n,
                                               rows_from(out.rows, first));
            if (out.volumes) out.volumes[c] = s.volume;
            if (out.status) out.status[c] = static_cast<int32_t>(s.status);
            if (out.n_faces) out.n_faces[c] = s.n_faces;
            if (out.bad_row) out.bad_row[c] = s.bad_row;
        }
    });
}

// The first cell of a batch whose input was refused (non_finite or too_many_rows), or -1.
inline int64_t first_refused_cell(const int32_t* status, int64_t m) noexcept {
    for (int64_t c = 0; c < m; ++c)
        if (status[c] == static_cast<int32_t>(Status::non_finite) || status[c] == static_cast<int32_t>(Status::too_many_rows))
            return c;
    return -1;
}

}  // namespace vorotrack
