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

/// A unit quaternion as four plain doubles (x, y, z, w), for the per-step frame updates: the
/// same algebra as Eigen::Quaterniond without its temporaries, so that the compiler keeps the
/// chains in registers (the Eigen form of update_spoke_axes / update_atom_frames was ~420 and
/// ~230 instructions per axis / atom).
struct Quat4 {
  double x, y, z, w;
};

// quat_mul, quat_rotate and quat_matrix are templates on the quaternion (Quat4, or one of four
// lanes per component: surface_reconstruction.cpp's axes four at a time) and its scalar, so that
// both forms run the same expressions, hence the same bits. Always inlined: the lane form passes
// 32-byte vectors, whose by-value ABI differs between the AVX2 and default clones.

/// Hamilton product a b (apply b, then a): Eigen's a * b.
template <class Quat>
[[gnu::always_inline]] inline Quat quat_mul(const Quat& a, const Quat& b) {
  return {a.w * b.x + b.w * a.x + (a.y * b.z - a.z * b.y), a.w * b.y + b.w * a.y + (a.z * b.x - a.x * b.z),
          a.w * b.z + b.w * a.z + (a.x * b.y - a.y * b.x), a.w * b.w - (a.x * b.x + a.y * b.y + a.z * b.z)};
}

/// q v q⁻¹ for a unit q: v + w c + q.vec x c with c = 2 q.vec x v (Eigen's q * v).
template <class Quat, class Scalar>
[[gnu::always_inline]] inline void quat_rotate(const Quat& q, const Scalar* v, Scalar* out) {
  const Scalar cx = 2.0 * (q.y * v[2] - q.z * v[1]), cy = 2.0 * (q.z * v[0] - q.x * v[2]),
               cz = 2.0 * (q.x * v[1] - q.y * v[0]);
  out[0] = v[0] + q.w * cx + (q.y * cz - q.z * cy);
  out[1] = v[1] + q.w * cy + (q.z * cx - q.x * cz);
  out[2] = v[2] + q.w * cz + (q.x * cy - q.y * cx);
}

/// The rotation matrix of a unit q, row-major (Eigen's toRotationMatrix, the same expressions).
template <class Quat, class Scalar>
[[gnu::always_inline]] inline void quat_matrix(const Quat& q, Scalar* r) {
  const Scalar tx = 2.0 * q.x, ty = 2.0 * q.y, tz = 2.0 * q.z;
  const Scalar twx = tx * q.w, twy = ty * q.w, twz = tz * q.w;
  const Scalar txx = tx * q.x, txy = ty * q.x, txz = tz * q.x;
  const Scalar tyy = ty * q.y, tyz = tz * q.y, tzz = tz * q.z;
  r[0] = 1.0 - (tyy + tzz), r[1] = txy - twz, r[2] = txz + twy;
  r[3] = txy + twz, r[4] = 1.0 - (txx + tzz), r[5] = tyz - twx;
  r[6] = txz - twy, r[7] = tyz + twx, r[8] = 1.0 - (txx + tyy);
}

/// q scaled back to unit length when it is unit up to round-off (a product of unit
/// quaternions): one Newton step for 1/|q|, (3 − |q|²)/2, which leaves |q| − 1 at O((|q|² − 1)²),
/// i.e. at the round-off of the product itself, without a square root or a division.
inline Quat4 quat_renormalized(const Quat4& q) {
  const double s = 1.5 - 0.5 * (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w);
  return {q.x * s, q.y * s, q.z * s, q.w * s};
}

/// smallest_rotation (below) for unit a and b as plain doubles: (1 + a·b, a x b) normalised,
/// the fixed half-turn about a.unitOrthogonal() when b = −a.
inline Quat4 smallest_rotation_q(const double* a, const double* b) {
  const double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const double ax = a[1] * b[2] - a[2] * b[1], ay = a[2] * b[0] - a[0] * b[2], az = a[0] * b[1] - a[1] * b[0];
  const double s2 = ax * ax + ay * ay + az * az;
  if (c < 0 && s2 < 1e-24) {
    const Vec3 k = Vec3(a[0], a[1], a[2]).unitOrthogonal();
    return {k[0], k[1], k[2], 0.0};
  }
  const double w = 1.0 + c;
  const double inv = 1.0 / std::sqrt(w * w + s2);
  return {ax * inv, ay * inv, az * inv, w * inv};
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

/// Taylor coefficients of sin δ and cos δ for the small-change form below (sin to δ⁷, cos to δ⁶:
/// error below 3e-15 and 2.5e-13 for |δ| < 0.1), for Horner's form.
constexpr double kSmallSin3 = -1.0 / 6, kSmallSin5 = 1.0 / 120, kSmallSin7 = -1.0 / 5040;
constexpr double kSmallCos2 = -1.0 / 2, kSmallCos4 = 1.0 / 24, kSmallCos6 = -1.0 / 720;

/// sin δ and cos δ for |δ| < 0.1 by those polynomials: sd = δ + δ³(s3 + δ²(s5 + δ² s7)),
/// cd = 1 + δ²(c2 + δ²(c4 + δ² c6)) (7 multiplications; the reconstruction's spoke runs do the
/// same operations, surface_reconstruction.cpp). For |δ| < 1e-8 they are exactly (δ, 1).
inline void sincos_small(double delta, double& sd, double& cd) {
  const double d2 = delta * delta;
  sd = delta + (delta * d2) * (kSmallSin3 + d2 * (kSmallSin5 + d2 * kSmallSin7));
  cd = 1.0 + d2 * (kSmallCos2 + d2 * (kSmallCos4 + d2 * kSmallCos6));
}

/// The advanced mechanism's spoke from its rest elevation's exact cos/sin, for the common case of
/// a small change delta = beta − beta0 (|delta| < 0.1, error < 1e-13 r): rotates (cos beta0,
/// sin beta0) by delta with sincos_small instead of evaluating sin/cos of beta.
/// r_cos0 = r cos beta0, r_sin0 = r sin beta0; w = cos phi tn + sin phi tb.
inline Vec3 spoke_advanced_small_change(const Vec3& hub, const Vec3& t, const Vec3& w, double r_cos0,
                                        double r_sin0, double delta) {
  double sd, cd;
  sincos_small(delta, sd, cd);
  return hub + (r_cos0 * cd - r_sin0 * sd) * w + (r_sin0 * cd + r_cos0 * sd) * t;
}

/// The change of a spoke's elevation, delta = beta − beta0 of spoke_advanced before its clamp,
/// from the change (dkn, dkb) = bend (kn, kb) − bend0 (kn0, kb0) of the bend vector since rest:
/// angular_room(φ) − room0(φ) = −(cos φ dkn + sin φ dkb) exactly, so
///   delta = beta0 (room/room0 − 1) = −(beta0 inv_room0) (cos φ dkn + sin φ dkb)
/// without the cancellation of room/room0 − 1.
inline double spoke_elevation_change(double beta0, double inv_room0, double cos_phi, double sin_phi, double dkn,
                                     double dkb) {
  return -(beta0 * inv_room0) * (cos_phi * dkn + sin_phi * dkb);
}

/// atan x for 0 <= x <= 0.66 by the rational form of Cephes' atan.c (S. L. Moshier):
/// x + x³ P(x²)/Q(x²), within 1 ulp of std::atan there (test). T is double or a vector of
/// doubles (GCC/Clang vector extension): the reconstruction evaluates it four axes at a time for
/// the bend angle 2 atan(|u + v| / |v − u|). (Result through a reference: see -Wpsabi.)
template <typename T>
inline void atan_rational(const T& x, T& out) {
  constexpr double p0 = -8.750608600031904122785e-1, p1 = -1.615753718733365076637e1,
                   p2 = -7.500855792314704667340e1, p3 = -1.228866684490136173410e2,
                   p4 = -6.485021904942025371773e1;
  constexpr double q0 = 2.485846490142306297962e1, q1 = 1.650270098316988542046e2,
                   q2 = 4.328810604912902668951e2, q3 = 4.853903996359136964868e2,
                   q4 = 1.945506571482613964425e2;
  const T z = x * x;
  const T p = (((p0 * z + p1) * z + p2) * z + p3) * z + p4;
  const T q = ((((z + q0) * z + q1) * z + q2) * z + q3) * z + q4;
  out = x + x * z * p / q;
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
