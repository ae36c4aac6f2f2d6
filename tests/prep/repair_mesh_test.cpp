// Tests of prep/repair_mesh: each problem of the policy table, repaired or refused.
#include "prep/repair_mesh.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "prep/import_mesh.h"
#include "prep/weld_vertices.h"
#include "tests/prep/mesh_fixtures.h"
#include "tests/prep/repair_test_util.h"

namespace vessel::prep {
namespace {

using namespace vessel::prep::testing;

bool has_warning(const RepairResult& r, const std::string& text) {
  for (const std::string& w : r.warnings)
    if (w.find(text) != std::string::npos) return true;
  return false;
}

std::string all_warnings(const RepairResult& r) {
  std::string s;
  for (const std::string& w : r.warnings) s += w + "\n";
  return s;
}

void expect_clean_closed(const RepairResult& r, double volume) {
  EXPECT_TRUE(r.report.is_closed);
  EXPECT_TRUE(r.report.is_manifold);
  EXPECT_TRUE(r.report.consistently_oriented);
  EXPECT_EQ(r.report.components.size(), 1u);
  EXPECT_TRUE(r.report.degenerate_triangles.empty());
  EXPECT_TRUE(r.report.duplicate_triangles.empty());
  EXPECT_NEAR(r.report.signed_volume, volume, 1e-9);
  EXPECT_EQ(r.report.unreferenced_vertices, 0);
}

TEST(RepairMesh, LeavesACleanMeshAlone) {
  const SurfaceMesh m = box();
  const RepairResult r = repair_mesh(m, {}, "box.stl");
  EXPECT_TRUE(r.warnings.empty()) << all_warnings(r);
  EXPECT_EQ(r.mesh.vertices, m.vertices);
  EXPECT_EQ(r.mesh.triangles, m.triangles);
  expect_clean_closed(r, 1.0);
}

TEST(RepairMesh, RefusesNaNAndBadIndices) {
  SurfaceMesh m = box();
  m.vertices(3, 2) = std::numeric_limits<double>::quiet_NaN();
  expect_input_error([&] { repair_mesh(m, {}, "nan.stl"); }, {"nan.stl", "vertex 3", "non-finite coordinate (1, 1, nan)"});
  m = box();
  m.triangles(7, 1) = 8;
  expect_input_error([&] { repair_mesh(m, {}, "bad.stl"); }, {"bad.stl", "triangle 7", "names vertex 8 but the mesh has 8 vertices"});
}

TEST(RepairMesh, RemovesUnreferencedVertices) {
  SurfaceMesh m = box();
  m.vertices.conservativeResize(9, 3);
  m.vertices.row(8) << 9, 9, 9;
  const RepairResult r = repair_mesh(m);
  EXPECT_EQ(r.warnings, (std::vector<std::string>{"removed 1 unreferenced vertex"}));
  EXPECT_EQ(r.mesh.vertices.rows(), 8);
}

// A box whose bottom diagonal 1-2 has a T-junction at its midpoint m, closed by the zero-area
// "cap" triangle (2, 1, m), plus a triangle with a repeated vertex.
SurfaceMesh box_with_degenerates() {
  SurfaceMesh m = box();
  m.vertices.conservativeResize(9, 3);
  m.vertices.row(8) << 0.5, 0.5, 0;
  m.triangles.row(0) << 0, 2, 8;  // was (0, 2, 1)
  m.triangles.conservativeResize(15, 3);
  m.triangles.row(12) << 0, 8, 1;
  m.triangles.row(13) << 2, 1, 8;  // zero area
  m.triangles.row(14) << 4, 4, 6;  // repeated index
  return m;
}

TEST(RepairMesh, RemovesDegenerateTrianglesAndClosesTheCrack) {
  const RepairResult r = repair_mesh(box_with_degenerates(), {}, "d.stl");
  EXPECT_TRUE(has_warning(r, "removed 2 degenerate triangles (1 with a repeated vertex, 1 of zero area; split 1 neighbouring "
                             "triangle to close the gap)")) << all_warnings(r);
  EXPECT_EQ(r.mesh.triangles.rows(), 14);
  expect_clean_closed(r, 1.0);
}

TEST(RepairMesh, RefusesDegenerateTrianglesWhenToldTo) {
  RepairPolicy policy;
  policy.remove_degenerate = false;
  expect_input_error([&] { repair_mesh(box_with_degenerates(), policy, "d.stl"); },
                     {"d.stl", "triangle 13", "degenerate", "2 such triangles", "remove_degenerate"});
}

TEST(RepairMesh, RemovesDuplicatedFaces) {
  SurfaceMesh m = box();
  m.triangles.conservativeResize(14, 3);
  m.triangles.row(12) = m.triangles.row(3);
  m.triangles.row(13) << m.triangles(5, 0), m.triangles(5, 2), m.triangles(5, 1);
  const RepairResult r = repair_mesh(m);
  EXPECT_EQ(r.warnings, (std::vector<std::string>{"removed 2 duplicated triangles (kept the first copy of each)"}));
  expect_clean_closed(r, 1.0);
  RepairPolicy policy;
  policy.remove_duplicate_faces = false;
  expect_input_error([&] { repair_mesh(m, policy, "dup.stl"); },
                     {"dup.stl", "triangle 12", "duplicates an earlier triangle", "2 duplicated triangles"});
}

// The box with a flap of two triangles hanging off its edge 3-7 (x = y = 1).
SurfaceMesh box_with_fin() {
  SurfaceMesh m = box();
  m.vertices.conservativeResize(10, 3);
  m.vertices.row(8) << 2, 2, 0.2;
  m.vertices.row(9) << 2.5, 2.5, 0.8;
  m.triangles.conservativeResize(14, 3);
  m.triangles.row(12) << 3, 7, 8;
  m.triangles.row(13) << 8, 7, 9;
  return m;
}

TEST(RepairMesh, RemovesFins) {
  const RepairResult r = repair_mesh(box_with_fin(), {}, "fin.stl");
  EXPECT_TRUE(has_warning(r, "removed 1 fin (2 triangles hanging off non-manifold edges), the first at (1.333, 1.333, 0.4) mm"))
      << all_warnings(r);
  EXPECT_EQ(r.mesh.vertices.rows(), 8);
  expect_clean_closed(r, 1.0);
}

TEST(RepairMesh, RefusesANonManifoldEdgeOfThreeTriangles) {
  RepairPolicy policy;
  policy.remove_fins = false;
  expect_input_error([&] { repair_mesh(box_with_fin(), policy, "fin.stl"); },
                     {"fin.stl: non-manifold edge between vertices 3 and 7 at (1, 1, 0.5) mm: 3 triangles share it (1 such edge)"});
}

TEST(RepairMesh, RefusesTwoClosedBoxesSharingAnEdge) {
  const SurfaceMesh m = weld_vertices(merge(box(), box(Vector3d(1, 1, 0), Vector3d(2, 2, 1))));
  expect_input_error([&] { repair_mesh(m, {}, "book.obj"); },
                     {"book.obj: non-manifold edge between vertices", "at (1, 1, 0.5) mm: 4 triangles share it"});
}

SurfaceMesh two_cones() {
  return weld_vertices(merge(cone(Vector3d(1, 2, 3), 1.0, 2.0, true, 12), cone(Vector3d(1, 2, 3), 0.8, 1.5, false, 12)));
}

TEST(RepairMesh, RefusesANonManifoldVertex) {
  expect_input_error([&] { repair_mesh(two_cones(), {}, "cones.stl"); },
                     {"cones.stl: non-manifold vertex 0 at (1, 2, 3) mm", "1 such vertex", "split_non_manifold_vertices"});
}

TEST(RepairMesh, SplitsANonManifoldVertexWhenAllowed) {
  RepairPolicy policy;
  policy.split_non_manifold_vertices = true;
  const RepairResult r = repair_mesh(two_cones(), policy, "cones.stl");
  EXPECT_TRUE(has_warning(r, "split 1 non-manifold vertex into one copy per fan of triangles (1 vertex added), the first at (1, 2, 3) mm"))
      << all_warnings(r);
  // the two cones are now two components; the larger (the first, radius 1) is kept
  EXPECT_TRUE(has_warning(r, "kept the largest of 2 components (14 vertices, 24 triangles); dropped a component of 14 vertices"))
      << all_warnings(r);
  const double big_cone = 2.0 / 3.0 * (0.5 * 12 * std::sin(2 * M_PI / 12));  // base 12-gon x height 2 / 3
  expect_clean_closed(r, big_cone);
}

TEST(RepairMesh, KeepsTheLargestComponentAndNamesTheOthers) {
  const SurfaceMesh m = merge(box(Vector3d(10, 0, 0), Vector3d(11, 1, 1)), tube(16, 6, 2.0, 10.0, true));
  const RepairResult r = repair_mesh(m, {}, "two.stl");
  EXPECT_EQ(r.warnings, (std::vector<std::string>{"kept the largest of 2 components (98 vertices, 192 triangles); dropped a "
                                                  "component of 8 vertices at (10.5, 0.5, 0.5) mm"}));
  EXPECT_EQ(r.mesh.vertices.rows(), 98);
  EXPECT_TRUE(r.report.is_closed);
  RepairPolicy all;
  all.keep_largest_component = false;
  const RepairResult kept = repair_mesh(m, all);
  EXPECT_EQ(kept.report.components.size(), 2u);
  EXPECT_EQ(kept.mesh.triangles.rows(), 204);
}

TEST(RepairMesh, FixesAnInvertedPatch) {
  SurfaceMesh m = box();
  for (int f : {4, 5}) std::swap(m.triangles(f, 1), m.triangles(f, 2));
  const RepairResult r = repair_mesh(m);
  EXPECT_EQ(r.warnings, (std::vector<std::string>{"reversed 2 triangles to make the orientation consistent"}));
  expect_clean_closed(r, 1.0);
  RepairPolicy policy;
  policy.fix_orientation = false;
  expect_input_error([&] { repair_mesh(m, policy, "patch.stl"); },
                     {"patch.stl", "inconsistent orientation: 4 edges are run in the same direction", "fix_orientation"});
}

TEST(RepairMesh, TurnsAnInwardSurfaceOutward) {
  SurfaceMesh m = tube(16, 6, 2.0, 10.0, false);  // open ends: the volume closes them with fans
  m.triangles.col(1).swap(m.triangles.col(2));
  const RepairResult r = repair_mesh(m);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("reversed all 160 triangles: the surface was oriented inward (signed volume -"), std::string::npos)
      << r.warnings[0];
  EXPECT_GT(r.report.signed_volume, 0);
  EXPECT_EQ(r.report.boundary_loops.size(), 2u);  // open ends are kept
  RepairPolicy policy;
  policy.fix_orientation = false;
  expect_input_error([&] { repair_mesh(m, policy, "in.stl"); }, {"in.stl", "oriented inward (signed volume -"});
}

TEST(RepairMesh, RefusesAMoebiusStrip) {
  SurfaceMesh m;
  const int n = 24;
  m.vertices.resize(2 * n, 3);
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * i / n, w = 0.5 * std::cos(t / 2), h = 0.5 * std::sin(t / 2);
    m.vertices.row(2 * i) << (3 + w) * std::cos(t), (3 + w) * std::sin(t), h;
    m.vertices.row(2 * i + 1) << (3 - w) * std::cos(t), (3 - w) * std::sin(t), -h;
  }
  m.triangles.resize(2 * n, 3);
  for (int i = 0; i < n; ++i) {
    int a = 2 * i, b = 2 * i + 1, c = 2 * ((i + 1) % n), d = c + 1;
    if (i == n - 1) std::swap(c, d);  // the half twist
    m.triangles.row(2 * i) << a, b, d;
    m.triangles.row(2 * i + 1) << a, d, c;
  }
  expect_input_error([&] { repair_mesh(m, {}, "moebius.obj"); }, {"moebius.obj", "not orientable"});
}

SurfaceMesh folded_tube() {
  SurfaceMesh m = tube(16, 7, 2.0, 12.0, true);
  for (int i = 0; i < 16; ++i) m.vertices.row(3 * 16 + i).head<2>() *= -1.5;
  return m;
}

TEST(RepairMesh, RefusesSelfIntersections) {
  expect_input_error([&] { repair_mesh(folded_tube(), {}, "folded.stl"); },
                     {"folded.stl: the surface intersects itself: triangles ", " intersect near (", "intersecting pairs",
                      "refuse_self_intersections"});
}

TEST(RepairMesh, KeepsSelfIntersectionsWithAWarningWhenAllowed) {
  RepairPolicy policy;
  policy.refuse_self_intersections = false;
  const RepairResult r = repair_mesh(folded_tube(), policy);
  EXPECT_FALSE(r.self_intersections.empty());
  EXPECT_TRUE(has_warning(r, "kept self-intersections: triangles")) << all_warnings(r);
}

TEST(RepairMesh, RealClosedAortaIsOnlyTurnedOutward) {
  const std::string path = shared_data("vmtk/aorta-surface.stl");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is missing";
  const SurfaceMesh m = import_mesh(path);
  const RepairResult r = repair_mesh(m, {}, path);
  ASSERT_EQ(r.warnings.size(), 1u) << all_warnings(r);
  EXPECT_EQ(r.warnings[0], "reversed all 12932 triangles: the surface was oriented inward (signed volume -1.32e+04 mm^3, now 1.32e+04 mm^3)");
  EXPECT_EQ(r.mesh.vertices.rows(), 6468);
  EXPECT_EQ(r.mesh.triangles.rows(), 12932);
  EXPECT_TRUE(r.self_intersections.empty());
  expect_clean_closed(r, r.report.signed_volume);
  EXPECT_NEAR(r.report.signed_volume, 13184.3, 0.1);
}

}  // namespace
}  // namespace vessel::prep
