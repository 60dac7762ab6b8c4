# rubble::engine — model, element laws, integrators, scene input, HDF5 run files.
# Depends on no other rubble module.
file(GLOB RUBBLE_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(rubble_engine STATIC ${RUBBLE_ENGINE_SOURCES})
add_library(rubble::engine ALIAS rubble_engine)
target_include_directories(rubble_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(rubble_engine SYSTEM PRIVATE ${HDF5_C_INCLUDE_DIRS})
target_link_libraries(rubble_engine
  PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX rubble_options
  PRIVATE rubble_warnings tomlplusplus::tomlplusplus ${HDF5_C_LIBRARIES})
target_compile_definitions(rubble_engine PRIVATE ${HDF5_C_DEFINITIONS}
  RUBBLE_VERSION="${PROJECT_VERSION}")
