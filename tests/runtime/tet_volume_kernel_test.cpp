// Tests of runtime/kernels/tet_volume.h: the volume-preservation term of the volume model.
#include "runtime/kernels/tet_volume.h"

#include <gtest/gtest.h>

namespace vessel::runtime::kernels {
namespace {

using Vec3 = Eigen::Vector3d;

TEST(TetVolumeKernel, UnitTetVolumeAndOrientation) {
  EXPECT_NEAR(tet_volume(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(0, 0, 1)), 1.0 / 6.0, 1e-15);
  EXPECT_NEAR(tet_volume(Vec3(0, 0, 0), Vec3(0, 1, 0), Vec3(1, 0, 0), Vec3(0, 0, 1)), -1.0 / 6.0, 1e-15);
}

TEST(TetVolumeKernel, GradientMatchesFiniteDifferences) {
  std::array<Vec3, 4> x = {Vec3(0.1, 0.0, -0.2), Vec3(1.3, 0.2, 0.1), Vec3(0.2, 1.1, 0.3), Vec3(0.0, 0.4, 1.2)};
  Eigen::Matrix<double, 4, 3> g;
  tet_volume_gradient(x[0], x[1], x[2], x[3], g);
  const double h = 1e-6;
  for (int a = 0; a < 4; ++a)
    for (int c = 0; c < 3; ++c) {
      auto xp = x, xm = x;
      xp[a][c] += h;
      xm[a][c] -= h;
      const double numeric = (tet_volume(xp[0], xp[1], xp[2], xp[3]) - tet_volume(xm[0], xm[1], xm[2], xm[3])) / (2 * h);
      EXPECT_NEAR(g(a, c), numeric, 1e-8) << "node " << a << " axis " << c;
    }
  // Translation invariance: the gradients sum to zero.
  EXPECT_LT(g.colwise().sum().norm(), 1e-14);
}

TEST(TetVolumeKernel, ForceIsMinusEnergyGradient) {
  std::array<Vec3, 4> x = {Vec3(0, 0, 0), Vec3(1.4, 0, 0), Vec3(0, 0.9, 0), Vec3(0.1, 0.2, 0.7)};
  const double rest = 0.2, k = 15.0;
  Eigen::Matrix<double, 4, 3> g;
  tet_volume_gradient(x[0], x[1], x[2], x[3], g);
  const double c = tet_volume_force_factor(tet_volume(x[0], x[1], x[2], x[3]), rest, k);
  auto energy = [&](const std::array<Vec3, 4>& y) { return tet_volume_energy(tet_volume(y[0], y[1], y[2], y[3]), rest, k); };
  const double h = 1e-6;
  for (int a = 0; a < 4; ++a)
    for (int cc = 0; cc < 3; ++cc) {
      auto xp = x, xm = x;
      xp[a][cc] += h;
      xm[a][cc] -= h;
      const double numeric_force = -(energy(xp) - energy(xm)) / (2 * h);
      EXPECT_NEAR(-c * g(a, cc), numeric_force, 1e-6 * (1 + std::abs(numeric_force)));
    }
  // At rest volume: no energy, no force.
  EXPECT_EQ(tet_volume_energy(rest, rest, k), 0.0);
  EXPECT_EQ(tet_volume_force_factor(rest, rest, k), 0.0);
}

TEST(TetVolumeKernel, StiffnessFactorIsSecondDerivativeInVolume) {
  const double rest = 0.5, k = 8.0, v = 0.6, h = 1e-5;
  const double numeric = (tet_volume_energy(v + h, rest, k) - 2 * tet_volume_energy(v, rest, k) +
                          tet_volume_energy(v - h, rest, k)) / (h * h);
  EXPECT_NEAR(tet_volume_stiffness_factor(rest, k), numeric, 1e-4 * numeric);
}

TEST(TetVolumeKernel, StiffnessMeansTheSameAtAnyMeshScale) {
  // A 1% volume change costs energy proportional to the tet's length scale squared, like a
  // spring of stiffness k stretched by 1% of that length.
  for (const double scale : {1e-3, 1.0, 1e3}) {
    const double rest = scale * scale * scale;
    const double e = tet_volume_energy(1.01 * rest, rest, 10.0);
    EXPECT_NEAR(e, 0.5 * 10.0 * (0.01 * scale) * (0.01 * scale), 1e-9 * e);
  }
}

}  // namespace
}  // namespace vessel::runtime::kernels
