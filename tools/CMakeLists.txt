# Command-line programs. Each tool file owns its own block below.
if(VESSEL_BUILD_PREP)
  add_executable(vessel-prep vessel_prep_main.cpp)
  target_link_libraries(vessel-prep PRIVATE vessel_prep vessel_common CLI11::CLI11 vessel_warnings)
endif()
add_executable(vessel-inspect vessel_inspect_main.cpp)
target_link_libraries(vessel-inspect PRIVATE vessel_common CLI11::CLI11 vessel_warnings)
# vessel-run: a package's default scene with every model, speed against error (the demo's main job).
add_executable(vessel-run vessel_run_main.cpp)
target_link_libraries(vessel-run PRIVATE vessel_scenes vessel_runtime vessel_common nlohmann_json::nlohmann_json CLI11::CLI11 vessel_warnings)
include(datasets.cmake)   # vessel-datasets
include(bench.cmake)      # vessel-bench
