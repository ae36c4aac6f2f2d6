# The pipeline: run_prep on real and synthetic vessels, the vessel-prep tool, --keep-surface.
vessel_add_test(run_prep_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/run_prep_test.cpp LIBS vessel_prep vessel_datasets)
target_compile_definitions(run_prep_test PRIVATE VESSEL_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(run_prep_test vessel-prep)
vessel_add_test(tetrahedralize_keeping_surface_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/tetrahedralize_keeping_surface_test.cpp LIBS vessel_prep vessel_datasets)
vessel_add_test(find_rounded_caps_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/find_rounded_caps_test.cpp LIBS vessel_prep)
