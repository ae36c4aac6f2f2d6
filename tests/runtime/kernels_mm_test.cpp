// Kernels of the MM-Model: angular spring, return spring, spoke reconstruction, crossing test.
// Every force is checked against a central finite difference of its energy.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>

#include "common/spoke_geometry.h"
#include "runtime/kernels/angular_spring.h"
#include "runtime/kernels/return_spring.h"
#include "runtime/kernels/spoke_reconstruction.h"

namespace vessel::runtime::kernels {
namespace {

using Vec3 = Eigen::Vector3d;

Vec3 random_unit(std::mt19937& rng) {
  std::normal_distribution<double> g;
  return Vec3(g(rng), g(rng), g(rng)).normalized();
}

// −∂E/∂x_node by central differences.
template <typename Energy>
Vec3 fd_force(Energy energy, Vec3& x, double h = 1e-6) {
  Vec3 f;
  for (int c = 0; c < 3; ++c) {
    const double x0 = x[c];
    x[c] = x0 + h;
    const double ep = energy();
    x[c] = x0 - h;
    const double em = energy();
    x[c] = x0;
    f[c] = -(ep - em) / (2 * h);
  }
  return f;
}

TEST(AngularSpring, ForceIsMinusEnergyGradient) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> len(0.5, 4.0), ang(0.2, 3.0), rest(0.3, 3.14159);
  for (int trial = 0; trial < 200; ++trial) {
    Vec3 xb = 3 * random_unit(rng);
    const Vec3 d1 = random_unit(rng);
    Vec3 d2 = random_unit(rng);
    d2 = (d2 - d2.dot(d1) * d1).normalized();
    const double phi = ang(rng);
    Vec3 xa = xb + len(rng) * d1;
    Vec3 xc = xb + len(rng) * (std::cos(phi) * d1 + std::sin(phi) * d2);
    const double k = 150.0, phi0 = rest(rng);
    const AngularSpringForce f = angular_spring_force(xa, xb, xc, k, phi0);
    auto energy = [&] { return angular_spring_energy(xa, xb, xc, k, phi0); };
    const Vec3 fa = fd_force(energy, xa), fb = fd_force(energy, xb), fc = fd_force(energy, xc);
    const double scale = 1.0 + f.fa.norm() + f.fb.norm() + f.fc.norm();
    EXPECT_LT((f.fa - fa).norm(), 1e-6 * scale) << trial;
    EXPECT_LT((f.fb - fb).norm(), 1e-6 * scale) << trial;
    EXPECT_LT((f.fc - fc).norm(), 1e-6 * scale) << trial;
    // Internal force: no net force and no net torque.
    EXPECT_LT((f.fa + f.fb + f.fc).norm(), 1e-9 * scale);
    const Vec3 torque = xa.cross(f.fa) + xb.cross(f.fb) + xc.cross(f.fc);
    EXPECT_LT(torque.norm(), 1e-8 * scale * (1 + xb.norm()));
  }
}

TEST(AngularSpring, NearlyStraightWithStraightRestIsSmooth) {
  // phi0 = pi (straight rest): the force vanishes linearly as the chain straightens, no blow-up
  // from the 1/sin(phi) of the angle's gradient.
  const Vec3 xa(-2, 0, 0), xb(0, 0, 0);
  for (double eps : {1e-2, 1e-4, 1e-7, 1e-10, 0.0}) {
    const Vec3 xc(2, eps, 0);
    const AngularSpringForce f = angular_spring_force(xa, xb, xc, 100.0, kernels::kSpokePi);
    EXPECT_TRUE(f.fa.allFinite() && f.fb.allFinite() && f.fc.allFinite());
    // Lateral stiffness of the hub: phi ≈ pi − eps/2 − ..., |fc| ≈ k (eps/2)/2 = k eps / 4.
    EXPECT_NEAR(f.fc.norm(), 100.0 * eps / 4, 1e-3 * 100.0 * eps + 1e-12) << eps;
  }
}

TEST(AngularSpring, RestAngleGivesNoForce) {
  const Vec3 xa(1, 2, 0), xb(0, 0, 0), xc(3, -1, 0.5);
  const double phi0 = included_angle(xa, xb, xc);
  const AngularSpringForce f = angular_spring_force(xa, xb, xc, 1e4, phi0);
  EXPECT_LT(f.fa.norm() + f.fb.norm() + f.fc.norm(), 1e-9);
  EXPECT_NEAR(f.phi, phi0, 1e-15);
}

TEST(AngularSpring, DegenerateArmsGiveNoForce) {
  const Vec3 x(1, 1, 1);
  const AngularSpringForce f = angular_spring_force(x, x, Vec3(2, 1, 1), 10.0, 1.0);
  EXPECT_EQ(f.fa.norm() + f.fb.norm() + f.fc.norm(), 0.0);
}

TEST(AngularSpring, StiffnessBoundCoversTheLargestEigenvalue) {
  // The substep bound must not be below the largest eigenvalue of the (finite-difference)
  // stiffness matrix, away from the cusp of a straightened curved hub.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> U(0, 1);
  int checked = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Vec3 d1 = random_unit(rng);
    Vec3 d2 = random_unit(rng);
    d2 = (d2 - d2.dot(d1) * d1).normalized();
    const double phi = trial % 2 ? 0.3 + 2.5 * U(rng) : kSpokePi - std::pow(10.0, -5 * U(rng));
    const double phi0 = trial % 3 == 0 ? kSpokePi : 0.5 + 2.6 * U(rng);
    if (std::sin(phi) < 0.25 && phi0 != kSpokePi) continue;
    const double la = 0.5 + 3 * U(rng), lc = 0.5 + 3 * U(rng), k = 40.0;
    Eigen::Matrix<double, 9, 1> x;
    x << la * d1, Vec3::Zero(), lc * (std::cos(phi) * d1 + std::sin(phi) * d2);
    auto forces = [&](const Eigen::Matrix<double, 9, 1>& y) {
      const AngularSpringForce f = angular_spring_force(y.segment<3>(0), y.segment<3>(3), y.segment<3>(6), k, phi0);
      Eigen::Matrix<double, 9, 1> out;
      out << f.fa, f.fb, f.fc;
      return out;
    };
    Eigen::Matrix<double, 9, 9> H;
    const double h = 1e-7;
    for (int j = 0; j < 9; ++j) {
      Eigen::Matrix<double, 9, 1> p = x, m = x;
      p[j] += h;
      m[j] -= h;
      H.col(j) = -(forces(p) - forces(m)) / (2 * h);
    }
    const Eigen::Matrix<double, 9, 9> sym = 0.5 * (H + H.transpose());
    const double lmax = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>>(sym).eigenvalues().maxCoeff();
    const double bound = angular_spring_stiffness_bound(k, la, lc, phi, phi0);
    EXPECT_LE(lmax, bound * 1.0001) << trial;
    ++checked;
  }
  EXPECT_GT(checked, 250);
}

TEST(DirectionalAngularSpring, ForceIsMinusEnergyGradient) {
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> U(0, 1);
  for (int trial = 0; trial < 300; ++trial) {
    Vec3 xb = 2 * random_unit(rng);
    const Vec3 d1 = random_unit(rng);
    Vec3 d2 = random_unit(rng);
    d2 = (d2 - d2.dot(d1) * d1).normalized();
    const double psi = trial % 3 == 0 ? 1e-7 * U(rng) : 2.5 * U(rng);  // turning angle, incl. straight
    Vec3 xa = xb - (0.5 + 3 * U(rng)) * d1;
    Vec3 xc = xb + (0.5 + 3 * U(rng)) * (std::cos(psi) * d1 + std::sin(psi) * d2);
    const Vec3 target = trial % 2 ? Vec3(0.3 * random_unit(rng)) : Vec3::Zero();
    const double k = 80.0;
    const AngularSpringForce f = directional_angular_force(xa, xb, xc, k, target);
    auto energy = [&] { return directional_angular_energy(xa, xb, xc, k, target); };
    const Vec3 fa = fd_force(energy, xa), fb = fd_force(energy, xb), fc = fd_force(energy, xc);
    const double scale = 1.0 + f.fa.norm() + f.fb.norm() + f.fc.norm();
    EXPECT_LT((f.fa - fa).norm(), 1e-6 * scale) << trial;
    EXPECT_LT((f.fb - fb).norm(), 1e-6 * scale) << trial;
    EXPECT_LT((f.fc - fc).norm(), 1e-6 * scale) << trial;
    EXPECT_LT((f.fa + f.fb + f.fc).norm(), 1e-9 * scale);
    EXPECT_NEAR(f.phi, included_angle(xa, xb, xc), 1e-12);
  }
}

TEST(DirectionalAngularSpring, MatchesTheScalarSpringInTheRestPlaneAndResistsTurningIt) {
  // A hub bent by psi0 at rest in the xy plane.
  const double psi0 = 0.3;
  const Vec3 xa(-2, 0, 0), xb(0, 0, 0);
  const Vec3 rest_c = 2 * Vec3(std::cos(psi0), std::sin(psi0), 0);
  const Vec3 target = curvature_binormal(xa, xb, rest_c).kb;
  EXPECT_NEAR(target.norm(), 2 * std::tan(psi0 / 2), 1e-12);
  EXPECT_LT(directional_angular_force(xa, xb, rest_c, 100.0, target).fc.norm(), 1e-12);
  // Bent further in the rest plane: same energy as the scalar spring to second order.
  const double psi = 0.31;
  const Vec3 c2 = 2 * Vec3(std::cos(psi), std::sin(psi), 0);
  const double e_dir = directional_angular_energy(xa, xb, c2, 100.0, target);
  const double e_sca = angular_spring_energy(xa, xb, c2, 100.0, kSpokePi - psi0);
  EXPECT_NEAR(e_dir, e_sca, 0.05 * e_sca);
  // Same turning angle, bending plane turned by 90° about x: the scalar spring sees no change,
  // the directional one resists.
  const Vec3 c3 = 2 * Vec3(std::cos(psi0), 0, std::sin(psi0));
  EXPECT_LT(angular_spring_energy(xa, xb, c3, 100.0, kSpokePi - psi0), 1e-20);
  EXPECT_GT(directional_angular_energy(xa, xb, c3, 100.0, target), 1.0);
}

TEST(DirectionalAngularSpring, StiffnessBoundCoversTheLargestEigenvalue) {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> U(0, 1);
  for (int trial = 0; trial < 300; ++trial) {
    const Vec3 d1 = random_unit(rng);
    Vec3 d2 = random_unit(rng);
    d2 = (d2 - d2.dot(d1) * d1).normalized();
    const double psi = trial % 2 ? 2.5 * U(rng) : std::pow(10.0, -6 * U(rng));
    const double l1 = 0.5 + 3 * U(rng), l2 = 0.5 + 3 * U(rng), k = 30.0;
    const Vec3 target = trial % 3 ? Vec3(0.3 * random_unit(rng)) : Vec3::Zero();
    Eigen::Matrix<double, 9, 1> x;
    x << -l1 * d1, Vec3::Zero(), l2 * (std::cos(psi) * d1 + std::sin(psi) * d2);
    auto forces = [&](const Eigen::Matrix<double, 9, 1>& y) {
      const AngularSpringForce f = directional_angular_force(y.segment<3>(0), y.segment<3>(3), y.segment<3>(6), k, target);
      Eigen::Matrix<double, 9, 1> out;
      out << f.fa, f.fb, f.fc;
      return out;
    };
    Eigen::Matrix<double, 9, 9> H;
    for (int j = 0; j < 9; ++j) {
      Eigen::Matrix<double, 9, 1> p = x, m = x;
      p[j] += 1e-7;
      m[j] -= 1e-7;
      H.col(j) = -(forces(p) - forces(m)) / 2e-7;
    }
    const Eigen::Matrix<double, 9, 9> sym = 0.5 * (H + H.transpose());
    const double lmax = Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>>(sym).eigenvalues().maxCoeff();
    const CurvatureBinormal c = curvature_binormal(x.segment<3>(0), x.segment<3>(3), x.segment<3>(6));
    EXPECT_LE(lmax, 1.0001 * directional_angular_stiffness_bound(k, l1, l2, c.denominator, (c.kb - target).norm())) << trial;
  }
}

TEST(ReturnSpring, ForceIsMinusEnergyGradient) {
  Vec3 x(1.5, -2, 0.25);
  const Vec3 x0(0.5, 1, -1);
  const double k = 3.0;
  auto energy = [&] { return return_spring_energy(x, x0, k); };
  const Vec3 f = return_spring_force(x, x0, k);
  EXPECT_LT((f - fd_force(energy, x)).norm(), 1e-6);
  EXPECT_LT((f + k * (x - x0)).norm(), 1e-15);
  EXPECT_EQ(return_spring_force(x0, x0, k).norm(), 0.0);
}

TEST(SpokeReconstruction, BasicMatchesSpokeDecode) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ang(0, 3.14159), az(-3.14159, 3.14159), rad(0.5, 10);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3 b = random_unit(rng), a = b + 2 * random_unit(rng);
    const Vec3 u = (a - b).normalized();
    const Vec3 n = spoke::reference_normal(u, random_unit(rng), random_unit(rng));
    const double r = rad(rng), th = ang(rng), phi = az(rng);
    const Vec3 coef(r * std::cos(th), r * std::sin(th) * std::cos(phi), r * std::sin(th) * std::sin(phi));
    EXPECT_LT((spoke_basic(b, u, n, coef) - spoke::decode(a, b, n, r, th, phi)).norm(), 1e-12);
  }
}

TEST(SpokeReconstruction, PolynomialSinCos) {
  double worst = 0;
  for (int i = -1000; i <= 1000; ++i) {
    const double x = 0.5 * kSpokePi * i / 1000.0;
    double s, c;
    sincos_half_pi(x, s, c);
    worst = std::max({worst, std::abs(s - std::sin(x)), std::abs(c - std::cos(x))});
  }
  EXPECT_LT(worst, 1e-11);
}

TEST(SpokeReconstruction, SmallChangeSinCos) {
  // sincos_small (the spoke runs' polynomials, Horner form) against std::sin/cos over the range
  // the runs use it for (|δ| < 0.1), and exactly (δ, 1) below 1e-8 (the runs' tiny form relies on it).
  double worst = 0;
  for (int i = -2000; i <= 2000; ++i) {
    const double d = 0.1 * i / 2000.0;
    double s, c;
    sincos_small(d, s, c);
    worst = std::max({worst, std::abs(s - std::sin(d)), std::abs(c - std::cos(d))});
  }
  EXPECT_LT(worst, 3e-13);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> exponent(-30.0, -8.0);
  for (int trial = 0; trial < 2000; ++trial) {
    const double d = (trial % 2 ? -1.0 : 1.0) * std::pow(10.0, exponent(rng));
    double s, c;
    sincos_small(d, s, c);
    ASSERT_EQ(s, d) << d;
    ASSERT_EQ(c, 1.0) << d;
  }
}

TEST(SpokeReconstruction, ElevationChangeIsTheRoomRatioChange) {
  // spoke_elevation_change = beta0 (room/room0 − 1) of spoke_advanced, written without the
  // cancellation: agreement to the ratio's round-off.
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> beta(-1.5, 1.5), phi(-3.1, 3.1), unit(-1.0, 1.0), bend(0.0, 1.2);
  for (int trial = 0; trial < 500; ++trial) {
    const double b0 = beta(rng), p = phi(rng), cp = std::cos(p), sp = std::sin(p);
    const double a0 = unit(rng) * kSpokePi, a1 = a0 + 0.3 * unit(rng);
    const double kn0 = std::cos(a0), kb0 = std::sin(a0), bend0 = bend(rng);
    const double kn = std::cos(a1), kb = std::sin(a1), bend1 = bend0 + 0.2 * unit(rng);
    const double inv_room0 = 1.0 / angular_room(cp, sp, kn0, kb0, bend0);
    const double expected = b0 * (angular_room(cp, sp, kn, kb, bend1) * inv_room0 - 1.0);
    const double delta = spoke_elevation_change(b0, inv_room0, cp, sp, bend1 * kn - bend0 * kn0, bend1 * kb - bend0 * kb0);
    EXPECT_NEAR(delta, expected, 1e-14) << trial;
  }
}

TEST(SpokeReconstruction, SmallChangeSpokeIsTheFullKernel) {
  // spoke_advanced_small_change from the rest elevation's cos/sin and δ against spoke_advanced
  // (which evaluates sin/cos of beta0 + δ by the degree-15/16 polynomials), |δ| < 0.1.
  std::mt19937 rng(19);
  std::uniform_real_distribution<double> beta(-1.2, 1.2), phi(-3.1, 3.1), change(-0.099, 0.099), rad(0.5, 10.0);
  const Vec3 t = random_unit(rng);
  const Vec3 tn = t.unitOrthogonal(), tb = t.cross(tn);
  const Vec3 hub(3.0, -2.0, 7.0);
  double worst = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const double b0 = beta(rng), p = phi(rng), r = rad(rng), d = change(rng);
    if (std::abs(b0 + d) > 0.5 * kSpokePi) continue;
    // A room ratio giving this δ: beta0 ratio = beta0 + δ (kn = 1, kb = 0, the bend chosen).
    const double inv_room0 = 1.0 / kSpokePi;
    const double bend = b0 != 0.0 ? -kSpokePi * d / (b0 * std::cos(p)) : 0.0;
    if (std::abs(std::cos(p)) < 0.2 || std::abs(bend) > 1.0 || b0 == 0.0) continue;
    const Vec3 full = spoke_advanced(hub, t, tn, tb, r, std::cos(p), std::sin(p), b0, inv_room0, 1.0, 0.0, bend);
    const double delta = spoke_elevation_change(b0, inv_room0, std::cos(p), std::sin(p), bend, 0.0);
    const Vec3 w = std::cos(p) * tn + std::sin(p) * tb;
    const Vec3 small = spoke_advanced_small_change(hub, t, w, r * std::cos(b0), r * std::sin(b0), delta);
    worst = std::max(worst, (small - full).norm() / r);
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(SpokeReconstruction, RationalAtanIsWithinAnUlpOfStdAtan) {
  // atan_rational on [0, 0.66] (the reconstruction's bend angle, four axes at a time) against
  // std::atan: at most 1 ulp apart; also through a 4-double vector (the form the lanes use).
  double worst_ulps = 0;
  for (int i = 0; i <= 66000; ++i) {
    const double x = 0.66 * i / 66000.0;
    double a;
    atan_rational(x, a);
    const double e = std::atan(x);
    if (e > 0) worst_ulps = std::max(worst_ulps, std::abs(a - e) / (std::nextafter(e, 2.0) - e));
    else EXPECT_EQ(a, 0.0);
  }
  EXPECT_LE(worst_ulps, 1.0);
#if defined(__GNUC__) || defined(__clang__)
  typedef double Lanes __attribute__((vector_size(32)));
  const Lanes x = {0.0, 1e-9, 0.3, 0.66};
  Lanes a;
  atan_rational(x, a);
  for (int l = 0; l < 4; ++l) {
    double scalar;
    atan_rational(x[l], scalar);
    EXPECT_EQ(a[l], scalar) << l;
  }
#endif
}

TEST(SpokeReconstruction, AdvancedKeepsDegreeRatioInThePlaneOfTheBend) {
  // Straight rest: theta_i0 = pi. A spoke at rest angle theta0 from BA (in the plane of the later
  // bend, on its inside) must sit at theta = lambda theta_i after the bend, lambda = theta0/pi;
  // on the outside, at lambda (2 pi − theta_i) (the room on that side).
  const double theta_i = 2.0 * kSpokePi / 3.0;  // 120° included angle
  const double bend = kSpokePi - theta_i;
  // Current geometry: B at origin, A along −x, D at angle theta_i from BA in the xy plane.
  const Vec3 b(0, 0, 0);
  const Vec3 u(-1, 0, 0);
  const Vec3 v(std::cos(kSpokePi - theta_i) , std::sin(kSpokePi - theta_i), 0);  // angle(u, v) = theta_i
  ASSERT_NEAR(spoke::angle_between(u, v), theta_i, 1e-12);
  const Vec3 t = (v - u).normalized();
  const Vec3 inside = (u + v).normalized();
  // Tangent frame with tn pointing inside the bend.
  const Vec3 tn = inside, tb = t.cross(tn);
  for (double theta0 : {0.8, 1.2, kSpokePi / 2, 2.0}) {
    const double beta0 = theta0 - kSpokePi / 2;  // straight rest: elevation from the normal plane
    const double inv_room0 = 1.0 / kSpokePi;
    // Inside: phi = 0 (towards tn = inside).
    const Vec3 ci = spoke_advanced(b, t, tn, tb, 3.0, 1.0, 0.0, beta0, inv_room0, 1.0, 0.0, bend);
    EXPECT_NEAR(spoke::angle_between(u, ci - b), theta0 / kSpokePi * theta_i, 1e-9) << theta0;
    EXPECT_NEAR((ci - b).norm(), 3.0, 1e-9);
    // Outside: phi = pi.
    const Vec3 co = spoke_advanced(b, t, tn, tb, 3.0, -1.0, 0.0, beta0, inv_room0, 1.0, 0.0, bend);
    const double expected = theta0 / kSpokePi * (2 * kSpokePi - theta_i);  // measured through the outside
    const double measured = spoke::angle_between(u, co - b);                 // in [0, pi]
    EXPECT_NEAR(measured, expected <= kSpokePi ? expected : 2 * kSpokePi - expected, 1e-9) << theta0;
  }
}

TEST(SpokeReconstruction, AdvancedAtRestIsTheRestSpoke) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> beta(-1.5, 1.5), phi(-3.1, 3.1);
  const Vec3 t = random_unit(rng);
  const Vec3 tn = t.unitOrthogonal(), tb = t.cross(tn);
  for (int trial = 0; trial < 50; ++trial) {
    const double b0 = beta(rng), p = phi(rng);
    const Vec3 expected = 2.5 * (std::cos(b0) * (std::cos(p) * tn + std::sin(p) * tb) + std::sin(b0) * t);
    const double kn = 0.6, kb = 0.8, bend = 0.4;
    const double room0 = angular_room(std::cos(p), std::sin(p), kn, kb, bend);
    const Vec3 c = spoke_advanced(Vec3::Zero(), t, tn, tb, 2.5, std::cos(p), std::sin(p), b0, 1.0 / room0, kn, kb, bend);
    EXPECT_LT((c - expected).norm(), 1e-10);
  }
}

TEST(SpokeReconstruction, PlainQuaternionsMatchEigen) {
  // kernels::Quat4 helpers (the per-step frame updates) against Eigen::Quaterniond.
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  auto random_unit = [&] { return Vec3(g(rng), g(rng), g(rng)).normalized(); };
  auto to_eigen = [](const Quat4& q) { return Eigen::Quaterniond(q.w, q.x, q.y, q.z); };
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Quaterniond ea = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Eigen::Quaterniond eb = Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Quat4 a{ea.x(), ea.y(), ea.z(), ea.w()}, b{eb.x(), eb.y(), eb.z(), eb.w()};
    EXPECT_LT((to_eigen(quat_mul(a, b)).coeffs() - (ea * eb).coeffs()).cwiseAbs().maxCoeff(), 1e-15);
    const Vec3 v(g(rng), g(rng), g(rng));
    Vec3 r;
    quat_rotate(a, v.data(), r.data());
    EXPECT_LT((r - ea * v).cwiseAbs().maxCoeff(), 1e-14);
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> m;
    quat_matrix(a, m.data());
    EXPECT_LT((m - ea.toRotationMatrix()).cwiseAbs().maxCoeff(), 1e-15);
    // smallest rotation: the same quaternion, and it takes u onto w
    const Vec3 u = random_unit(), w = trial % 20 == 0 ? Vec3(-u) : random_unit();
    const Quat4 s = smallest_rotation_q(u.data(), w.data());
    EXPECT_LT((to_eigen(s).coeffs() - smallest_rotation(u, w).coeffs()).cwiseAbs().maxCoeff(), 1e-15);
    EXPECT_LT((to_eigen(s) * u - w).norm(), 1e-14);
    // Newton renormalisation of a product that drifted off unit length by 1e-12
    const Quat4 d{a.x * (1 + 1e-12), a.y * (1 + 1e-12), a.z * (1 + 1e-12), a.w * (1 + 1e-12)};
    EXPECT_NEAR(to_eigen(quat_renormalized(d)).norm(), 1.0, 1e-15);  // was 1e-12 off
  }
}

TEST(SpokeCrossing, ParallelSpokesDoNotCrossConvergingOnesDo) {
  const Vec3 b1(0, 0, 0), b2(1, 0, 0);
  EXPECT_FALSE(spokes_cross(b1, Vec3(0, 3, 0), b2, Vec3(1, 3, 0)));      // parallel
  EXPECT_FALSE(spokes_cross(b1, Vec3(-0.2, 3, 0), b2, Vec3(1.2, 3, 0))); // diverging
  EXPECT_TRUE(spokes_cross(b1, Vec3(1.5, 3, 0), b2, Vec3(-0.5, 3, 0)));  // X
  EXPECT_FALSE(spokes_cross(b1, Vec3(0.4, 1, 0), b2, Vec3(0.6, 1, 0)));  // converge beyond their ends
  EXPECT_TRUE(spokes_cross(b1, Vec3(1.5, 3, 0.1), b2, Vec3(-0.5, 3, -0.1)));  // nearly planar X
  EXPECT_FALSE(spokes_cross(b1, Vec3(2, 0, 0), b2, Vec3(3, 0, 0)));      // along the chord
}

}  // namespace
}  // namespace vessel::runtime::kernels
