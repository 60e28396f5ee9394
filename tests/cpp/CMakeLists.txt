# C++ tests of the header-only core, a standalone project:
#
#   cmake -S tests/cpp -B build/cpp                            # plain, -O2
#   cmake -S tests/cpp -B build/cpp-san -DVOROTRACK_SANITIZE=ON  # ASan + UBSan
#   cmake --build build/cpp -j && ctest --test-dir build/cpp --output-on-failure
#
# Every target is compiled with -Wall -Wextra -Werror.  tests/test_cpp.py runs both
# configurations from pytest.
cmake_minimum_required(VERSION 3.18)
project(vorotrack_cpp_tests LANGUAGES CXX)

option(VOROTRACK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

get_filename_component(VOROTRACK_INCLUDE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../../include" ABSOLUTE)
find_package(Threads REQUIRED)

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  message(FATAL_ERROR "the vorotrack C++ tests need GCC or Clang (got ${CMAKE_CXX_COMPILER_ID})")
endif()

set(VOROTRACK_TEST_FLAGS -Wall -Wextra -Werror)
set(VOROTRACK_TEST_LINK_FLAGS "")
if(VOROTRACK_SANITIZE)
  # -fno-sanitize-recover=all: any undefined behaviour aborts, so the test fails.
  # float-cast-overflow (a double out of an integer's range converted to it) is not part of
  # GCC's "undefined" group.
  list(APPEND VOROTRACK_TEST_FLAGS -O1 -g -fsanitize=address,undefined,float-cast-overflow
       -fno-omit-frame-pointer -fno-sanitize-recover=all)
  list(APPEND VOROTRACK_TEST_LINK_FLAGS -fsanitize=address,undefined,float-cast-overflow)
else()
  list(APPEND VOROTRACK_TEST_FLAGS -O2)
endif()

function(vorotrack_test_executable name source)
  add_executable(${name} ${source})
  target_include_directories(${name} PRIVATE ${VOROTRACK_INCLUDE_DIR})
  target_compile_options(${name} PRIVATE ${VOROTRACK_TEST_FLAGS})
  target_link_options(${name} PRIVATE ${VOROTRACK_TEST_LINK_FLAGS})
  target_link_libraries(${name} PRIVATE Threads::Threads)
endfunction()

enable_testing()
set(VOROTRACK_TEST_ENV
    "ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:halt_on_error=1"
    "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")

# The core's tests, one ctest test per group (test_core runs every group without argument).
vorotrack_test_executable(test_core test_core.cpp)
foreach(group known_cells degenerate gradient batch limits no_allocation tracker range)
  add_test(NAME core.${group} COMMAND test_core ${group})
  set_tests_properties(core.${group} PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 300)
endforeach()

# The tracker's restore and import paths on damaged buffers, one ctest test per group.
vorotrack_test_executable(test_restore test_restore.cpp)
foreach(group header cell_state format2 mutations batch_inputs reference)
  add_test(NAME restore.${group} COMMAND test_restore ${group})
  set_tests_properties(restore.${group} PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 600)
endforeach()

# The tracker's untied rows, open cells and folded step; the format-3 save fixture in data/
# (its generator, data/make_format3_save.cpp, is built against an earlier revision's headers
# by hand, not here).
vorotrack_test_executable(test_tracking test_tracking.cpp)
target_compile_definitions(test_tracking PRIVATE VOROTRACK_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
foreach(group untied_gradient untied_tracking untied_state format3 open_cells folded_step)
  add_test(NAME tracking.${group} COMMAND test_tracking ${group})
  set_tests_properties(tracking.${group} PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 300)
endforeach()

# A DEM code's view: only the public header, the FCC cell's volume and gradient.
vorotrack_test_executable(fcc_example fcc_example.cpp)
add_test(NAME fcc_example COMMAND fcc_example)
set_tests_properties(fcc_example PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 60)

# The row policy (particle_rows.hpp): Jacobians, tie rule, keys, ParticleCells' rows.
vorotrack_test_executable(particle_rows_check particle_rows_check.cpp)
add_test(NAME particle_rows COMMAND particle_rows_check)
set_tests_properties(particle_rows PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 300)

# The cell search (cell_search.hpp) against brute force with the Lasserre engine.
vorotrack_test_executable(cell_search_check cell_search_check.cpp)
add_test(NAME cell_search COMMAND cell_search_check)
set_tests_properties(cell_search PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 600)

# The per-step logic of tracked particles (tracked_particles.hpp), driven as the fix drives it.
vorotrack_test_executable(tracked_cells_check tracked_cells_check.cpp)
add_test(NAME tracked_cells COMMAND tracked_cells_check)
set_tests_properties(tracked_cells PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 120)

# The filtered engine's incremental interface (its outputs are checked against clip's, bit
# for bit, by test_clip).
vorotrack_test_executable(test_convex_cell test_convex_cell.cpp)
add_test(NAME convex_cell COMMAND test_convex_cell)
set_tests_properties(convex_cell PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 120)

# The clipping engine's cross-check (written separately; optional here).
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/test_clip.cpp)
  vorotrack_test_executable(test_clip test_clip.cpp)
  if(VOROTRACK_SANITIZE)
    add_test(NAME clip COMMAND test_clip quick)  # fewer random cells under the sanitizers
  else()
    add_test(NAME clip COMMAND test_clip)
  endif()
  set_tests_properties(clip PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 600)
endif()

# Cutoff mode's certificates (face_certificate.hpp) against the engines' cells.
vorotrack_test_executable(face_certificate_check face_certificate_check.cpp)
add_test(NAME face_certificates COMMAND face_certificate_check)
set_tests_properties(face_certificates PROPERTIES ENVIRONMENT "${VOROTRACK_TEST_ENV}" TIMEOUT 300)
