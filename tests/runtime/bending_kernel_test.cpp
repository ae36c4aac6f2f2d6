// Tests of runtime/kernels/bending.h: the dihedral angle of a hinge, its gradient, the energy.
#include "runtime/kernels/bending.h"

#include <gtest/gtest.h>

#include <array>

namespace vessel::runtime::kernels {
namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

// A hinge along the x axis: x2 at angle a about the axis from +y... both wings at given angles.
std::array<Vec3, 4> hinge(double wing_a, double wing_b) {
  // x0 = origin, x1 = (1,0,0); x2 in the plane at angle wing_a from -y towards +z, x3 at wing_b.
  return {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0.4, -std::cos(wing_a), std::sin(wing_a)),
          Vec3(0.6, std::cos(wing_b), std::sin(wing_b))};
}

TEST(BendingKernel, FlatHingeHasZeroAngle) {
  const auto x = hinge(0.0, 0.0);
  EXPECT_NEAR(dihedral_angle(x[0], x[1], x[2], x[3]), 0.0, 1e-14);
}

TEST(BendingKernel, AngleMagnitudeIsTheTurnBetweenNormals) {
  // Both wings raised by 0.3 rad: the normals turn by 0.6 rad.
  const auto x = hinge(0.3, 0.3);
  EXPECT_NEAR(std::abs(dihedral_angle(x[0], x[1], x[2], x[3])), 0.6, 1e-12);
  // Folding the other way flips the sign.
  const auto y = hinge(-0.3, -0.3);
  EXPECT_NEAR(dihedral_angle(y[0], y[1], y[2], y[3]), -dihedral_angle(x[0], x[1], x[2], x[3]), 1e-12);
}

TEST(BendingKernel, ConvexHingesArePositive) {
  // Convex: each opposite vertex lies behind the other triangle's plane (against its normal),
  // as on a tube with outward normals.
  for (const double wing : {0.2, -0.2}) {
    const auto x = hinge(wing, wing);
    const Vec3 na = (x[1] - x[0]).cross(x[2] - x[0]);
    const bool convex = (x[3] - x[0]).dot(na) < 0.0;
    const double theta = dihedral_angle(x[0], x[1], x[2], x[3]);
    EXPECT_EQ(convex, theta > 0.0) << "wing " << wing << " theta " << theta;
  }
}

TEST(BendingKernel, GradientMatchesFiniteDifferences) {
  for (const auto& x : {hinge(0.3, -0.5), hinge(1.2, 0.9), hinge(-2.5, 0.4)}) {
    Eigen::Matrix<double, 4, 3> g;
    ASSERT_TRUE(dihedral_angle_gradient(x[0], x[1], x[2], x[3], g));
    const double h = 1e-6;
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 3; ++c) {
        auto xp = x, xm = x;
        xp[a][c] += h;
        xm[a][c] -= h;
        const double numeric = wrapped_angle_difference(dihedral_angle(xp[0], xp[1], xp[2], xp[3]),
                                                        dihedral_angle(xm[0], xm[1], xm[2], xm[3])) / (2 * h);
        EXPECT_NEAR(g(a, c), numeric, 1e-6) << "vertex " << a << " axis " << c;
      }
    EXPECT_LT(g.colwise().sum().norm(), 1e-12);  // translation invariance
  }
}

TEST(BendingKernel, ForceIsMinusEnergyGradient) {
  const auto x = hinge(0.7, -0.1);
  const double theta0 = 0.2, k = 3.0, rest = 1.0;
  Eigen::Matrix<double, 4, 3> g;
  ASSERT_TRUE(dihedral_angle_gradient(x[0], x[1], x[2], x[3], g));
  const double theta = dihedral_angle(x[0], x[1], x[2], x[3]);
  const double factor = k * rest * rest * std::sin(theta - theta0);  // dE/dθ of the cosine form
  const double h = 1e-6;
  for (int a = 0; a < 4; ++a)
    for (int c = 0; c < 3; ++c) {
      auto xp = x, xm = x;
      xp[a][c] += h;
      xm[a][c] -= h;
      const double ep = hinge_energy(dihedral_angle(xp[0], xp[1], xp[2], xp[3]), theta0, k, rest);
      const double em = hinge_energy(dihedral_angle(xm[0], xm[1], xm[2], xm[3]), theta0, k, rest);
      EXPECT_NEAR(-factor * g(a, c), -(ep - em) / (2 * h), 1e-6);
    }
}

TEST(BendingKernel, EnergyIsQuadraticNearRestAndBounded) {
  // ½ k ℓ² Δθ² for small Δθ; at most 2 k ℓ² however far the hinge folds.
  EXPECT_NEAR(hinge_energy(0.21, 0.2, 3.0, 2.0), 0.5 * 3.0 * 4.0 * 0.01 * 0.01, 1e-5 * 6e-4);
  EXPECT_NEAR(hinge_energy(0.2 + kPi, 0.2, 3.0, 2.0), 2.0 * 3.0 * 4.0, 1e-12);
}

TEST(BendingKernel, OnePassEvaluationMatchesTheReference) {
  for (const auto& x : {hinge(0.3, -0.5), hinge(1.2, 0.9), hinge(-2.5, 0.4), hinge(0.0, 0.0)}) {
    const double theta0 = 0.37;
    Eigen::Matrix<double, 4, 3> reference;
    ASSERT_TRUE(dihedral_angle_gradient(x[0], x[1], x[2], x[3], reference));
    double g[12], sin_diff, cos_diff;
    ASSERT_TRUE(evaluate_hinge(x[0].data(), x[1].data(), x[2].data(), x[3].data(), std::cos(theta0), std::sin(theta0),
                               g, sin_diff, cos_diff));
    const double theta = dihedral_angle(x[0], x[1], x[2], x[3]);
    EXPECT_NEAR(sin_diff, std::sin(theta - theta0), 1e-12);
    EXPECT_NEAR(cos_diff, std::cos(theta - theta0), 1e-12);
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(g[3 * a + c], reference(a, c), 1e-12);
  }
  double g[12], s, c;
  const Vec3 p(0, 0, 0), q(1, 0, 0), r(2, 0, 0), w(0.5, 1, 0);
  EXPECT_FALSE(evaluate_hinge(p.data(), q.data(), r.data(), w.data(), 1.0, 0.0, g, s, c));
  EXPECT_EQ(s, 0.0);
}

TEST(BendingKernel, WrapKeepsDifferencesShort) {
  EXPECT_NEAR(wrapped_angle_difference(kPi - 0.1, -kPi + 0.1), -0.2, 1e-12);
  EXPECT_NEAR(wrapped_angle_difference(-kPi + 0.1, kPi - 0.1), 0.2, 1e-12);
  EXPECT_NEAR(wrapped_angle_difference(0.5, 0.2), 0.3, 1e-15);
}

TEST(BendingKernel, DegenerateHingeHasNoGradient) {
  Eigen::Matrix<double, 4, 3> g;
  EXPECT_FALSE(dihedral_angle_gradient(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(2, 0, 0), Vec3(0.5, 1, 0), g));
  EXPECT_EQ(g.norm(), 0.0);
}

}  // namespace
}  // namespace vessel::runtime::kernels
