# Tests of datasets/, the vessel-datasets tool and the mesh writers in common/mesh_write
# (owner: datasets).
vessel_add_test(synthetic_vessels_test SOURCES synthetic_vessels_test.cpp LIBS vessel_datasets)
vessel_add_test(implicit_meshing_test SOURCES implicit_meshing_test.cpp LIBS vessel_datasets)
vessel_add_test(mesh_write_test SOURCES mesh_write_test.cpp LIBS vessel_datasets vessel_common)
vessel_add_test(vessel_datasets_tool_test SOURCES vessel_datasets_tool_test.cpp LIBS vessel_datasets)
target_compile_definitions(vessel_datasets_tool_test PRIVATE VESSEL_DATASETS_TOOL="$<TARGET_FILE:vessel-datasets>")
add_dependencies(vessel_datasets_tool_test vessel-datasets)
