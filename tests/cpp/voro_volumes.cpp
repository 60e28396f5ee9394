// Reference cell volumes from voro++ (Debian's voro++-dev), for tests/test_particles.py.
//
//   g++ -O2 voro_volumes.cpp -lvoro++ -o voro_volumes
//
// Reads from stdin:
//   radical 0|1                        plain Voronoi (container) or radical (container_poly)
//   box xlo xhi ylo yhi zlo zhi px py pz
//   tilt xy xz yz                      optional: a triclinic box, all axes periodic
//                                      (container_periodic[_poly], lo must be 0)
//   cylinder xc yc zc xa ya za rc      optional, repeatable: wall_cylinder
//   plane ax ay az d                   optional, repeatable: wall_plane, ax x + ay y + az z <= d
//   particles n
//   id x y z r                         n lines
// Writes one line per particle, "id volume" (%.17g), in input order; 0 for a particle whose
// cell voro++ does not compute (removed by a wall, or an empty power cell).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "voro++/voro++.hh"

using namespace voro;

struct Particle {
    int id;
    double x, y, z, r;
};

template <class Container, class Loop>
void collect(Container& con, Loop& loop, std::map<int, double>& vol) {
    voronoicell c;
    if (loop.start()) do {
            if (con.compute_cell(c, loop)) vol[loop.pid()] = c.volume();
        } while (loop.inc());
}

int main() {
    int radical = 0;
    double lo[3] = {0, 0, 0}, hi[3] = {1, 1, 1};
    int per[3] = {0, 0, 0};
    bool tri = false;
    double xy = 0, xz = 0, yz = 0;
    std::vector<std::vector<double>> cylinders, planes;
    std::vector<Particle> parts;
    char word[64];
    while (std::scanf("%63s", word) == 1) {
        std::string w(word);
        if (w == "radical") {
            if (std::scanf("%d", &radical) != 1) return 2;
        } else if (w == "box") {
            if (std::scanf("%lf %lf %lf %lf %lf %lf %d %d %d", &lo[0], &hi[0], &lo[1], &hi[1], &lo[2], &hi[2], &per[0],
                           &per[1], &per[2]) != 9)
                return 2;
        } else if (w == "tilt") {
            if (std::scanf("%lf %lf %lf", &xy, &xz, &yz) != 3) return 2;
            tri = true;
        } else if (w == "cylinder") {
            std::vector<double> c(7);
            for (double& v : c)
                if (std::scanf("%lf", &v) != 1) return 2;
            cylinders.push_back(c);
        } else if (w == "plane") {
            std::vector<double> p(4);
            for (double& v : p)
                if (std::scanf("%lf", &v) != 1) return 2;
            planes.push_back(p);
        } else if (w == "particles") {
            int n;
            if (std::scanf("%d", &n) != 1) return 2;
            parts.resize(n);
            for (Particle& p : parts)
                if (std::scanf("%d %lf %lf %lf %lf", &p.id, &p.x, &p.y, &p.z, &p.r) != 5) return 2;
        } else {
            std::fprintf(stderr, "unknown keyword %s\n", word);
            return 2;
        }
    }
    const double vol_box = (hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
    const double spacing = std::cbrt(vol_box / std::max<size_t>(1, parts.size()) * 5.0);  // ~5 per block
    int nb[3];
    for (int a = 0; a < 3; ++a) nb[a] = std::max(1, static_cast<int>((hi[a] - lo[a]) / spacing));
    std::map<int, double> vol;
    std::vector<wall_cylinder*> wc;
    std::vector<wall_plane*> wp;
    for (size_t k = 0; k < cylinders.size(); ++k) {
        const auto& c = cylinders[k];
        wc.push_back(new wall_cylinder(c[0], c[1], c[2], c[3], c[4], c[5], c[6], -7 - static_cast<int>(k)));
    }
    for (size_t k = 0; k < planes.size(); ++k) {
        const auto& p = planes[k];
        wp.push_back(new wall_plane(p[0], p[1], p[2], p[3], -100 - static_cast<int>(k)));
    }
    if (tri) {
        if (lo[0] != 0 || lo[1] != 0 || lo[2] != 0 || !per[0] || !per[1] || !per[2]) {
            std::fprintf(stderr, "tilt needs lo = 0 and all axes periodic\n");
            return 2;
        }
        const double bx = hi[0], by = hi[1], bz = hi[2];
        if (radical) {
            container_periodic_poly con(bx, xy, by, xz, yz, bz, nb[0], nb[1], nb[2], 8);
            for (const Particle& p : parts) con.put(p.id, p.x, p.y, p.z, p.r);
            c_loop_all_periodic loop(con);
            collect(con, loop, vol);
        } else {
            container_periodic con(bx, xy, by, xz, yz, bz, nb[0], nb[1], nb[2], 8);
            for (const Particle& p : parts) con.put(p.id, p.x, p.y, p.z);
            c_loop_all_periodic loop(con);
            collect(con, loop, vol);
        }
    } else if (radical) {
        container_poly con(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], nb[0], nb[1], nb[2], per[0], per[1], per[2], 8);
        for (auto* w : wc) con.add_wall(w);
        for (auto* w : wp) con.add_wall(w);
        for (const Particle& p : parts) con.put(p.id, p.x, p.y, p.z, p.r);
        c_loop_all loop(con);
        collect(con, loop, vol);
    } else {
        container con(lo[0], hi[0], lo[1], hi[1], lo[2], hi[2], nb[0], nb[1], nb[2], per[0], per[1], per[2], 8);
        for (auto* w : wc) con.add_wall(w);
        for (auto* w : wp) con.add_wall(w);
        for (const Particle& p : parts) con.put(p.id, p.x, p.y, p.z);
        c_loop_all loop(con);
        collect(con, loop, vol);
    }
    for (const Particle& p : parts) {
        auto it = vol.find(p.id);
        std::printf("%d %.17g\n", p.id, it == vol.end() ? 0.0 : it->second);
    }
    for (auto* w : wc) delete w;
    for (auto* w : wp) delete w;
    return 0;
}
