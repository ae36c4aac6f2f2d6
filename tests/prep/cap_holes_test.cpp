// Tests of prep/cap_holes: flat caps that keep the cut plane, their records, and refusals.
#include "prep/cap_holes.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "prep/analyze_mesh.h"
#include "prep/find_self_intersections.h"
#include "prep/import_mesh.h"
#include "prep/repair_mesh.h"
#include "tests/prep/mesh_fixtures.h"
#include "tests/prep/repair_test_util.h"

namespace vessel::prep {
namespace {

using namespace vessel::prep::testing;

void expect_closed_outward(const SurfaceMesh& m) {
  const MeshReport r = analyze_mesh(m);
  EXPECT_TRUE(r.is_closed);
  EXPECT_TRUE(r.is_manifold);
  EXPECT_TRUE(r.consistently_oriented);
  EXPECT_GT(r.signed_volume, 0);
  EXPECT_TRUE(r.degenerate_triangles.empty());
}

TEST(CapHoles, CapsAnOpenTubeFlatWithTheRightRecords) {
  // Tapered: radius 2 at z = 0, 1 at z = 10, so the bottom end is the inlet.
  const int around = 16;
  SurfaceMesh m = tube(around, 6, 2.0, 10.0, false);
  for (int j = 0; j < 6; ++j)
    for (int i = 0; i < around; ++i) m.vertices.row(j * around + i).head<2>() *= 1.0 - 0.5 * j / 5.0;
  const CapResult c = cap_holes(m, "tube.stl");
  expect_closed_outward(c.mesh);
  ASSERT_EQ(c.caps.size(), 2u);
  EXPECT_EQ(c.mesh.vertices.rows(), m.vertices.rows() + 2);
  EXPECT_EQ(c.mesh.triangles.rows(), m.triangles.rows() + 2 * around);
  const double polygon = 0.5 * around * std::sin(2 * M_PI / around);  // area of the unit-radius 16-gon
  const Cap& inlet = c.caps[0];
  EXPECT_EQ(inlet.kind, CapKind::inlet);
  EXPECT_NEAR((inlet.centre - Vector3d(0, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((inlet.normal - Vector3d(0, 0, -1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(inlet.area, 4 * polygon, 1e-12);
  EXPECT_NEAR(inlet.radius, std::sqrt(4 * polygon / M_PI), 1e-12);
  EXPECT_NEAR(inlet.max_deviation, 0.0, 1e-12);
  EXPECT_EQ(inlet.loop.size(), static_cast<size_t>(around));
  EXPECT_EQ(c.mesh.vertices.row(inlet.centre_vertex), inlet.centre.transpose());
  const Cap& outlet = c.caps[1];
  EXPECT_EQ(outlet.kind, CapKind::outlet);
  EXPECT_NEAR((outlet.centre - Vector3d(0, 0, 10)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((outlet.normal - Vector3d(0, 0, 1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(outlet.area, polygon, 1e-12);
  // every cap triangle lies in the cap plane and faces along its normal
  for (const Cap& cap : c.caps)
    for (int32_t f = cap.first_triangle; f < cap.first_triangle + cap.ntriangles; ++f) {
      const Vector3d a = c.mesh.vertices.row(c.mesh.triangles(f, 0)), b = c.mesh.vertices.row(c.mesh.triangles(f, 1)),
                     d = c.mesh.vertices.row(c.mesh.triangles(f, 2));
      EXPECT_GT((b - a).cross(d - a).normalized().dot(cap.normal), 1 - 1e-12);
    }
  EXPECT_TRUE(find_self_intersections(c.mesh).empty());
}

TEST(CapHoles, CapsASquareHoleInABoxAtTheFaceCentre) {
  SurfaceMesh m = box();
  m.triangles.middleRows(0, 10) = m.triangles.middleRows(2, 10).eval();  // drop the two z = 0 triangles
  m.triangles.conservativeResize(10, 3);
  const CapResult c = cap_holes(m);
  expect_closed_outward(c.mesh);
  ASSERT_EQ(c.caps.size(), 1u);
  EXPECT_NEAR((c.caps[0].centre - Vector3d(0.5, 0.5, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((c.caps[0].normal - Vector3d(0, 0, -1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(c.caps[0].area, 1.0, 1e-12);
  EXPECT_NEAR(analyze_mesh(c.mesh).signed_volume, 1.0, 1e-12);
}

TEST(CapHoles, ClosedSurfaceIsReturnedUnchanged) {
  const SurfaceMesh m = box();
  const CapResult c = cap_holes(m);
  EXPECT_TRUE(c.caps.empty());
  EXPECT_EQ(c.mesh.triangles, m.triangles);
}

TEST(CapHoles, RefusesALoopTooFarFromPlanar) {
  SurfaceMesh m = tube(16, 6, 2.0, 10.0, false);
  for (int i = 0; i < 16; ++i) m.vertices(5 * 16 + i, 2) += (i % 2 ? 0.8 : -0.8);  // a zigzag top rim
  expect_input_error([&] { cap_holes(m, "zigzag.stl"); },
                     {"zigzag.stl: boundary loop", "(16 vertices)", "too far from planar to cap flat", "a vertex lies 0.8 mm off",
                      "(limit 0.25 x its radius"});
  CapOptions lenient;
  lenient.max_deviation_ratio = 0.5;
  EXPECT_EQ(cap_holes(m, "zigzag.stl", lenient).caps.size(), 2u);
}

TEST(CapHoles, RefusesALoopThatAFanWouldFold) {
  // A C-shaped cross-section: its area centroid lies outside the section.
  std::vector<Eigen::Vector2d> section;
  const int k = 20;
  for (int i = 0; i <= k; ++i) {
    const double a = M_PI / 6 + (2 * M_PI - M_PI / 3) * i / k;
    section.emplace_back(3 * std::cos(a), 3 * std::sin(a));
  }
  for (int i = k; i >= 0; --i) {
    const double a = M_PI / 6 + (2 * M_PI - M_PI / 3) * i / k;
    section.emplace_back(2.5 * std::cos(a), 2.5 * std::sin(a));
  }
  const SurfaceMesh m = prism_tube(section, 4, 6.0);
  ASSERT_EQ(analyze_mesh(m).boundary_loops.size(), 2u);
  expect_input_error([&] { cap_holes(m, "c.stl"); }, {"c.stl: boundary loop", "not star-shaped around its centre"});
}

TEST(CapHoles, RealOpenAortaGetsThreeCaps) {
  const std::string path = shared_data("vmtk/aorta-surface-open-ends.stl");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is missing";
  const RepairResult repaired = repair_mesh(import_mesh(path), {}, path);
  const CapResult c = cap_holes(repaired.mesh, path);
  expect_closed_outward(c.mesh);
  ASSERT_EQ(c.caps.size(), 3u);
  EXPECT_EQ(c.mesh.vertices.rows(), 6068 + 3);
  EXPECT_EQ(c.mesh.triangles.rows(), 11887 + 251);
  // The cuts are planar (VMTK clipped them): measured 8e-6 mm.
  for (const Cap& cap : c.caps) EXPECT_LT(cap.max_deviation, 1e-3);
  // Trunk (inlet): equivalent radius 7.69 mm at the cut; iliacs 4.41 and 4.37 mm (the data's
  // README gives about 6 and 3 mm as typical radii along the vessels, which narrow away from
  // the cuts).
  EXPECT_EQ(c.caps[0].kind, CapKind::inlet);
  EXPECT_NEAR(c.caps[0].radius, 7.69, 0.05);
  EXPECT_EQ(c.caps[1].kind, CapKind::outlet);
  EXPECT_NEAR(c.caps[1].radius, 4.41, 0.05);
  EXPECT_NEAR(c.caps[2].radius, 4.37, 0.05);
  // The inlet faces away from the two outlets, which share one cut plane (parallel normals).
  EXPECT_GT(c.caps[1].normal.dot(c.caps[2].normal), 0.9999);
  EXPECT_LT(c.caps[0].normal.dot(c.caps[1].normal), -0.9);
  // Each centre is inside its loop: within the loop's radius of every loop vertex, and the
  // loop vertices sit at about the equivalent radius from it.
  for (const Cap& cap : c.caps) {
    double mean = 0;
    for (int32_t v : cap.loop) mean += (c.mesh.vertices.row(v).transpose() - cap.centre).norm();
    mean /= static_cast<double>(cap.loop.size());
    EXPECT_NEAR(mean / cap.radius, 1.0, 0.03);
  }
  // The outlets are the two iliacs, about 25 mm apart, about 78 mm from the inlet.
  EXPECT_NEAR((c.caps[1].centre - c.caps[2].centre).norm(), 25.1, 1.0);
  EXPECT_GT((c.caps[0].centre - c.caps[1].centre).norm(), 60.0);
  EXPECT_TRUE(find_self_intersections(c.mesh).empty());
}

}  // namespace
}  // namespace vessel::prep
