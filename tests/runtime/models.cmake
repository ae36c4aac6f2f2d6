# Tests of the runtime models: kernels, Model/State, integrators, stepping, scenes.
# Shared file: the MM-Model's tests go under "# mm-model" (tests/runtime/mm_*).
vessel_add_test(spring_kernel_test SOURCES spring_kernel_test.cpp LIBS vessel_runtime)
vessel_add_test(tet_volume_kernel_test SOURCES tet_volume_kernel_test.cpp LIBS vessel_runtime)
vessel_add_test(bending_kernel_test SOURCES bending_kernel_test.cpp LIBS vessel_runtime)
vessel_add_test(step_allocation_test SOURCES step_allocation_test.cpp LIBS vessel_scenes)
vessel_add_test(model_test SOURCES model_test.cpp LIBS vessel_scenes)
vessel_add_test(integrator_test SOURCES integrator_test.cpp LIBS vessel_scenes)
vessel_add_test(stability_test SOURCES stability_test.cpp LIBS vessel_scenes)
vessel_add_test(scenes_test SOURCES scenes_test.cpp LIBS vessel_scenes)
# mm-model tests
vessel_add_test(kernels_mm_test SOURCES kernels_mm_test.cpp LIBS vessel_common)
vessel_add_test(mm_model_test SOURCES mm_model_test.cpp LIBS vessel_runtime)
vessel_add_test(mm_centerline_test SOURCES mm_centerline_test.cpp LIBS vessel_runtime)
vessel_add_test(mm_switching_test SOURCES mm_switching_test.cpp LIBS vessel_runtime)
vessel_add_test(mm_reconstruction_test SOURCES mm_reconstruction_test.cpp LIBS vessel_runtime)
vessel_add_test(mm_artificial_test SOURCES mm_artificial_test.cpp LIBS vessel_scenes)
vessel_add_test(mm_implicit_test SOURCES mm_implicit_test.cpp LIBS vessel_scenes)
vessel_add_test(solver_accuracy_test SOURCES solver_accuracy_test.cpp LIBS vessel_scenes)
