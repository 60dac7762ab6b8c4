# The engine in five parts, each a shared library of its own folder (PART/include/rubble/engine/
# holds its public headers, PART/src/ its sources and private headers; docs/ARCHITECTURE.md):
#
#   records   rubble::records    the plain data: scene, run records, outcomes, frame generator
#   physics   rubble::physics    model, element laws, contact, integrators, static solver
#   scenefile rubble::scenefile  scene files (TOML, toml++)
#   runfile   rubble::runfile    run files (HDF5, libdeflate), XDMF sidecar, CSV cells
#   run       rubble::run        the simulation and its run loop (physics + runfile)
#
# physics, scenefile and runfile each need records only, and none of them another; run ties
# physics and runfile together. Only Eigen and OpenMP are public dependencies: toml++, HDF5
# and libdeflate stay inside scenefile and runfile. rubble::engine links all five (the
# umbrella that the analysis, the renderer, the CLI and the Python module use). The engine
# depends on no other rubble module.

# rubble_engine_part(NAME DIR): the library rubble_NAME (alias rubble::NAME) of DIR/src/*.cpp,
# with DIR/include public.
function(rubble_engine_part name dir)
  file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/src/*.cpp)
  rubble_add_library(rubble_${name} ${_sources})
  add_library(rubble::${name} ALIAS rubble_${name})
  target_include_directories(rubble_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${dir}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(rubble_${name} PUBLIC rubble_options
    PRIVATE $<BUILD_INTERFACE:rubble_warnings>)
endfunction()
# The parts, in the order of their dependencies; the install (cmake/install.cmake) and the
# package (rubbleConfig.cmake) iterate this list.
set(RUBBLE_ENGINE_PARTS records physics scenefile runfile run CACHE INTERNAL "")

rubble_engine_part(records records)
target_link_libraries(rubble_records PUBLIC Eigen3::Eigen)

rubble_engine_part(physics physics)
target_link_libraries(rubble_physics PUBLIC rubble_records Eigen3::Eigen OpenMP::OpenMP_CXX)

rubble_engine_part(scenefile scenefile)
if(RUBBLE_SANITIZE)
  # The TOML parser compiled into the scene reader (header-only toml++, the same headers), so
  # that the sanitizers and the fuzzer's coverage see into it; Debian's libtomlplusplus.so is
  # not instrumented. The ordinary build links that library.
  get_target_property(_toml_include tomlplusplus::tomlplusplus INTERFACE_INCLUDE_DIRECTORIES)
  add_library(rubble_toml_header_only INTERFACE)
  target_include_directories(rubble_toml_header_only SYSTEM INTERFACE ${_toml_include})
  # toml++'s internal assertions off, as in Debian's library (built with NDEBUG; with g++ its
  # TOML_ASSERT_ASSUME is then no check at all): toml++ 3.3.0 asserts that a table header's
  # key starts with a key character, which `[ }x]` or `[&` break (marzer/tomlplusplus #294;
  # the parser then reports the syntax error, exit 2). Our own assert()s stay on. The macro
  # is set in scene_io.cpp (RUBBLE_TOML_NO_ASSERT): CMake drops function-like definitions.
  target_compile_definitions(rubble_toml_header_only INTERFACE TOML_HEADER_ONLY=1
    RUBBLE_TOML_NO_ASSERT=1)
  # Not installed (cmake/install.cmake): the instrumented tree is for the checks only.
  set(_rubble_toml $<BUILD_INTERFACE:rubble_toml_header_only>)
else()
  set(_rubble_toml tomlplusplus::tomlplusplus)
endif()
target_link_libraries(rubble_scenefile PUBLIC rubble_records PRIVATE ${_rubble_toml})

rubble_engine_part(runfile runfile)
target_include_directories(rubble_runfile SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
# OpenMP: the writer packs a frame's compressed rows on the run's threads.
target_link_libraries(rubble_runfile PUBLIC rubble_records
  PRIVATE ${HDF5_C_LIBRARIES} PkgConfig::LIBDEFLATE OpenMP::OpenMP_CXX)
target_compile_definitions(rubble_runfile PRIVATE ${HDF5_C_DEFINITIONS}
  RUBBLE_VERSION="${PROJECT_VERSION}")

rubble_engine_part(run run)
target_link_libraries(rubble_run PUBLIC rubble_physics rubble_runfile)

# The umbrella: every part.
add_library(rubble_engine INTERFACE)
add_library(rubble::engine ALIAS rubble_engine)
target_link_libraries(rubble_engine INTERFACE rubble_records rubble_physics rubble_scenefile
  rubble_runfile rubble_run)
