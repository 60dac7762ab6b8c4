# The studies library (studies/: sweeps and the accuracy study, rubble::studies) and the
# `rubble` command-line tool (rubble/: one source file per subcommand; its sweep and study are
# the library's). The renderer is optional (RUBBLE_WITH_RENDER); the analysis, the sweep and
# the study always build.
add_subdirectory(studies)
set(RUBBLE_APP_SOURCES
  rubble/main.cpp rubble/cmd_run.cpp rubble/outputs.cpp rubble/progress.cpp rubble/cmd_info.cpp
  rubble/cmd_analyze.cpp rubble/cmd_sweep.cpp rubble/cmd_study.cpp)
if(TARGET rubble_render)
  list(APPEND RUBBLE_APP_SOURCES rubble/cmd_render.cpp)
  set(RUBBLE_APP_HAVE_RENDER 1)
endif()
add_executable(rubble ${RUBBLE_APP_SOURCES})
target_link_libraries(rubble PRIVATE rubble::engine rubble::analysis rubble::studies CLI11::CLI11
  nlohmann_json::nlohmann_json rubble_warnings)
target_compile_definitions(rubble PRIVATE RUBBLE_APP_VERSION="${PROJECT_VERSION}")
if(RUBBLE_APP_HAVE_RENDER)
  # rubble_link_render() is defined by render/CMakeLists.txt: it links the renderer with the
  # OSMesa-first link order and the exported GLX shim symbols an executable needs.
  rubble_link_render(rubble)
  target_compile_definitions(rubble PRIVATE RUBBLE_HAVE_RENDER=1)
endif()
if(RUBBLE_WITH_MPI)
  find_package(MPI COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    target_link_libraries(rubble PRIVATE MPI::MPI_CXX)
    target_compile_definitions(rubble PRIVATE RUBBLE_HAVE_MPI=1)
    message(STATUS "rubble sweep: MPI ${MPI_CXX_VERSION} (mpirun -n K rubble sweep ...)")
  else()
    message(STATUS "rubble sweep: no MPI found (local jobs only)")
  endif()
endif()
