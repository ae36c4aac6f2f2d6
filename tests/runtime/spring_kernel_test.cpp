// Tests of runtime/kernels/spring.h: paper eq. (1), its energy, its linearisation.
#include "runtime/kernels/spring.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

namespace vessel::runtime::kernels {
namespace {

// Central-difference gradient of f at x, step h.
template <typename F>
Vec3 numeric_gradient(F f, const Vec3& x, double h = 1e-6) {
  Vec3 g;
  for (int c = 0; c < 3; ++c) {
    Vec3 xp = x, xm = x;
    xp[c] += h;
    xm[c] -= h;
    g[c] = (f(xp) - f(xm)) / (2 * h);
  }
  return g;
}

TEST(SpringKernel, ForceIsMinusEnergyGradient) {
  const Vec3 xj(0.3, -0.2, 0.5);
  const double k = 37.0, l0 = 1.3;
  for (const Vec3& xi : {Vec3(1.7, 0.4, -0.3), Vec3(0.9, 0.1, 0.6), Vec3(0.31, -0.2, 0.52)}) {
    const Vec3 f = spring_force(xi, xj, Vec3::Zero(), Vec3::Zero(), k, 0.0, l0);
    const Vec3 g = numeric_gradient([&](const Vec3& x) { return spring_energy(x, xj, k, l0); }, xi);
    EXPECT_LT((f + g).norm(), 1e-6 * (1 + f.norm())) << "xi = " << xi.transpose();
  }
}

TEST(SpringKernel, PaperEquationOneValues) {
  // Stretched along x by 0.5 mm: f_i = -k (l - l0) n = -10 * 0.5 * (+x).
  const Vec3 f = spring_force(Vec3(2.5, 0, 0), Vec3(0, 0, 0), Vec3::Zero(), Vec3::Zero(), 10.0, 0.0, 2.0);
  EXPECT_NEAR(f.x(), -5.0, 1e-12);
  EXPECT_NEAR(f.y(), 0.0, 1e-12);
  // Compressed: pushes i away from j.
  const Vec3 g = spring_force(Vec3(1.5, 0, 0), Vec3(0, 0, 0), Vec3::Zero(), Vec3::Zero(), 10.0, 0.0, 2.0);
  EXPECT_NEAR(g.x(), 5.0, 1e-12);
  // At rest length: no force.
  EXPECT_NEAR(spring_force(Vec3(0, 2, 0), Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 10, 0, 2).norm(), 0.0, 1e-12);
}

TEST(SpringKernel, DamperActsOnlyAlongTheSpring) {
  const Vec3 xi(1, 0, 0), xj(0, 0, 0);
  // Relative velocity (2, 3, 0): only its x part (along n) is damped, -d * 2.
  const Vec3 f = spring_force(xi, xj, Vec3(2, 3, 0), Vec3::Zero(), 0.0, 0.5, 1.0);
  EXPECT_NEAR(f.x(), -1.0, 1e-12);
  EXPECT_NEAR(f.y(), 0.0, 1e-12);
  EXPECT_NEAR(f.z(), 0.0, 1e-12);
  // Dissipative: the damper force opposes the relative velocity.
  EXPECT_LT(f.dot(Vec3(2, 3, 0)), 0.0);
}

TEST(SpringKernel, CoincidentNodesGiveZeroForce) {
  const Vec3 x(1, 2, 3);
  EXPECT_EQ(spring_force(x, x, Vec3(1, 0, 0), Vec3::Zero(), 10, 1, 1).norm(), 0.0);
  const SpringLinearization lin = linearize_spring(x, x, 10, 1);
  EXPECT_EQ(lin.axial, 0.0);
  EXPECT_EQ(lin.direction.norm(), 0.0);
}

TEST(SpringKernel, StiffnessBlockMatchesFiniteDifferenceOfForce) {
  const Vec3 xj(-0.1, 0.2, 0.0);
  const double k = 12.0, l0 = 0.8;
  for (const Vec3& xi : {Vec3(1.0, 0.5, 0.2), Vec3(0.2, 0.3, 0.1)}) {  // stretched, compressed
    const Mat3 block = spring_stiffness_block(xi, xj, k, l0);
    Mat3 numeric;
    const double h = 1e-6;
    for (int c = 0; c < 3; ++c) {
      Vec3 xp = xi, xm = xi;
      xp[c] += h;
      xm[c] -= h;
      numeric.col(c) = (spring_force(xp, xj, Vec3::Zero(), Vec3::Zero(), k, 0, l0) -
                        spring_force(xm, xj, Vec3::Zero(), Vec3::Zero(), k, 0, l0)) / (2 * h);
    }
    EXPECT_LT((block - numeric).norm(), 1e-5 * k) << "xi = " << xi.transpose();
  }
}

TEST(SpringKernel, LinearizationEqualsExactBlockWhenStretchedAndIsSemidefiniteWhenCompressed) {
  const Vec3 xj = Vec3::Zero();
  const double k = 5.0, l0 = 1.0;
  auto clamped_block = [&](const Vec3& xi) {
    const SpringLinearization lin = linearize_spring(xi, xj, k, l0);
    const Mat3 nn = lin.direction * lin.direction.transpose();
    return Mat3(-(lin.axial * nn + lin.transverse * (Mat3::Identity() - nn)));
  };
  const Vec3 stretched(1.2, 0.9, -0.4);
  EXPECT_LT((clamped_block(stretched) - spring_stiffness_block(stretched, xj, k, l0)).norm(), 1e-12);
  const Vec3 compressed(0.3, 0.2, 0.1);
  // The exact block has positive eigenvalues (indefinite -K) when compressed ...
  Eigen::SelfAdjointEigenSolver<Mat3> exact(spring_stiffness_block(compressed, xj, k, l0));
  EXPECT_GT(exact.eigenvalues().maxCoeff(), 1e-3);
  // ... the clamped one is negative semidefinite, so M - h^2 K stays positive definite.
  Eigen::SelfAdjointEigenSolver<Mat3> clamped(clamped_block(compressed));
  EXPECT_LE(clamped.eigenvalues().maxCoeff(), 1e-12);
}

TEST(SpringKernel, AnchorForceIsMinusEnergyGradient) {
  const Vec3 x0(1, 2, 3), x(1.5, 1.0, 3.2);
  const Vec3 f = anchor_force(x, x0, 3.0);
  const Vec3 g = numeric_gradient([&](const Vec3& y) { return anchor_energy(y, x0, 3.0); }, x);
  EXPECT_LT((f + g).norm(), 1e-7);
}

}  // namespace
}  // namespace vessel::runtime::kernels
