// Surface reconstruction from one spoke (paper section 2.2), basic and advanced mechanisms, and
// the crossing test of the advanced mechanism. Pure functions, no state. Units: mm, rad.
//
// The encoding is common/spoke_geometry.h's: a spoke joins hub atom B to surface node C, A is
// the atom before B and D the atom after it (mirrored through B when missing).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace vessel::runtime::kernels {

using Vec3 = Eigen::Vector3d;
constexpr double kSpokePi = 3.14159265358979323846;

/// Basic mechanism, paper eq. (2): C = x + R_{V,AB}(theta) AB r/|AB|, written in the axis frame
/// of the spoke: u = (A − B)/|A − B|, n the reference normal carried with u without spin
/// (spoke::transport), b = u x n, and the constant coefficients
///   coef = r (cos theta, sin theta cos az, sin theta sin az)
/// so that C = B + coef0 u + coef1 n + coef2 b (spoke::decode with the trigonometry hoisted).
inline Vec3 spoke_basic(const Vec3& hub, const Vec3& u, const Vec3& n, const Vec3& coef) {
  const Vec3 b = u.cross(n);
  return hub + coef[0] * u + coef[1] * n + coef[2] * b;
}

/// The smallest rotation taking unit a to unit b, as a unit quaternion: the same rotation as
/// spoke::transport (no spin about the axis; a fixed half-turn about a.unitOrthogonal() when b = −a).
inline Eigen::Quaterniond smallest_rotation(const Vec3& a, const Vec3& b) {
  const double c = a.dot(b);
  const Vec3 axis = a.cross(b);
  if (c < 0 && axis.squaredNorm() < 1e-24) {
    const Vec3 k = a.unitOrthogonal();
    return Eigen::Quaterniond(0.0, k[0], k[1], k[2]);
  }
  Eigen::Quaterniond q(1.0 + c, axis[0], axis[1], axis[2]);
  q.normalize();
  return q;
}

/// sin and cos on [−pi/2, pi/2] by Taylor polynomials of degree 15 and 16 (absolute error below
/// 1e-11 there), so that the advanced mechanism costs no libm call per spoke.
inline void sincos_half_pi(double x, double& s, double& c) {
  const double x2 = x * x;
  s = x * (1.0 + x2 * (-1.0 / 6 + x2 * (1.0 / 120 + x2 * (-1.0 / 5040 + x2 * (1.0 / 362880 +
          x2 * (-1.0 / 39916800 + x2 * (1.0 / 6227020800.0 + x2 * (-1.0 / 1307674368000.0))))))));
  c = 1.0 + x2 * (-0.5 + x2 * (1.0 / 24 + x2 * (-1.0 / 720 + x2 * (1.0 / 40320 + x2 * (-1.0 / 3628800 +
          x2 * (1.0 / 479001600.0 + x2 * (-1.0 / 87178291200.0 + x2 * (1.0 / 20922789888000.0))))))));
}

/// The angular room on the side phi of a spoke: the angle between the subsections BA and BD
/// measured through the half-plane of azimuth phi around the tangent. With theta_i the included
/// angle ABD and phi_b the azimuth of the inside of the bend,
///   room(phi) = pi − (pi − theta_i) cos(phi − phi_b)
/// which is theta_i on the inside of the bend, 2 pi − theta_i on the outside and pi on a
/// straight centerline. cos(phi − phi_b) = cos phi kn + sin phi kb, with (kn, kb) the unit bend
/// direction in the tangent frame (zero when straight), so no trigonometry is needed.
inline double angular_room(double cos_phi, double sin_phi, double kn, double kb, double bend) {
  return kSpokePi - bend * (cos_phi * kn + sin_phi * kb);
}

/// Advanced mechanism of paper section 2.2. The spoke turns about the tangent t of the
/// centerline at B (the bisector of the subsections, Fig. 4(C)) instead of about AB, and its
/// angle keeps the degree ratio lambda = theta0 / theta_i0: measured from the tangent's normal
/// plane its elevation is
///   beta = beta0 room(phi) / room0(phi)        (clamped to [−pi/2, pi/2])
/// which is exactly theta = lambda theta_i in the spoke's plane (theta = room/2 + beta).
///   C = B + r (cos beta (cos phi tn + sin phi tb) + sin beta t)
/// t, tn, tb: the current tangent frame (carried without spin from rest); phi, beta0, r and
/// inv_room0 = 1/room0(phi) are the spoke's rest values; (kn, kb, bend = pi − theta_i) as in
/// angular_room.
inline Vec3 spoke_advanced(const Vec3& hub, const Vec3& t, const Vec3& tn, const Vec3& tb, double r,
                           double cos_phi, double sin_phi, double beta0, double inv_room0, double kn,
                           double kb, double bend) {
  const double ratio = angular_room(cos_phi, sin_phi, kn, kb, bend) * inv_room0;
  const double beta = std::clamp(beta0 * ratio, -0.5 * kSpokePi, 0.5 * kSpokePi);
  double sb, cb;
  sincos_half_pi(beta, sb, cb);
  return hub + (r * cb) * (cos_phi * tn + sin_phi * tb) + (r * sb) * t;
}

/// The advanced mechanism's spoke from its rest elevation's exact cos/sin, for the common case of
/// a small change delta = beta − beta0 (|delta| < 0.1, error < 1e-13): rotates (cos beta0,
/// sin beta0) by delta with short Taylor polynomials instead of evaluating sin/cos of beta.
/// r_cos0 = r cos beta0, r_sin0 = r sin beta0; w = cos phi tn + sin phi tb.
inline Vec3 spoke_advanced_small_change(const Vec3& hub, const Vec3& t, const Vec3& w, double r_cos0,
                                        double r_sin0, double delta) {
  const double d2 = delta * delta;
  // Multiplications by reciprocal constants (a division would not be folded without -ffast-math).
  constexpr double i6 = 1.0 / 6, i20 = 1.0 / 20, i42 = 1.0 / 42, i12 = 1.0 / 12, i30 = 1.0 / 30;
  const double sd = delta * (1.0 - d2 * i6 * (1.0 - d2 * i20 * (1.0 - d2 * i42)));
  const double cd = 1.0 - 0.5 * d2 * (1.0 - d2 * i12 * (1.0 - d2 * i30));
  return hub + (r_cos0 * cd - r_sin0 * sd) * w + (r_sin0 * cd + r_cos0 * sd) * t;
}

/// The crossing test of the advanced mechanism ("neighbouring spokes intersect"). Spokes B1C1 and
/// B2C2 with different hubs cross when their segments, projected onto the plane through the
/// chord B1B2 that contains their mean direction, intersect properly (each segment's ends lie
/// strictly on both sides of the other's line). Spokes along the chord (no such plane) do not
/// cross.
inline bool spokes_cross(const Vec3& b1, const Vec3& c1, const Vec3& b2, const Vec3& c2) {
  const Vec3 chord = b2 - b1;
  // Proper crossing puts each end beyond the crossing point, so the ends' order along the chord
  // is reversed: a cheap necessary condition that rejects almost every pair.
  if ((c2 - c1).dot(chord) >= 0) return false;
  const Vec3 s1 = c1 - b1, s2 = c2 - b2;
  const Vec3 normal = chord.cross(s1 + s2);
  if (!(normal.squaredNorm() > 1e-24 * chord.squaredNorm() * (s1 + s2).squaredNorm())) return false;
  // Orientation of R against the line P->P+s, in the plane of `normal`.
  const auto side = [&normal](const Vec3& p, const Vec3& s, const Vec3& r) {
    return s.cross(r - p).dot(normal);
  };
  const double o1 = side(b1, s1, b2), o2 = side(b1, s1, c2);
  if (!(o1 * o2 < 0)) return false;
  const double o3 = side(b2, s2, b1), o4 = side(b2, s2, c1);
  return o3 * o4 < 0;
}

}  // namespace vessel::runtime::kernels
