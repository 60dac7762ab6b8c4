cmake_minimum_required(VERSION 3.20)
project(rubble VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "DEM progressive-collapse simulator for RC frames")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
include(GNUInstallDirs)

option(RUBBLE_WITH_RENDER "Build the VTK/OSMesa renderer (rubble::render)" ON)
option(RUBBLE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(RUBBLE_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(RUBBLE_NATIVE "Optimise for the build machine (-march=native)" OFF)
option(RUBBLE_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
# The libFuzzer targets (tests/fuzz/): clang only; implies RUBBLE_SANITIZE and adds coverage
# instrumentation (-fsanitize=fuzzer-no-link) to every rubble target. docs/RELIABILITY.md 7.
option(RUBBLE_FUZZ "Build the libFuzzer targets (clang; implies RUBBLE_SANITIZE)" OFF)
# ctest entries (labels sanitize, fuzz) that build a second, instrumented tree with clang-14 in
# BUILD/sanitize (scripts/build-sanitize.sh) and run the reduced test set and the fuzzers there.
option(RUBBLE_SANITIZE_CHECKS
  "Register the sanitizer and fuzzing checks (ctest -L 'sanitize|fuzz'; needs clang-14)" ON)
if(RUBBLE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "RUBBLE_FUZZ needs clang (CXX=clang++-14): libFuzzer is clang's")
  endif()
  set(RUBBLE_SANITIZE ON)
endif()

# Compiler flags live on small INTERFACE targets, not in global flags.
add_library(rubble_warnings INTERFACE)
target_compile_options(rubble_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter>)
add_library(rubble_options INTERFACE)
if(RUBBLE_NATIVE)
  target_compile_options(rubble_options INTERFACE -march=native)
endif()
if(RUBBLE_SANITIZE)
  # Every undefined-behaviour report is fatal (-fno-sanitize-recover), so that a test or a
  # fuzzer fails on it instead of printing and going on.
  target_compile_options(rubble_options INTERFACE -fsanitize=address,undefined
    -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(rubble_options INTERFACE -fsanitize=address,undefined)
endif()
if(RUBBLE_FUZZ)
  target_compile_options(rubble_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
# libdeflate (Debian's libdeflate-dev): the run writer deflates the frames' rows with it
# (engine/runfile/src/row_packer.hpp); no CMake package of its own in Debian 12, a pkg-config one.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBDEFLATE REQUIRED IMPORTED_TARGET GLOBAL libdeflate)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Boost 1.74 REQUIRED)  # Boost.Graph is header-only
find_package(nlohmann_json 3 REQUIRED)
option(RUBBLE_WITH_MPI "rubble sweep farms points over MPI ranks when MPI is found" ON)
option(RUBBLE_WITH_PYTHON
  "Build the Python module (import rubble) when Python 3 and pybind11 are found" ON)

# The Python module (python/): pybind11 over Debian's /usr/bin/python3 first (a pyenv python3
# earlier on PATH may lack numpy and h5py). Without Python 3 or pybind11 the rest still builds.
set(RUBBLE_PYTHON OFF)
if(RUBBLE_WITH_PYTHON)
  if(NOT Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python 3 interpreter")
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  if(Python3_FOUND)
    find_package(pybind11 2.6 CONFIG QUIET)
  endif()
  if(Python3_FOUND AND pybind11_FOUND)
    set(RUBBLE_PYTHON ON)
    set(RUBBLE_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
    # Installed into the prefix's site-packages layout of that interpreter: Debian's python3
    # (its sysconfig scheme posix_local) looks in PREFIX/lib/python3.X/dist-packages for
    # /usr and /usr/local, a venv or another Python in PREFIX/lib/python3.X/site-packages.
    # Worked out at each configure (for the interpreter of now) unless given:
    # -DRUBBLE_INSTALL_PYTHONDIR=... (relative to the prefix).
    if(NOT RUBBLE_INSTALL_PYTHONDIR)
      execute_process(COMMAND ${Python3_EXECUTABLE} -c
        "import sysconfig; print('dist' if sysconfig.get_default_scheme() == 'posix_local' else 'site')"
        OUTPUT_VARIABLE _py_kind OUTPUT_STRIP_TRAILING_WHITESPACE)
      set(RUBBLE_INSTALL_PYTHONDIR
        "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/${_py_kind}-packages")
    endif()
    message(STATUS "Python module: ${Python3_EXECUTABLE} ${Python3_VERSION}, "
                   "pybind11 ${pybind11_VERSION} (PYTHONPATH=${RUBBLE_PYTHON_DIR})")
  else()
    message(STATUS "Python module: skipped (needs Python 3 development files and pybind11: "
                   "python3-dev pybind11-dev, scripts/install-deps.sh)")
  endif()
endif()

# The libraries are shared (librubble_physics.so.0.1, ...; cmake/install.cmake versions them):
# position-independent code everywhere, without semantic interposition so that calls inside a
# library are inlined and bound locally as in a PIE executable (-Bsymbolic-functions at link
# time binds the calls between its files); docs/install.md.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
add_compile_options($<$<CXX_COMPILER_ID:GNU,Clang>:-fno-semantic-interposition>)
function(rubble_add_library name)
  add_library(${name} SHARED ${ARGN})
  target_link_options(${name} PRIVATE LINKER:-Bsymbolic-functions)
endfunction()

add_subdirectory(engine)
add_subdirectory(analysis)
if(RUBBLE_WITH_RENDER)
  add_subdirectory(render)
endif()
add_subdirectory(apps)

if(RUBBLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(RUBBLE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# After tests/ (enable_testing): python/ registers its pytest suite with ctest.
if(RUBBLE_PYTHON)
  add_subdirectory(python)
endif()
include(cmake/install.cmake)
include(cmake/package.cmake)
