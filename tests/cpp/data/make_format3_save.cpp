// Writes format3_save.txt: the save (one value per line, its 64 bits in hex: ids are bit
// copies, often NaN patterns, which no decimal or %a text keeps) of the fixture scenario after
// six steps, made by the tracker as it was before untied rows and recession directions
// (save format 3).  test_tracking's format3 group restores it.  Regenerate with the headers
// of that revision:
//   git archive 56b50c9 include | tar -x -C /tmp/old
//   g++ -std=c++17 -O2 -I/tmp/old/include -Itests/cpp tests/cpp/data/make_format3_save.cpp -o /tmp/mk -pthread
//   /tmp/mk > tests/cpp/data/format3_save.txt
#include <cinttypes>
#include <cstdio>
#include <cstring>

#include "tracker_fixture.hpp"

int main() {
    vorotrack::VolumeTracker t = vorotrack_test::fixture_tracker();
    std::vector<double> v;
    vorotrack_test::fixture_steps(t, 0, 6, v);
    for (double x : t.save()) {
        std::uint64_t bits;
        std::memcpy(&bits, &x, sizeof bits);
        std::printf("%016" PRIx64 "\n", bits);
    }
    return 0;
}
