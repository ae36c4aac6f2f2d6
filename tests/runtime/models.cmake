# Tests of the runtime models: kernels, Model/State, integrators, stepping, scenes.
# Shared file: the MM-Model's tests go under "# mm-model" (tests/runtime/mm_*).
vessel_add_test(spring_kernel_test SOURCES spring_kernel_test.cpp LIBS vessel_runtime)
vessel_add_test(tet_volume_kernel_test SOURCES tet_volume_kernel_test.cpp LIBS vessel_runtime)
vessel_add_test(bending_kernel_test SOURCES bending_kernel_test.cpp LIBS vessel_runtime)
vessel_add_test(step_allocation_test SOURCES step_allocation_test.cpp LIBS vessel_scenes)
# mm-model tests
vessel_add_test(kernels_mm_test SOURCES kernels_mm_test.cpp LIBS vessel_common)
vessel_add_test(mm_model_test SOURCES mm_model_test.cpp LIBS vessel_runtime)
vessel_add_test(mm_centerline_test SOURCES mm_centerline_test.cpp LIBS vessel_runtime)
