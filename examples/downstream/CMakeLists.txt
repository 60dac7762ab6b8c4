# A project of its own that uses an installed rubble (docs/install.md):
#   cmake -S share/rubble/examples/downstream -B build-downstream -DCMAKE_PREFIX_PATH=PREFIX
#   cmake --build build-downstream && build-downstream/downstream share/rubble/examples/cantilever.toml
# (PREFIX: where `cmake --install` put rubble; /usr for the Debian package, which needs no
# CMAKE_PREFIX_PATH.) The test install_downstream (tests/install/) builds and runs it.
cmake_minimum_required(VERSION 3.20)
project(rubble_downstream LANGUAGES C CXX)  # C: Debian's VTK config (rubble::render) needs it

find_package(rubble 0.1 REQUIRED)

add_executable(downstream main.cpp)
target_compile_features(downstream PRIVATE cxx_std_20)
target_link_libraries(downstream PRIVATE rubble::engine)
