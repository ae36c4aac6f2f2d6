#include "prep/tetrahedralize_keeping_surface.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <map>
#include <set>

#include "common/error.h"
#include "datasets/synthetic_vessels.h"
#include "prep/tet_quality.h"

using namespace vessel;

namespace {

std::set<std::array<int32_t, 3>> boundary_faces(const TetMesh& m) {
  std::map<std::array<int32_t, 3>, int> uses;
  static constexpr int kFaces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (Eigen::Index t = 0; t < m.tets.rows(); ++t)
    for (const auto& f : kFaces) {
      std::array<int32_t, 3> k = {m.tets(t, f[0]), m.tets(t, f[1]), m.tets(t, f[2])};
      std::sort(k.begin(), k.end());
      ++uses[k];
    }
  std::set<std::array<int32_t, 3>> out;
  for (const auto& [k, n] : uses)
    if (n == 1) out.insert(k);
  return out;
}

TEST(TetrahedralizeKeepingSurface, PaperVesselKeepsEverySurfacePointAndTriangle) {
  const auto vessel = datasets::paper_artificial_vessel();
  prep::KeepSurfaceOptions options;
  options.interior_spacing_mm = 1.2;
  prep::KeepSurfaceStats stats;
  const TetMesh m = prep::tetrahedralize_keeping_surface(vessel.surface, options, "paper", &stats);
  // The first 1,142 nodes are the surface vertices, unchanged.
  ASSERT_GE(m.nodes.rows(), 1142);
  EXPECT_EQ(m.nodes.topRows(1142), vessel.surface.vertices);
  std::set<std::array<int32_t, 3>> input;
  for (Eigen::Index f = 0; f < vessel.surface.triangles.rows(); ++f) {
    std::array<int32_t, 3> k = {vessel.surface.triangles(f, 0), vessel.surface.triangles(f, 1), vessel.surface.triangles(f, 2)};
    std::sort(k.begin(), k.end());
    input.insert(k);
  }
  EXPECT_EQ(boundary_faces(m), input);
  const prep::TetQuality q = prep::tet_quality(m, &vessel.surface);
  EXPECT_EQ(q.inverted_tets, 0);
  EXPECT_EQ(q.degenerate_tets, 0);
  EXPECT_NEAR(q.volume_ratio, 1.0, 1e-9);
  // Close to the paper's volume mesh: 3,564 points and 17,887 tets.
  EXPECT_NEAR(double(m.nodes.rows()), 3564.0, 0.1 * 3564);
  EXPECT_NEAR(double(m.tets.rows()), 17887.0, 0.1 * 17887);
  // Deterministic.
  const TetMesh again = prep::tetrahedralize_keeping_surface(vessel.surface, options, "paper");
  EXPECT_EQ(again.nodes, m.nodes);
  EXPECT_EQ(again.tets, m.tets);
}

TEST(TetrahedralizeKeepingSurface, RefusesANonsensicalSpacing) {
  const auto vessel = datasets::paper_artificial_vessel();
  prep::KeepSurfaceOptions options;
  options.interior_spacing_mm = -1;
  EXPECT_THROW(prep::tetrahedralize_keeping_surface(vessel.surface, options, "paper"), InputError);
}

}  // namespace
