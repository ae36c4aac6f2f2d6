// Exact orientation sign by floating-point expansion arithmetic (Shewchuk 1997, "Adaptive
// precision floating-point arithmetic and fast robust geometric predicates"). Only reached when
// the filter in orient3d_sign cannot decide, i.e. for (nearly) coplanar points.
#include "runtime/collision/point_in_tet.h"

#include <cmath>

namespace vessel::collision {
namespace {

// An expansion is a sum of doubles, stored in increasing magnitude, nonoverlapping; its value
// is the exact sum. All routines eliminate zero components.

// x + y == a + b exactly, x = fl(a + b).
inline void two_sum(double a, double b, double& x, double& y) {
  x = a + b;
  const double b_virtual = x - a;
  const double a_virtual = x - b_virtual;
  y = (a - a_virtual) + (b - b_virtual);
}

// x + y == a + b exactly, assuming |a| >= |b|.
inline void fast_two_sum(double a, double b, double& x, double& y) {
  x = a + b;
  y = b - (x - a);
}

// x + y == a - b exactly.
inline void two_diff(double a, double b, double& x, double& y) {
  x = a - b;
  const double b_virtual = a - x;
  const double a_virtual = x + b_virtual;
  y = (a - a_virtual) + (b_virtual - b);
}

// x + y == a * b exactly (fused multiply-add gives the rounding error of the product).
inline void two_product(double a, double b, double& x, double& y) {
  x = a * b;
  y = std::fma(a, b, -x);
}

// h = e + b. Returns the length of h (at most elen + 1).
int grow_expansion(int elen, const double* e, double b, double* h) {
  double q = b;
  int n = 0;
  for (int i = 0; i < elen; ++i) {
    double q_new, err;
    two_sum(q, e[i], q_new, err);
    q = q_new;
    if (err != 0.0) h[n++] = err;
  }
  if (q != 0.0 || n == 0) h[n++] = q;
  return n;
}

// h = e + f (at most elen + flen components). scratch must hold elen + flen doubles.
int expansion_sum(int elen, const double* e, int flen, const double* f, double* h,
                  double* scratch) {
  int n = elen;
  for (int i = 0; i < elen; ++i) h[i] = e[i];
  for (int j = 0; j < flen; ++j) {
    n = grow_expansion(n, h, f[j], scratch);
    for (int i = 0; i < n; ++i) h[i] = scratch[i];
  }
  return n;
}

// h = e * b (at most 2 elen components).
int scale_expansion(int elen, const double* e, double b, double* h) {
  double q, err;
  int n = 0;
  two_product(e[0], b, q, err);
  if (err != 0.0) h[n++] = err;
  for (int i = 1; i < elen; ++i) {
    double p_hi, p_lo, sum;
    two_product(e[i], b, p_hi, p_lo);
    two_sum(q, p_lo, sum, err);
    if (err != 0.0) h[n++] = err;
    fast_two_sum(p_hi, sum, q, err);
    if (err != 0.0) h[n++] = err;
  }
  if (q != 0.0 || n == 0) h[n++] = q;
  return n;
}

constexpr int kMax = 256;  // longest expansion below is 192 components

// h = e * f (at most 2 elen flen components).
int expansion_product(int elen, const double* e, int flen, const double* f, double* h) {
  double term[kMax], acc[kMax], scratch[kMax];
  int n = 0;
  for (int j = 0; j < flen; ++j) {
    const int tn = scale_expansion(elen, e, f[j], term);
    n = expansion_sum(n, acc, tn, term, h, scratch);
    for (int i = 0; i < n; ++i) acc[i] = h[i];
  }
  if (n == 0) {
    h[0] = 0.0;
    n = 1;
  }
  return n;
}

int negate(int n, double* e) {
  for (int i = 0; i < n; ++i) e[i] = -e[i];
  return n;
}

struct Diff {
  double c[2];
  int n;
};

Diff exact_diff(double a, double b) {
  Diff d;
  double hi, lo;
  two_diff(a, b, hi, lo);
  d.n = 0;
  if (lo != 0.0) d.c[d.n++] = lo;
  d.c[d.n++] = hi;  // may be 0 when a == b; a one-component zero expansion is valid
  return d;
}

// h = s * (p * q - r * t) for 2-component differences.
int cofactor_term(const Diff& s, const Diff& p, const Diff& q, const Diff& r, const Diff& t,
                  double* h) {
  double pq[kMax], rt[kMax], minor[kMax], scratch[kMax];
  const int npq = expansion_product(p.n, p.c, q.n, q.c, pq);
  int nrt = expansion_product(r.n, r.c, t.n, t.c, rt);
  nrt = negate(nrt, rt);
  const int nminor = expansion_sum(npq, pq, nrt, rt, minor, scratch);
  return expansion_product(nminor, minor, s.n, s.c, h);
}

}  // namespace

int orient3d_exact_sign(const double* a, const double* b, const double* c, const double* d) {
  const Diff ux = exact_diff(b[0], a[0]), uy = exact_diff(b[1], a[1]), uz = exact_diff(b[2], a[2]);
  const Diff vx = exact_diff(c[0], a[0]), vy = exact_diff(c[1], a[1]), vz = exact_diff(c[2], a[2]);
  const Diff wx = exact_diff(d[0], a[0]), wy = exact_diff(d[1], a[1]), wz = exact_diff(d[2], a[2]);
  // det = ux (vy wz - vz wy) + uy (vz wx - vx wz) + uz (vx wy - vy wx)
  double t0[kMax], t1[kMax], t2[kMax], s01[kMax], det[kMax], scratch[kMax];
  const int n0 = cofactor_term(ux, vy, wz, vz, wy, t0);
  const int n1 = cofactor_term(uy, vz, wx, vx, wz, t1);
  const int n2 = cofactor_term(uz, vx, wy, vy, wx, t2);
  const int n01 = expansion_sum(n0, t0, n1, t1, s01, scratch);
  const int n = expansion_sum(n01, s01, n2, t2, det, scratch);
  // Zero-eliminated and in increasing magnitude: the last component carries the sign.
  const double top = det[n - 1];
  return (top > 0.0) - (top < 0.0);
}

}  // namespace vessel::collision
