# Stage 5 tests: tetrahedralize, boundary extraction, tet quality, tet-mesh readers, binding.
vessel_add_test(tetrahedralize_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/tetrahedralize_test.cpp
  LIBS vessel_prep)
