include(GoogleTest)

# Tests that read ../shared/data skip cleanly when it is absent (a user's checkout).
get_filename_component(VESSEL_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)

# vessel_add_test(NAME source.cpp... LIBS lib...): one executable per test file.
function(vessel_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main vessel_warnings)
  target_compile_definitions(${name} PRIVATE
    VESSEL_SHARED_DATA_DIR="${VESSEL_SHARED_DATA_DIR}"
    VESSEL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

add_subdirectory(common)
add_subdirectory(datasets)
add_subdirectory(runtime)
if(VESSEL_BUILD_PREP)
  add_subdirectory(prep)
endif()
add_subdirectory(tools)
include(fuzz/fuzz.cmake)                 # issue 6: fuzz replay tests, bad-input corpus
include(reliability/reliability.cmake)   # issue 6: determinism, soak, faults
