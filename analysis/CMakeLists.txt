# rubble::analysis — fragments, demolition ratio, classification; reads run files.
# Depends on the engine's run files (rubble::runfile, with rubble::records), not on its physics;
# Boost.Graph (header-only) inside its sources only, so a consumer needs no Boost. It reads run
# files only through rubble::RunReader (the engine owns the HDF5 layout).
file(GLOB RUBBLE_ANALYSIS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rubble_add_library(rubble_analysis ${RUBBLE_ANALYSIS_SOURCES})
add_library(rubble::analysis ALIAS rubble_analysis)
target_include_directories(rubble_analysis PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rubble_analysis PUBLIC rubble::runfile
                      PRIVATE $<BUILD_INTERFACE:rubble_warnings> $<BUILD_INTERFACE:Boost::boost>
                              nlohmann_json::nlohmann_json)
