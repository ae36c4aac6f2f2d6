# Reliability tests (issue 6): determinism, the 10^4-step soak, tools on bad input, SIGKILL
# during prep. Included from tests/CMakeLists.txt. Paths are relative to this file's folder.
set(VESSEL_RELIABILITY_DIR ${CMAKE_CURRENT_LIST_DIR})

vessel_add_test(determinism_test
  SOURCES ${VESSEL_RELIABILITY_DIR}/determinism_test.cpp LIBS vessel_scenes vessel_runtime)
vessel_add_test(soak_test
  SOURCES ${VESSEL_RELIABILITY_DIR}/soak_test.cpp LIBS vessel_scenes vessel_runtime)

# Fault tests: the tools as child processes (tests/reliability/subprocess.h).
if(VESSEL_BUILD_PREP)
  set(VESSEL_RELIABILITY_PREP_TOOL "$<TARGET_FILE:vessel-prep>")
else()
  set(VESSEL_RELIABILITY_PREP_TOOL "")
endif()
vessel_add_test(tools_bad_input_test
  SOURCES ${VESSEL_RELIABILITY_DIR}/tools_bad_input_test.cpp LIBS vessel_common nlohmann_json::nlohmann_json)
target_compile_definitions(tools_bad_input_test PRIVATE
  VESSEL_PREP_TOOL="${VESSEL_RELIABILITY_PREP_TOOL}" VESSEL_INSPECT_TOOL="$<TARGET_FILE:vessel-inspect>")
add_dependencies(tools_bad_input_test vessel-inspect)
if(VESSEL_BUILD_PREP)
  add_dependencies(tools_bad_input_test vessel-prep)
  vessel_add_test(sigkill_prep_test
    SOURCES ${VESSEL_RELIABILITY_DIR}/sigkill_prep_test.cpp LIBS vessel_datasets vessel_common)
  target_compile_definitions(sigkill_prep_test PRIVATE VESSEL_PREP_TOOL="${VESSEL_RELIABILITY_PREP_TOOL}")
  add_dependencies(sigkill_prep_test vessel-prep)
endif()

vessel_add_test(run_parameters_test
  SOURCES ${VESSEL_RELIABILITY_DIR}/run_parameters_test.cpp LIBS vessel_scenes vessel_runtime)
