# Stage 5 tests: tetrahedralize, boundary extraction, tet quality, tet-mesh readers, binding.
# Paths are relative to this file so that it can be included from any directory.
vessel_add_test(tetrahedralize_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/tetrahedralize_test.cpp
  LIBS vessel_prep vessel_datasets)
vessel_add_test(read_tet_mesh_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/read_tet_mesh_test.cpp
  LIBS vessel_prep ZLIB::ZLIB)
vessel_add_test(bind_visual_surface_test
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/bind_visual_surface_test.cpp
  LIBS vessel_prep)
