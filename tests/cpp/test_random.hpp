// Random numbers and rotations for the C++ tests (test_core, test_clip): splitmix64, so
// that every test draws the same cells on every platform.
#pragma once

#include <cmath>
#include <cstdint>

namespace vorotrack_test {

struct Rng {
    std::uint64_t s;
    // salt keeps the streams of test programs that use the same seeds apart
    explicit Rng(std::uint64_t seed, std::uint64_t salt) : s(seed * 0x9E3779B97F4A7C15ull + salt) {}
    std::uint64_t next() {  // splitmix64
        std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
    double uniform(double a, double b) { return a + (b - a) * uniform(); }
    double normal() {  // Box-Muller
        const double u1 = std::fmax(uniform(), 1e-300), u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
    }
    void unit(double* v) {  // uniform on the sphere
        double n2;
        do {
            v[0] = normal(), v[1] = normal(), v[2] = normal();
            n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        } while (n2 < 1e-12);
        const double n = std::sqrt(n2);
        v[0] /= n, v[1] /= n, v[2] /= n;
    }
};

struct Rot {
    double m[3][3];
    void apply(const double* a, double* b) const {
        for (int i = 0; i < 3; ++i) b[i] = m[i][0] * a[0] + m[i][1] * a[1] + m[i][2] * a[2];
    }
};

inline Rot random_rotation(Rng& rng) {  // from a uniformly random unit quaternion
    double q[4], n = 0.0;
    for (double& c : q) c = rng.normal(), n += c * c;
    n = std::sqrt(n);
    for (double& c : q) c /= n;
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    Rot r;
    r.m[0][0] = 1 - 2 * (y * y + z * z), r.m[0][1] = 2 * (x * y - w * z), r.m[0][2] = 2 * (x * z + w * y);
    r.m[1][0] = 2 * (x * y + w * z), r.m[1][1] = 1 - 2 * (x * x + z * z), r.m[1][2] = 2 * (y * z - w * x);
    r.m[2][0] = 2 * (x * z - w * y), r.m[2][1] = 2 * (y * z + w * x), r.m[2][2] = 1 - 2 * (x * x + y * y);
    return r;
}

}  // namespace vorotrack_test
