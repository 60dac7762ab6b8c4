# One GoogleTest executable per module; every *_test.cpp in a module's folder joins it.
find_package(GTest REQUIRED)
include(GoogleTest)

function(rubble_add_test_suite name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main rubble_warnings)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    RUBBLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RUBBLE_BINARY="$<TARGET_FILE:rubble>")
  add_dependencies(${name} rubble)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endfunction()

# The physics alone (tests/physics/): linked with rubble::physics and nothing else of rubble,
# which must link without the scene reader and the run files, and so without toml++, HDF5 and
# libdeflate; physics_needs_no_file_formats reads the NEEDED entries of the physics, its records
# and that executable (readelf).
add_executable(rubble_physics_tests physics/physics_only_test.cpp)
target_link_libraries(rubble_physics_tests PRIVATE rubble::physics GTest::gtest GTest::gtest_main
  rubble_warnings)
target_include_directories(rubble_physics_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
gtest_discover_tests(rubble_physics_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
set(_physics_files $<TARGET_FILE:rubble_records> $<TARGET_FILE:rubble_physics>
  $<TARGET_FILE:rubble_physics_tests>)
add_test(NAME physics_needs_no_file_formats
  COMMAND ${CMAKE_COMMAND} "-DFILES=${_physics_files}" "-DFORBIDDEN=hdf5|toml|deflate"
          "-DRUBBLE_ALLOWED=records;physics"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/physics/check_needed.cmake)
set_tests_properties(physics_needs_no_file_formats PROPERTIES TIMEOUT 60)

rubble_add_test_suite(rubble_engine_tests engine rubble::engine nlohmann_json::nlohmann_json)
# checkpoint_test.cpp compares run files dataset by dataset through the HDF5 C API.
target_include_directories(rubble_engine_tests SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(rubble_engine_tests PRIVATE ${HDF5_C_DEFINITIONS})
target_link_libraries(rubble_engine_tests PRIVATE ${HDF5_C_LIBRARIES})
# The analysis tests run simulations too (rubble::engine).
rubble_add_test_suite(rubble_analysis_tests analysis rubble::analysis rubble::engine
  nlohmann_json::nlohmann_json)
# test_runs.hpp damages run files (deletes links, adds a malformed failure_cause) through the
# HDF5 C API.
target_include_directories(rubble_analysis_tests SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(rubble_analysis_tests PRIVATE ${HDF5_C_DEFINITIONS})
target_link_libraries(rubble_analysis_tests PRIVATE ${HDF5_C_LIBRARIES})
# The CLI through the binary: `rubble sweep`, `rubble study`, and the collapse system test
# (`rubble run` + `rubble analyze`; it reads the run file's masses with RunReader).
rubble_add_test_suite(rubble_apps_tests apps nlohmann_json::nlohmann_json rubble::engine)
if(TARGET rubble_render)
  rubble_add_test_suite(rubble_render_tests render rubble::render nlohmann_json::nlohmann_json)
  if(TARGET rubble_render_tests)
    rubble_link_render(rubble_render_tests)
  endif()
endif()

# The XDMF sidecar read back with a real XDMF reader: the Xdmf 3 library (libxdmf-dev, which
# ParaView's Xdmf3 readers are built on) through tests/xdmf/xdmf3_dump, compared dataset by
# dataset with h5py (tests/xdmf/test_xdmf_sidecar.py). Without the library the test is still
# registered and fails, saying what to install.
find_path(RUBBLE_XDMF_INCLUDE_DIR XdmfReader.hpp)
find_library(RUBBLE_XDMF_LIBRARY Xdmf HINTS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/xdmf/serial)
find_library(RUBBLE_XDMF_CORE_LIBRARY XdmfCore
  HINTS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/xdmf/serial)
find_package(LibXml2 QUIET)
set(_xdmf3_dump "missing")
if(RUBBLE_XDMF_INCLUDE_DIR AND RUBBLE_XDMF_LIBRARY AND RUBBLE_XDMF_CORE_LIBRARY AND LibXml2_FOUND)
  add_executable(rubble_xdmf3_dump xdmf/xdmf3_dump.cpp)
  target_include_directories(rubble_xdmf3_dump SYSTEM PRIVATE ${RUBBLE_XDMF_INCLUDE_DIR})
  target_link_libraries(rubble_xdmf3_dump PRIVATE ${RUBBLE_XDMF_LIBRARY}
    ${RUBBLE_XDMF_CORE_LIBRARY} LibXml2::LibXml2 Boost::headers)
  set(_xdmf3_dump "$<TARGET_FILE:rubble_xdmf3_dump>")
else()
  message(WARNING "libxdmf-dev not found: the test xdmf_sidecar_reads_back will fail "
                  "(scripts/install-deps.sh installs it)")
endif()
# The Debian python3 first: a pyenv python3 on PATH may lack h5py.
find_program(RUBBLE_TEST_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
find_program(RUBBLE_TEST_PYTHON python3)
add_test(NAME xdmf_sidecar_reads_back
  COMMAND ${RUBBLE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/xdmf/test_xdmf_sidecar.py
          --rubble $<TARGET_FILE:rubble> --dump=${_xdmf3_dump} --source ${PROJECT_SOURCE_DIR})
set_tests_properties(xdmf_sidecar_reads_back PROPERTIES TIMEOUT 300)
# The same sidecars through meshio's TimeSeriesReader (python3-meshio).
add_test(NAME xdmf_meshio_reads_back
  COMMAND ${RUBBLE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/xdmf/test_meshio.py
          --rubble $<TARGET_FILE:rubble> --source ${PROJECT_SOURCE_DIR})
set_tests_properties(xdmf_meshio_reads_back PROPERTIES TIMEOUT 300)

# The LAMMPS comparison's lattice pile (bench/make_lattice_pile.py): both files hold the same
# spheres and rubble runs the scene as bench/run_contact_comparison.sh does.
add_test(NAME bench_lattice_pile_files_agree
  COMMAND ${RUBBLE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/bench/test_lattice_pile.py
          --rubble $<TARGET_FILE:rubble> --source ${PROJECT_SOURCE_DIR})
set_tests_properties(bench_lattice_pile_files_agree PROPERTIES TIMEOUT 120)

# The scene fuzzer's dictionary names every key and enumerated value the scene reader knows
# (a key added to scene_io.cpp without its dictionary entry fails here, not silently).
add_test(NAME fuzz_dictionary_covers_scene_keys
  COMMAND ${RUBBLE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/test_dict_covers_keys.py
          --source ${PROJECT_SOURCE_DIR})
set_tests_properties(fuzz_dictionary_covers_scene_keys PROPERTIES TIMEOUT 60)

# The fuzz runner's classifier (run_fuzz.py): a fault inside HDF5 under glibc's or the
# sanitizers' frames is HDF5's, one with rubble's frame first is ours.
add_test(NAME fuzz_classifier_names_hdf5_faults
  COMMAND ${RUBBLE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/test_classify.py)
set_tests_properties(fuzz_classifier_names_hdf5_faults PROPERTIES TIMEOUT 60)

# The hostile-input corpus (tests/hostile/, docs/RELIABILITY.md "Hostile inputs"): malformed,
# absurd and damaged scenes, run files, sweep and study files against every subcommand, each
# checked for exit 2 and one line naming the file, no crash, no hang and no output written on
# rejection. The binary and HDF5 inputs are generated at test time (make_corpus.py, h5py).
# Alone: ctest -L hostile --output-on-failure.
add_test(NAME hostile_corpus
  COMMAND ${RUBBLE_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/hostile/run_corpus.py
          --rubble $<TARGET_FILE:rubble>)
set_tests_properties(hostile_corpus PROPERTIES TIMEOUT 300 LABELS hostile)

# Sanitizers and fuzzing (docs/RELIABILITY.md 7). In the instrumented tree (RUBBLE_SANITIZE,
# RUBBLE_FUZZ: scripts/build-sanitize.sh) a reduced engine suite and the libFuzzer targets;
# in the ordinary tree, the ctest entries that build that tree (fixture sanitize_build) and run
# them: ctest -L 'sanitize|fuzz' --output-on-failure.
if(RUBBLE_SANITIZE)
  # The reduced set: the readers and writers of scenes and run files, the element laws and the
  # contact detection, which are quick; the long physics runs (frames under gravity, the
  # dynamics convergence studies) would take minutes under the sanitizers.
  set(_sanitize_sources
    engine/scene_io_test.cpp engine/examples_test.cpp engine/run_file_test.cpp
    engine/frame_test.cpp engine/beam_test.cpp engine/beam_batch_test.cpp
    engine/rotation_math_test.cpp engine/outcomes_test.cpp engine/contact_test.cpp
    engine/sleep_test.cpp engine/plastic_test.cpp engine/options_test.cpp)
  list(TRANSFORM _sanitize_sources PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/)
  add_executable(rubble_engine_sanitize_tests ${_sanitize_sources})
  target_link_libraries(rubble_engine_sanitize_tests PRIVATE rubble::engine
    nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main rubble_warnings)
  target_include_directories(rubble_engine_sanitize_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # As the ordinary suite: the HDF5 C API directly (the shared engine links it privately).
  target_include_directories(rubble_engine_sanitize_tests SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
  target_compile_definitions(rubble_engine_sanitize_tests PRIVATE ${HDF5_C_DEFINITIONS})
  target_link_libraries(rubble_engine_sanitize_tests PRIVATE ${HDF5_C_LIBRARIES})
  # No rubble binary in this tree: the one test that runs it is filtered out (build-sanitize.sh).
  target_compile_definitions(rubble_engine_sanitize_tests PRIVATE
    RUBBLE_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RUBBLE_BINARY="/nonexistent/rubble")
endif()
if(RUBBLE_FUZZ)
  add_subdirectory(fuzz)
endif()
if(RUBBLE_SANITIZE_CHECKS AND NOT RUBBLE_SANITIZE)
  include(${CMAKE_CURRENT_SOURCE_DIR}/sanitize/checks.cmake)
endif()

# The installed tree (cmake/install.cmake, docs/install.md): `cmake --install` into a fresh
# prefix, then, from there alone, the downstream project (examples/downstream: find_package)
# configured, built and run, and `import rubble`. Alone: ctest -L install.
set(_prefix ${CMAKE_BINARY_DIR}/tests/install-prefix)
set(_install_py ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.py)
set(_pythondir "")
if(RUBBLE_PYTHON)
  set(_pythondir ${RUBBLE_INSTALL_PYTHONDIR})
endif()
add_test(NAME install_tree
  COMMAND ${RUBBLE_TEST_PYTHON} ${_install_py} install --build ${CMAKE_BINARY_DIR}
          --prefix ${_prefix} "--pythondir=${_pythondir}")
set_tests_properties(install_tree PROPERTIES FIXTURES_SETUP rubble_installed LABELS install
  TIMEOUT 120)
add_test(NAME install_downstream
  COMMAND ${RUBBLE_TEST_PYTHON} ${_install_py} downstream --prefix ${_prefix}
          "--pythondir=${_pythondir}" "--python=${Python3_EXECUTABLE}"
          --work ${CMAKE_BINARY_DIR}/tests/install-downstream --generator ${CMAKE_GENERATOR}
          --cxx ${CMAKE_CXX_COMPILER} --cc ${CMAKE_C_COMPILER})
set_tests_properties(install_downstream PROPERTIES FIXTURES_REQUIRED rubble_installed
  LABELS install TIMEOUT 300)
if(RUBBLE_PYTHON)
  add_test(NAME install_python_import
    COMMAND ${RUBBLE_TEST_PYTHON} ${_install_py} python --prefix ${_prefix}
            "--pythondir=${_pythondir}" "--python=${Python3_EXECUTABLE}")
  set_tests_properties(install_python_import PROPERTIES FIXTURES_REQUIRED rubble_installed
    LABELS install TIMEOUT 60)
endif()
