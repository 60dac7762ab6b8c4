# rubble_link_render(<target>): links an executable with rubble::render, the GLX shim's object
# code and the OSMesa-first link options (render/CMakeLists.txt says why), and registers VTK's
# object factories in it. One definition for this tree (render/CMakeLists.txt includes it) and
# for the installed package (rubbleConfig.cmake includes it): it names the targets by their
# rubble:: names, aliases here and imported targets there.
function(rubble_link_render target)
  # VTK's imported targets are visible in the directory that found VTK and below: found again
  # here for a target defined elsewhere. Debian's VTK config needs MPI (C) before it.
  find_package(MPI QUIET COMPONENTS C)
  get_property(_components GLOBAL PROPERTY RUBBLE_RENDER_VTK_COMPONENTS)
  find_package(VTK 9 REQUIRED COMPONENTS ${_components})
  target_link_libraries(${target} PRIVATE rubble::render_link rubble::render_glx_shim
                        PkgConfig::OSMESA rubble::render ${VTK_LIBRARIES})
  vtk_module_autoinit(TARGETS ${target} MODULES ${VTK_LIBRARIES})
endfunction()
