// The spring of paper eq. (1) and Fig. 1(B): a linear elastic spring with a damper along it.
// Pure functions, no state. Units: mm, s, kg; forces in mN, energies in mN·mm (= µJ).
//
// Bending uses the same kernel: the surface model puts a spring across every interior edge,
// between the two vertices opposite that edge (runtime/surface_mass_spring.h), so no separate
// bending kernel is needed there.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace vessel::runtime::kernels {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Below this length (mm) the direction of a spring is undefined: its force is taken as zero.
constexpr double kDegenerateLengthMm = 1e-12;

/// Elastic energy of a spring, the potential of paper eq. (1):
///   E = ½ k (|xi − xj| − l0)²        [mN·mm]
/// k stiffness (mN/mm), l0 rest length (mm).
inline double spring_energy(const Vec3& xi, const Vec3& xj, double k, double l0) {
  const double stretch = (xi - xj).norm() - l0;
  return 0.5 * k * stretch * stretch;
}

/// Force on node i of a spring ij, paper eq. (1) (the term k_ij δl_ij) with the damper of
/// Fig. 1(B) acting along the spring:
///   f_i = −k (|xi − xj| − l0) n − d ((vi − vj)·n) n,   n = (xi − xj)/|xi − xj|
/// The force on j is −f_i. k in mN/mm, d in mN·s/mm, l0 in mm; result in mN. The elastic
/// part equals −∂E/∂xi of spring_energy. Zero for coincident nodes.
inline Vec3 spring_force(const Vec3& xi, const Vec3& xj, const Vec3& vi, const Vec3& vj, double k,
                         double d, double l0) {
  const Vec3 delta = xi - xj;
  const double length = delta.norm();
  if (!(length > kDegenerateLengthMm)) return Vec3::Zero();
  const Vec3 n = delta / length;
  return (-k * (length - l0) - d * (vi - vj).dot(n)) * n;
}

/// The linearisation of spring_force about (xi, xj), for the implicit integrator:
///   ∂f_i/∂xi = −(axial n nᵀ + transverse (I − n nᵀ)),   ∂f_i/∂vi = −d n nᵀ
/// with axial = k and transverse = k (1 − l0/l). The exact transverse term turns negative when
/// the spring is compressed (l < l0), which makes the stiffness matrix indefinite and
/// M − h²K possibly not positive definite; it is clamped at 0 (Choi and Ko 2002, "Stable but
/// responsive cloth"), so the system matrix stays symmetric positive definite and conjugate
/// gradients apply. The blocks for (i, j) and (j, i) are the negatives of this one.
struct SpringLinearization {
  Vec3 direction = Vec3::Zero();  // n, unit (zero for a degenerate spring)
  double axial = 0;               // mN/mm
  double transverse = 0;          // mN/mm, >= 0
};

inline SpringLinearization linearize_spring(const Vec3& xi, const Vec3& xj, double k, double l0) {
  SpringLinearization out;
  const Vec3 delta = xi - xj;
  const double length = delta.norm();
  if (!(length > kDegenerateLengthMm)) return out;
  out.direction = delta / length;
  out.axial = k;
  out.transverse = std::max(0.0, k * (1.0 - l0 / length));
  return out;
}

/// The exact (unclamped) stiffness block ∂f_i/∂xi of a spring: −k [n nᵀ + (1 − l0/l)(I − n nᵀ)].
/// For tests and for callers who want the true Hessian.
inline Mat3 spring_stiffness_block(const Vec3& xi, const Vec3& xj, double k, double l0) {
  const Vec3 delta = xi - xj;
  const double length = delta.norm();
  if (!(length > kDegenerateLengthMm)) return Mat3::Zero();
  const Vec3 n = delta / length;
  const Mat3 nn = n * n.transpose();
  return -k * (nn + (1.0 - l0 / length) * (Mat3::Identity() - nn));
}

/// Return ("anchor") spring of a node to its rest position x0: E = ½ k |x − x0|²,
/// f = −k (x − x0). It holds the surface near its rest pose like the paper's return springs
/// (section 2.1) and takes the place of the tissue around the vessel.
inline double anchor_energy(const Vec3& x, const Vec3& x0, double k) {
  return 0.5 * k * (x - x0).squaredNorm();
}
inline Vec3 anchor_force(const Vec3& x, const Vec3& x0, double k) { return -k * (x - x0); }

}  // namespace vessel::runtime::kernels
