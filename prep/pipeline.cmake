# run_prep: the whole pipeline behind vessel-prep.
target_sources(vessel_prep PRIVATE ${CMAKE_CURRENT_LIST_DIR}/run_prep.cpp)
