# `import rubble`: pybind11 bindings (one translation unit, rubble_module.cpp) built into
# build/python/rubble/_rubble*.so beside the pure-Python part of the package (rubble/*.py,
# copied at build time), so that PYTHONPATH=build/python makes it importable (docs/python.md);
# RUBBLE_PYTHON_DIR is set by the top-level CMakeLists.txt, the install by cmake/install.cmake.
pybind11_add_module(rubble_python MODULE rubble_module.cpp)
set_target_properties(rubble_python PROPERTIES
  OUTPUT_NAME _rubble
  LIBRARY_OUTPUT_DIRECTORY ${RUBBLE_PYTHON_DIR}/rubble)
target_link_libraries(rubble_python PRIVATE rubble::engine rubble::analysis rubble::studies
  rubble_warnings)
target_compile_definitions(rubble_python PRIVATE RUBBLE_VERSION="${PROJECT_VERSION}")

file(GLOB RUBBLE_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/rubble/*.py)
set(_copied)
foreach(src ${RUBBLE_PYTHON_SOURCES})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${RUBBLE_PYTHON_DIR}/rubble/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${RUBBLE_PYTHON_DIR}/rubble/${name}
    DEPENDS ${src} COMMENT "python/rubble/${name}")
  list(APPEND _copied ${RUBBLE_PYTHON_DIR}/rubble/${name})
endforeach()
# The interpreter the module is built for, which rubble/__init__.py compares with the one
# importing it, and where the installed rubble executable is relative to the installed package
# (rubble/studies.py runs it for the points of a sweep when the package is where the install
# puts it, PREFIX/RUBBLE_INSTALL_PYTHONDIR/rubble; not in the build tree).
file(RELATIVE_PATH RUBBLE_PYTHON_BIN_FROM_PACKAGE /p/${RUBBLE_INSTALL_PYTHONDIR}/rubble
  /p/${CMAKE_INSTALL_BINDIR})
set(RUBBLE_PYTHON_PACKAGE_IN_PREFIX ${RUBBLE_INSTALL_PYTHONDIR}/rubble)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/rubble/_build_info.py.in
  ${RUBBLE_PYTHON_DIR}/rubble/_build_info.py @ONLY)
add_custom_target(rubble_python_package ALL DEPENDS ${_copied})
add_dependencies(rubble_python rubble_python_package)

if(RUBBLE_BUILD_TESTS)
  # The pytest suite (python/tests/) with the module on PYTHONPATH; the CLI for comparisons.
  add_test(NAME python_module
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_module PROPERTIES TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${RUBBLE_PYTHON_DIR};RUBBLE_BINARY=$<TARGET_FILE:rubble>;RUBBLE_SOURCE_DIR=${PROJECT_SOURCE_DIR};OMP_NUM_THREADS=1")
endif()
