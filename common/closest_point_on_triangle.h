// Closest point to p on triangle (a, b, c), as barycentric weights (w0 a + w1 b + w2 c): Ericson,
// Real-Time Collision Detection, 5.1.5. Shared by prep's exact distance field and the runtime's
// contact response. A degenerate triangle (no face region) gives the vertex a. Pure, no allocation.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace vessel {

inline Eigen::Vector3d closest_point_weights_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                                         const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return {1, 0, 0};  // vertex region a
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return {0, 1, 0};  // vertex region b
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {  // edge region ab
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return {0, 0, 1};  // vertex region c
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {  // edge region ac
    const double v = d2 / (d2 - d6);
    return {1 - v, 0, v};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {  // edge region bc
    const double v = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - v, v};
  }
  const double denom = va + vb + vc;  // face region
  if (!(std::abs(denom) > 0.0)) return {1, 0, 0};  // degenerate triangle
  const double v = vb / denom, w = vc / denom;
  return {1 - v - w, v, w};
}

}  // namespace vessel
