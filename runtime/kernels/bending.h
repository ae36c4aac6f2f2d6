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

/// Bending energy of a hinge, the one the surface model uses:
///   E = k ℓ² (1 − cos(θ − θ0))  ≈ ½ k ℓ² (θ − θ0)² near rest          [mN·mm]
/// with ℓ the rest length of the hinge edge, so that k (mN/mm) acts like a spring of stiffness k
/// stretched by the arc ℓ (θ − θ0). The cosine form is smooth and periodic (no jump when a
/// folded hinge passes ±π) and needs no atan2. Forces: f_a = −k ℓ² sin(θ − θ0) ∂θ/∂x_a.
/// Stiffness for the implicit integrator: ∂f_a/∂x_b ≈ −k ℓ² ∂θ/∂x_a ∂θ/∂x_bᵀ (Gauss–Newton with
/// the rest curvature k ℓ², positive semidefinite; the dropped term with ∂²θ is indefinite).
inline double hinge_energy(double theta, double theta0, double k, double rest_edge_length) {
  return k * rest_edge_length * rest_edge_length * (1.0 - std::cos(theta - theta0));
}

/// One pass over a hinge for the solver: the gradient ∂θ/∂x of the four vertices into g
/// (row-major 4 x 3: g[3a + c]) and sin(θ − θ0), cos(θ − θ0) from the rest angle's cosine and
/// sine, with one division and two square roots (sin θ |nA||nB| = −|e| nA·(x3 − x0), the vector
/// triple product). The same gradient as dihedral_angle_gradient. Returns false (g = 0,
/// sin = 0, cos = 1) for a degenerate hinge.
inline bool evaluate_hinge(const double* x0, const double* x1, const double* x2, const double* x3,
                           double cos_rest, double sin_rest, double* g, double& sin_diff,
                           double& cos_diff) {
  const double e0 = x1[0] - x0[0], e1 = x1[1] - x0[1], e2 = x1[2] - x0[2];
  const double a0 = x2[0] - x0[0], a1 = x2[1] - x0[1], a2 = x2[2] - x0[2];
  const double b0 = x3[0] - x0[0], b1 = x3[1] - x0[1], b2 = x3[2] - x0[2];
  // nA = e x a, nB = b x e.
  const double na0 = e1 * a2 - e2 * a1, na1 = e2 * a0 - e0 * a2, na2 = e0 * a1 - e1 * a0;
  const double nb0 = b1 * e2 - b2 * e1, nb1 = b2 * e0 - b0 * e2, nb2 = b0 * e1 - b1 * e0;
  const double na_sq = na0 * na0 + na1 * na1 + na2 * na2;
  const double nb_sq = nb0 * nb0 + nb1 * nb1 + nb2 * nb2;
  const double e_sq = e0 * e0 + e1 * e1 + e2 * e2;
  const double product = na_sq * nb_sq;
  if (!(na_sq > kDegenerateHingeArea2) || !(nb_sq > kDegenerateHingeArea2) || !(e_sq > 0.0)) {
    for (int k = 0; k < 12; ++k) g[k] = 0.0;
    sin_diff = 0.0;
    cos_diff = 1.0;
    return false;
  }
  const double el = std::sqrt(e_sq);
  const double inv_el = 1.0 / el;
  const double inv_product = 1.0 / product;
  const double inv_norms = std::sqrt(inv_product);  // 1 / (|nA| |nB|)
  const double cos_theta = (na0 * nb0 + na1 * nb1 + na2 * nb2) * inv_norms;
  const double sin_theta = -el * (na0 * b0 + na1 * b1 + na2 * b2) * inv_norms;
  sin_diff = sin_theta * cos_rest - cos_theta * sin_rest;
  cos_diff = cos_theta * cos_rest + sin_theta * sin_rest;
  // nA/|nA|², nB/|nB|².
  const double sa = nb_sq * inv_product, sb = na_sq * inv_product;
  const double ua0 = na0 * sa, ua1 = na1 * sa, ua2 = na2 * sa;
  const double ub0 = nb0 * sb, ub1 = nb1 * sb, ub2 = nb2 * sb;
  // Projections on the hinge direction: (x1 − x2)·ê, (x1 − x3)·ê, (x2 − x0)·ê, (x3 − x0)·ê.
  const double pa = (a0 * e0 + a1 * e1 + a2 * e2) * inv_el;  // (x2 − x0)·ê
  const double pb = (b0 * e0 + b1 * e1 + b2 * e2) * inv_el;  // (x3 − x0)·ê
  const double qa = el - pa, qb = el - pb;                   // (x1 − x2)·ê, (x1 − x3)·ê
  g[0] = qa * ua0 + qb * ub0, g[1] = qa * ua1 + qb * ub1, g[2] = qa * ua2 + qb * ub2;
  g[3] = pa * ua0 + pb * ub0, g[4] = pa * ua1 + pb * ub1, g[5] = pa * ua2 + pb * ub2;
  g[6] = -el * ua0, g[7] = -el * ua1, g[8] = -el * ua2;
  g[9] = -el * ub0, g[10] = -el * ub1, g[11] = -el * ub2;
  return true;
}

}  // namespace vessel::runtime::kernels
