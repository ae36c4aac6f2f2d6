vessel_add_test(package_test SOURCES package_test.cpp LIBS vessel_common)
vessel_add_test(vtk_export_test SOURCES vtk_export_test.cpp LIBS vessel_common)
