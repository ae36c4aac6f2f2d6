// Narrow phase of the vertex-in-tetrahedron collision test (Teschner et al. 2003; paper
// section 3.1): is a point inside a closed tetrahedron? Every detection method (adaptive hash,
// uniform hash, brute force, the FCL broad-phase reference) calls exactly this function, so their
// contact sets can be compared as sets, exactly.
//
// Policy on faces, edges and vertices: tetrahedra are CLOSED. A point exactly on a face, an
// edge or a vertex of a tetrahedron is inside it. "Exactly" is decided by an exact orientation
// predicate (a floating-point filter with Shewchuk's error bound, then an exact expansion
// arithmetic fallback), so the answer never depends on rounding, on the order of the vertices
// within a face, or on which method asked. Consequences: a point on a face shared by two tets is
// inside both; a point touching the other object's surface counts as a contact (zero depth).
// A degenerate tetrahedron (its four nodes exactly coplanar) contains nothing. An inverted
// tetrahedron (negative orientation, e.g. after a large deformation) is handled like a positive
// one: insideness is "all four barycentric volumes have the tet's sign, or are zero".
//
// Exact for all finite inputs, barring underflow of products below about 1e-290 mm^3 and
// overflow above 1e300; callers skip non-finite positions before calling (see detect()).
// Requires IEEE double arithmetic without -ffast-math (the error-free transformations below
// rely on it).
#pragma once

#include <cmath>

namespace vessel::collision {

// Exact sign of det[b-a; c-a; d-a] with the expansion-arithmetic fallback only: -1, 0 or +1.
// Used by orient3d_sign when the filter cannot decide. Pure, no allocation (fixed stack arrays).
int orient3d_exact_sign(const double* a, const double* b, const double* c, const double* d);

// Sign of the orientation of (a, b, c, d): +1 when (b-a)·((c-a)×(d-a)) > 0 (the positive
// orientation of common/types.h TetMesh), -1 when negative, 0 when exactly coplanar.
// Each argument points at 3 doubles (x, y, z in mm).
inline int orient3d_sign(const double* a, const double* b, const double* c, const double* d) {
  const double bax = b[0] - a[0], bay = b[1] - a[1], baz = b[2] - a[2];
  const double cax = c[0] - a[0], cay = c[1] - a[1], caz = c[2] - a[2];
  const double dax = d[0] - a[0], day = d[1] - a[1], daz = d[2] - a[2];
  const double m0 = cay * daz, m1 = caz * day;
  const double m2 = caz * dax, m3 = cax * daz;
  const double m4 = cax * day, m5 = cay * dax;
  const double det = bax * (m0 - m1) + bay * (m2 - m3) + baz * (m4 - m5);
  // Shewchuk (1997), orient3d error bound A: (7 + 56 eps) eps times the permanent, eps = 2^-53.
  const double permanent = std::fabs(bax) * (std::fabs(m0) + std::fabs(m1)) +
                           std::fabs(bay) * (std::fabs(m2) + std::fabs(m3)) +
                           std::fabs(baz) * (std::fabs(m4) + std::fabs(m5));
  constexpr double kEps = 1.1102230246251565e-16;  // 2^-53
  constexpr double kErrBoundA = (7.0 + 56.0 * kEps) * kEps;
  const double bound = kErrBoundA * permanent;
  if (det > bound) return 1;
  if (-det > bound) return -1;
  return orient3d_exact_sign(a, b, c, d);
}

// Is p inside the bounding box of the tet (a, b, c, d)? Exact: min and max of coordinates are
// exact in floating point, and a point outside the box is outside the closed tet.
// (Plain comparisons instead of std::fmin/fmax: inputs are finite, and this compiles to
// min/max instructions without a library call.)
inline bool point_in_box_of_tet(const double* p, const double* a, const double* b,
                                const double* c, const double* d) {
  for (int k = 0; k < 3; ++k) {
    const double ab_lo = a[k] < b[k] ? a[k] : b[k], ab_hi = a[k] < b[k] ? b[k] : a[k];
    const double cd_lo = c[k] < d[k] ? c[k] : d[k], cd_hi = c[k] < d[k] ? d[k] : c[k];
    const double lo = ab_lo < cd_lo ? ab_lo : cd_lo, hi = ab_hi < cd_hi ? cd_hi : ab_hi;
    if (p[k] < lo || p[k] > hi) return false;
  }
  return true;
}

// The orientation part of point_in_closed_tet (no bounding-box rejection).
// Barycentric volume i: the tet with node i replaced by p. The closed tet (of orientation o,
// nonzero) contains p iff none of them has the sign -o. The four volumes sum exactly to the
// tet's (for every p), so that is the same as: no two of their exact signs are opposite, and
// not all four are zero (then o, the sign of the sum, is the sign they share; o == 0, a flat
// tet, forces opposite signs or four zeros). This needs no fifth orientation test for o, and
// stops at the first sign opposite to an earlier one.
inline bool point_in_closed_tet_exact(const double* p, const double* a, const double* b,
                                      const double* c, const double* d) {
  int sign = orient3d_sign(a, b, c, p);
  const int s1 = orient3d_sign(a, b, p, d);
  if (sign * s1 < 0) return false;
  sign = sign != 0 ? sign : s1;
  const int s2 = orient3d_sign(a, p, c, d);
  if (sign * s2 < 0) return false;
  sign = sign != 0 ? sign : s2;
  const int s3 = orient3d_sign(p, b, c, d);
  if (sign * s3 < 0) return false;
  return (sign != 0 ? sign : s3) != 0;
}

// Is point p inside the closed tetrahedron (a, b, c, d)? Exact (see the policy above).
// Each argument points at 3 doubles, mm.
inline bool point_in_closed_tet(const double* p, const double* a, const double* b,
                                const double* c, const double* d) {
  return point_in_box_of_tet(p, a, b, c, d) && point_in_closed_tet_exact(p, a, b, c, d);
}

}  // namespace vessel::collision
