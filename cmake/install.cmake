# The install layout, all of it: what `cmake --install build --prefix P` (and the Debian
# package, P = /usr) puts where. docs/install.md is its manual. Included last by the top-level
# CMakeLists.txt, when every target exists.
include(CMakePackageConfigHelpers)

set(RUBBLE_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/rubble CACHE STRING
  "Where the CMake package (rubbleConfig.cmake) goes, relative to the prefix")
set(RUBBLE_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/rubble)

# The CLI and its manual page.
install(TARGETS rubble RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
set(_man ${CMAKE_BINARY_DIR}/man/rubble.1)
add_custom_command(OUTPUT ${_man}
  COMMAND ${CMAKE_COMMAND} -DRUBBLE=$<TARGET_FILE:rubble> -DOUT=${_man}
          -DVERSION=${PROJECT_VERSION} -P ${PROJECT_SOURCE_DIR}/cmake/man_page.cmake
  DEPENDS rubble ${PROJECT_SOURCE_DIR}/cmake/man_page.cmake
  COMMENT "man/rubble.1 from rubble --help")
add_custom_target(rubble_man ALL DEPENDS ${_man})
install(FILES ${_man} DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)

# The libraries: SONAME librubble_X.so.MAJOR.MINOR (below 1.0 a minor version may change the
# ABI), file librubble_X.so.VERSION. The CLI and the Python module find them relative to
# themselves ($ORIGIN), and each library the others beside it (the renderer needs the analysis,
# which an executable linking only rubble::render does not name), so that any prefix works
# without LD_LIBRARY_PATH.
set(_rubble_engine_libs ${RUBBLE_ENGINE_PARTS})
list(TRANSFORM _rubble_engine_libs PREPEND rubble_)
foreach(_lib ${_rubble_engine_libs} rubble_analysis rubble_studies rubble_render)
  if(TARGET ${_lib})
    set_target_properties(${_lib} PROPERTIES VERSION ${PROJECT_VERSION}
      SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR} INSTALL_RPATH "$ORIGIN")
  endif()
endforeach()
file(RELATIVE_PATH _bin_to_lib /p/${CMAKE_INSTALL_BINDIR} /p/${CMAKE_INSTALL_LIBDIR})
set_target_properties(rubble PROPERTIES INSTALL_RPATH "$ORIGIN/${_bin_to_lib}")

# Their headers and the package that finds them. Two export sets: the engine's parts, its
# umbrella and the analysis (rubbleTargets.cmake), the renderer (rubbleRenderTargets.cmake), so
# that a project that does not ask for the renderer does not need VTK (rubbleConfig.cmake.in).
# The engine's parts are rubble::records, rubble::physics, ... (engine/CMakeLists.txt), their
# headers all in include/rubble/engine/ as in one tree.
foreach(_part ${RUBBLE_ENGINE_PARTS})
  set_target_properties(rubble_${_part} PROPERTIES EXPORT_NAME ${_part})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/engine/${_part}/include/
    DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endforeach()
set_target_properties(rubble_engine PROPERTIES EXPORT_NAME engine)
set_target_properties(rubble_options PROPERTIES EXPORT_NAME options)
install(TARGETS ${_rubble_engine_libs} rubble_engine rubble_options EXPORT rubbleTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
set(RUBBLE_HAVE_ANALYSIS OFF)
if(TARGET rubble_analysis)
  set(RUBBLE_HAVE_ANALYSIS ON)
  set_target_properties(rubble_analysis PROPERTIES EXPORT_NAME analysis)
  install(TARGETS rubble_analysis EXPORT rubbleTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/analysis/include/
    DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
# The studies (apps/studies: sweeps and the accuracy study), which the CLI and the Python module
# link; in rubbleTargets too: the renderer is a private dependency of theirs (a shared
# library's, which a consumer does not link), so a project using rubble::studies needs no VTK.
set_target_properties(rubble_studies PROPERTIES EXPORT_NAME studies)
install(TARGETS rubble_studies EXPORT rubbleTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/apps/studies/include/
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT rubbleTargets NAMESPACE rubble:: DESTINATION ${RUBBLE_INSTALL_CMAKEDIR})
set(RUBBLE_HAVE_RENDER OFF)
if(TARGET rubble_render)
  set(RUBBLE_HAVE_RENDER ON)
  get_property(RUBBLE_RENDER_VTK_COMPONENTS GLOBAL PROPERTY RUBBLE_RENDER_VTK_COMPONENTS)
  set_target_properties(rubble_render PROPERTIES EXPORT_NAME render)
  set_target_properties(rubble_render_link PROPERTIES EXPORT_NAME render_link)
  set_target_properties(rubble_render_glx_shim PROPERTIES EXPORT_NAME render_glx_shim)
  install(TARGETS rubble_render rubble_render_link rubble_render_glx_shim
    EXPORT rubbleRenderTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    OBJECTS DESTINATION ${CMAKE_INSTALL_LIBDIR}/rubble)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/render/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT rubbleRenderTargets NAMESPACE rubble:: DESTINATION ${RUBBLE_INSTALL_CMAKEDIR})
  install(FILES ${PROJECT_SOURCE_DIR}/render/rubble_link_render.cmake
    DESTINATION ${RUBBLE_INSTALL_CMAKEDIR})
endif()
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/rubbleConfig.cmake.in
  ${CMAKE_BINARY_DIR}/cmake/rubbleConfig.cmake
  INSTALL_DESTINATION ${RUBBLE_INSTALL_CMAKEDIR})
# 0.x: a minor version may change the API (semantic versioning's rule for 0.y.z).
write_basic_package_version_file(${CMAKE_BINARY_DIR}/cmake/rubbleConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/cmake/rubbleConfig.cmake
  ${CMAKE_BINARY_DIR}/cmake/rubbleConfigVersion.cmake DESTINATION ${RUBBLE_INSTALL_CMAKEDIR})

# The Python package (python/CMakeLists.txt sets RUBBLE_INSTALL_PYTHONDIR).
if(RUBBLE_PYTHON)
  file(RELATIVE_PATH _py_to_lib /p/${RUBBLE_INSTALL_PYTHONDIR}/rubble /p/${CMAKE_INSTALL_LIBDIR})
  set_target_properties(rubble_python PROPERTIES INSTALL_RPATH "$ORIGIN/${_py_to_lib}")
  install(TARGETS rubble_python LIBRARY DESTINATION ${RUBBLE_INSTALL_PYTHONDIR}/rubble)
  install(DIRECTORY ${RUBBLE_PYTHON_DIR}/rubble/ DESTINATION ${RUBBLE_INSTALL_PYTHONDIR}/rubble
    FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
endif()

# Examples and documentation.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/examples/ DESTINATION ${RUBBLE_INSTALL_DATADIR}/examples)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${RUBBLE_INSTALL_DATADIR}/docs)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/CHANGELOG.md
  DESTINATION ${RUBBLE_INSTALL_DATADIR})
