// The benchmarks' cell file: m (int64), offsets (m + 1 int64), then the rows (3 doubles
// each), as bench/run.py and bench/engine_probe.py write it.  Shared by cells_bench.cpp and
// engine_probe.cpp.
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <vector>

struct Cells {
    int64_t m = 0;
    std::vector<int64_t> offsets;
    std::vector<double> R;
    int rows(int64_t c) const { return static_cast<int>(offsets[c + 1] - offsets[c]); }
    const double* cell(int64_t c) const { return R.data() + 3 * offsets[c]; }
};

// The cells of `path`; a file that cannot be read ends the program with status 2.
inline Cells read_cells(const char* path, const char* program) {
    Cells c;
    std::ifstream in(path, std::ios::binary);
    in.read(reinterpret_cast<char*>(&c.m), sizeof c.m);
    c.offsets.resize(static_cast<size_t>(c.m + 1));
    in.read(reinterpret_cast<char*>(c.offsets.data()), sizeof(int64_t) * (c.m + 1));
    c.R.resize(static_cast<size_t>(3 * c.offsets[c.m]));
    in.read(reinterpret_cast<char*>(c.R.data()), sizeof(double) * c.R.size());
    if (!in) {
        std::fprintf(stderr, "%s: cannot read %s\n", program, path);
        std::exit(2);
    }
    return c;
}
