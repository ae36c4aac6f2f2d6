// Tests of prep/voxelize.cpp, prep/distance_field.cpp and prep/estimate_vessel_radius.cpp.
#include "prep/voxelize.h"

#include <cmath>

#include <gtest/gtest.h>

#include "common/error.h"
#include "prep/estimate_vessel_radius.h"
#include "tests/prep/centerline_test_shapes.h"
#include "tests/prep/input_error_message.h"

namespace vessel::prep {
namespace {

TEST(EstimateVesselRadius, StraightTubeGivesItsRadius) {
  const SurfaceMesh tube = test::straight_tube(2.0, 30.0);
  const VesselRadiusEstimate est = estimate_vessel_radius(tube);
  EXPECT_NEAR(est.smallest_radius_mm, 2.0, 0.05);
  EXPECT_NEAR(est.median_radius_mm, 2.0, 0.05);
  EXPECT_GT(est.hits, est.rays * 9 / 10);
}

TEST(EstimateVesselRadius, InwardOrientedSurfaceStillWorks) {
  SurfaceMesh tube = test::straight_tube(2.0, 30.0);
  tube.triangles.col(1).swap(tube.triangles.col(2));
  EXPECT_NEAR(estimate_vessel_radius(tube).smallest_radius_mm, 2.0, 0.05);
}

TEST(Voxelize, FilledFieldOfAStraightTube) {
  const double r = 2.0, L = 30.0;
  const SurfaceMesh tube = test::straight_tube(r, L);
  VoxelizeReport rep;
  const DistanceField field = voxelize(tube, {}, &rep);
  // Automatic voxel size: a sixth of the radius.
  EXPECT_TRUE(rep.voxel_size_automatic);
  EXPECT_NEAR(field.voxel_size(), r / 6.0, 0.01);
  // Interior voxel count matches the enclosed volume (48-gon area = 0.9971 pi r^2).
  const double h = field.voxel_size();
  const double volume = 0.5 * 48 * r * r * std::sin(2 * M_PI / 48) * L;
  EXPECT_NEAR(rep.enclosed_volume_mm3, volume, 2e-3 * volume);
  EXPECT_NEAR(static_cast<double>(field.interior_voxel_count()) * h * h * h, volume, 0.04 * volume);
  EXPECT_LE(rep.active_voxels, 2 * rep.estimated_voxels);
  EXPECT_GE(rep.active_voxels, rep.estimated_voxels / 2);
  // Filled: the axis is at depth ~r, and the field is signed.
  for (double z : {5.0, 15.0, 25.0}) {
    EXPECT_NEAR(field.signed_distance(Vector3d(0, 0, z)), -r, 0.05 * r);
    EXPECT_LT(field.signed_distance(Vector3d(1.0, 0.3, z)), 0.0);
    EXPECT_GT(field.signed_distance(Vector3d(2.3, 0.0, z)), 0.0);
    // Exact distance on the axis: the inscribed radius of the 48-gon rings.
    EXPECT_NEAR(field.surface_distance(Vector3d(0, 0, z)), r * std::cos(M_PI / 48), 1e-3);
    // Off-axis: r - rho, up to the polygon's flats.
    EXPECT_NEAR(field.surface_distance(Vector3d(0.7, 0.4, z)), r - std::hypot(0.7, 0.4), 5e-3);
  }
  // Gradient points outward, about unit length off the axis.
  const Vector3d g = field.gradient(Vector3d(1.0, 0.0, 15.0));
  EXPECT_GT(g.x(), 0.9);
  EXPECT_LT(std::abs(g.z()), 0.05);
  // Bounds cover the tube plus the band.
  EXPECT_LE(field.bounds_min().z(), 0.0);
  EXPECT_GE(field.bounds_max().z(), L);
  EXPECT_NEAR(field.max_interior_distance(), r, 0.05 * r);
}

TEST(Voxelize, RefusesAnOpenSurface) {
  const SurfaceMesh open = test::straight_tube(2.0, 30.0, /*capped=*/false);
  VoxelizeOptions o;
  o.source_name = "open.stl";
  const std::string msg = error_of([&] { voxelize(open, o); });
  EXPECT_NE(msg.find("open.stl"), std::string::npos) << msg;
  EXPECT_NE(msg.find("open"), std::string::npos) << msg;
  EXPECT_NE(msg.find("boundary edges"), std::string::npos) << msg;
}

TEST(Voxelize, RefusesAVoxelCountOverTheGuardAndNamesAVoxelSizeThatFits) {
  const SurfaceMesh tube = test::straight_tube(2.0, 30.0);
  VoxelizeOptions o;
  o.voxel_size_mm = 0.01;
  o.max_voxels = 300'000;
  const std::string msg = error_of([&] { voxelize(tube, o); });
  ASSERT_NE(msg.find("--voxel-size"), std::string::npos) << msg;
  ASSERT_NE(msg.find("memory guard"), std::string::npos) << msg;
  // The suggested voxel size fits under the guard.
  const double suggested = std::stod(msg.substr(msg.find("--voxel-size") + 13));
  o.voxel_size_mm = suggested;
  VoxelizeReport rep;
  EXPECT_NO_THROW(voxelize(tube, o, &rep));
  EXPECT_LE(rep.estimated_voxels, o.max_voxels);
  EXPECT_LE(rep.active_voxels, 1.2 * o.max_voxels);
}

TEST(Voxelize, RefusesAVesselThinnerThanTwoVoxelsAndSuggestsAVoxelSize) {
  const SurfaceMesh thin = test::straight_tube(0.5, 20.0);
  VoxelizeOptions o;
  o.voxel_size_mm = 0.6;
  const std::string msg = error_of([&] { voxelize(thin, o); });
  ASSERT_NE(msg.find("thinner than two voxels"), std::string::npos) << msg;
  const double suggested = std::stod(msg.substr(msg.find("--voxel-size") + 13));
  EXPECT_LT(suggested, 0.5 / 4);
  o.voxel_size_mm = suggested;
  EXPECT_NO_THROW(voxelize(thin, o));
}

TEST(Voxelize, RefusesEmptyAndNonFiniteSurfaces) {
  EXPECT_NE(error_of([] { voxelize(SurfaceMesh{}); }).find("empty"), std::string::npos);
  SurfaceMesh tube = test::straight_tube(2.0, 10.0);
  tube.vertices(3, 1) = std::nan("");
  EXPECT_NE(error_of([&] { voxelize(tube); }).find("NaN"), std::string::npos);
}

TEST(Voxelize, ExtremeScalesGiveTheSameFieldInRelativeTerms) {
  for (double scale : {1e-3, 1e3}) {
    SurfaceMesh tube = test::straight_tube(2.0, 30.0);
    tube.vertices *= scale;
    const DistanceField field = voxelize(tube);
    EXPECT_NEAR(field.voxel_size(), 2.0 / 6.0 * scale, 0.01 * scale);
    EXPECT_NEAR(field.signed_distance(Vector3d(0, 0, 15.0 * scale)), -2.0 * scale, 0.1 * scale);
    EXPECT_NEAR(field.surface_distance(Vector3d(0, 0, 15.0 * scale)), 2.0 * scale, 0.01 * scale);
  }
}

}  // namespace
}  // namespace vessel::prep
