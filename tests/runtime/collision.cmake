# Tests of runtime/collision (owner: collision). The scenes come from tools/collision_scenes.cpp,
# shared with the benchmark.
set(VESSEL_COLLISION_SCENES ${PROJECT_SOURCE_DIR}/tools/collision_scenes.cpp)
vessel_add_test(collision_spatial_hash_test
  SOURCES collision_spatial_hash_test.cpp ${VESSEL_COLLISION_SCENES} LIBS vessel_runtime)
vessel_add_test(collision_point_in_tet_test SOURCES collision_point_in_tet_test.cpp LIBS vessel_runtime)
# FCL is the reference: tests and the benchmark link it, vessel_runtime never does.
vessel_add_test(collision_fcl_test
  SOURCES collision_fcl_test.cpp ${VESSEL_COLLISION_SCENES} ${PROJECT_SOURCE_DIR}/tools/fcl_reference.cpp
  LIBS vessel_runtime fcl Eigen3::Eigen)
vessel_add_test(collision_contact_response_test
  SOURCES collision_contact_response_test.cpp ${VESSEL_COLLISION_SCENES} LIBS vessel_runtime)
