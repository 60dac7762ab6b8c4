# rubble::analysis — fragments, demolition ratio, classification; reads run files.
# Depends on rubble::engine and Boost (Boost.Graph, header-only). It reads the run file through
# rubble::RunReader and, for the datasets and attributes the reader does not expose (optional
# /elements/failure_cause, positions-only frame reads), through the HDF5 C API directly.
file(GLOB RUBBLE_ANALYSIS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(RUBBLE_ANALYSIS_SOURCES)
  add_library(rubble_analysis STATIC ${RUBBLE_ANALYSIS_SOURCES})
else()
  add_library(rubble_analysis INTERFACE)
endif()
add_library(rubble::analysis ALIAS rubble_analysis)
if(RUBBLE_ANALYSIS_SOURCES)
  target_include_directories(rubble_analysis PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  # HDF5 headers are public (as SYSTEM) only so that tests can write the optional datasets the
  # engine does not write yet; no public analysis header includes hdf5.h.
  target_include_directories(rubble_analysis SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS})
  target_compile_definitions(rubble_analysis PRIVATE ${HDF5_C_DEFINITIONS})
  target_link_libraries(rubble_analysis PUBLIC rubble::engine Boost::boost ${HDF5_C_LIBRARIES}
                        PRIVATE rubble_warnings nlohmann_json::nlohmann_json)
endif()
