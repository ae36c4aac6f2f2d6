# vessel_runtime: the simulation library. Links only Eigen and vessel_common: never CGAL or OpenVDB.
add_library(vessel_runtime STATIC)
target_include_directories(vessel_runtime PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vessel_runtime PUBLIC vessel_common Eigen3::Eigen PRIVATE vessel_warnings)
# std::sqrt without errno: a bare sqrtsd instead of a compare and a branch to libm for negative
# arguments, which the runtime never relies on (its guards test the results). The same bits;
# ~1 % fewer instructions in the MM-Model's update (session 9, callgrind).
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(vessel_runtime PRIVATE -fno-math-errno)
endif()
if(VESSEL_VALIDATE)
  target_compile_definitions(vessel_runtime PUBLIC VESSEL_VALIDATE=1)
endif()
include(models.cmake)     # Model, State, kernels, mass-spring models, MM-Model, integrators
include(collision.cmake)  # spatial hashing, contact response
