// Spoke encoding of paper section 2.2, shared by prep (encode at rest) and the runtime
// (decode from the moving centerline), so that the rest surface is rebuilt exactly.
//
// A spoke joins medial atom B to surface node C. A is the atom before B on the spoke's branch
// and D the atom after it (a missing one is mirrored through B). The spoke is stored as
//   r       = |BC|
//   theta   = angle ABC, between the segment BA and the spoke BC (paper: "the angle between AB
//             and BC")
//   azimuth = angle of BC around the axis BA, measured from the reference normal n, towards
//             b = u x n, where u = (A - B)/|A - B|
//   lambda  = theta / theta_i, theta_i = angle ABD, the included angle of the centerline's
//             subsections at B (pi on a straight centerline)
// The basic reconstruction, eq. (2): C = B + r (cos(theta) u + sin(theta) (cos(az) n + sin(az) b)).
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace vessel::spoke {

using Vec3 = Eigen::Vector3d;

// Mirrors a missing neighbour through B: the atom before the first atom of a branch, or after
// the last one.
inline Vec3 mirrored_neighbour(const Vec3& b, const Vec3& other) { return 2.0 * b - other; }

// The reference normal around axis u: the atom frame's normal made orthogonal to u. Falls back
// to the binormal when the normal is (nearly) parallel to u, e.g. at a junction atom whose frame
// follows another branch.
inline Vec3 reference_normal(const Vec3& u, const Vec3& atom_normal, const Vec3& atom_binormal) {
  Vec3 n = atom_normal - atom_normal.dot(u) * u;
  if (n.norm() < 1e-6) n = atom_binormal - atom_binormal.dot(u) * u;
  if (n.norm() < 1e-6) n = u.unitOrthogonal();
  return n.normalized();
}

// The angle between two non-zero vectors, robust near 0 and pi (atan2 form).
inline double angle_between(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

struct Coords {
  double r = 0, theta = 0, azimuth = 0;
};

// Encodes surface node c around hub b with axis towards a and reference normal n (unit, normal
// to (a - b)).
inline Coords encode(const Vec3& a, const Vec3& b, const Vec3& n, const Vec3& c) {
  const Vec3 u = (a - b).normalized();
  const Vec3 bn = u.cross(n);
  const Vec3 w = c - b;
  Coords out;
  out.r = w.norm();
  out.theta = angle_between(u, w);
  out.azimuth = std::atan2(w.dot(bn), w.dot(n));
  return out;
}

// Paper eq. (2): rebuilds the surface node from hub b, axis towards a, reference normal n.
inline Vec3 decode(const Vec3& a, const Vec3& b, const Vec3& n, double r, double theta,
                   double azimuth) {
  const Vec3 u = (a - b).normalized();
  const Vec3 bn = u.cross(n);
  return b + r * (std::cos(theta) * u +
                  std::sin(theta) * (std::cos(azimuth) * n + std::sin(azimuth) * bn));
}

// Applies the smallest rotation taking unit u0 to unit u1 to v (no spin about the axis, as the
// paper's centerline "translates and rotates but does not spin").
inline Vec3 transport(const Vec3& u0, const Vec3& u1, const Vec3& v) {
  const Vec3 axis = u0.cross(u1);
  const double s = axis.norm();
  const double c = u0.dot(u1);
  if (s < 1e-12) {
    if (c > 0) return v;
    // Half turn: any axis orthogonal to u0 would do; pick a fixed one for determinism.
    const Vec3 k = u0.unitOrthogonal();
    return 2.0 * k.dot(v) * k - v;
  }
  const Vec3 k = axis / s;
  // Rodrigues' formula.
  return v * c + k.cross(v) * s + k * k.dot(v) * (1.0 - c);
}

}  // namespace vessel::spoke
