# A project of its own that uses an installed rubble (docs/install.md):
#   cmake -S share/rubble/examples/downstream -B build-downstream -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build-downstream && build-downstream/downstream share/rubble/examples/demo-collapse.toml
#   build-downstream/downstream_render RUN.h5 frames/ 0     # a frame of a run file, as PNG
#   build-downstream/downstream_physics                     # a cantilever, the physics alone
# (PREFIX: where `cmake --install` put rubble; /usr for the Debian package, which needs no
# CMAKE_PREFIX_PATH.) The test install_downstream (tests/install/) builds and runs it.
cmake_minimum_required(VERSION 3.20)
project(rubble_downstream LANGUAGES C CXX)  # C: Debian's VTK config (rubble::render) needs it

find_package(rubble 0.1 REQUIRED)

add_executable(downstream main.cpp)
target_compile_features(downstream PRIVATE cxx_std_20)
target_link_libraries(downstream PRIVATE rubble::engine)

# The physics alone: rubble::physics (with its records), neither the scene files' toml++ nor
# the run files' HDF5.
add_executable(downstream_physics physics.cpp)
target_compile_features(downstream_physics PRIVATE cxx_std_20)
target_link_libraries(downstream_physics PRIVATE rubble::physics)

# Rendering, when the installation has the renderer: rubble_link_render() (from the package)
# links rubble::render with what headless VTK over OSMesa needs in an executable.
if(rubble_render_FOUND)
  add_executable(downstream_render render.cpp)
  target_compile_features(downstream_render PRIVATE cxx_std_20)
  rubble_link_render(downstream_render)
endif()
