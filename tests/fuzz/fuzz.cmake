# Fuzzing and bad input (issue 6). Included from tests/CMakeLists.txt.
#
# Always (the normal and the sanitizer build): the seed-corpus generator, a replay test per fuzz
# target (seeds plus every input that ever crashed) and the bad-input corpus test.
# With -DVESSEL_FUZZ=ON and clang (tools/fuzz.sh): the libFuzzer executables fuzz_<target>.
option(VESSEL_FUZZ "Build the libFuzzer targets (clang only; see tools/fuzz.sh)" OFF)

set(VESSEL_FUZZ_DIR ${CMAKE_CURRENT_LIST_DIR})

# fuzz_<target>_regression_test: the target's LLVMFuzzerTestOneInput, driven by GoogleTest.
function(vessel_add_fuzz_regression target lib)
  vessel_add_test(fuzz_${target}_regression_test
    SOURCES ${VESSEL_FUZZ_DIR}/regression_test.cpp ${VESSEL_FUZZ_DIR}/${target}_fuzz.cpp
    LIBS ${lib})
  target_include_directories(fuzz_${target}_regression_test PRIVATE ${PROJECT_SOURCE_DIR})
    # The GoogleTest suite is named after the target, so ctest's names are unique.
  target_compile_definitions(fuzz_${target}_regression_test PRIVATE VESSEL_FUZZ_TARGET="${target}"
    VESSEL_FUZZ_SUITE=FuzzRegression_${target})
endfunction()

if(NOT VESSEL_FUZZ)
  vessel_add_fuzz_regression(package vessel_common)
  if(VESSEL_BUILD_PREP)
    vessel_add_fuzz_regression(mesh vessel_prep)
    vessel_add_fuzz_regression(tet_mesh vessel_prep)

    # Writes tests/fuzz/corpus/ and the generated files of tests/bad_inputs/ (outputs committed):
    #   cmake --build B --target vessel-make-fuzz-corpus && B/tests/vessel-make-fuzz-corpus tests
    add_executable(vessel-make-fuzz-corpus ${VESSEL_FUZZ_DIR}/make_corpus.cpp)
    target_link_libraries(vessel-make-fuzz-corpus PRIVATE vessel_prep vessel_datasets vessel_common ZLIB::ZLIB vessel_warnings)

    vessel_add_test(bad_inputs_test
      SOURCES ${PROJECT_SOURCE_DIR}/tests/common/bad_inputs_test.cpp
      LIBS vessel_prep vessel_common nlohmann_json::nlohmann_json)
  endif()
endif()

if(VESSEL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VESSEL_FUZZ needs clang (libFuzzer): configure with CMAKE_CXX_COMPILER=clang++-14")
  endif()
  # Only the readers under test are compiled with the fuzzer instrumentation: a small library
  # of their sources, so that the fuzz build never compiles CGAL Mesh_3 or OpenVDB.
  find_package(assimp REQUIRED)
  add_library(vessel_fuzz_readers STATIC
    ${PROJECT_SOURCE_DIR}/prep/import_mesh.cpp
    ${PROJECT_SOURCE_DIR}/prep/validate_off_text.cpp
    ${PROJECT_SOURCE_DIR}/prep/weld_vertices.cpp
    ${PROJECT_SOURCE_DIR}/prep/read_tet_mesh.cpp
    ${PROJECT_SOURCE_DIR}/prep/extract_boundary_surface.cpp
    ${PROJECT_SOURCE_DIR}/prep/tet_quality.cpp)
  target_include_directories(vessel_fuzz_readers PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(vessel_fuzz_readers PUBLIC vessel_common Eigen3::Eigen assimp::assimp ZLIB::ZLIB)

  foreach(target package mesh tet_mesh)
    add_executable(fuzz_${target} ${VESSEL_FUZZ_DIR}/${target}_fuzz.cpp)
    target_include_directories(fuzz_${target} PRIVATE ${PROJECT_SOURCE_DIR})
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer,address,undefined)
  endforeach()
  target_link_libraries(fuzz_package PRIVATE vessel_common)
  target_link_libraries(fuzz_mesh PRIVATE vessel_fuzz_readers)
  target_link_libraries(fuzz_tet_mesh PRIVATE vessel_fuzz_readers)
endif()
