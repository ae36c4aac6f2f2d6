# sources of this stage group: target_sources(vessel_prep PRIVATE ...)
# medial atoms + spokes
target_sources(vessel_prep PRIVATE ${CMAKE_CURRENT_LIST_DIR}/place_medial_atoms.cpp ${CMAKE_CURRENT_LIST_DIR}/assign_spokes.cpp)
# voxelize + centerline
target_sources(vessel_prep PRIVATE ${CMAKE_CURRENT_LIST_DIR}/distance_field.cpp ${CMAKE_CURRENT_LIST_DIR}/estimate_vessel_radius.cpp ${CMAKE_CURRENT_LIST_DIR}/voxelize.cpp
  ${CMAKE_CURRENT_LIST_DIR}/trace_skeleton.cpp ${CMAKE_CURRENT_LIST_DIR}/refine_centerline.cpp ${CMAKE_CURRENT_LIST_DIR}/extract_centerline.cpp)

# The clang sanitizer build does not instrument oneTBB's headers, which these OpenVDB users
# instantiate (tests/sanitizer_ignorelist.txt says why). Per file, so that no other
# translation unit's flags change.
if(VESSEL_SANITIZE AND CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/distance_field.cpp ${CMAKE_CURRENT_LIST_DIR}/voxelize.cpp
    ${CMAKE_CURRENT_LIST_DIR}/trace_skeleton.cpp TARGET_DIRECTORY vessel_prep
    PROPERTIES COMPILE_OPTIONS "-fsanitize-ignorelist=${PROJECT_SOURCE_DIR}/tests/sanitizer_ignorelist.txt")
endif()
