# Stage 5: tetrahedralize (CGAL Mesh_3), read a user's tet mesh, tet quality, boundary
# extraction and the visual-surface binding. Only tetrahedralize.cpp includes Mesh_3.
# Paths are relative to this file so that it can be included from any directory.
target_sources(vessel_prep PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/tetrahedralize.cpp
  ${CMAKE_CURRENT_LIST_DIR}/extract_boundary_surface.cpp
  ${CMAKE_CURRENT_LIST_DIR}/tet_quality.cpp
  ${CMAKE_CURRENT_LIST_DIR}/read_tet_mesh.cpp
  ${CMAKE_CURRENT_LIST_DIR}/bind_visual_surface.cpp
)
# read_tet_mesh decompresses zlib-compressed .vtu data.
target_link_libraries(vessel_prep PRIVATE ZLIB::ZLIB)
