# run_prep: the whole pipeline behind vessel-prep.
target_sources(vessel_prep PRIVATE ${CMAKE_CURRENT_LIST_DIR}/run_prep.cpp
  ${CMAKE_CURRENT_LIST_DIR}/find_flat_caps.cpp
  ${CMAKE_CURRENT_LIST_DIR}/find_rounded_caps.cpp
  ${CMAKE_CURRENT_LIST_DIR}/tetrahedralize_keeping_surface.cpp)
