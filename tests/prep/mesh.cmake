# Tests of the mesh stage (prep/mesh.cmake), one executable per source file.
foreach(name import_mesh analyze_mesh find_self_intersections repair_mesh cap_holes export_mesh)
  vessel_add_test(${name}_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/${name}_test.cpp LIBS vessel_prep)
endforeach()
