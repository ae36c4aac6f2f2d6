// The angular spring (AS) of paper section 2.1: "the curvature force which controls the bending
// degree" of the deformable centerline. Pure functions, no state.
// Units: mm; stiffness mN·mm/rad²; forces mN; energies mN·mm.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace vessel::runtime::kernels {

// Below this length (mm) an arm of the angle has no direction: the spring gives no force.
constexpr double kAngularDegenerateArmMm = 1e-12;

/// The included angle at hub b between the arms b->a and b->c, in [0, pi] (atan2 form, exact
/// near 0 and pi).
inline double included_angle(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                             const Eigen::Vector3d& xc) {
  const Eigen::Vector3d p = xa - xb, q = xc - xb;
  return std::atan2(p.cross(q).norm(), p.dot(q));
}

/// Energy of an angular spring at hub b (paper section 2.1, after [8][9]):
///   E = ½ k (phi − phi0)²,   phi = angle(xa − xb, xc − xb) ∈ [0, pi]     [mN·mm]
/// k in mN·mm/rad², phi0 the rest angle (pi on a straight centerline).
inline double angular_spring_energy(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                                    const Eigen::Vector3d& xc, double k, double phi0) {
  const double d = included_angle(xa, xb, xc) - phi0;
  return 0.5 * k * d * d;
}

struct AngularSpringForce {
  Eigen::Vector3d fa = Eigen::Vector3d::Zero();  // mN on a
  Eigen::Vector3d fb = Eigen::Vector3d::Zero();  // mN on b (= −fa − fc: no net force)
  Eigen::Vector3d fc = Eigen::Vector3d::Zero();  // mN on c
  double phi = 0;                                // the current angle, rad
};

/// Forces of the angular spring, f = −∂E/∂x of angular_spring_energy:
///   ∂phi/∂xa = −p_a/|a|,  ∂phi/∂xc = −p_c/|c|,  ∂phi/∂xb = −(∂phi/∂xa + ∂phi/∂xc)
///   fa = k (phi − phi0) p_a/|a|,   fc = k (phi − phi0) p_c/|c|,   fb = −fa − fc
/// with a = xa − xb, c = xc − xb and p_a the unit vector normal to a in the plane (a, c) towards
/// c (p_c likewise). At phi = 0 or pi the plane is undefined: a fixed normal of a is used, which
/// is the limit of the formula for phi0 = phi (no force) and picks a bending direction
/// deterministically otherwise (the energy has a ridge there when phi0 ≠ pi).
inline AngularSpringForce angular_spring_force(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                                               const Eigen::Vector3d& xc, double k, double phi0) {
  AngularSpringForce out;
  const Eigen::Vector3d a = xa - xb, c = xc - xb;
  const double la = a.norm(), lc = c.norm();
  if (!(la > kAngularDegenerateArmMm) || !(lc > kAngularDegenerateArmMm)) return out;
  const Eigen::Vector3d ua = a / la, uc = c / lc;
  const Eigen::Vector3d axis = ua.cross(uc);
  const double s = axis.norm();
  const double cosphi = ua.dot(uc);
  out.phi = std::atan2(s, cosphi);
  Eigen::Vector3d pa, pc;
  if (s > 1e-12) {
    const Eigen::Vector3d nrm = axis / s;
    pa = nrm.cross(ua);  // normal to ua, towards uc
    pc = uc.cross(nrm);  // normal to uc, towards ua
  } else {
    pa = ua.unitOrthogonal();
    pc = cosphi < 0 ? pa : Eigen::Vector3d(-pa);
  }
  const double m = k * (out.phi - phi0);
  out.fa = (m / la) * pa;
  out.fc = (m / lc) * pc;
  out.fb = -out.fa - out.fc;
  return out;
}

/// A bound on the largest eigenvalue of the spring's 9x9 stiffness matrix (mN/mm), used to choose
/// a stable explicit substep (an element-wise bound: a node's share of M⁻¹K is at most the sum of
/// its elements' bounds over its mass). The Gauss–Newton part k ∇phi ∇phiᵀ has eigenvalue
/// k |∇phi|² ≤ 2 k G², G = 1/|a| + 1/|c|; the curvature part k (phi − phi0) ∇²phi adds terms of
/// order k G² |phi − phi0| / sin(phi):
///   bound = 2 k G² (1 + |phi − phi0| / max(sin phi, min(0.25, |phi − phi0|)))
/// (within 20% of the true largest eigenvalue in a 10⁵-sample check, never below it, except
/// in the cusp within ~14° of a straight or folded hub whose rest angle is not: there the
/// energy's ridge is not smooth and its stiffness is capped at the 0.25 floor).
inline double angular_spring_stiffness_bound(double k, double la, double lc, double phi,
                                             double phi0) {
  if (!(la > kAngularDegenerateArmMm) || !(lc > kAngularDegenerateArmMm)) return 0.0;
  const double g = 1.0 / la + 1.0 / lc;
  const double dev = std::abs(phi - phi0);
  const double term = dev > 0 ? dev / std::max(std::sin(phi), std::min(0.02, dev)) : 0.0;
  return 2.0 * k * g * g * (1.0 + term);
}

// ---- Directional angular spring (the one the deformable centerline uses) -------------------
//
// The scalar spring above is isotropic: for a curved rest hub (phi0 < pi) every bending
// direction with the rest angle costs nothing, so the curvature of a curved vessel could turn
// freely about its tangent and a bend pushed through straight would not come back. The
// directional spring compares the discrete curvature binormal (Bergou et al. 2008, "Discrete
// elastic rods")
//   kb = 2 (e1 x e2) / (|e1| |e2| + e1·e2),   e1 = xb − xa, e2 = xc − xb,   |kb| = 2 tan(psi/2)
// (psi = pi − phi the turning angle at b) with a target kb* = Q_b kb0: the rest binormal turned
// with the hub's frame (the caller carries the frames along the centerline without spin and
// passes kb*). For small turning |kb| ≈ psi, so
//   E = ½ k |kb − kb*|²        [mN·mm], k in mN·mm/rad² as for the scalar spring,
// equals ½ k (phi − phi0)² for bends in the rest plane and also resists turning the plane.

// Near a fold (psi → pi) kb grows without bound, and an explicit step that jumps over the fold
// lands on a huge opposite kb. The denominator is therefore floored at kFoldFloor |e1||e2|
// (psi beyond ~154°): kb stays continuous through the fold (it returns to zero there), the
// energy and the stiffness stay bounded (|∂kb/∂x| ≤ 2 G / kFoldFloor).
constexpr double kFoldFloor = 0.05;

struct CurvatureBinormal {
  Eigen::Vector3d kb = Eigen::Vector3d::Zero();
  double denominator = 0;  // max(|e1||e2| + e1·e2, kFoldFloor |e1||e2|); 0 for a degenerate arm
};

inline CurvatureBinormal curvature_binormal(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                                            const Eigen::Vector3d& xc) {
  CurvatureBinormal out;
  const Eigen::Vector3d e1 = xb - xa, e2 = xc - xb;
  const double l1 = e1.norm(), l2 = e2.norm();
  if (!(l1 > kAngularDegenerateArmMm) || !(l2 > kAngularDegenerateArmMm)) return out;
  out.denominator = std::max(l1 * l2 + e1.dot(e2), kFoldFloor * l1 * l2);
  out.kb = 2.0 * e1.cross(e2) / out.denominator;
  return out;
}

/// Energy of the directional angular spring: E = ½ k |kb(xa, xb, xc) − target|² [mN·mm].
inline double directional_angular_energy(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                                         const Eigen::Vector3d& xc, double k,
                                         const Eigen::Vector3d& target) {
  const CurvatureBinormal c = curvature_binormal(xa, xb, xc);
  return 0.5 * k * (c.kb - target).squaredNorm();
}

/// Forces of the directional angular spring, f = −∂E/∂x with the target held fixed. With
/// r = kb − target, D the (floored) denominator and ∂D/∂e1 = |e2| ê1 + e2, ∂D/∂e2 = |e1| ê2 + e1
/// (floored: kFoldFloor |e2| ê1 and kFoldFloor |e1| ê2),
///   g1 = ∂E/∂e1 = k (2 e2 x r − ∂D/∂e1 (kb·r))/D,   g2 = ∂E/∂e2 = −k (2 e1 x r + ∂D/∂e2 (kb·r))/D,
///   fa = g1,   fb = g2 − g1,   fc = −g2.
/// `phi` returns the included angle when with_angle is set (an atan2 the force does not need;
/// hot loops pass false and get phi = 0).
/// Always inlined: centerline_forces calls it for every chain hub each update, and GCC kept it
/// out of line, with the vectors passed and returned through memory.
[[gnu::always_inline]] inline AngularSpringForce directional_angular_force(
    const Eigen::Vector3d& xa, const Eigen::Vector3d& xb, const Eigen::Vector3d& xc, double k,
    const Eigen::Vector3d& target, bool with_angle = true) {
  AngularSpringForce out;
  const Eigen::Vector3d e1 = xb - xa, e2 = xc - xb;
  const double l1 = e1.norm(), l2 = e2.norm();
  if (!(l1 > kAngularDegenerateArmMm) || !(l2 > kAngularDegenerateArmMm)) return out;
  const Eigen::Vector3d cr = e1.cross(e2);
  const double dot = e1.dot(e2);
  if (with_angle) out.phi = std::atan2(cr.norm(), -dot);
  const double raw = l1 * l2 + dot;
  const bool floored = raw < kFoldFloor * l1 * l2;
  const double den = floored ? kFoldFloor * l1 * l2 : raw;
  const Eigen::Vector3d kb = (2.0 / den) * cr;
  const Eigen::Vector3d r = kb - target;
  const double kr = kb.dot(r);
  const Eigen::Vector3d dd1 = floored ? Eigen::Vector3d(kFoldFloor * l2 / l1 * e1) : Eigen::Vector3d(l2 / l1 * e1 + e2);
  const Eigen::Vector3d dd2 = floored ? Eigen::Vector3d(kFoldFloor * l1 / l2 * e2) : Eigen::Vector3d(l1 / l2 * e2 + e1);
  const Eigen::Vector3d g1 = (k / den) * (2.0 * e2.cross(r) - dd1 * kr);
  const Eigen::Vector3d g2 = (-k / den) * (2.0 * e1.cross(r) + dd2 * kr);
  out.fa = g1;
  out.fb = g2 - g1;
  out.fc = -g2;
  return out;
}

/// A bound on the largest eigenvalue of the directional spring's stiffness (mN/mm), for the
/// explicit substep: the Gauss–Newton part k JᵀJ, |∂kb/∂x| ≤ (2 |e1||e2|/D) G at most, and the
/// residual part k r·∂²kb of the same order times |r|:
///   bound = 2 k G² s² (1 + 2 |r|),   s = 2 |e1||e2| / D  (1 when straight, at most 2/kFoldFloor)
inline double directional_angular_stiffness_bound(double k, double l1, double l2, double den,
                                                  double residual) {
  if (!(l1 > kAngularDegenerateArmMm) || !(l2 > kAngularDegenerateArmMm) || !(den > 0)) return 0.0;
  const double g = 1.0 / l1 + 1.0 / l2;
  const double s = 2.0 * l1 * l2 / den;
  return 2.0 * k * g * g * s * s * (1.0 + 2.0 * residual);
}

// ---- Cosine angular spring (junction hubs) ----------------------------------------------------
//
// At a junction the three pairwise angles of the arms already fix their plane, so an isotropic
// spring suffices there; but the angle itself has a cusp at 0 and pi (its gradient jumps), which
// an explicit integrator cannot step across when a large force straightens or folds a pair. The
// cosine form is smooth everywhere and equals ½ k (phi − phi0)² to second order at phi0:
//   E = ½ k (cos phi − cos phi0)² / s0²,   s0² = max(sin² phi0, 0.01)            [mN·mm]

inline double cosine_angular_energy(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                                    const Eigen::Vector3d& xc, double k, double phi0) {
  const Eigen::Vector3d a = xa - xb, c = xc - xb;
  const double la = a.norm(), lc = c.norm();
  if (!(la > kAngularDegenerateArmMm) || !(lc > kAngularDegenerateArmMm)) return 0.0;
  const double s0 = std::max(std::sin(phi0) * std::sin(phi0), 0.01);
  const double d = a.dot(c) / (la * lc) - std::cos(phi0);
  return 0.5 * k * d * d / s0;
}

/// Forces of the cosine spring: with â, ĉ the unit arms and cos phi = â·ĉ,
///   ∂cos/∂xa = (ĉ − cos phi â)/|a|,  ∂cos/∂xc = (â − cos phi ĉ)/|c|,  ∂cos/∂xb = −(sum)
///   f = −k (cos phi − cos phi0)/s0² ∂cos/∂x.
inline AngularSpringForce cosine_angular_force(const Eigen::Vector3d& xa, const Eigen::Vector3d& xb,
                                               const Eigen::Vector3d& xc, double k, double phi0) {
  AngularSpringForce out;
  const Eigen::Vector3d a = xa - xb, c = xc - xb;
  const double la = a.norm(), lc = c.norm();
  if (!(la > kAngularDegenerateArmMm) || !(lc > kAngularDegenerateArmMm)) return out;
  const Eigen::Vector3d ua = a / la, uc = c / lc;
  const double cosphi = ua.dot(uc);
  out.phi = std::atan2(ua.cross(uc).norm(), cosphi);
  const double s0 = std::max(std::sin(phi0) * std::sin(phi0), 0.01);
  const double m = -k * (cosphi - std::cos(phi0)) / s0;
  out.fa = (m / la) * (uc - cosphi * ua);
  out.fc = (m / lc) * (ua - cosphi * uc);
  out.fb = -out.fa - out.fc;
  return out;
}

/// Largest-eigenvalue bound of the cosine spring's stiffness (mN/mm), for the explicit substep:
///   bound = 2 (k/s0²) G² (1 + 3 |cos phi − cos phi0|),   G = 1/|a| + 1/|c|
inline double cosine_angular_stiffness_bound(double k, double la, double lc, double cosphi, double phi0) {
  if (!(la > kAngularDegenerateArmMm) || !(lc > kAngularDegenerateArmMm)) return 0.0;
  const double s0 = std::max(std::sin(phi0) * std::sin(phi0), 0.01);
  const double g = 1.0 / la + 1.0 / lc;
  return 2.0 * (k / s0) * g * g * (1.0 + 3.0 * std::abs(cosphi - std::cos(phi0)));
}

}  // namespace vessel::runtime::kernels
