# Collision detection and response (paper section 3.1). Eigen and vessel_common only: FCL is a
# reference used by tests and the benchmark, never by the library.
target_sources(vessel_runtime PRIVATE
  collision/point_in_tet.cpp
  collision/spatial_hash.cpp
  collision/uniform_hash.cpp
  collision/brute_force.cpp
  collision/collision_world.cpp
  collision/contact_response.cpp
)
