// vorotrack — one entry point over the exact engines.
#pragma once

#include "cell.hpp"
#include "lasserre.hpp"

namespace vorotrack {

enum class Engine : int {
    automatic = 0,  // the fastest engine that is exact for the input
    lasserre = 1,   // Lasserre's recursive projection (the reference, SPEC §2)
};

inline const char* engine_name(Engine e) noexcept {
    switch (e) {
        case Engine::automatic: return "auto";
        case Engine::lasserre: return "lasserre";
    }
    return "unknown";
}

// Volume, and whatever `out` asks for, of the cell {x : R x <= f} (f = nullptr: tied).
inline CellSummary compute_cell(Engine engine, const double* R, const double* f, int n,
                                const CellOutputs& out = {}) noexcept {
    switch (engine) {
        case Engine::automatic:
        case Engine::lasserre:
        default: return lasserre_cell(R, f, n, out);
    }
}

}  // namespace vorotrack
