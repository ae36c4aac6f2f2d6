// Tests of runtime/collision/point_in_tet.{h,cpp}: the orientation sign is exact (checked
// against 128-bit integer arithmetic on dyadic coordinates, where the filter must give up and
// the expansion arithmetic decide), and the closed-tet policy on faces, edges and nodes.
#include <gtest/gtest.h>

#include <cstdint>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "runtime/collision/point_in_tet.h"

namespace vessel::collision {
namespace {

__extension__ typedef __int128 i128;  // GCC extension: exact reference arithmetic

// Exact sign of det[b-a; c-a; d-a] for integer coordinates below 2^40 in magnitude.
int reference_sign(const int64_t* a, const int64_t* b, const int64_t* c, const int64_t* d) {
  i128 u[3], v[3], w[3];
  for (int k = 0; k < 3; ++k) {
    u[k] = b[k] - a[k];
    v[k] = c[k] - a[k];
    w[k] = d[k] - a[k];
  }
  const i128 det = u[0] * (v[1] * w[2] - v[2] * w[1]) + u[1] * (v[2] * w[0] - v[0] * w[2]) +
                   u[2] * (v[0] * w[1] - v[1] * w[0]);
  return (det > 0) - (det < 0);
}

struct Dyadic {
  int64_t n[4][3];   // integer coordinates of a, b, c, d
  double x[4][3];    // the same points as doubles: n * 2^-exponent + offset (exactly)
};

// Points n * 2^-e with |n| < 2^40, so both the doubles and the 128-bit reference are exact.
void to_doubles(Dyadic& q, int exponent) {
  for (int i = 0; i < 4; ++i)
    for (int k = 0; k < 3; ++k) q.x[i][k] = std::ldexp(static_cast<double>(q.n[i][k]), -exponent);
}

TEST(PointInTet, OrientationIsExactOnNearlyCoplanarPoints) {
  std::mt19937_64 rng(42);
  std::uniform_int_distribution<int64_t> big(-(int64_t(1) << 34), int64_t(1) << 34);
  std::uniform_int_distribution<int64_t> small(-3, 3);
  std::uniform_int_distribution<int> expo(0, 60);
  int exact_zero = 0, nonzero = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    Dyadic q;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) q.n[i][k] = 4 * big(rng);  // multiples of 4: (b - a) / 4 exact
    // d = a + s (b - a) + t (c - a) + a tiny perturbation, with s, t small integers over 2^j
    // chosen so that everything stays integral: d lies on or next to the plane of a, b, c.
    const int64_t s = small(rng), t = small(rng);
    for (int k = 0; k < 3; ++k)
      q.n[3][k] = q.n[0][k] + s * (q.n[1][k] - q.n[0][k]) / 4 + t * (q.n[2][k] - q.n[0][k]) / 4 +
                  (trial % 3 == 0 ? small(rng) : 0);
    to_doubles(q, expo(rng));
    const int expected = reference_sign(q.n[0], q.n[1], q.n[2], q.n[3]);
    ASSERT_EQ(orient3d_sign(q.x[0], q.x[1], q.x[2], q.x[3]), expected) << "trial " << trial;
    ASSERT_EQ(orient3d_exact_sign(q.x[0], q.x[1], q.x[2], q.x[3]), expected) << "trial " << trial;
    // Even permutations keep the sign, odd ones flip it.
    ASSERT_EQ(orient3d_sign(q.x[1], q.x[2], q.x[0], q.x[3]), expected);
    ASSERT_EQ(orient3d_sign(q.x[1], q.x[0], q.x[2], q.x[3]), -expected);
    (expected == 0 ? exact_zero : nonzero)++;
  }
  // Both outcomes were exercised heavily.
  EXPECT_GT(exact_zero, 10000);
  EXPECT_GT(nonzero, 10000);
}

TEST(PointInTet, OrientationOfGeneralPoints) {
  std::mt19937_64 rng(3);
  std::uniform_int_distribution<int64_t> coord(-(int64_t(1) << 39), int64_t(1) << 39);
  for (int trial = 0; trial < 100000; ++trial) {
    Dyadic q;
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < 3; ++k) q.n[i][k] = coord(rng);
    to_doubles(q, 30);
    ASSERT_EQ(orient3d_sign(q.x[0], q.x[1], q.x[2], q.x[3]),
              reference_sign(q.n[0], q.n[1], q.n[2], q.n[3]));
  }
}

// Closed tets: faces, edges and nodes are inside; a point one representable step outside a
// face is outside. Holds for the tet in both orientations; a flat tet contains nothing.
TEST(PointInTet, ClosedTetPolicy) {
  const double a[3] = {0, 0, 0}, b[3] = {4, 0, 0}, c[3] = {0, 4, 0}, d[3] = {0, 0, 4};
  auto inside = [&](const double* p) {
    const bool positive = point_in_closed_tet(p, a, b, c, d);
    const bool negative = point_in_closed_tet(p, a, c, b, d);  // inverted tet
    EXPECT_EQ(positive, negative);
    return positive;
  };
  const double nodes[4][3] = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {0, 0, 4}};
  for (const auto& n : nodes) EXPECT_TRUE(inside(n));
  const double edge_mid[3] = {2, 2, 0}, edge_point[3] = {0, 1.25, 2.75};
  EXPECT_TRUE(inside(edge_mid));
  EXPECT_TRUE(inside(edge_point));
  const double face_slanted[3] = {1, 1, 2}, face_axis[3] = {1, 1, 0}, interior[3] = {1, 1, 1};
  EXPECT_TRUE(inside(face_slanted));  // on x + y + z = 4
  EXPECT_TRUE(inside(face_axis));
  EXPECT_TRUE(inside(interior));
  const double beyond_slanted[3] = {1, 1, std::nextafter(2.0, 3.0)};
  const double below_axis[3] = {1, 1, -std::numeric_limits<double>::denorm_min()};
  const double far[3] = {5, 5, 5};
  EXPECT_FALSE(inside(beyond_slanted));
  EXPECT_FALSE(inside(below_axis));
  EXPECT_FALSE(inside(far));
  // A slanted face with non-dyadic coefficients: points built as exact affine combinations
  // are decided by the exact predicate, whatever the rounding of the filter.
  const double e[3] = {0.1, 0.2, 0.3}, f[3] = {1.7, 0.3, 0.1}, g[3] = {0.4, 1.9, 0.2}, h[3] = {0.5, 0.6, 2.1};
  const double on_edge[3] = {0.5 * (e[0] + f[0]), 0.5 * (e[1] + f[1]), 0.5 * (e[2] + f[2])};
  // (e + f) / 2 may round; whatever it is, all methods see the same answer, and the answer
  // agrees with the sign tests themselves:
  const int o = orient3d_sign(e, f, g, h);
  const bool expected = orient3d_sign(e, f, g, on_edge) != -o && orient3d_sign(e, f, on_edge, h) != -o &&
                        orient3d_sign(e, on_edge, g, h) != -o && orient3d_sign(on_edge, f, g, h) != -o;
  EXPECT_EQ(point_in_closed_tet(on_edge, e, f, g, h), expected);
  // A flat tet (all nodes in z = 0) contains nothing, not even its own nodes.
  const double flat_d[3] = {1, 1, 0};
  EXPECT_FALSE(point_in_closed_tet(a, a, b, c, flat_d));
  EXPECT_FALSE(point_in_closed_tet(face_axis, a, b, c, flat_d));
}

// point_in_closed_tet_exact (the four volumes from differences to p, shared cross products)
// answers exactly as the sequential four orientation tests and as 128-bit integer arithmetic:
// on dyadic points on and next to faces, edges and nodes (where the filter gives up), on flat
// and inverted tets, and on general points.
TEST(PointInTet, SharedDifferenceTestMatchesTheSequentialOne) {
  std::mt19937_64 rng(17);
  std::uniform_int_distribution<int64_t> big(-(int64_t(1) << 30), int64_t(1) << 30);
  std::uniform_int_distribution<int64_t> weight(-1, 9), jitter(-1, 1);
  std::uniform_int_distribution<int> expo(0, 60), kind(0, 5);
  int inside = 0, outside = 0, on_boundary = 0;
  for (int trial = 0; trial < 300000; ++trial) {
    Dyadic q;  // the tet a, b, c, d
    for (int i = 0; i < 4; ++i)
      for (int k = 0; k < 3; ++k) q.n[i][k] = 8 * big(rng);
    const int shape = kind(rng);
    if (shape == 0)  // flat: d in the plane of a, b, c
      for (int k = 0; k < 3; ++k) q.n[3][k] = q.n[0][k] + (q.n[1][k] - q.n[0][k]) / 2 + (q.n[2][k] - q.n[0][k]) / 4;
    if (shape == 1) std::swap(q.n[1], q.n[2]);  // inverted
    // p = a + (s (b - a) + t (c - a) + u (d - a)) / 8, exactly, plus sometimes one unit off:
    // on a node, an edge, a face, inside or outside.
    const int64_t s = weight(rng), t = weight(rng), u = shape == 2 ? 0 : weight(rng);
    const bool off = trial % 4 == 0;
    int64_t pn[3];
    for (int k = 0; k < 3; ++k)
      pn[k] = q.n[0][k] + (s * (q.n[1][k] - q.n[0][k]) + t * (q.n[2][k] - q.n[0][k]) + u * (q.n[3][k] - q.n[0][k])) / 8 +
              (off ? jitter(rng) : 0);
    const int e = expo(rng);
    to_doubles(q, e);
    double p[3];
    for (int k = 0; k < 3; ++k) p[k] = std::ldexp(static_cast<double>(pn[k]), -e);
    const int r0 = reference_sign(q.n[0], q.n[1], q.n[2], pn), r1 = reference_sign(q.n[0], q.n[1], pn, q.n[3]);
    const int r2 = reference_sign(q.n[0], pn, q.n[2], q.n[3]), r3 = reference_sign(pn, q.n[1], q.n[2], q.n[3]);
    const bool pos = r0 > 0 || r1 > 0 || r2 > 0 || r3 > 0, neg = r0 < 0 || r1 < 0 || r2 < 0 || r3 < 0;
    const bool expected = pos != neg;
    ASSERT_EQ(point_in_closed_tet_exact(p, q.x[0], q.x[1], q.x[2], q.x[3]), expected) << "trial " << trial;
    ASSERT_EQ(point_in_closed_tet_exact_sequential(p, q.x[0], q.x[1], q.x[2], q.x[3]), expected) << "trial " << trial;
    if (!expected) ++outside;
    else if (r0 == 0 || r1 == 0 || r2 == 0 || r3 == 0) ++on_boundary;
    else ++inside;
  }
  EXPECT_GT(inside, 5000);
  EXPECT_GT(outside, 10000);
  EXPECT_GT(on_boundary, 10000);
  // General (rounded) points around unit-size tets.
  std::uniform_real_distribution<double> unit(-1.0, 2.0);
  for (int trial = 0; trial < 200000; ++trial) {
    double x[5][3];
    for (auto& pt : x)
      for (double& v : pt) v = unit(rng);
    ASSERT_EQ(point_in_closed_tet_exact(x[4], x[0], x[1], x[2], x[3]),
              point_in_closed_tet_exact_sequential(x[4], x[0], x[1], x[2], x[3]));
  }
}

// Points on the shared face of two tets are in both; points just off it are in exactly one.
TEST(PointInTet, SharedFaceBelongsToBoth) {
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double a[3] = {0.3, -0.7, 0.2}, b[3] = {2.1, 0.4, -0.3}, c[3] = {0.2, 1.8, 0.5};
  const double top[3] = {0.9, 0.6, 2.2}, bottom[3] = {0.7, 0.4, -1.9};
  for (int trial = 0; trial < 20000; ++trial) {
    // A random point near the shared face abc (inside its triangle), rounded to doubles.
    double u = unit(rng), v = unit(rng);
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    double p[3];
    for (int k = 0; k < 3; ++k) p[k] = a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]);
    const bool in_top = point_in_closed_tet(p, a, b, c, top);
    const bool in_bottom = point_in_closed_tet(p, a, c, b, bottom);
    // Never in neither (the union of the two closed tets covers the face triangle); in both
    // exactly when p lies on the plane of abc.
    const int side = orient3d_sign(a, b, c, p);
    if (side == 0) {
      EXPECT_TRUE(in_top && in_bottom);
    } else {
      EXPECT_NE(in_top, in_bottom);
    }
  }
}

}  // namespace
}  // namespace vessel::collision
