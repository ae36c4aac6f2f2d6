// Tests of prep/assign_spokes on tubes: one spoke per node, every spoke inside the vessel (checked
// with an independent winding-number test), the rest surface rebuilt through spoke::decode exactly
// as the runtime does it, lambda and the plane normal, visibility, fallbacks and errors. The
// bifurcation and the aorta are in assign_spokes_junction_test.cpp.
#include "prep/assign_spokes.h"

#include <gtest/gtest.h>

#include <set>

#include "common/error.h"
#include "common/spoke_geometry.h"
#include "prep/place_medial_atoms.h"
#include "tests/prep/atoms_test_shapes.h"
#include "tests/prep/spoke_checks.h"

namespace vessel::prep {
namespace {

using test::Vec3;
using test::check_spokes;
using test::Checked;

CenterlineSection single_branch(const test::Curve& curve, double radius) {
  return test::make_centerline({test::sample(curve, 0.05)}, [=](const Vec3&) { return radius; });
}

TEST(WindingNumber, SeparatesInsideFromOutside) {  // the checker itself
  const SurfaceMesh tube = test::tube_mesh(test::straight_curve(10.0), 2.0, 11, 24);
  EXPECT_GT(test::signed_volume(tube), 0.0);
  EXPECT_NEAR(test::winding_number(tube, Vec3(0, 0, 5)), 1.0, 1e-9);
  EXPECT_NEAR(test::winding_number(tube, Vec3(1.9, 0, 5)), 1.0, 1e-9);
  EXPECT_NEAR(test::winding_number(tube, Vec3(2.1, 0, 5)), 0.0, 1e-9);
  EXPECT_NEAR(test::winding_number(tube, Vec3(0, 0, 10.1)), 0.0, 1e-9);
}

struct TubeCase {
  const char* name;
  test::Curve curve;
  double radius;
  int rings, ring_points;
  double curvature;  // 1/mm
};

class TubeSpokes : public ::testing::TestWithParam<int> {};

TubeCase tube_case(int i) {
  switch (i) {
    case 0: return {"straight", test::straight_curve(30.0, Vec3(1, 2, 3), Vec3(0, 1, 1)), 3.0, 31, 32, 0.0};
    case 1: return {"arc", test::arc_curve(20.0, 2.0), 3.0, 41, 32, 1.0 / 20.0};
    default: return {"helix", test::helix_curve(10.0, 2.0, 1.25), 2.0, 81, 24, 10.0 / 104.0};
  }
}

TEST_P(TubeSpokes, EveryNodeGetsOneVisibleSpokeRebuiltExactly) {
  const TubeCase tc = tube_case(GetParam());
  SCOPED_TRACE(tc.name);
  const SurfaceMesh surface = test::tube_mesh(tc.curve, tc.radius, tc.rings, tc.ring_points);
  ASSERT_GT(test::signed_volume(surface), 0.0);
  const PlacedMedialAtoms placed = place_medial_atoms(single_branch(tc.curve, tc.radius));
  AssignSpokesReport report;
  const SpokesSection spokes = assign_spokes(surface, placed, {}, "tube", &report);
  EXPECT_EQ(report.nodes, surface.vertices.rows());
  EXPECT_EQ(report.invisible, 0);
  EXPECT_EQ(report.other_branch, 0);
  EXPECT_LE(report.max_rest_error_mm, 1e-9);
  const Checked checked = check_spokes(surface, placed, spokes, test::every(1));
  EXPECT_EQ(checked.outside_samples, 0);
  EXPECT_LE(checked.max_rest_error_mm, 1e-9);

  // Hub = the cross-section's atom: away from the caps a ring node is within half a spacing of its
  // hub along the axis, which on the outside of a bend of curvature k is (1 + R k) x longer on
  // the wall, so the spoke is within atan(spacing / 2 x (1 + R k) / R) of B's normal plane; and
  // theta is measured from the chord BA, which leans k x spacing / 2 off the tangent.
  const int ring_points = tc.ring_points;
  const double s = placed.spacing_mm;
  const double limit = std::atan(0.5 * s * (1.0 + tc.radius * tc.curvature) / tc.radius) + 0.5 * s * tc.curvature + 1e-3;
  for (int v = ring_points; v < (tc.rings - 1) * ring_points; ++v)
    EXPECT_LE(std::abs(spokes.theta[v] - M_PI / 2), limit) << "node " << v;
  // Short spokes only: a node is at most a spacing (longer by 1 + R k on the outside of a bend)
  // from its hub along the axis, the cap rims included.
  const double longest = std::hypot(tc.radius, s * (1.0 + tc.radius * tc.curvature)) * 1.01;
  EXPECT_LE(spokes.rest_length.maxCoeff(), longest);
  // The cap centres sit on the end atoms: zero-length spokes that follow their atom.
  for (int v : {tc.rings * ring_points, tc.rings * ring_points + 1}) EXPECT_LT(spokes.rest_length[v], 1e-9);
  // Cap rim nodes are in the end atom's cap plane: their spoke comes from the next atom inward.
  for (int v = 0; v < ring_points; ++v) EXPECT_NE(spokes.atom[v], placed.branch_atoms[0]) << "node " << v;
}

INSTANTIATE_TEST_SUITE_P(Shapes, TubeSpokes, ::testing::Values(0, 1, 2));

TEST(AssignSpokes, NodesNearADecoyBranchOutsideGoToTheAtomsThatSeeThem) {
  // Branch 1 runs outside the tube, 1.5 mm from its +x wall: it is the nearest branch of the
  // wall nodes facing it, but no spoke from it could stay inside.
  const double radius = 3.0;
  const SurfaceMesh surface = test::tube_mesh(test::straight_curve(30.0), radius, 31, 32);
  const CenterlineSection c = test::make_centerline(
      {test::sample(test::straight_curve(30.0), 0.1), test::sample(test::straight_curve(20.0, Vec3(4.5, 0, 5)), 0.1)},
      [](const Vec3&) { return 3.0; });
  const PlacedMedialAtoms placed = place_medial_atoms(c);
  AssignSpokesReport report;
  const SpokesSection spokes = assign_spokes(surface, placed, {}, "decoy", &report);
  EXPECT_EQ(report.invisible, 0);
  EXPECT_GT(report.other_branch, 30) << "the decoy should be the nearest branch of some wall nodes";
  for (Eigen::Index v = 0; v < spokes.atom.size(); ++v)
    EXPECT_EQ(placed.atoms.branch[spokes.atom[v]], 0) << "node " << v << " got a spoke from outside";
  EXPECT_EQ(check_spokes(surface, placed, spokes, test::every(1)).outside_samples, 0);

  // With one candidate only, those nodes keep their (invisible) nearest hub, and are reported.
  AssignSpokesOptions one;
  one.max_candidates = 1;
  AssignSpokesReport limited;
  const SpokesSection fallback = assign_spokes(surface, placed, one, "decoy", &limited);
  // Invisible now: the decoy's nodes, and the cap rims (their cross-section hub is the end atom,
  // whose spokes to them lie in the cap plane).
  EXPECT_EQ(limited.invisible, report.nodes - report.first_choice);
  EXPECT_GE(limited.invisible, report.other_branch + 2 * 32);
  EXPECT_EQ(int64_t(limited.invisible_vertices.size()), limited.invisible);
  const Checked checked = check_spokes(surface, placed, fallback, test::every(1));
  EXPECT_LE(checked.max_rest_error_mm, 1e-9);  // still rebuilt exactly: only not inside
  const std::set<int32_t> invisible(limited.invisible_vertices.begin(), limited.invisible_vertices.end());
  for (int32_t s : checked.outside_spokes) EXPECT_TRUE(invisible.count(s)) << "node " << s << " is outside but was not reported";
  int64_t from_decoy = 0;
  for (Eigen::Index v = 0; v < fallback.atom.size(); ++v)
    if (placed.atoms.branch[fallback.atom[v]] == 1) {
      ++from_decoy;
      EXPECT_NE(std::find(checked.outside_spokes.begin(), checked.outside_spokes.end(), int32_t(v)),
                checked.outside_spokes.end()) << "spoke " << v << " from the decoy not found outside";
    }
  EXPECT_EQ(from_decoy, report.other_branch);
}

TEST(AssignSpokes, ACenterlineOutsideTheVesselIsReportedInvisibleEverywhere) {
  const SurfaceMesh surface = test::tube_mesh(test::straight_curve(20.0), 2.0, 21, 16);
  const PlacedMedialAtoms placed = place_medial_atoms(single_branch(test::straight_curve(20.0, Vec3(8, 0, 0)), 2.0));
  AssignSpokesReport report;
  const SpokesSection spokes = assign_spokes(surface, placed, {}, "outside", &report);
  EXPECT_EQ(report.invisible, surface.vertices.rows());
  EXPECT_LE(check_spokes(surface, placed, spokes, test::no_inside_check()).max_rest_error_mm, 1e-9);
}

TEST(AssignSpokes, BadInputIsRefusedWithTheFileName) {
  const SurfaceMesh surface = test::tube_mesh(test::straight_curve(10.0), 2.0, 11, 16);
  const PlacedMedialAtoms placed = place_medial_atoms(single_branch(test::straight_curve(10.0), 2.0));
  auto expect_error = [](const SurfaceMesh& s, const PlacedMedialAtoms& p, const char* what) {
    try {
      assign_spokes(s, p, {}, "bad.stl");
      ADD_FAILURE() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.stl"), std::string::npos) << e.what();
    }
  };
  expect_error(SurfaceMesh{}, placed, "an empty surface");
  SurfaceMesh s = surface;
  s.triangles(3, 1) = 10000;
  expect_error(s, placed, "a triangle index out of range");
  s = surface;
  s.vertices(2, 0) = std::nan("");
  expect_error(s, placed, "a NaN vertex");
  PlacedMedialAtoms p = placed;
  p.branch_atoms[1] = 999;
  expect_error(surface, p, "an atom index out of range");
  p = placed;
  p.branch_offsets[1] = 1;
  expect_error(surface, p, "offsets that do not span the atoms");
  p = placed;
  p.atoms.position.row(1) = p.atoms.position.row(0);
  expect_error(surface, p, "two consecutive atoms at one place");
  s = surface;
  s.triangles.row(5) = s.triangles.row(4);
  expect_error(s, placed, "a repeated triangle (not a manifold)");
}

}  // namespace
}  // namespace vessel::prep
