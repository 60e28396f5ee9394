cmake_minimum_required(VERSION 3.18)
project(vorotrack LANGUAGES CXX)

# The core is header-only: a C++ code just adds include/ to its include path.
add_library(vorotrack_core INTERFACE)
target_include_directories(vorotrack_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(vorotrack_core INTERFACE cxx_std_17)

if(SKBUILD)
  find_package(Python 3.9 COMPONENTS Interpreter Development.Module REQUIRED)
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
    OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
  find_package(nanobind CONFIG REQUIRED)
  find_package(Threads REQUIRED)
  nanobind_add_module(_core NB_STATIC NOMINSIZE src/vorotrack/_core.cpp src/vorotrack/_particles_bind.cpp
                     src/vorotrack/_names_bind.cpp
                     src/vorotrack/_tracked_bind.cpp)
  target_link_libraries(_core PRIVATE vorotrack_core Threads::Threads)
  install(TARGETS _core LIBRARY DESTINATION vorotrack)
endif()
