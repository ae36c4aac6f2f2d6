// Tests of prep/place_medial_atoms: even spacing, ends and junctions included and shared,
// orthonormal rotation-minimizing frames, springs, and errors. Centerlines are analytic.
#include "prep/place_medial_atoms.h"

#include <gtest/gtest.h>

#include <queue>
#include <set>

#include "common/error.h"
#include "common/spoke_geometry.h"
#include "tests/prep/atoms_test_shapes.h"

namespace vessel::prep {
namespace {

using test::Vec3;

Vec3 pos(const MedialAtomsSection& a, Eigen::Index i) { return a.position.row(i).transpose(); }
Vec3 tan_(const MedialAtomsSection& a, Eigen::Index i) { return a.frame.block<1, 3>(i, 0).transpose(); }
Vec3 nrm(const MedialAtomsSection& a, Eigen::Index i) { return a.frame.block<1, 3>(i, 3).transpose(); }
Vec3 bin(const MedialAtomsSection& a, Eigen::Index i) { return a.frame.block<1, 3>(i, 6).transpose(); }

std::vector<int32_t> chain(const PlacedMedialAtoms& p, int b) {
  return std::vector<int32_t>(p.branch_atoms.data() + p.branch_offsets[b],
                              p.branch_atoms.data() + p.branch_offsets[b + 1]);
}

void expect_orthonormal_frames(const MedialAtomsSection& a) {
  for (Eigen::Index i = 0; i < a.position.rows(); ++i) {
    EXPECT_NEAR(tan_(a, i).norm(), 1.0, 1e-12) << "atom " << i;
    EXPECT_NEAR(nrm(a, i).norm(), 1.0, 1e-12) << "atom " << i;
    EXPECT_NEAR(tan_(a, i).dot(nrm(a, i)), 0.0, 1e-12) << "atom " << i;
    EXPECT_LT((bin(a, i) - tan_(a, i).cross(nrm(a, i))).norm(), 1e-12) << "atom " << i;
  }
}

TEST(PlaceMedialAtoms, StraightLineIsEvenWithEndsAndDoesNotTwist) {
  const Vec3 origin(5, -3, 2), dir = Vec3(1, 2, 3).normalized();
  const double length = 40.0;
  // Radius grows linearly from 2 to 3 mm: mean 2.5, so the automatic spacing is 1.25 mm.
  auto radius = [&](const Vec3& p) { return 2.0 + (p - origin).dot(dir) / length; };
  const CenterlineSection c = test::make_centerline({test::sample(test::straight_curve(length, origin, dir), 0.1)}, radius);
  const PlacedMedialAtoms p = place_medial_atoms(c);
  const MedialAtomsSection& a = p.atoms;
  EXPECT_NEAR(p.spacing_mm, 1.25, 1e-12);
  ASSERT_EQ(a.position.rows(), 33);
  EXPECT_LT((pos(a, 0) - origin).norm(), 1e-12);
  EXPECT_LT((pos(a, 32) - (origin + length * dir)).norm(), 1e-12);
  for (Eigen::Index i = 1; i < 33; ++i) EXPECT_NEAR((pos(a, i) - pos(a, i - 1)).norm(), 1.25, 1e-9);
  for (Eigen::Index i = 0; i < 33; ++i) {
    EXPECT_NEAR(a.radius[i], radius(pos(a, i)), 1e-9);
    EXPECT_LT((tan_(a, i) - dir).norm(), 1e-12);
    // Rotation-minimizing on a straight line: the same normal everywhere.
    EXPECT_LT((nrm(a, i) - nrm(a, 0)).norm(), 1e-12) << "twist at atom " << i;
    EXPECT_EQ(a.branch[i], 0);
    EXPECT_EQ(a.junction[i], 0);
  }
  expect_orthonormal_frames(a);
  ASSERT_EQ(a.springs.rows(), 32);
  for (Eigen::Index s = 0; s < 32; ++s) {
    EXPECT_EQ(a.springs(s, 0), s);
    EXPECT_EQ(a.springs(s, 1), s + 1);
  }
  EXPECT_EQ(chain(p, 0).size(), 33u);
}

TEST(PlaceMedialAtoms, ExplicitSpacingIsRoundedToEqualPieces) {
  const CenterlineSection c =
      test::make_centerline({test::sample(test::straight_curve(10.0), 0.1)}, [](const Vec3&) { return 1.0; });
  PlaceMedialAtomsOptions o;
  o.atom_spacing_mm = 3.0;  // 10 / 3 -> 3 pieces of 3.333 mm
  const PlacedMedialAtoms p = place_medial_atoms(c, o);
  ASSERT_EQ(p.atoms.position.rows(), 4);
  for (Eigen::Index i = 0; i < 4; ++i) EXPECT_NEAR(p.atoms.position(i, 2), 10.0 * double(i) / 3.0, 1e-12);
  o.atom_spacing_mm = 100.0;  // longer than the branch: just its two ends
  EXPECT_EQ(place_medial_atoms(c, o).atoms.position.rows(), 2);
}

TEST(PlaceMedialAtoms, ArcIsEvenAndItsFrameDoesNotLeaveThePlane) {
  const double rc = 20.0;
  const CenterlineSection c =
      test::make_centerline({test::sample(test::arc_curve(rc, 2.0), 0.05)}, [](const Vec3&) { return 2.0; });
  const PlacedMedialAtoms p = place_medial_atoms(c);  // spacing 1 mm: 40 pieces of the 40 mm arc
  const MedialAtomsSection& a = p.atoms;
  ASSERT_EQ(a.position.rows(), 41);
  expect_orthonormal_frames(a);
  for (Eigen::Index i = 0; i < 41; ++i) {
    const double phi = std::atan2(a.position(i, 1), a.position(i, 0));
    EXPECT_NEAR(phi, 2.0 * double(i) / 40.0, 1e-6) << "atom " << i << " not evenly spaced";
    EXPECT_NEAR(pos(a, i).norm(), rc, 2e-5);  // on the chord of a 0.05 mm sample: sag 1.6e-5
    if (i > 0 && i < 40) {
      EXPECT_LT((tan_(a, i) - Vec3(-std::sin(phi), std::cos(phi), 0)).norm(), 1e-6);
    }
    // A planar curve's rotation-minimizing frame turns about the plane normal only, so the
    // normal keeps its angle to z.
    EXPECT_NEAR(nrm(a, i).z(), nrm(a, 0).z(), 1e-12) << "twist at atom " << i;
  }
}

// Largest difference, rad, between the atom normals' angle in the Frenet frame and that of a
// rotation-minimizing frame: for n = cos(phi) N + sin(phi) B, phi' = -torsion. On a helix of
// radius a and rise c: torsion = c / (a^2 + c^2), N = -(cos, sin, 0). Also checks the tangents.
double helix_twist_error(double spacing) {
  const double a = 10.0, c = 2.0, k = std::sqrt(a * a + c * c), torsion = c / (k * k);
  const test::Curve curve = test::helix_curve(a, c, 1.5);
  const CenterlineSection cl = test::make_centerline({test::sample(curve, 0.05)}, [](const Vec3&) { return 2.0; });
  PlaceMedialAtomsOptions o;
  o.atom_spacing_mm = spacing;
  const PlacedMedialAtoms p = place_medial_atoms(cl, o);
  const MedialAtomsSection& m = p.atoms;
  expect_orthonormal_frames(m);
  const Eigen::Index natom = m.position.rows();
  EXPECT_GT(natom, 50);
  double phi0 = 0, worst = 0;
  for (Eigen::Index i = 1; i + 1 < natom; ++i) {  // interior atoms: central-difference tangents
    const double s = m.position(i, 2) * k / c;    // the atom's arc length, from its height
    const double t = s / k;
    const Vec3 T = Vec3(-a * std::sin(t), a * std::cos(t), c) / k;
    const Vec3 N(-std::cos(t), -std::sin(t), 0.0);
    const Vec3 B = T.cross(N);
    // A chord of a helix leans off the tangent by ~ (h/k)^2/6 x ac/k^2: 3e-4 at h = 1 mm.
    EXPECT_LT((tan_(m, i) - T).norm(), 1e-3) << "atom " << i;
    const double phi = std::atan2(nrm(m, i).dot(B), nrm(m, i).dot(N));
    if (i == 1) phi0 = phi + torsion * s;
    worst = std::max(worst, std::abs(std::remainder(phi - (phi0 - torsion * s), 2.0 * M_PI)));
  }
  return worst;
}

TEST(PlaceMedialAtoms, HelixFrameTurnsAgainstTheTorsion) {
  // Over 1.5 turns the torsion turns a Frenet frame by 2 pi 1.5 c / k = 1.85 rad; the atoms' frame
  // must not follow it, up to the O(h^2) error of central-difference tangents.
  const double coarse = helix_twist_error(1.0), fine = helix_twist_error(0.5);
  EXPECT_LT(coarse, 1e-2);
  EXPECT_LT(fine, coarse / 3.0) << "the twist error does not shrink like h^2";
}

// Trunk along z up to the junction at the origin, two straight daughters.
CenterlineSection y_centerline(bool daughters_towards_junction) {
  const Vec3 j = Vec3::Zero();
  std::vector<Vec3> trunk = test::sample(test::straight_curve(20.0, Vec3(0, 0, -20), Vec3::UnitZ()), 0.1);
  trunk.back() = j;
  std::vector<std::vector<Vec3>> branches{trunk};
  for (double side : {1.0, -1.0}) {
    std::vector<Vec3> d = test::sample(test::straight_curve(18.0, j, Vec3(side * 10, 0, 15)), 0.1);
    d.front() = j;
    if (daughters_towards_junction) std::reverse(d.begin(), d.end());
    branches.push_back(d);
  }
  return test::make_centerline(branches, [](const Vec3&) { return 2.0; });
}

void expect_connected(const MedialAtomsSection& a) {
  const Eigen::Index n = a.position.rows();
  std::vector<std::vector<int32_t>> adj(static_cast<size_t>(n));
  for (Eigen::Index s = 0; s < a.springs.rows(); ++s) {
    adj[size_t(a.springs(s, 0))].push_back(a.springs(s, 1));
    adj[size_t(a.springs(s, 1))].push_back(a.springs(s, 0));
  }
  std::vector<char> seen(size_t(n), 0);
  std::queue<int32_t> q;
  q.push(0);
  seen[0] = 1;
  while (!q.empty()) {
    const int32_t i = q.front();
    q.pop();
    for (int32_t j : adj[size_t(i)])
      if (!seen[size_t(j)]) seen[size_t(j)] = 1, q.push(j);
  }
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), n) << "the atom graph is not connected";
}

TEST(PlaceMedialAtoms, YJunctionAtomIsSharedAndFramesContinueThroughIt) {
  for (bool towards : {false, true}) {
    SCOPED_TRACE(towards ? "daughters listed towards the junction" : "daughters listed from the junction");
    const CenterlineSection c = y_centerline(towards);
    ASSERT_EQ(c.junctions.size(), 1);
    const PlacedMedialAtoms p = place_medial_atoms(c);
    const MedialAtomsSection& a = p.atoms;
    expect_orthonormal_frames(a);
    ASSERT_EQ(p.branch_offsets.size(), 4);
    const auto trunk = chain(p, 0), d1 = chain(p, 1), d2 = chain(p, 2);
    const int32_t j = trunk.back();
    EXPECT_EQ(towards ? d1.back() : d1.front(), j);
    EXPECT_EQ(towards ? d2.back() : d2.front(), j);
    EXPECT_LT(pos(a, j).norm(), 1e-12);
    EXPECT_EQ(a.junction.sum(), 1);
    EXPECT_EQ(a.junction[j], 1);
    EXPECT_EQ(a.branch[j], 0);
    EXPECT_EQ(a.position.rows(), Eigen::Index(trunk.size() + d1.size() + d2.size() - 2));
    EXPECT_EQ(a.springs.rows(), a.position.rows() - 1);  // a tree
    expect_connected(a);
    // Straight daughters keep one normal, the junction's normal carried onto their direction.
    for (int side = 0; side < 2; ++side) {
      const auto& d = side == 0 ? d1 : d2;
      const Vec3 dir = Vec3(side == 0 ? 10 : -10, 0, 15).normalized() * (towards ? -1.0 : 1.0);
      const Vec3 expected = spoke::transport(tan_(a, j), dir, nrm(a, j)).normalized();
      for (int32_t i : d) {
        if (i == j) continue;
        EXPECT_LT((tan_(a, i) - dir).norm(), 1e-12);
        EXPECT_LT((nrm(a, i) - expected).norm(), 1e-9) << "atom " << i;
        EXPECT_EQ(a.branch[i], side + 1);
      }
    }
  }
}

TEST(PlaceMedialAtoms, PointSharedInsideABranchBecomesASharedAtom) {
  // Branch 0 runs straight through P = (0,0,5); branch 1 starts at P. P must be an atom of both.
  std::vector<Vec3> main = test::sample(test::straight_curve(10.0), 0.1);
  const Vec3 P = main[50];
  std::vector<Vec3> side = test::sample(test::straight_curve(6.0, P, Vec3::UnitX()), 0.1);
  side.front() = P;
  const CenterlineSection c = test::make_centerline({main, side}, [](const Vec3&) { return 1.0; });
  PlaceMedialAtomsOptions o;
  o.atom_spacing_mm = 2.5;
  const PlacedMedialAtoms p = place_medial_atoms(c, o);
  const auto b0 = chain(p, 0), b1 = chain(p, 1);
  const int32_t shared = b1.front();
  EXPECT_LT((pos(p.atoms, shared) - P).norm(), 1e-12);
  EXPECT_NE(std::find(b0.begin(), b0.end(), shared), b0.end());
  expect_connected(p.atoms);
  // Each stretch of branch 0 (5 mm each side of P) is cut evenly into 2 pieces.
  ASSERT_EQ(b0.size(), 5u);
  for (size_t i = 1; i < b0.size(); ++i)
    EXPECT_NEAR((pos(p.atoms, b0[i]) - pos(p.atoms, b0[i - 1])).norm(), 2.5, 1e-9);
}

TEST(PlaceMedialAtoms, BadInputIsRefusedWithTheFileName) {
  const CenterlineSection good =
      test::make_centerline({test::sample(test::straight_curve(10.0), 0.5)}, [](const Vec3&) { return 1.0; });
  auto expect_error = [](const CenterlineSection& c, const PlaceMedialAtomsOptions& o, const std::string& what) {
    try {
      place_medial_atoms(c, o, "case.vpkg");
      ADD_FAILURE() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("case.vpkg"), std::string::npos) << e.what();
    }
  };
  expect_error(CenterlineSection{}, {}, "an empty centerline");
  CenterlineSection c = good;
  c.radius[3] = 0.0;
  expect_error(c, {}, "a zero radius");
  c = good;
  c.points(2, 1) = std::nan("");
  expect_error(c, {}, "a NaN point");
  c = good;
  c.branch_points[4] = 999;
  expect_error(c, {}, "a point index out of range");
  c = good;
  c.branch_offsets[1] = 1;
  expect_error(c, {}, "offsets that do not span the points");
  c = good;
  const Eigen::RowVector3d first = c.points.row(0);
  c.points.rowwise() = first;  // all points equal: zero length
  expect_error(c, {}, "a zero-length branch");
  PlaceMedialAtomsOptions o;
  o.atom_spacing_mm = -1.0;
  expect_error(good, o, "a negative spacing");
  o.atom_spacing_mm = std::numeric_limits<double>::infinity();
  expect_error(good, o, "an infinite spacing");
}

}  // namespace
}  // namespace vessel::prep
