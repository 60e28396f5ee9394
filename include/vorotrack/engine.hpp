// vorotrack — one entry point over the exact engines.
#pragma once

#include "cell.hpp"
#include "clip.hpp"
#include "convex_cell.hpp"
#include "lasserre.hpp"

namespace vorotrack {

enum class Engine : int {
    automatic = 0,  // the fastest engine that is exact for the input: fast, which hands the
                    // cells with a vertex near a cut plane to clip, and clip its own hard
                    // cases (unbounded, empty, flat, huge) to Lasserre
    lasserre = 1,   // Lasserre's recursive projection (the reference, SPEC §2)
    clip = 2,       // incremental plane clipping (clip.hpp)
    fast = 3,       // filtered clipping (convex_cell.hpp): clip's polytope (outputs equal to
                    // rounding) on the cells where no decision is near rounding; the others go
                    // to clip
};

inline const char* engine_name(Engine e) noexcept {
    switch (e) {
        case Engine::automatic: return "auto";
        case Engine::lasserre: return "lasserre";
        case Engine::clip: return "clip";
        case Engine::fast: return "fast";
    }
    return "unknown";
}

// Volume, and whatever `out` asks for, of the cell {x : R x <= f} (f = nullptr: tied).
inline CellSummary compute_cell(Engine engine, const double* R, const double* f, int n,
                                const CellOutputs& out = {}) noexcept {
    switch (engine) {
        case Engine::lasserre: return lasserre_cell(R, f, n, out);
        case Engine::clip: return clip_cell(R, f, n, out);
        case Engine::automatic:
        case Engine::fast:
        default: return convex_cell_cell(R, f, n, out);
    }
}

}  // namespace vorotrack
