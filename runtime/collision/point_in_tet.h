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
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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
#if defined(__SSE2__)
  // x and y in one lane pair, z alone: the same comparisons (min and max are exact).
  const __m128d a_xy = _mm_loadu_pd(a), b_xy = _mm_loadu_pd(b), c_xy = _mm_loadu_pd(c), d_xy = _mm_loadu_pd(d);
  const __m128d a_z = _mm_load_sd(a + 2), b_z = _mm_load_sd(b + 2), c_z = _mm_load_sd(c + 2), d_z = _mm_load_sd(d + 2);
  const __m128d p_xy = _mm_loadu_pd(p), p_z = _mm_load_sd(p + 2);
  const __m128d lo_xy = _mm_min_pd(_mm_min_pd(a_xy, b_xy), _mm_min_pd(c_xy, d_xy));
  const __m128d hi_xy = _mm_max_pd(_mm_max_pd(a_xy, b_xy), _mm_max_pd(c_xy, d_xy));
  const __m128d lo_z = _mm_min_sd(_mm_min_sd(a_z, b_z), _mm_min_sd(c_z, d_z));
  const __m128d hi_z = _mm_max_sd(_mm_max_sd(a_z, b_z), _mm_max_sd(c_z, d_z));
  const __m128d out_xy = _mm_or_pd(_mm_cmplt_pd(p_xy, lo_xy), _mm_cmpgt_pd(p_xy, hi_xy));
  const __m128d out_z = _mm_or_pd(_mm_cmplt_sd(p_z, lo_z), _mm_cmpgt_sd(p_z, hi_z));
  return ((_mm_movemask_pd(out_xy) & 3) | (_mm_movemask_pd(out_z) & 1)) == 0;
#else
  for (int k = 0; k < 3; ++k) {
    const double ab_lo = a[k] < b[k] ? a[k] : b[k], ab_hi = a[k] < b[k] ? b[k] : a[k];
    const double cd_lo = c[k] < d[k] ? c[k] : d[k], cd_hi = c[k] < d[k] ? d[k] : c[k];
    const double lo = ab_lo < cd_lo ? ab_lo : cd_lo, hi = ab_hi < cd_hi ? cd_hi : ab_hi;
    if (p[k] < lo || p[k] > hi) return false;
  }
  return true;
#endif
}

// The orientation part of point_in_closed_tet (no bounding-box rejection).
// Barycentric volume i: the tet with node i replaced by p. The closed tet (of orientation o,
// nonzero) contains p iff none of them has the sign -o. The four volumes sum exactly to the
// tet's (for every p), so that is the same as: no two of their exact signs are opposite, and
// not all four are zero (then o, the sign of the sum, is the sign they share; o == 0, a flat
// tet, forces opposite signs or four zeros). This needs no fifth orientation test for o, and
// stops at the first sign opposite to an earlier one.
inline bool point_in_closed_tet_exact_sequential(const double* p, const double* a, const double* b,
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

// point_in_closed_tet_exact_sequential's answer with shared work: the four barycentric volumes
// as determinants of the nodes' differences from p (A = a - p, ..., D = d - p; 12 subtractions
// instead of 36), two at a time in SSE2 lanes:
//   orient(a, b, c, p) = -det[A; B; C],  orient(a, b, p, d) = det[A; B; D],
//   orient(a, p, c, d) = -det[A; C; D],  orient(p, b, c, d) = det[B; C; D]
// (the permutation of each argument list that puts p last, and orient(u, v, w, p) =
// -det[u - p; v - p; w - p]). Each determinant is orient3d_sign's expression X . (Y x Z) on
// rounded differences from a common fourth point (Shewchuk's orient3d form), with its error
// bound A, so a sign the filter gives is the exact sign; where the filter cannot decide,
// orient3d_exact_sign on the original arguments gives it. So every sign is exact and the answer
// is the sequential one, bit for bit (the test compares them, and 128-bit integer arithmetic, on
// points on, next to and away from faces, edges and nodes). The first pair of volumes rejects
// most candidates (opposite signs) before the second is computed.
inline bool point_in_closed_tet_exact(const double* p, const double* a, const double* b,
                                      const double* c, const double* d) {
#if defined(__SSE2__)
  constexpr double kEps = 1.1102230246251565e-16;  // 2^-53
  constexpr double kErrBoundA = (7.0 + 56.0 * kEps) * kEps;
  const __m128d abs_mask = _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL));
  const __m128d err = _mm_set1_pd(kErrBoundA);
  // Two determinants X . (Y x Z), one per lane; returns the filter's signs: bit 0 / 1 set in
  // `positive` (`negative`) when lane 0 / 1 is certainly positive (negative).
  auto two_dets = [&](__m128d xx, __m128d xy, __m128d xz, __m128d yx, __m128d yy, __m128d yz, __m128d zx,
                      __m128d zy, __m128d zz, int& positive, int& negative) {
    const __m128d m0 = _mm_mul_pd(yy, zz), m1 = _mm_mul_pd(yz, zy);
    const __m128d m2 = _mm_mul_pd(yz, zx), m3 = _mm_mul_pd(yx, zz);
    const __m128d m4 = _mm_mul_pd(yx, zy), m5 = _mm_mul_pd(yy, zx);
    const __m128d det = _mm_add_pd(_mm_add_pd(_mm_mul_pd(xx, _mm_sub_pd(m0, m1)), _mm_mul_pd(xy, _mm_sub_pd(m2, m3))),
                                   _mm_mul_pd(xz, _mm_sub_pd(m4, m5)));
    const __m128d permanent = _mm_add_pd(
        _mm_add_pd(_mm_mul_pd(_mm_and_pd(xx, abs_mask), _mm_add_pd(_mm_and_pd(m0, abs_mask), _mm_and_pd(m1, abs_mask))),
                   _mm_mul_pd(_mm_and_pd(xy, abs_mask), _mm_add_pd(_mm_and_pd(m2, abs_mask), _mm_and_pd(m3, abs_mask)))),
        _mm_mul_pd(_mm_and_pd(xz, abs_mask), _mm_add_pd(_mm_and_pd(m4, abs_mask), _mm_and_pd(m5, abs_mask))));
    const __m128d bound = _mm_mul_pd(err, permanent);
    positive = _mm_movemask_pd(_mm_cmpgt_pd(det, bound));
    negative = _mm_movemask_pd(_mm_cmpgt_pd(_mm_sub_pd(_mm_setzero_pd(), det), bound));
  };
  // A lane the filter left undecided gets orient3d_exact_sign(u, v, w, x) in bit `lane`.
  auto settle = [](int& positive, int& negative, int lane, const double* u, const double* v, const double* w,
                   const double* x) {
    if (((positive | negative) >> lane) & 1) return;
    const int s = orient3d_exact_sign(u, v, w, x);
    positive |= (s > 0) << lane;
    negative |= (s < 0) << lane;
  };
  const __m128d px = _mm_set1_pd(p[0]), py = _mm_set1_pd(p[1]), pz = _mm_set1_pd(p[2]);
  // Lanes (c, d) and (a, b) of each coordinate minus p: (C, D) and (A, B).
  const __m128d cdx = _mm_sub_pd(_mm_set_pd(d[0], c[0]), px), cdy = _mm_sub_pd(_mm_set_pd(d[1], c[1]), py),
                cdz = _mm_sub_pd(_mm_set_pd(d[2], c[2]), pz);
  const __m128d abx = _mm_sub_pd(_mm_set_pd(b[0], a[0]), px), aby = _mm_sub_pd(_mm_set_pd(b[1], a[1]), py),
                abz = _mm_sub_pd(_mm_set_pd(b[2], a[2]), pz);
  // Pair 1: X = A, Y = B, Z = (C, D): det[A; B; C] = -orient(a, b, c, p), det[A; B; D] = orient(a, b, p, d).
  int pos1, neg1;
  two_dets(_mm_unpacklo_pd(abx, abx), _mm_unpacklo_pd(aby, aby), _mm_unpacklo_pd(abz, abz), _mm_unpackhi_pd(abx, abx),
           _mm_unpackhi_pd(aby, aby), _mm_unpackhi_pd(abz, abz), cdx, cdy, cdz, pos1, neg1);
  // Signs of the orientations: bit 0 orient(a, b, c, p) (negated lane 0), bit 1 orient(a, b, p, d).
  int positive = (neg1 & 1) | (pos1 & 2), negative = (pos1 & 1) | (neg1 & 2);
  if ((positive | negative) != 3) {  // undecided: the exact sign
    settle(positive, negative, 0, a, b, c, p);
    settle(positive, negative, 1, a, b, p, d);
  }
  if (positive && negative) return false;
  // Pair 2: X = (A, B), Y = C, Z = D: det[A; C; D] = -orient(a, p, c, d), det[B; C; D] = orient(p, b, c, d).
  int pos2, neg2;
  two_dets(abx, aby, abz, _mm_unpacklo_pd(cdx, cdx), _mm_unpacklo_pd(cdy, cdy), _mm_unpacklo_pd(cdz, cdz),
           _mm_unpackhi_pd(cdx, cdx), _mm_unpackhi_pd(cdy, cdy), _mm_unpackhi_pd(cdz, cdz), pos2, neg2);
  int positive2 = (neg2 & 1) | (pos2 & 2), negative2 = (pos2 & 1) | (neg2 & 2);
  if ((positive2 | negative2) != 3) {
    settle(positive2, negative2, 0, a, p, c, d);
    settle(positive2, negative2, 1, p, b, c, d);
  }
  const bool any_positive = (positive | positive2) != 0, any_negative = (negative | negative2) != 0;
  return any_positive != any_negative;  // no two opposite signs, and not all zero
#else
  return point_in_closed_tet_exact_sequential(p, a, b, c, d);
#endif
}

// Is point p inside the closed tetrahedron (a, b, c, d)? Exact (see the policy above).
// Each argument points at 3 doubles, mm.
inline bool point_in_closed_tet(const double* p, const double* a, const double* b,
                                const double* c, const double* d) {
  return point_in_box_of_tet(p, a, b, c, d) && point_in_closed_tet_exact(p, a, b, c, d);
}

}  // namespace vessel::collision
