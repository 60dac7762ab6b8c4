# rubble::render — headless VTK over OSMesa: collapse frames, movies, analysis plots.
# Depends on the engine's run files (rubble::runfile), the node-element adjacency of its physics
# (rubble::physics, a header) and rubble::analysis (its fragment labelling, so that the
# fragments drawn are those `rubble analyze` reports); none depends on it. See docs/rendering.md and
# /work/shared/notes/vtk-osmesa.md for why the pieces below are needed.
#
# Executables that use the renderer must call rubble_link_render(<target>)
# (rubble_link_render.cmake, which the installed package ships too): it links the GLX shim
# object code (four exported C symbols that route GLEW to OSMesa), puts libOSMesa first in the
# link line and runs vtk_module_autoinit.

set(RUBBLE_RENDER_VTK_COMPONENTS
  CommonCore CommonDataModel CommonColor RenderingCore RenderingOpenGL2 RenderingAnnotation
  RenderingFreeType RenderingContext2D RenderingContextOpenGL2 ChartsCore IOImage FiltersSources)
set_property(GLOBAL PROPERTY RUBBLE_RENDER_VTK_COMPONENTS "${RUBBLE_RENDER_VTK_COMPONENTS}")

# Debian's VTK config needs MPI (C) before VTK; the project enables C.
macro(_rubble_render_find_vtk)
  find_package(MPI QUIET COMPONENTS C)
  get_property(_rubble_vtk_components GLOBAL PROPERTY RUBBLE_RENDER_VTK_COMPONENTS)
  find_package(VTK 9 ${ARGN} COMPONENTS ${_rubble_vtk_components})
endmacro()

# Without VTK or OSMesa the renderer is left out (no rubble_render target: apps, tests and
# benchmarks then build without it) rather than failing the whole configuration.
_rubble_render_find_vtk(QUIET)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA QUIET IMPORTED_TARGET GLOBAL osmesa)
if(NOT VTK_FOUND OR NOT OSMESA_FOUND)
  message(WARNING "rubble: VTK 9 (libvtk9-dev) or OSMesa (libosmesa6-dev) not found: the "
                  "renderer and `rubble render` are not built. Install them, or set VTK_DIR, or "
                  "configure with -DRUBBLE_WITH_RENDER=OFF to silence this.")
  return()
endif()

file(GLOB RUBBLE_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
rubble_add_library(rubble_render ${RUBBLE_RENDER_SOURCES})
add_library(rubble::render ALIAS rubble_render)
target_include_directories(rubble_render PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rubble_render
  PUBLIC rubble::runfile rubble::analysis
  PRIVATE rubble::physics $<BUILD_INTERFACE:rubble_warnings> PkgConfig::OSMESA ${VTK_LIBRARIES}
          ${CMAKE_DL_LIBS})
# The VTK object factories are registered from the translation units of rubble_render, which
# are the only ones that include VTK headers.
vtk_module_autoinit(TARGETS rubble_render MODULES ${VTK_LIBRARIES})

# The GLX shim: must be object code of the executable (a static library member would be dropped
# because nothing references it).
add_library(rubble_render_glx_shim OBJECT ${CMAKE_CURRENT_SOURCE_DIR}/shim/glx_shim.cpp)
add_library(rubble::render_glx_shim ALIAS rubble_render_glx_shim)
target_link_libraries(rubble_render_glx_shim
  PRIVATE PkgConfig::OSMESA $<BUILD_INTERFACE:rubble_warnings>)
set_target_properties(rubble_render_glx_shim PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Link options for executables: export the shim symbols so they win over libGLX's, and name
# libOSMesa before any library (link options precede objects and libraries on the command line),
# so VTK's direct gl* calls bind to OSMesa rather than to glvnd's no-op stubs.
add_library(rubble_render_link INTERFACE)
add_library(rubble::render_link ALIAS rubble_render_link)
set(_rubble_shim_symbols glXGetProcAddressARB glXGetProcAddress glXQueryVersion glXGetClientString)
foreach(sym ${_rubble_shim_symbols})
  target_link_options(rubble_render_link INTERFACE "LINKER:--export-dynamic-symbol=${sym}")
endforeach()
target_link_options(rubble_render_link INTERFACE
  "LINKER:--push-state,--no-as-needed" ${OSMESA_LINK_LIBRARIES} "LINKER:--pop-state")

include(${CMAKE_CURRENT_SOURCE_DIR}/rubble_link_render.cmake)
