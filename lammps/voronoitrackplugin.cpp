/* ----------------------------------------------------------------------
   voronoitrackplugin.cpp - registers fix voronoi/track with LAMMPS.

   Part of the vorotrack LAMMPS plugin.  Licensed under the GNU General Public
   License version 2 (see LICENSE in this folder), like LAMMPS itself.
------------------------------------------------------------------------- */

#include "fix_voronoi_track.h"

#include "lammps.h"

#include <string>

using namespace LAMMPS_NS;

// The PyPI wheel does not ship lammpsplugin.h; this is the registration interface of the
// LAMMPS plugin documentation (Developer_plugins), declared here with C linkage.
extern "C" {
typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);
typedef struct {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;
} lammpsplugin_t;
typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);
void lammpsplugin_init(void *, void *, void *);
}

static Fix *voronoi_track_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixVoronoiTrack(lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  // The wheel has no version.h either: take the version of the running instance.  LAMMPS
  // keeps a copy of the struct (and of its pointers) for the lifetime of the process, so the
  // string lives in static storage, not in the (possibly short-lived) LAMMPS instance.
  static std::string version;
  if (version.empty()) version = static_cast<LAMMPS *>(lmp)->version;

  lammpsplugin_t plugin;
  auto register_plugin = (lammpsplugin_regfunc) regfunc;
  plugin.version = version.c_str();
  plugin.style = "fix";
  plugin.name = "voronoi/track";
  plugin.info = "fix voronoi/track: tracked Voronoi-cell volumes (vorotrack)";
  plugin.author = "the vorotrack developers";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &voronoi_track_creator;
  plugin.handle = handle;
  (*register_plugin)(&plugin, lmp);
}
