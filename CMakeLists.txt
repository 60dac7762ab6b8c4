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

option(RUBBLE_WITH_RENDER "Build the VTK/OSMesa renderer (rubble::render)" ON)
option(RUBBLE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(RUBBLE_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(RUBBLE_NATIVE "Optimise for the build machine (-march=native)" OFF)
option(RUBBLE_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)

# Compiler flags live on small INTERFACE targets, not in global flags.
add_library(rubble_warnings INTERFACE)
target_compile_options(rubble_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter>)
add_library(rubble_options INTERFACE)
if(RUBBLE_NATIVE)
  target_compile_options(rubble_options INTERFACE -march=native)
endif()
if(RUBBLE_SANITIZE)
  target_compile_options(rubble_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(rubble_options INTERFACE -fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Boost 1.74 REQUIRED)  # Boost.Graph is header-only
find_package(nlohmann_json 3 REQUIRED)
option(RUBBLE_WITH_MPI "rubble sweep farms points over MPI ranks when MPI is found" ON)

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
