# Build of the LAMMPS plugin `fix voronoi/track` (voronoitrackplugin.so) against the PyPI
# wheels lammps==2025.7.22.4.0 and mpich.  Used by `pip install ./lammps` (scikit-build-core)
# and usable on its own:  cmake -S lammps -B build-plugin && cmake --build build-plugin
#
# Licence: GPL-2.0 (see LICENSE in this folder); the vorotrack core in ../include is BSD-3.
cmake_minimum_required(VERSION 3.18)
project(voronoitrackplugin LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

# --- the vorotrack core (header-only, BSD-3) -------------------------------------------
set(VOROTRACK_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../include" CACHE PATH
    "Directory that holds vorotrack/vorotrack.hpp")
if(NOT EXISTS "${VOROTRACK_INCLUDE_DIR}/vorotrack/vorotrack.hpp")
  message(FATAL_ERROR "vorotrack core headers not found in ${VOROTRACK_INCLUDE_DIR}; build from "
                      "the vorotrack repository (pip install ./lammps) or set VOROTRACK_INCLUDE_DIR")
endif()

# --- the LAMMPS and MPICH wheels, located through the Python that builds us ------------
# The wheel's own cmake/LAMMPS config computes a wrong prefix, so the imported targets are
# defined here from the files the wheels install (see README.md, "Build").
find_package(Python3 COMPONENTS Interpreter REQUIRED)
execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c [=[
import importlib.metadata as md, importlib.util, os
spec = importlib.util.find_spec("lammps")
if spec is None:
    raise SystemExit("the lammps wheel is not installed")
lmp = os.path.dirname(spec.origin)
mpi_h = mpi_lib = None
for f in md.files("mpich") or []:
    p = os.path.realpath(str(f.locate()))
    if p.endswith(os.sep + "mpi.h"):
        mpi_h = os.path.dirname(p)
    if os.path.basename(p) == "libmpi.so.12":
        mpi_lib = p
if not (mpi_h and mpi_lib):
    raise SystemExit("the mpich wheel (mpi.h, libmpi.so.12) is not installed")
print(";".join([lmp, mpi_h, mpi_lib, md.version("lammps")]), end="")
]=]
  OUTPUT_VARIABLE _wheels RESULT_VARIABLE _wheels_rc ERROR_VARIABLE _wheels_err)
if(NOT _wheels_rc EQUAL 0)
  message(FATAL_ERROR "Cannot locate the lammps/mpich wheels: ${_wheels_err}\n"
                      "Install them first: pip install lammps==2025.7.22.4.0 mpich")
endif()
list(GET _wheels 0 LAMMPS_WHEEL_DIR)
list(GET _wheels 1 MPICH_INCLUDE_DIR)
list(GET _wheels 2 MPICH_LIBRARY)
list(GET _wheels 3 LAMMPS_WHEEL_VERSION)
message(STATUS "LAMMPS wheel ${LAMMPS_WHEEL_VERSION} in ${LAMMPS_WHEEL_DIR}")
message(STATUS "MPICH headers ${MPICH_INCLUDE_DIR}, library ${MPICH_LIBRARY}")
if(NOT LAMMPS_WHEEL_VERSION STREQUAL "2025.7.22.4.0")
  message(WARNING "fix voronoi/track is pinned to lammps==2025.7.22.4.0, found ${LAMMPS_WHEEL_VERSION}")
endif()
if(NOT EXISTS "${LAMMPS_WHEEL_DIR}/include/lammps/fix.h")
  message(FATAL_ERROR "The lammps wheel in ${LAMMPS_WHEEL_DIR} ships no C++ headers")
endif()

if(NOT TARGET MPICH::mpi)
  add_library(MPICH::mpi SHARED IMPORTED)
  set_target_properties(MPICH::mpi PROPERTIES
    IMPORTED_LOCATION "${MPICH_LIBRARY}"
    IMPORTED_NO_SONAME FALSE
    INTERFACE_INCLUDE_DIRECTORIES "${MPICH_INCLUDE_DIR}")
endif()
if(NOT TARGET LAMMPS::lammps)
  add_library(LAMMPS::lammps SHARED IMPORTED)
  set_target_properties(LAMMPS::lammps PROPERTIES
    IMPORTED_LOCATION "${LAMMPS_WHEEL_DIR}/liblammps.so.0"
    INTERFACE_INCLUDE_DIRECTORIES "${LAMMPS_WHEEL_DIR}/include/lammps"
    INTERFACE_COMPILE_DEFINITIONS "LAMMPS_SMALLBIG"
    INTERFACE_LINK_LIBRARIES MPICH::mpi)
endif()

# --- the plugin -------------------------------------------------------------------------
add_library(voronoitrackplugin MODULE voronoitrackplugin.cpp fix_voronoi_track.cpp
            fix_voronoi_track_pressure.cpp)
target_include_directories(voronoitrackplugin PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}" "${VOROTRACK_INCLUDE_DIR}")
target_link_libraries(voronoitrackplugin PRIVATE LAMMPS::lammps)
# The name must end in plugin.so: LAMMPS autoloads only such files from LAMMPS_PLUGIN_PATH.
set_target_properties(voronoitrackplugin PROPERTIES PREFIX "" SUFFIX ".so"
                      SKIP_BUILD_RPATH TRUE INSTALL_RPATH "")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(voronoitrackplugin PRIVATE -Wall -Wextra -Wno-unused-parameter)
endif()

if(SKBUILD)
  install(TARGETS voronoitrackplugin LIBRARY DESTINATION vorotrack_lammps)
else()
  install(TARGETS voronoitrackplugin LIBRARY DESTINATION lib/lammps/plugins)
endif()
