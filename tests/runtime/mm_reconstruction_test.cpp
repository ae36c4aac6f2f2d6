// Surface reconstruction (paper section 2.2): a 120° bend at one atom. The basic mechanism
// (eq. (2), spokes turning with AB) makes neighbouring spokes intersect on the inside of the
// bend; the advanced one (theta = lambda theta_i, spokes turning about the tangents, crossed
// spokes re-spaced between V1 and V2) leaves none. "Intersect" is kernels::spokes_cross on
// consecutive spokes of a surface line (see runtime/surface_reconstruction.h).
#include <gtest/gtest.h>

#include <cmath>

#include "common/spoke_geometry.h"
#include "runtime/mm_model.h"
#include "runtime/surface_reconstruction.h"
#include "tests/runtime/mm_fixtures.h"

namespace vessel::runtime {
namespace {

using mm_test::Vec3;

// Bends a straight centerline by `turn` rad at atom `at` (the atoms after it turned about z).
void bend_at(const CenterlineModel& m, CenterlineState& s, int at, double turn) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(turn, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 pivot = m.rest_position.row(at).transpose();
  for (int a = 0; a < m.natom; ++a) {
    const Vec3 x = m.rest_position.row(a).transpose();
    s.position.row(a) = (a > at ? Vec3(R * (x - pivot) + pivot) : x).transpose();
  }
}

struct BendResult {
  int basic = 0, advanced_plain = 0, advanced = 0, respaced = 0, found = 0;
};

BendResult bend_crossings(const Package& pkg, int at, double turn) {
  const CenterlineModel m = build_centerline_model(pkg);
  CenterlineState s = make_centerline_state(m);
  bend_at(m, s, at, turn);
  BendResult r;
  reconstruct_surface(m, s, Reconstruction::basic, false);
  r.basic = count_spoke_crossings(m, s.position, s.surface_base);
  reconstruct_surface(m, s, Reconstruction::advanced, false);
  r.advanced_plain = count_spoke_crossings(m, s.position, s.surface_base);
  reconstruct_surface(m, s, Reconstruction::advanced, true);
  r.advanced = count_spoke_crossings(m, s.position, s.surface_base);
  r.respaced = s.last_respaced;
  r.found = s.last_crossings;
  EXPECT_TRUE(s.surface_base.allFinite());
  return r;
}

TEST(MMReconstruction, BendOf120DegreesAtOneAtom) {
  // Included angle 120° at atom 10: the atoms after it turn by 60°.
  for (int rings : {1, 2, 3}) {
    mm_test::RingOptions ro;
    ro.ring_points = 24;
    ro.rings_per_segment = rings;
    const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), ro);
    const BendResult r = bend_crossings(pkg, 10, M_PI / 3);
    EXPECT_GT(r.basic, 0) << "rings " << rings;
    EXPECT_EQ(r.advanced, 0) << "rings " << rings << " (before re-spacing: " << r.advanced_plain << ")";
    EXPECT_LE(r.found, r.advanced_plain);
    if (r.advanced_plain > 0) {
      EXPECT_GT(r.found, 0);
      EXPECT_GT(r.respaced, 0);
    }
  }
}

TEST(MMReconstruction, FilteredCrossingScanAgreesWithTheFullScan) {
  // respace_crossed_spokes tests only the pairs that pass a cheap necessary condition (with a
  // round-off margin); what it reports as left must be what the full pair scan counts, on bends
  // from gentle to extreme (some leave crossings even after re-spacing).
  int with_crossings = 0;
  for (int rings : {1, 2, 3}) {
    mm_test::RingOptions ro;
    ro.ring_points = 24;
    ro.rings_per_segment = rings;
    const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), ro);
    const CenterlineModel m = build_centerline_model(pkg);
    CenterlineState s = make_centerline_state(m);
    for (double turn : {0.15, 0.5, M_PI / 3, 1.5, 2.2, 2.8}) {
      bend_at(m, s, 10, turn);
      reconstruct_surface(m, s, Reconstruction::advanced, false);
      const int before = count_spoke_crossings(m, s.position, s.surface_base);
      with_crossings += before > 0;
      const int left = respace_crossed_spokes(m, s);
      EXPECT_EQ(left, count_spoke_crossings(m, s.position, s.surface_base)) << "rings " << rings << " turn " << turn;
      EXPECT_LE(s.last_crossings, before);
      EXPECT_EQ(s.last_crossings > 0, before > 0) << "rings " << rings << " turn " << turn;
    }
  }
  EXPECT_GT(with_crossings, 3);  // the filter was exercised on surfaces that have crossings
}

TEST(MMReconstruction, GentleBendsNeedNoRespacing) {
  mm_test::RingOptions ro;
  ro.ring_points = 24;
  ro.rings_per_segment = 2;
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), ro);
  const BendResult r = bend_crossings(pkg, 10, 0.15);
  EXPECT_EQ(r.basic, 0);
  EXPECT_EQ(r.advanced_plain, 0);
  EXPECT_EQ(r.respaced, 0);
}

TEST(MMReconstruction, AdvancedKeepsTheDegreeRatioAtTheBentAtom) {
  // Ring nodes at the bent atom, in the bending plane: theta = lambda theta_i with lambda
  // = theta0 / pi (straight rest), on the inside of the bend theta_i = 120°.
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), {24, 1, true, 0.5});
  MMOptions opt;
  opt.respace_crossings = false;
  const CenterlineModel m = build_centerline_model(pkg, opt);
  CenterlineState s = make_centerline_state(m);
  bend_at(m, s, 10, M_PI / 3);
  reconstruct_surface(m, s);
  const Vec3 a = s.position.row(9).transpose(), b = s.position.row(10).transpose();
  int checked = 0;
  for (int sp = 0; sp < m.nspoke; ++sp) {
    if (m.axis_atoms(m.spoke_axis[sp], 0) != 10) continue;
    const int v = m.spoke_vertex[sp];
    const Vec3 rest = (m.surface_rest.row(v) - m.rest_position.row(10)).transpose();
    if (std::abs(rest.z()) > 1e-9 || rest.y() <= 0) continue;  // inside of the bend, in its plane
    const double theta0 = spoke::angle_between(m.rest_position.row(9).transpose() - m.rest_position.row(10).transpose(), rest);
    const Vec3 c = s.surface_base.row(v).transpose();
    EXPECT_NEAR(spoke::angle_between(a - b, c - b), theta0 / M_PI * (2 * M_PI / 3), 1e-6);
    EXPECT_NEAR((c - b).norm(), rest.norm(), 1e-9);
    ++checked;
  }
  EXPECT_GE(checked, 1);
}

TEST(MMReconstruction, SpokesFarFromTheBendMoveRigidly) {
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), {24, 2, true, 0.5});
  const CenterlineModel m = build_centerline_model(pkg);
  CenterlineState s = make_centerline_state(m);
  bend_at(m, s, 10, M_PI / 3);
  reconstruct_surface(m, s);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 3, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 pivot = m.rest_position.row(10).transpose();
  for (int sp = 0; sp < m.nspoke; ++sp) {
    const int hub = m.axis_atoms(m.spoke_axis[sp], 0);
    if (std::abs(hub - 10) < 3 || s.spoke_respaced[sp]) continue;
    const int v = m.spoke_vertex[sp];
    const Vec3 x = m.surface_rest.row(v).transpose();
    const Vec3 expected = hub > 10 ? Vec3(R * (x - pivot) + pivot) : x;
    EXPECT_LT((s.surface_base.row(v).transpose() - expected).norm(), 1e-6) << "hub " << hub;
  }
}

}  // namespace
}  // namespace vessel::runtime
