# vessel_prep: the offline pipeline (assimp, CGAL, OpenVDB stay inside this library).
# Each stage group lists its sources in its own .cmake file.
add_library(vessel_prep STATIC)
target_include_directories(vessel_prep PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(vessel_prep
  PUBLIC vessel_common Eigen3::Eigen
  PRIVATE assimp::assimp CGAL::CGAL OpenVDB::openvdb TBB::tbb vessel_warnings)
# CGAL and Eigen: let CGAL use Eigen for its linear algebra where it can.
target_compile_definitions(vessel_prep PRIVATE CGAL_EIGEN3_ENABLED)
include(mesh.cmake)        # import, weld, analyze, self-intersections, repair, cap
include(centerline.cmake)  # voxelize, extract_centerline, atoms and spokes
include(tets.cmake)        # tetrahedralize (Mesh_3), tet-mesh readers, quality, visual binding
include(pipeline.cmake)    # run_prep: the whole pipeline behind vessel-prep
