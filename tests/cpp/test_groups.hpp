// The C++ tests' checks and their driver (test_core, test_restore): CHECK / CHECK_NEAR count
// into one pair of counters, and run_groups runs the named group (or every group) and
// reports per group.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstring>

namespace vorotrack_test {

inline int g_failures = 0;
inline int g_checks = 0;

struct Group {
    const char* name;
    void (*fn)();
};

// Runs groups[0, count) (only the one named argv[1] when given); 0 when every check held,
// 1 on a failed check, 2 for an unknown group name.
inline int run_groups(const Group* groups, int count, int argc, char** argv) {
    int ran = 0;
    for (int i = 0; i < count; ++i) {
        const Group& g = groups[i];
        if (argc > 1 && std::strcmp(argv[1], g.name) != 0) continue;
        const int f0 = g_failures, c0 = g_checks;
        g.fn();
        std::printf("%-14s %6d checks, %d failed\n", g.name, g_checks - c0, g_failures - f0);
        ++ran;
    }
    if (ran == 0) {
        std::fprintf(stderr, "unknown test group '%s'\n", argc > 1 ? argv[1] : "");
        return 2;
    }
    std::printf("%s: %d checks, %d failures\n", g_failures ? "FAILED" : "OK", g_checks, g_failures);
    return g_failures ? 1 : 0;
}

}  // namespace vorotrack_test

#define CHECK(cond)                                                                       \
    do {                                                                                  \
        ++vorotrack_test::g_checks;                                                       \
        if (!(cond)) {                                                                    \
            ++vorotrack_test::g_failures;                                                 \
            std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                                 \
    } while (0)

#define CHECK_NEAR(a, b, tol)                                                                     \
    do {                                                                                          \
        ++vorotrack_test::g_checks;                                                               \
        const double a_ = (a), b_ = (b), t_ = (tol);                                              \
        if (!(std::fabs(a_ - b_) <= t_)) {                                                        \
            ++vorotrack_test::g_failures;                                                         \
            std::fprintf(stderr, "%s:%d: CHECK_NEAR failed: %s = %.17g, %s = %.17g, tol %.3g\n", \
                         __FILE__, __LINE__, #a, a_, #b, b_, t_);                                 \
        }                                                                                         \
    } while (0)
