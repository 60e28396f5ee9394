// A small deterministic tracking scenario shared by the save-format fixture's generator
// (tests/cpp/data/make_format3_save.cpp, built against an earlier revision's headers) and
// test_tracking's format3 group: five bounded random cells and one open cone, tied rows,
// the tolerance rule, stepped under small random scalings.  Only the public step API that
// every save format's tracker has is used.
#pragma once

#include <vorotrack/vorotrack.hpp>

#include <cstdint>
#include <vector>

#include "test_random.hpp"

namespace vorotrack_test {

struct FixtureCells {
    std::vector<double> R;
    std::vector<int64_t> keys, offsets{0}, ids;
};

inline FixtureCells fixture_cells() {
    Rng rng(2024, 77);
    FixtureCells f;
    for (int c = 0; c < 6; ++c) {
        const int n = c == 5 ? 3 : 8 + c;
        for (int k = 0; k < n; ++k) {
            double u[3];
            rng.unit(u);
            if (c == 5) u[2] = -std::fabs(u[2]) - 0.5;  // every normal below the plane z = 0: open upward
            const double s = rng.uniform(0.45, 0.5) / std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
            for (double v : u) f.R.push_back(s * v);
            f.keys.push_back(100 * c + k);
        }
        if (c < 5)  // bounded for certain: the six axis rows at distance 0.6
            for (int a = 0; a < 6; ++a) {
                for (int l = 0; l < 3; ++l) f.R.push_back(l == a / 2 ? (a % 2 ? -0.6 : 0.6) : 0.0);
                f.keys.push_back(100 * c + 50 + a);
            }
        f.offsets.push_back(static_cast<int64_t>(f.keys.size()));
        f.ids.push_back(c == 3 ? -5 : 7 * c);  // a negative id goes to the hash map
    }
    return f;
}

inline vorotrack::VolumeTracker fixture_tracker() {
    return vorotrack::VolumeTracker(1e-3, 1.0, vorotrack::TrackMode::approx, vorotrack::Engine::automatic,
                                    vorotrack::UpdateRule::tolerance, 1e-5);
}

// Step `steps` times from step `first` on (the scalings depend on the step number only);
// the volumes of every step appended to `volumes`.
inline void fixture_steps(vorotrack::VolumeTracker& t, int first, int steps, std::vector<double>& volumes) {
    FixtureCells f = fixture_cells();
    const int64_t m = static_cast<int64_t>(f.ids.size());
    for (int s = 0; s < first + steps; ++s) {
        Rng rng(31 + static_cast<std::uint64_t>(s), 5);
        for (double& x : f.R) x *= 1.0 + 1e-4 * rng.uniform(-1.0, 1.0);
        if (s < first) continue;
        std::vector<double> v(static_cast<size_t>(m));
        vorotrack::StepOutputs out;
        out.volumes = v.data();
        t.step(f.R.data(), f.keys.data(), f.offsets.data(), m, f.ids.data(), nullptr, out);
        volumes.insert(volumes.end(), v.begin(), v.end());
    }
}

}  // namespace vorotrack_test
