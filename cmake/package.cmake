# The Debian package: `cpack -G DEB` in the build folder (scripts/check-deb.sh builds, installs,
# tries and removes it; docs/install.md, "Debian package"). The files are those of
# cmake/install.cmake under /usr. Its dependencies are Debian 12's packages by name: the
# runtime libraries the CLI, the libraries and the Python module link (what dpkg-shlibdeps
# reads from them, which check-deb.sh compares with this list), and the Python module's
# interpreter and numpy.
set(CPACK_PACKAGE_NAME rubble)
set(CPACK_PACKAGE_VENDOR "rubble")
set(CPACK_PACKAGE_CONTACT "rubble maintainers <rubble@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # rubble_0.1.0_amd64.deb
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# The long description (CPack indents it; the summary is the first line).
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "The rubble CLI (run, analyze, render, sweep, study), its shared
libraries with headers and CMake package (find_package(rubble)), the Python
module (import rubble), examples and manuals in /usr/share/rubble.")
set(_deps libc6 libgcc-s1 libstdc++6 libgomp1 libhdf5-103-1 libdeflate0 libtomlplusplus3)
if(TARGET rubble_render)
  list(APPEND _deps libvtk9.1 libosmesa6)
endif()
get_target_property(_cli_links rubble LINK_LIBRARIES)
if("MPI::MPI_CXX" IN_LIST _cli_links)  # apps/CMakeLists.txt: rubble sweep over MPI
  list(APPEND _deps libopenmpi3)
endif()
if(RUBBLE_PYTHON)
  # The extension module is built for this Python's minor version.
  math(EXPR _next_minor "${Python3_VERSION_MINOR} + 1")
  list(APPEND _deps "python3 (>= ${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR})"
    "python3 (<< ${Python3_VERSION_MAJOR}.${_next_minor})" python3-numpy)
endif()
list(JOIN _deps ", " CPACK_DEBIAN_PACKAGE_DEPENDS)
# Movies (rubble render --movie) pipe into ffmpeg; building against the package
# (find_package(rubble)) needs the headers of the libraries' public interface.
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "ffmpeg")
set(_suggests cmake g++ libeigen3-dev libvtk9-dev libosmesa6-dev)
if(RUBBLE_PYTHON)
  # The module's tables for pandas and the examples' plots (docs/python.md).
  list(APPEND _suggests python3-pandas python3-matplotlib)
endif()
list(JOIN _suggests ", " CPACK_DEBIAN_PACKAGE_SUGGESTS)
set(CPACK_GENERATOR DEB)
include(CPack)
