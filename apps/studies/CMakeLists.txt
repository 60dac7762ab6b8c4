# rubble::studies — sweeps (grids, boundary bisection, ensembles), their tables and figures,
# and the accuracy study: what `rubble sweep` and `rubble study` run and `rubble.sweep` runs
# from Python. A point is a `rubble run` child process of the executable its caller names (the
# CLI itself; the Python module the rubble it finds). include/rubble/studies/ holds the public
# headers, src/ the sources and private headers (docs/ARCHITECTURE.md). Depends on the engine
# and the analysis (each point's row is the analysis of its run file). The figures are the
# renderer's plot specs (render/include/rubble/render/plot.hpp: plain data, its header only),
# drawn by the PlotWriter the caller passes (the CLI: render::WritePlotPng), so the library
# does not link the renderer and `import rubble` does not load VTK.
# nlohmann-json is public (the rows are JSON); toml++ is used through its headers alone (the
# sweep and study files), inside.
file(GLOB _sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rubble_add_library(rubble_studies ${_sources})
add_library(rubble::studies ALIAS rubble_studies)
target_include_directories(rubble_studies PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rubble_studies
  PUBLIC rubble::records nlohmann_json::nlohmann_json
  PRIVATE rubble::engine rubble::analysis
          $<BUILD_INTERFACE:rubble_warnings>)
target_include_directories(rubble_studies PRIVATE ${PROJECT_SOURCE_DIR}/render/include)
