# rubble::render — headless VTK over OSMesa: frames, movies, plots. (Filled in by the renderer work.)
file(GLOB RUBBLE_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
