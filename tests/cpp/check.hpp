// The failure count and check() shared by the standalone C++ check programs
// (*_check.cpp): each failed check prints its name and value and is counted; main()
// returns non-zero when any failed.
#pragma once

#include <cstdio>

static int failures = 0;

[[maybe_unused]] static void check(bool ok, const char* what, double value = 0.0) {
    if (!ok) {
        std::printf("FAIL %s (%.6e)\n", what, value);
        ++failures;
    }
}
