// Surface reconstruction (paper section 2.2): a 120° bend at one atom. The basic mechanism
// (eq. (2), spokes turning with AB) makes neighbouring spokes intersect on the inside of the
// bend; the advanced one (theta = lambda theta_i, spokes turning about the tangents, crossed
// spokes re-spaced between V1 and V2) leaves none. "Intersect" is kernels::spokes_cross on
// consecutive spokes of a surface line (see runtime/surface_reconstruction.h).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "common/spoke_geometry.h"
#include "runtime/kernels/spoke_reconstruction.h"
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

// The bend of bend_at at the middle atom plus a random offset of every atom (uniform, ±noise mm).
void deform(const CenterlineModel& m, CenterlineState& s, double turn, double noise, std::mt19937& rng) {
  bend_at(m, s, m.natom / 2, turn);
  std::uniform_real_distribution<double> offset(-noise, noise);
  for (int a = 0; a < m.natom; ++a)
    for (int c = 0; c < 3; ++c) s.position(a, c) += offset(rng);
}

double max_difference(const Eigen::Ref<const Eigen::MatrixXd>& a, const Eigen::Ref<const Eigen::MatrixXd>& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

// The axis tests' centerlines: straight (`straight_atoms` atoms, 2.5 mm apart, radius 4 mm),
// curved and Y (mirrored neighbours at the ends, several axes per junction hub), with rings of
// `ring_points` nodes.
std::vector<CenterlineModel> axis_test_models(int straight_atoms, int ring_points) {
  mm_test::RingOptions ro;
  ro.ring_points = ring_points;
  std::vector<CenterlineModel> models;
  for (const mm_test::CenterlineFixture& fx : {mm_test::straight_centerline(straight_atoms, 2.5, 4.0),
                                               mm_test::curved_centerline(), mm_test::y_centerline()})
    models.push_back(build_centerline_model(mm_test::make_fixture_package(fx, ro)));
  return models;
}

TEST(MMReconstruction, FastAxesAgreeWithTheReferenceForm) {
  // update_spoke_axes (plain doubles, two passes, bend angle by the half-angle atan2, Newton
  // renormalised frame chain) against the Eigen form it replaced, on straight, curved and Y
  // centerlines (mirrored neighbours at the ends, several axes per junction hub), bent and
  // shaken: the same frames up to round-off.
  std::mt19937 rng(7);
  int compared = 0;
  for (const CenterlineModel& m : axis_test_models(21, 16)) {
    CenterlineState s = make_centerline_state(m);
    for (double turn : {0.0, 0.3, 1.2, 2.5}) {
      for (double noise : {0.05, 0.6}) {
        deform(m, s, turn, noise, rng);
        for (Reconstruction mech : {Reconstruction::basic, Reconstruction::advanced}) {
          CenterlineState fast = s, reference = s;
          update_spoke_axes(m, fast, mech);
          update_spoke_axes_reference(m, reference, mech);
          const std::string what = "turn " + std::to_string(turn) + " noise " + std::to_string(noise);
          EXPECT_LT(max_difference(fast.tangent, reference.tangent), 1e-13) << what;
          EXPECT_LT(max_difference(fast.atom_rotation, reference.atom_rotation), 1e-12) << what;
          EXPECT_LT(max_difference(fast.axis_u, reference.axis_u), 1e-13) << what;
          EXPECT_LT(max_difference(fast.axis_rotation, reference.axis_rotation), 1e-12) << what;
          if (mech == Reconstruction::basic) {
            EXPECT_LT(max_difference(fast.axis_n, reference.axis_n), 1e-12) << what;
          } else {
            EXPECT_LT(max_difference(fast.axis_t, reference.axis_t), 1e-13) << what;
            EXPECT_LT(max_difference(fast.axis_tn, reference.axis_tn), 1e-12) << what;
            EXPECT_LT(max_difference(fast.axis_k, reference.axis_k), 1e-12) << what;
          }
          ++compared;
        }
      }
    }
  }
  EXPECT_EQ(compared, 48);
}

TEST(MMReconstruction, AxisLanesAreThePlainAxes) {
  // update_spoke_axes computes the advanced axes four at a time (vector lanes doing the plain
  // form's operations): the same frames as update_spoke_axes_plain bit for bit, and the bend
  // angle (a rational atan instead of atan2) within a few ulp. Straight, curved and Y centerlines
  // (axis counts not multiples of 4, mirrored neighbours), gentle to sharp bends (> 66°: atan2),
  // and a degenerate subsection (two atoms at one point: the plain form's fallback for that axis).
  std::mt19937 rng(13);
  int compared = 0;
  for (const CenterlineModel& m : axis_test_models(22, 16)) {
    CenterlineState s = make_centerline_state(m);
    for (double turn : {0.01, 0.3, 1.2, 2.5, -1.0}) {
      for (double noise : {0.0, 0.05, 0.6}) {
        deform(m, s, std::abs(turn), noise, rng);
        if (turn < 0) s.position.row(2) = s.position.row(3);  // a zero-length subsection
        CenterlineState lanes = s, plain = s;
        update_spoke_axes(m, lanes, Reconstruction::advanced);
        update_spoke_axes_plain(m, plain, Reconstruction::advanced);
        const std::string what = "natom " + std::to_string(m.natom) + " turn " + std::to_string(turn) + " noise " +
                                 std::to_string(noise);
        EXPECT_TRUE(lanes.atom_rotation == plain.atom_rotation) << what;
        EXPECT_TRUE(lanes.axis_u == plain.axis_u) << what;
        EXPECT_TRUE(lanes.axis_t == plain.axis_t) << what;
        EXPECT_TRUE(lanes.axis_tn == plain.axis_tn) << what;
        EXPECT_TRUE(lanes.axis_rotation == plain.axis_rotation) << what;
        EXPECT_TRUE(lanes.axis_k.leftCols(2) == plain.axis_k.leftCols(2)) << what;
        EXPECT_LT(max_difference(lanes.axis_k.col(2), plain.axis_k.col(2)), 4e-16 * kernels::kSpokePi) << what;
        EXPECT_TRUE(lanes.axis_k.allFinite()) << what;
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 45);
}

TEST(MMReconstruction, SpokeRunsAgreeWithTheFullKernel) {
  // The advanced reconstruction's spoke runs (small-change rotation by δ from the bend change,
  // the tiny form without polynomials where every |δ| of an axis is below 1e-9, the flagged form
  // with the full kernel for large changes) against kernels::spoke_advanced for every spoke, from
  // the same axes. Rings normal to a straight centerline (β0 = 0: the tiny form) and tilted ones
  // on the curved and Y centerlines (β0 ≠ 0), gentle to sharp bends.
  std::mt19937 rng(23);
  int compared = 0;
  for (const CenterlineModel& m : axis_test_models(21, 20)) {
    CenterlineState s = make_centerline_state(m);
    for (double turn : {0.0, 0.02, 0.3, 1.5}) {
      for (double noise : {1e-4, 0.05}) {
        deform(m, s, turn, noise, rng);
        reconstruct_surface(m, s, Reconstruction::advanced, false);
        double worst = 0;
        for (int32_t i = 0; i < m.nspoke; ++i) {
          const int32_t g = m.spoke_axis[i];
          const Vec3 t = s.axis_t.row(g).transpose(), tn = s.axis_tn.row(g).transpose();
          // kernels::spoke_advanced with libm's sin/cos (the kernel's own degree-15 polynomials
          // are off by up to 1e-11 r near π/2: the cap centres' spokes)
          const double room = kernels::angular_room(m.spoke_cos_phi[i], m.spoke_sin_phi[i], s.axis_k(g, 0),
                                                    s.axis_k(g, 1), s.axis_k(g, 2));
          const double beta = std::clamp(m.spoke_beta0[i] * room * m.spoke_inv_room0[i], -M_PI / 2, M_PI / 2);
          const Vec3 c = s.position.row(m.axis_atoms(g, 0)).transpose() +
                         m.spoke_r[i] * (std::cos(beta) * (m.spoke_cos_phi[i] * tn + m.spoke_sin_phi[i] * t.cross(tn)) +
                                         std::sin(beta) * t);
          worst = std::max(worst, (c - s.surface_base.row(m.spoke_vertex[i]).transpose()).norm());
        }
        // Runs: the small-change form (< 1e-13 r); sharp bends may need the full kernel (< 1e-11 r).
        const double tolerance = turn < 1.0 ? 1e-12 : 5e-11;
        EXPECT_LT(worst, tolerance) << "natom " << m.natom << " turn " << turn << " noise " << noise;
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 24);
}

TEST(MMReconstruction, CrossingGuardSkipsOnlyScansThatFindNothing) {
  // reconstruct_surface skips the crossing scan when spoke_crossings_possible's bound says no
  // pair of consecutive line spokes can pass kernels::spokes_cross's necessary test. Then no
  // pair may pass it, and with or without the guard the result is the full scan's, bit for bit.
  std::mt19937 rng(11);
  int skipped = 0, scanned = 0;
  for (int rings : {1, 2, 3}) {
    mm_test::RingOptions ro;
    ro.ring_points = 24;
    ro.rings_per_segment = rings;
    const CenterlineModel m = build_centerline_model(mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), ro));
    CenterlineState s = make_centerline_state(m);
    for (double turn : {0.02, 0.1, 0.2, 0.4, 0.8, M_PI / 3, 1.5, 2.2, 2.8}) {
      for (double noise : {0.0, 0.15}) {
        deform(m, s, turn, noise, rng);
        CenterlineState full = s;
        reconstruct_surface(m, full, Reconstruction::advanced, false);
        const bool possible = spoke_crossings_possible(m, full);  // axes of this configuration
        int passing = 0;  // pairs that pass the necessary test
        for (int l = 0; l < m.nline; ++l)
          for (int j = m.line_offsets[l]; j + 1 < m.line_offsets[l + 1]; ++j) {
            const int h1 = m.line_hub[j], h2 = m.line_hub[j + 1];
            if (h1 == h2) continue;
            const Vec3 chord = (full.position.row(h2) - full.position.row(h1)).transpose();
            const Vec3 ends = (full.surface_base.row(m.line_vertex[j + 1]) - full.surface_base.row(m.line_vertex[j])).transpose();
            passing += ends.dot(chord) < 0;
          }
        respace_crossed_spokes(m, full);
        CenterlineState guarded = s;
        reconstruct_surface(m, guarded, Reconstruction::advanced, true);
        const std::string what = "rings " + std::to_string(rings) + " turn " + std::to_string(turn);
        EXPECT_TRUE(guarded.surface_base == full.surface_base) << what;
        EXPECT_EQ(guarded.last_crossings, full.last_crossings) << what;
        EXPECT_EQ(guarded.last_respaced, full.last_respaced) << what;
        if (!possible) {
          EXPECT_EQ(passing, 0) << what;
          ++skipped;
        } else {
          ++scanned;
        }
      }
    }
  }
  std::printf("crossing guard: cleared %d of %d configurations\n", skipped, skipped + scanned);
  EXPECT_GE(skipped, 6);  // gentle bends: the guard clears
  EXPECT_GE(scanned, 6);  // sharp ones: the scan runs
}

TEST(MMReconstruction, MirroredOutputIsTheReconstructionBitForBit) {
  // reconstruct_surface(..., mirror) also writes the surface to the caller's rows (mm_step's
  // output without a copy of surface_base): the same bits as surface_base, and surface_base the
  // same as without a mirror, on every path (basic; advanced with the guard clearing, with the
  // crossing scan, with spokes that need the full kernel at sharp bends).
  std::mt19937 rng(5);
  int checked = 0;
  for (int rings : {1, 3}) {
    mm_test::RingOptions ro;
    ro.ring_points = 24;
    ro.rings_per_segment = rings;
    const CenterlineModel m = build_centerline_model(mm_test::make_fixture_package(mm_test::straight_centerline(21, 2.5, 4.0), ro));
    CenterlineState s = make_centerline_state(m);
    for (double turn : {0.05, 0.4, M_PI / 3, 2.8}) {
      deform(m, s, turn, 0.1, rng);
      for (const Reconstruction mech : {Reconstruction::basic, Reconstruction::advanced})
        for (const bool respace : {false, true}) {
          CenterlineState plain = s, mirrored = s;
          reconstruct_surface(m, plain, mech, respace);
          MatrixX3d out = MatrixX3d::Constant(m.nvert, 3, -1.0);
          reconstruct_surface(m, mirrored, mech, respace, out.data());
          const std::string what = "rings " + std::to_string(rings) + " turn " + std::to_string(turn);
          EXPECT_TRUE(mirrored.surface_base == plain.surface_base) << what;
          EXPECT_TRUE(out == plain.surface_base) << what;
          EXPECT_EQ(mirrored.last_crossings, plain.last_crossings) << what;
          ++checked;
        }
    }
    // Through mm_step: a global force (above the switch threshold), the output without a local part.
    CenterlineState st = make_centerline_state(m);
    const PointForce push{m.spoke_vertex[m.nspoke / 2], Vec3(0.0, 0.0, -4.0 * m.switch_force_mN)};
    const MMForces forces{&push, 1};
    MatrixX3d out = MatrixX3d::Zero(m.nvert, 3);
    for (int i = 0; i < 20; ++i) {
      mm_step(m, st, forces, 1e-3, out);
      ASSERT_TRUE(out == st.surface_base) << "step " << i;
    }
    EXPECT_GT((st.surface_base - m.surface_rest).cwiseAbs().maxCoeff(), 1e-3);  // it moved
  }
  EXPECT_EQ(checked, 32);
}

}  // namespace
}  // namespace vessel::runtime
