# Model, State, the stepper, kernels, the mass-spring models and integrators, and the MM-Model.
# Shared file: the MM-Model's sources go under "# mm-model" (runtime/mm_*.cpp and friends).
target_sources(vessel_runtime PRIVATE
  model.cpp
  state.cpp
  step.cpp
  integrator.cpp
  coarse_correction.cpp
  surface_mass_spring.cpp
  volume_mass_spring.cpp
  local_patch.cpp
  kernels/implicit_passes.cpp
  kernels/system_matrix.cpp
)
# mm-model
target_sources(vessel_runtime PRIVATE
  mm_model.cpp
  deformable_centerline.cpp
  centerline_implicit.cpp
  surface_reconstruction.cpp
)

# Registered scenes shared by tests and benchmarks (runtime/scenes.h). A separate library because
# the scenes build their vessels with datasets/ (synthetic_vessels.h); vessel_runtime itself still
# links only Eigen and vessel_common.
add_library(vessel_scenes STATIC scenes.cpp)
target_include_directories(vessel_scenes PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vessel_scenes PUBLIC vessel_runtime vessel_datasets PRIVATE vessel_warnings)
