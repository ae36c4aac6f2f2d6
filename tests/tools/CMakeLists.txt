# Command-line tools, run as a user runs them.
if(VESSEL_BUILD_PREP)
  vessel_add_test(vessel_inspect_test SOURCES vessel_inspect_test.cpp LIBS vessel_prep vessel_datasets nlohmann_json::nlohmann_json)
  target_compile_definitions(vessel_inspect_test PRIVATE VESSEL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_dependencies(vessel_inspect_test vessel-inspect)
endif()
vessel_add_test(vessel_run_test SOURCES vessel_run_test.cpp LIBS vessel_scenes nlohmann_json::nlohmann_json)
target_compile_definitions(vessel_run_test PRIVATE VESSEL_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(vessel_run_test vessel-run)
