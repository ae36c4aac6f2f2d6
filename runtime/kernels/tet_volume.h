// Volume preservation of a tetrahedron, the term added to the volume mass-spring model (issue 4:
// "volume preservation terms are welcome"). Tet edge springs alone let a tet collapse to a flat
// one at little cost; this term resists it. Pure functions; mm, mN, mN·mm.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace vessel::runtime::kernels {

/// Signed volume of tet (x0, x1, x2, x3): V = (x1 − x0)·((x2 − x0) × (x3 − x0)) / 6, mm³.
/// Positive for the orientation of common/types.h TetMesh.
inline double tet_volume(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1,
                         const Eigen::Vector3d& x2, const Eigen::Vector3d& x3) {
  return (x1 - x0).dot((x2 - x0).cross(x3 - x0)) / 6.0;
}

/// ∂V/∂x_a for the four nodes, rows of g (4 x 3):
///   g1 = (x2 − x0) × (x3 − x0)/6, g2 = (x3 − x0) × (x1 − x0)/6, g3 = (x1 − x0) × (x2 − x0)/6,
///   g0 = −(g1 + g2 + g3).
inline void tet_volume_gradient(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1,
                                const Eigen::Vector3d& x2, const Eigen::Vector3d& x3,
                                Eigen::Matrix<double, 4, 3>& g) {
  const Eigen::Vector3d e1 = x1 - x0, e2 = x2 - x0, e3 = x3 - x0;
  g.row(1) = e2.cross(e3) / 6.0;
  g.row(2) = e3.cross(e1) / 6.0;
  g.row(3) = e1.cross(e2) / 6.0;
  g.row(0) = -(g.row(1) + g.row(2) + g.row(3));
}

/// Volume-preservation energy of a tet with rest volume V0 > 0 and stiffness k (mN/mm):
///   E = ½ k V0^(2/3) (V/V0 − 1)²                 [mN·mm]
/// i.e. a spring of stiffness k on the tet's length scale V0^(1/3), stretched by the relative
/// volume change, so k means the same as an edge spring's stiffness at any mesh size.
inline double tet_volume_energy(double volume, double rest_volume, double k) {
  const double strain = volume / rest_volume - 1.0;
  return 0.5 * k * std::cbrt(rest_volume * rest_volume) * strain * strain;
}

/// The factor c with f_a = −c g_a (forces on the four nodes, g from tet_volume_gradient):
///   c = ∂E/∂V = k V0^(2/3) (V/V0 − 1)/V0.
inline double tet_volume_force_factor(double volume, double rest_volume, double k) {
  return k * std::cbrt(rest_volume * rest_volume) * (volume / rest_volume - 1.0) / rest_volume;
}

/// Gauss–Newton stiffness of the term for the implicit integrator: ∂f_a/∂x_b ≈ −s g_a g_bᵀ with
/// s = ∂²E/∂V² = k V0^(2/3)/V0². The dropped part c ∂²V/∂x² is indefinite; without it the
/// system matrix stays positive definite.
inline double tet_volume_stiffness_factor(double rest_volume, double k) {
  return k * std::cbrt(rest_volume * rest_volume) / (rest_volume * rest_volume);
}

}  // namespace vessel::runtime::kernels
