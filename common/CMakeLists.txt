# vessel_common: types, errors, the package format, hashing, atomic files, VTK export.
# Links only Eigen, zlib and nlohmann-json, so that a trainer linking the runtime needs nothing else.
add_library(vessel_common STATIC
  package.cpp
  atomic_file.cpp
  sha256.cpp
  vtk_export.cpp
  mesh_write.cpp
)
target_include_directories(vessel_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vessel_common
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE ZLIB::ZLIB vessel_warnings)
target_compile_definitions(vessel_common PUBLIC VESSEL_VERSION="${PROJECT_VERSION}")
