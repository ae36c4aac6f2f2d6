// Dihedral-angle bending of the surface mass-spring model: one hinge per interior edge, so the
// tube keeps its round cross-section under a local dent (issue 4: "bending springs so the tube
// keeps its shape"). A spring across the edge (between the two opposite vertices) would resist
// a dent only to second order where the surface is nearly flat; the dihedral angle changes to
// first order. Pure functions; mm, mN, mN·mm.
//
// Hinge layout: x0, x1 are the edge's ends; x2 is the third vertex of the triangle (x0, x1, x2),
// x3 the third vertex of the triangle (x1, x0, x3) (both counter-clockwise seen from outside).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace vessel::runtime::kernels {

// Below this squared triangle-normal length (mm⁴) a hinge is treated as degenerate: no force.
constexpr double kDegenerateHingeArea2 = 1e-24;

/// Signed dihedral angle of the hinge, rad, in (−π, π]: θ = atan2((nA × nB)·ê, nA·nB) with the
/// triangle normals nA = e × (x2 − x0), nB = (x3 − x0) × e and ê = e/|e|, e = x1 − x0. It is 0
/// when the triangles are coplanar and positive on a convex fold (each opposite vertex behind
/// the other triangle's plane), as everywhere on a tube with outward normals.
inline double dihedral_angle(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1,
                             const Eigen::Vector3d& x2, const Eigen::Vector3d& x3) {
  const Eigen::Vector3d e = x1 - x0;
  const Eigen::Vector3d na = e.cross(x2 - x0);  // normal of (x0, x1, x2)
  const Eigen::Vector3d nb = (x3 - x0).cross(e);  // normal of (x1, x0, x3)
  const double en = e.norm();
  if (!(en > 0.0)) return 0.0;
  return std::atan2(na.cross(nb).dot(e) / en, na.dot(nb));
}

/// Gradient of dihedral_angle with respect to the four vertices, rows of g (4 x 3). From
/// Bridson, Marino and Fedkiw 2003 ("Simulation of clothing with folds and wrinkles", eq. for
/// the bending modes), with unnormalised normals nA, nB and the hinge e = x1 − x0:
///   ∂θ/∂x2 = −|e| nA/|nA|²,  ∂θ/∂x3 = −|e| nB/|nB|²,
///   ∂θ/∂x0 = ((x1 − x2)·ê) nA/|nA|² + ((x1 − x3)·ê) nB/|nB|²,
///   ∂θ/∂x1 = ((x2 − x0)·ê) nA/|nA|² + ((x3 − x0)·ê) nB/|nB|²   (the four sum to zero).
/// Returns false (g = 0) for a degenerate hinge.
inline bool dihedral_angle_gradient(const Eigen::Vector3d& x0, const Eigen::Vector3d& x1,
                                    const Eigen::Vector3d& x2, const Eigen::Vector3d& x3,
                                    Eigen::Matrix<double, 4, 3>& g) {
  const Eigen::Vector3d e = x1 - x0;
  const double el = e.norm();
  const Eigen::Vector3d na = e.cross(x2 - x0);
  const Eigen::Vector3d nb = (x3 - x0).cross(e);
  const double na2 = na.squaredNorm(), nb2 = nb.squaredNorm();
  if (!(el > 0.0) || !(na2 > kDegenerateHingeArea2) || !(nb2 > kDegenerateHingeArea2)) {
    g.setZero();
    return false;
  }
  const Eigen::Vector3d ua = na / na2, ub = nb / nb2;
  const Eigen::Vector3d eh = e / el;
  g.row(2) = -el * ua;
  g.row(3) = -el * ub;
  g.row(0) = (x1 - x2).dot(eh) * ua + (x1 - x3).dot(eh) * ub;
  g.row(1) = (x2 - x0).dot(eh) * ua + (x3 - x0).dot(eh) * ub;
  return true;
}

/// The angle difference θ − θ0 wrapped into (−π, π], so a hinge whose angle crosses ±π is not
/// pulled the long way round.
inline double wrapped_angle_difference(double theta, double theta0) {
  constexpr double kPi = 3.14159265358979323846;
  double d = theta - theta0;
  if (d > kPi) d -= 2.0 * kPi;
  if (d <= -kPi) d += 2.0 * kPi;
  return d;
}

/// Bending energy of a hinge: E = ½ k ℓ² (θ − θ0)², ℓ the rest length of the hinge edge, so
/// that k (mN/mm) means a spring of stiffness k stretched by the arc ℓ (θ − θ0) [mN·mm].
/// Forces: f_a = −k ℓ² (θ − θ0) ∂θ/∂x_a. Gauss–Newton stiffness for the implicit integrator:
/// ∂f_a/∂x_b ≈ −k ℓ² ∂θ/∂x_a ∂θ/∂x_bᵀ (positive semidefinite; the dropped curvature term of θ is
/// indefinite).
inline double hinge_energy(double theta, double theta0, double k, double rest_edge_length) {
  const double d = wrapped_angle_difference(theta, theta0);
  return 0.5 * k * rest_edge_length * rest_edge_length * d * d;
}

}  // namespace vessel::runtime::kernels
