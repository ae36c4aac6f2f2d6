# Mesh stage (issue 2 "Mesh import", issue 3 stage 1 "Repair and cap"): one concept per file.
target_sources(vessel_prep PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/import_mesh.cpp              # assimp reader, merged scene, triangles only
  ${CMAKE_CURRENT_LIST_DIR}/validate_off_text.cpp        # strict OFF layout check before assimp
  ${CMAKE_CURRENT_LIST_DIR}/weld_vertices.cpp            # exact-position welding of corners
  ${CMAKE_CURRENT_LIST_DIR}/analyze_mesh.cpp             # MeshReport: every problem, measured
  ${CMAKE_CURRENT_LIST_DIR}/find_self_intersections.cpp  # CGAL PMP self_intersections
  ${CMAKE_CURRENT_LIST_DIR}/repair_mesh.cpp              # RepairPolicy: repair or refuse
  ${CMAKE_CURRENT_LIST_DIR}/cap_holes.cpp                # flat caps, inlet/outlet records
  ${CMAKE_CURRENT_LIST_DIR}/export_mesh.cpp              # assimp Exporter, atomic
)
