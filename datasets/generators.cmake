# Generators of synthetic vessels (owner: datasets). No CGAL or OpenVDB here: the Y-bifurcation
# is meshed by the library's own marching tetrahedra and remesher.
target_sources(vessel_datasets PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/synthetic_vessels.cpp
  ${CMAKE_CURRENT_LIST_DIR}/tube_mesh.cpp
  ${CMAKE_CURRENT_LIST_DIR}/planar_cap.cpp
  ${CMAKE_CURRENT_LIST_DIR}/marching_tetrahedra.cpp
  ${CMAKE_CURRENT_LIST_DIR}/isotropic_remesh.cpp
  ${CMAKE_CURRENT_LIST_DIR}/y_bifurcation.cpp
  ${CMAKE_CURRENT_LIST_DIR}/truth_csv.cpp
)
