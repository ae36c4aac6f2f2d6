# sources of this stage group: target_sources(vessel_prep PRIVATE ...)
# medial atoms + spokes
target_sources(vessel_prep PRIVATE ${CMAKE_CURRENT_LIST_DIR}/place_medial_atoms.cpp ${CMAKE_CURRENT_LIST_DIR}/assign_spokes.cpp)
# voxelize + centerline
target_sources(vessel_prep PRIVATE ${CMAKE_CURRENT_LIST_DIR}/distance_field.cpp ${CMAKE_CURRENT_LIST_DIR}/estimate_vessel_radius.cpp ${CMAKE_CURRENT_LIST_DIR}/voxelize.cpp
  ${CMAKE_CURRENT_LIST_DIR}/trace_skeleton.cpp ${CMAKE_CURRENT_LIST_DIR}/refine_centerline.cpp ${CMAKE_CURRENT_LIST_DIR}/extract_centerline.cpp)
