# vessel_datasets: generators of synthetic vessels with analytic centerlines, and scene files.
add_library(vessel_datasets STATIC)
target_include_directories(vessel_datasets PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vessel_datasets PUBLIC vessel_common Eigen3::Eigen PRIVATE vessel_warnings)
include(generators.cmake)
