// Tests of prep/analyze_mesh: each problem measured on a small mesh built in code.
#include "prep/analyze_mesh.h"

#include <gtest/gtest.h>

#include "prep/weld_vertices.h"
#include "tests/prep/mesh_fixtures.h"

namespace vessel::prep {
namespace {

using namespace vessel::prep::testing;

TEST(AnalyzeMesh, CleanBoxIsClosedManifoldOutward) {
  const MeshReport r = analyze_mesh(box(Vector3d(0, 0, 0), Vector3d(2, 3, 4)));
  EXPECT_TRUE(r.is_closed);
  EXPECT_TRUE(r.is_manifold);
  EXPECT_TRUE(r.consistently_oriented);
  EXPECT_NEAR(r.signed_volume, 24.0, 1e-12);
  EXPECT_NEAR(r.area, 2 * (6 + 8 + 12), 1e-12);
  EXPECT_EQ(r.components.size(), 1u);
  EXPECT_EQ(r.components[0].vertices, 8);
  EXPECT_TRUE(r.boundary_loops.empty());
  EXPECT_TRUE(r.summary().empty());
}

TEST(AnalyzeMesh, InwardBoxHasNegativeVolume) {
  SurfaceMesh m = box();
  m.triangles.col(1).swap(m.triangles.col(2));
  const MeshReport r = analyze_mesh(m);
  EXPECT_TRUE(r.consistently_oriented);
  EXPECT_NEAR(r.signed_volume, -1.0, 1e-12);
  ASSERT_EQ(r.summary().size(), 1u);
  EXPECT_NE(r.summary()[0].find("inward orientation"), std::string::npos);
}

TEST(AnalyzeMesh, OpenTubeHasTwoOrderedLoopsAndAPositiveClosedUpVolume) {
  const int around = 16;
  const SurfaceMesh m = tube(around, 6, 2.0, 10.0);
  const MeshReport r = analyze_mesh(m);
  EXPECT_FALSE(r.is_closed);
  EXPECT_TRUE(r.is_manifold);
  EXPECT_EQ(r.boundary_edges, 2 * around);
  ASSERT_EQ(r.boundary_loops.size(), 2u);
  for (const auto& loop : r.boundary_loops) {
    ASSERT_EQ(loop.size(), static_cast<size_t>(around));
    // consecutive loop vertices are neighbours on the ring
    for (size_t i = 0; i < loop.size(); ++i) {
      const int d = std::abs(loop[(i + 1) % loop.size()] - loop[i]);
      EXPECT_TRUE(d == 1 || d == around - 1);
    }
  }
  // closed by fans, the volume is the 16-gon prism's
  const double polygon_area = 0.5 * around * 4.0 * std::sin(2 * M_PI / around);
  EXPECT_NEAR(r.signed_volume, polygon_area * 10.0, 1e-9);
}

TEST(AnalyzeMesh, FindsDegenerateAndDuplicatedTriangles) {
  SurfaceMesh m = box();
  const Eigen::Index nf = m.triangles.rows();
  m.triangles.conservativeResize(nf + 4, 3);
  m.triangles.row(nf) << 0, 0, 5;        // repeated index
  m.triangles.row(nf + 1) = m.triangles.row(3);  // same triangle again
  m.triangles.row(nf + 2) << m.triangles(5, 0), m.triangles(5, 2), m.triangles(5, 1);  // reversed copy
  m.vertices.conservativeResize(9, 3);
  m.vertices.row(8) << 0.5, 0, 0;         // on the edge 0-1: a zero-area triangle
  m.triangles.row(nf + 3) << 0, 1, 8;
  const MeshReport r = analyze_mesh(m);
  EXPECT_EQ(r.degenerate_triangles, (std::vector<int32_t>{12, 15}));
  EXPECT_EQ(r.duplicate_triangles, (std::vector<int32_t>{13, 14}));
  EXPECT_FALSE(r.is_manifold);  // the repeated index
}

TEST(AnalyzeMesh, FindsANonManifoldEdge) {
  // Two boxes sharing the edge x = y = 1: four triangles on it.
  SurfaceMesh m = weld_vertices(merge(box(), box(Vector3d(1, 1, 0), Vector3d(2, 2, 1))));
  const MeshReport r = analyze_mesh(m);
  ASSERT_EQ(r.non_manifold_edges.size(), 1u);
  const auto [a, b] = r.non_manifold_edges[0];
  EXPECT_EQ(m.vertices.row(a), Eigen::RowVector3d(1, 1, 0));
  EXPECT_EQ(m.vertices.row(b), Eigen::RowVector3d(1, 1, 1));
  EXPECT_FALSE(r.is_manifold);
  EXPECT_FALSE(r.is_closed);
  EXPECT_EQ(r.components.size(), 1u);
}

TEST(AnalyzeMesh, FindsANonManifoldVertexWhereTwoConesTouch) {
  const SurfaceMesh m = weld_vertices(merge(cone(Vector3d::Zero(), 1.0, 2.0, true), cone(Vector3d::Zero(), 1.0, 2.0, false)));
  const MeshReport r = analyze_mesh(m);
  EXPECT_TRUE(r.non_manifold_edges.empty());
  ASSERT_EQ(r.non_manifold_vertices.size(), 1u);
  EXPECT_EQ(m.vertices.row(r.non_manifold_vertices[0]), Eigen::RowVector3d(0, 0, 0));
  EXPECT_TRUE(r.is_closed);
  EXPECT_FALSE(r.is_manifold);
  EXPECT_EQ(r.components.size(), 1u);  // components join through shared vertices
  const double cone_volume = 2.0 / 3.0 * (0.5 * 12 * std::sin(2 * M_PI / 12));  // 12-gon base x height / 3
  EXPECT_NEAR(r.signed_volume, 2 * cone_volume, 1e-9);
}

TEST(AnalyzeMesh, FindsAnInvertedPatch) {
  SurfaceMesh m = box();
  for (int f : {4, 5}) std::swap(m.triangles(f, 1), m.triangles(f, 2));  // the y = 0 face
  const MeshReport r = analyze_mesh(m);
  EXPECT_FALSE(r.consistently_oriented);
  EXPECT_EQ(r.inconsistent_edges, 4);  // the four sides of that square
}

TEST(AnalyzeMesh, CountsComponentsLargestFirst) {
  const SurfaceMesh m = merge(box(Vector3d(10, 0, 0), Vector3d(11, 1, 1)), tube(16, 6, 2.0, 10.0, true));
  const MeshReport r = analyze_mesh(m);
  ASSERT_EQ(r.components.size(), 2u);
  EXPECT_EQ(r.components[0].triangles, 2 * 16 * 5 + 2 * 16);
  EXPECT_EQ(r.components[1].triangles, 12);
  EXPECT_EQ(r.components[1].vertices, 8);
  EXPECT_NEAR((r.components[1].centroid - Vector3d(10.5, 0.5, 0.5)).norm(), 0.0, 1e-12);
  EXPECT_EQ(r.triangle_component[0], 1);
  EXPECT_EQ(r.triangle_component[12], 0);
}

TEST(AnalyzeMesh, CountsUnreferencedVertices) {
  SurfaceMesh m = box();
  m.vertices.conservativeResize(10, 3);
  m.vertices.bottomRows(2).setConstant(5.0);
  EXPECT_EQ(analyze_mesh(m).unreferenced_vertices, 2);
}

}  // namespace
}  // namespace vessel::prep
