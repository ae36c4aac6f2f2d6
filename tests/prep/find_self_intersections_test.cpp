// Tests of prep/find_self_intersections (CGAL PMP on a Surface_mesh).
#include "prep/find_self_intersections.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "prep/import_mesh.h"
#include "tests/prep/mesh_fixtures.h"

namespace vessel::prep {
namespace {

using namespace vessel::prep::testing;

TEST(FindSelfIntersections, NoneOnACleanBoxOrTube) {
  EXPECT_TRUE(find_self_intersections(box()).empty());
  EXPECT_TRUE(find_self_intersections(tube(16, 6, 2.0, 10.0, true)).empty());
  EXPECT_TRUE(find_self_intersections(tube(16, 6, 2.0, 10.0, false)).empty());
}

TEST(FindSelfIntersections, TwoInterpenetratingBoxes) {
  const SurfaceMesh m = merge(box(Vector3d(0, 0, 0), Vector3d(2, 2, 2)), box(Vector3d(1, 1, 1), Vector3d(3, 3, 3)));
  const auto pairs = find_self_intersections(m);
  ASSERT_FALSE(pairs.empty());
  for (const auto& [i, j] : pairs) {
    EXPECT_LT(i, 12);   // every pair is one triangle of each box
    EXPECT_GE(j, 12);
  }
  // Disjoint boxes: none.
  EXPECT_TRUE(find_self_intersections(merge(box(), box(Vector3d(2, 0, 0), Vector3d(3, 1, 1)))).empty());
}

TEST(FindSelfIntersections, AFoldedTube) {
  // Pull the middle ring through the axis: its triangles cross the opposite wall.
  SurfaceMesh m = tube(16, 7, 2.0, 12.0, true);
  for (int i = 0; i < 16; ++i) m.vertices.row(3 * 16 + i).head<2>() *= -1.5;
  EXPECT_FALSE(find_self_intersections(m).empty());
}

TEST(FindSelfIntersections, RefusesANonManifoldInput) {
  SurfaceMesh m = box();
  m.triangles.conservativeResize(13, 3);
  m.triangles.row(12) = m.triangles.row(0);
  EXPECT_THROW(find_self_intersections(m), std::invalid_argument);
}

TEST(FindSelfIntersections, NoneOnTheRealAorta) {
  const std::string path = shared_data("vmtk/aorta-surface.stl");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is missing";
  EXPECT_TRUE(find_self_intersections(import_mesh(path)).empty());
}

}  // namespace
}  // namespace vessel::prep
