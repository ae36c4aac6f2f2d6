// Tests of prep/assign_spokes where branches meet: the Y-bifurcation of datasets/ (nodes near the
// junction go to a branch they can see) and the VMTK aorta with the centerline that prep extracts.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>

#include "datasets/synthetic_vessels.h"
#include "prep/assign_spokes.h"
#include "prep/extract_centerline.h"
#include "prep/import_mesh.h"
#include "prep/place_medial_atoms.h"
#include "prep/voxelize.h"
#include "tests/prep/atoms_test_shapes.h"
#include "tests/prep/spoke_checks.h"

namespace vessel::prep {
namespace {

using test::Vec3;
using test::check_spokes;
using test::Checked;

// The Y-bifurcation of datasets/: trunk radius 5 along +z to the junction at the origin,
// daughters radius 4 at +-30 degrees. Its carina (the crotch between the daughters) is at about
// z = 8, where wall nodes of one daughter are near the other's centerline.
TEST(AssignSpokes, YBifurcationNodesNearTheJunctionGoToABranchTheySee) {
  const datasets::SyntheticVessel y = datasets::y_bifurcation();
  ASSERT_TRUE(y.capped);
  ASSERT_EQ(y.truth.branches.size(), 3u);
  std::vector<std::vector<Vec3>> branches;
  for (const auto& tb : y.truth.branches) {
    std::vector<Vec3> pts;
    for (Eigen::Index i = 0; i < tb.points.rows(); ++i) pts.push_back(tb.points.row(i).transpose());
    branches.push_back(pts);
  }
  const CenterlineSection c =
      test::make_centerline(branches, [](const Vec3& p) { return p.z() < 0 ? 5.0 : 4.0; });
  ASSERT_EQ(c.junctions.size(), 1) << "the truth branches should share the junction point";
  const PlacedMedialAtoms placed = place_medial_atoms(c);
  AssignSpokesReport report;
  const SpokesSection spokes = assign_spokes(y.surface, placed, {}, "y", &report);
  EXPECT_EQ(report.invisible, 0);
  // Every spoke inside, checked by the winding number (nvert x ntri x samples: too slow for all
  // 13k nodes, so every 3rd node within 10 mm of the junction and every 25th elsewhere).
  const auto sampled = [&](Eigen::Index s) {
    return Vec3(y.surface.vertices.row(spokes.vertex[s])).norm() < 10.0 ? s % 3 == 0 : s % 25 == 0;
  };
  const Checked checked = check_spokes(y.surface, placed, spokes, sampled, 6);
  EXPECT_EQ(checked.outside_samples, 0);
  EXPECT_LE(checked.max_rest_error_mm, 1e-6);

  // Every node's hub lies on the node's nearest true branch (segments ending at the junction
  // J = 0; J's atom is on all three): the junction does not pull nodes onto the wrong branch.
  // (On this smooth Y no node is hidden from its nearest branch; the cap nodes, which lie in
  // their end atom's plane, go to the next atom inwards. The hidden case is the decoy test's.)
  std::vector<std::vector<char>> on_branch(3, std::vector<char>(size_t(placed.atoms.position.rows()), 0));
  for (int b = 0; b < 3; ++b)
    for (int32_t i = placed.branch_offsets[b]; i < placed.branch_offsets[b + 1]; ++i)
      on_branch[size_t(b)][size_t(placed.branch_atoms[i])] = 1;
  int64_t elsewhere = 0;
  double farthest = 0;
  for (Eigen::Index v = 0; v < y.surface.vertices.rows(); ++v) {
    const Vec3 p = y.surface.vertices.row(v).transpose();
    int nearest = 0;
    double best = 1e300;
    for (int b = 0; b < 3; ++b) {
      const Vec3 cap = y.truth.branches[size_t(b)].points.row(0).transpose();
      const double t = std::clamp(p.dot(cap) / cap.squaredNorm(), 0.0, 1.0);
      const double d = (p - t * cap).norm();
      if (d < best) best = d, nearest = b;
    }
    if (!on_branch[size_t(nearest)][size_t(spokes.atom[v])]) {
      ++elsewhere;
      farthest = std::max(farthest, p.norm());
    }
  }
  EXPECT_EQ(elsewhere, 0) << "farthest from J: " << farthest << " mm";
  // Short spokes everywhere: no cap or junction node hangs on a far atom.
  EXPECT_LE(spokes.rest_length.maxCoeff(), 1.5 * 5.0);
  EXPECT_GT(report.nodes - report.first_choice, 0) << "the cap nodes should need a second candidate";
  std::cout << "[ y-bifurcation ] nodes " << report.nodes << ", atoms " << placed.atoms.position.rows()
            << ", not the cross-section hub " << report.nodes - report.first_choice << ", on another branch "
            << report.other_branch << " (by the true branches: " << elsewhere << "), longest spoke " << spokes.rest_length.maxCoeff() << " mm, invisible " << report.invisible << ", AABB " << report.seconds_tree * 1e3 << " ms, assign "
            << report.seconds_assign * 1e3 << " ms, max rest error " << checked.max_rest_error_mm << " mm\n";
}


// The VMTK aorta (closed: 6,468 nodes), with the centerline that prep extracts at its defaults.
TEST(AssignSpokes, AortaEveryNodeGetsOneSpoke) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
  using Clock = std::chrono::steady_clock;
  SurfaceMesh surface = import_mesh(path);
  ASSERT_EQ(surface.vertices.rows(), 6468);
  // The simulation surface is outward (repair_mesh orients it); this STL is inward.
  if (test::signed_volume(surface) < 0) surface.triangles.col(1).swap(surface.triangles.col(2));
  ASSERT_GT(test::signed_volume(surface), 0.0);
  VoxelizeOptions vo;
  vo.source_name = path;
  const DistanceField field = voxelize(surface, vo);
  CenterlineOptions co;
  co.source_name = path;
  const CenterlineSection centerline = extract_centerline(field, {}, co);
  ASSERT_EQ(centerline.junctions.size(), 1);
  ASSERT_EQ(centerline.branch_count(), 3);

  const Clock::time_point t0 = Clock::now();
  const PlacedMedialAtoms placed = place_medial_atoms(centerline, {}, path);
  const double place_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  AssignSpokesReport report;
  const SpokesSection spokes = assign_spokes(surface, placed, {}, path, &report);
  EXPECT_EQ(spokes.vertex.size(), 6468);
  // The rest surface comes back through spoke::decode; every 4th spoke's samples are checked
  // inside with the winding number.
  const Checked checked = check_spokes(surface, placed, spokes, test::every(4));
  EXPECT_LE(checked.max_rest_error_mm, 1e-6);
  // Nodes no atom sees get their nearest hub and may be outside: all of those are reported.
  const std::set<int32_t> invisible(report.invisible_vertices.begin(), report.invisible_vertices.end());
  for (int32_t s : checked.outside_spokes) EXPECT_TRUE(invisible.count(s)) << "spoke " << s << " outside, not reported";
  EXPECT_LE(report.invisible, report.nodes / 100) << "more than 1% of the aorta's nodes are invisible";
  int32_t junction_atom = -1;
  for (Eigen::Index a = 0; a < placed.atoms.junction.size(); ++a)
    if (placed.atoms.junction[a]) junction_atom = int32_t(a);
  ASSERT_GE(junction_atom, 0);
  std::cout << "[ aorta ] atoms " << placed.atoms.position.rows() << " at " << placed.spacing_mm
            << " mm (place " << place_seconds * 1e3 << " ms), junction radius " << placed.atoms.radius[junction_atom]
            << " mm; spokes " << report.nodes << ": cross-section hub " << report.first_choice << ", other branch "
            << report.other_branch << ", invisible " << report.invisible << ", longest spoke "
            << spokes.rest_length.maxCoeff() << " mm, outside samples "
            << checked.outside_samples << "; AABB tree " << report.seconds_tree * 1e3 << " ms, assign "
            << report.seconds_assign * 1e3 << " ms, " << report.visibility_queries << " segment queries, max rest error "
            << checked.max_rest_error_mm << " mm\n";
}

}  // namespace
}  // namespace vessel::prep
