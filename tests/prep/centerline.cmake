# vessel_add_test(...)
# atoms + spokes tests
vessel_add_test(place_medial_atoms_test SOURCES place_medial_atoms_test.cpp LIBS vessel_prep)
vessel_add_test(assign_spokes_test SOURCES assign_spokes_test.cpp LIBS vessel_prep)
vessel_add_test(assign_spokes_junction_test SOURCES assign_spokes_junction_test.cpp LIBS vessel_prep vessel_datasets)
# voxelize + centerline
vessel_add_test(voxelize_test SOURCES voxelize_test.cpp LIBS vessel_prep vessel_datasets)
vessel_add_test(extract_centerline_test SOURCES extract_centerline_test.cpp LIBS vessel_prep vessel_datasets)
