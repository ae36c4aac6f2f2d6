# vessel-datasets (owner: datasets): writes the synthetic vessels and their true centerlines.
add_executable(vessel-datasets ${CMAKE_CURRENT_LIST_DIR}/vessel_datasets_main.cpp)
target_link_libraries(vessel-datasets PRIVATE vessel_datasets vessel_common CLI11::CLI11 vessel_warnings)
