# Tests of datasets/ and of the mesh writers in common/mesh_write (owner: datasets).
vessel_add_test(synthetic_vessels_test SOURCES synthetic_vessels_test.cpp LIBS vessel_datasets)
vessel_add_test(mesh_write_test SOURCES mesh_write_test.cpp LIBS vessel_datasets vessel_common)
