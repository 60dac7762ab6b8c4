# rubble::engine — model, element laws, integrators, scene input, HDF5 run files.
# Depends on no other rubble module.
file(GLOB RUBBLE_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rubble_add_library(rubble_engine ${RUBBLE_ENGINE_SOURCES})
add_library(rubble::engine ALIAS rubble_engine)
target_include_directories(rubble_engine PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(rubble_engine SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
if(RUBBLE_SANITIZE)
  # The TOML parser compiled into the engine (header-only toml++, the same headers), so that
  # the sanitizers and the fuzzer's coverage see into it; Debian's libtomlplusplus.so is not
  # instrumented. The ordinary build links that library.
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
target_link_libraries(rubble_engine
  PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX rubble_options
  PRIVATE $<BUILD_INTERFACE:rubble_warnings> ${_rubble_toml} ${HDF5_C_LIBRARIES} PkgConfig::LIBDEFLATE)
target_compile_definitions(rubble_engine PRIVATE ${HDF5_C_DEFINITIONS}
  RUBBLE_VERSION="${PROJECT_VERSION}")
