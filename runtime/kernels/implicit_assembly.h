// The per-element and per-node pieces of the implicit Euler step of a mass-spring system
// (runtime/integrator.h, Baraff and Witkin 1998). Each element (spring, four-node term) has an
// element function that writes only that element's results, and a gather function that adds
// them to one of its nodes; runtime/kernels/implicit_passes.h runs them as element passes and a
// per-node gather (no scatter: each node's sums run in its own registers, in ascending element
// order, springs first, then four-node terms), for the full step and the local patch step alike,
// so the two compute the same numbers in the same order (the patch step with every node awake is
// the full step bit for bit). Pure functions over the row-major flat arrays of runtime/state.h:
// x, v, q are (nnode x 3), mm or mm/s; f, kv (K v) 3 doubles, b a 3x3 block (9, row-major).
// Units: mm, s, kg, mN.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "runtime/kernels/spring.h"

namespace vessel::runtime::kernels {

// A node of mass m and anchor (return) stiffness ka, with mass damping alpha, at x (3) with rest
// position x0 (3), velocity v (3) and external force ext (3): its external, anchor and damping
// force into f (3), its anchor share of K v into kv (3) and, when `implicit`, its diagonal block
// (1 + h alpha) m I + h² ka I into b (9). Starts the node's sums (assigns); the node gathers then
// add its springs and four-node terms.
inline void init_node(double m, double ka, double alpha, const double* ext, const double* x, const double* x0,
                      const double* v, double h, double h2, bool implicit, double* f, double* kv, double* b) {
  for (int c = 0; c < 3; ++c) {
    f[c] = ext[c] - ka * (x[c] - x0[c]) - alpha * m * v[c];
    kv[c] = ka * v[c];
  }
  if (!implicit) return;
  const double dd = (1.0 + h * alpha) * m + h2 * ka;
  b[0] = dd, b[1] = 0, b[2] = 0, b[3] = 0, b[4] = dd, b[5] = 0, b[6] = 0, b[7] = 0, b[8] = dd;
}

// The spring (i, j) of stiffness k, damping d and rest length l0 at positions x and velocities v,
// its element pass (it writes only its own outputs, so springs can be evaluated in any order or
// several at once; gather_spring_force adds them to the nodes): paper eq. (1) with the damper of
// Fig. 1(B), f_i = fs n with fs = −k (l − l0) − d (vi − vj)·n and f_j = −f_i. When `implicit`,
// also its share y of K v at i (−y at j) and its system block B = h d n nᵀ + h² (k n nᵀ + kt (I −
// n nᵀ)) = c1 n nᵀ + c2 I, with kt = max(0, k (1 − l0 / l)) (the compressive transverse
// stiffness dropped, so the system stays positive definite), as its six distinct entries
// (b00 b01 b02 b11 b12 b22). Writes the unit direction n (3), fs, and when `implicit` y (3),
// block (6), c1 and c2; all zero for coincident nodes (no force).
inline void spring_element(int32_t i, int32_t j, double k, double damping, double l0, const double* x,
                           const double* v, double h, double h2, bool implicit, double* n, double& fs_out,
                           double* y, double* block, double& c1_out, double& c2_out) {
  const double d0 = x[3 * i] - x[3 * j], d1 = x[3 * i + 1] - x[3 * j + 1], d2 = x[3 * i + 2] - x[3 * j + 2];
  const double length = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
  if (!(length > kDegenerateLengthMm)) {
    n[0] = n[1] = n[2] = 0.0;
    fs_out = 0.0;
    if (!implicit) return;
    y[0] = y[1] = y[2] = 0.0;
    for (int c = 0; c < 6; ++c) block[c] = 0.0;
    c1_out = c2_out = 0.0;
    return;
  }
  const double inv = 1.0 / length;
  const double n0 = d0 * inv, n1 = d1 * inv, n2 = d2 * inv;
  n[0] = n0, n[1] = n1, n[2] = n2;
  const double q0 = v[3 * i] - v[3 * j], q1 = v[3 * i + 1] - v[3 * j + 1], q2 = v[3 * i + 2] - v[3 * j + 2];
  const double nq = n0 * q0 + n1 * q1 + n2 * q2;
  fs_out = -k * (length - l0) - damping * nq;
  if (!implicit) return;
  const double kt = std::max(0.0, k * (1.0 - l0 * inv));
  // K v of this spring: (k − kt) n (n·q) + kt q, q = vi − vj.
  const double a = (k - kt) * nq;
  y[0] = a * n0 + kt * q0, y[1] = a * n1 + kt * q1, y[2] = a * n2 + kt * q2;
  const double c1 = h * damping + h2 * (k - kt);
  const double c2 = h2 * kt;
  c1_out = c1;
  c2_out = c2;
  block[0] = c1 * n0 * n0 + c2, block[1] = c1 * n0 * n1, block[2] = c1 * n0 * n2;
  block[3] = c1 * n1 * n1 + c2, block[4] = c1 * n1 * n2, block[5] = c1 * n2 * n2 + c2;
}

// Adds a spring's element results to one of its nodes' force f (3), K v share kv (3) and
// diagonal block b (9, when `implicit`): sign = +1 at its first node, −1 at its second.
inline void gather_spring_force(double sign, const double* n, double fs, const double* y, const double* block,
                                bool implicit, double* f, double* kv, double* b) {
  const double sfs = sign * fs;  // exact: ±fs
  f[0] += sfs * n[0], f[1] += sfs * n[1], f[2] += sfs * n[2];
  if (!implicit) return;
  kv[0] += sign * y[0], kv[1] += sign * y[1], kv[2] += sign * y[2];
  b[0] += block[0], b[1] += block[1], b[2] += block[2];
  b[3] += block[1], b[4] += block[3], b[5] += block[4];
  b[6] += block[2], b[7] += block[4], b[8] += block[5];
}

// ∂V/∂x of the tet `tv` (kernels::tet_volume_gradient) into g (4 x 3, row-major); returns its
// volume e1·(e2 × e3)/6 (kernels::tet_volume), mm³.
inline double tet_volume_gradient_flat(const double* x, const int32_t* tv, double* g) {
  using CMap3 = Eigen::Map<const Eigen::Vector3d>;
  const CMap3 p0(x + 3 * tv[0]), p1(x + 3 * tv[1]), p2(x + 3 * tv[2]), p3(x + 3 * tv[3]);
  const Eigen::Vector3d e1 = p1 - p0, e2 = p2 - p0, e3 = p3 - p0;
  const Eigen::Vector3d g1 = e2.cross(e3) / 6.0, g2 = e3.cross(e1) / 6.0, g3 = e1.cross(e2) / 6.0;
  const Eigen::Vector3d g0 = -(g1 + g2 + g3);
  for (int c = 0; c < 3; ++c) g[c] = g0[c], g[3 + c] = g1[c], g[6 + c] = g2[c], g[9 + c] = g3[c];
  return e1.dot(g1);
}

// A four-node term (tet volume, hinge bending) on nodes tv with gradient g (4 x 3) of its
// measure q, its element pass: the force factor fc with f_a = −fc g_a, fc = force_factor (dE/dq)
// plus the damper term_damping s (g·v), s = stiffness (d²E/dq²); when `implicit` also the factor
// sgv = s (g·v) of its K v share sgv g_a and the coefficient (h² + h term_damping) s of its
// Gauss–Newton block coef g gᵀ (0 otherwise). gather_term_force adds them to the nodes.
inline void term_element(const int32_t* tv, const double* g, double force_factor, double stiffness,
                         double term_damping, const double* v, double h, double h2, bool implicit, double& fc_out,
                         double& sgv_out, double& coef_out) {
  double gv = 0.0;
  for (int a = 0; a < 4; ++a)
    gv += g[3 * a] * v[3 * tv[a]] + g[3 * a + 1] * v[3 * tv[a] + 1] + g[3 * a + 2] * v[3 * tv[a] + 2];
  fc_out = force_factor + term_damping * stiffness * gv;
  sgv_out = stiffness * gv;
  coef_out = implicit ? (h2 + h * term_damping) * stiffness : 0.0;
}

// Adds a four-node term's results to its node in slot a: ga = g_a (3), into f, kv and (when
// `implicit`) the diagonal block b (9) as coef g_a g_aᵀ.
inline void gather_term_force(const double* ga, double fc, double sgv, double coef, bool implicit, double* f,
                              double* kv, double* b) {
  const double g0 = ga[0], g1 = ga[1], g2 = ga[2];
  f[0] -= fc * g0, f[1] -= fc * g1, f[2] -= fc * g2;
  if (!implicit) return;
  kv[0] += sgv * g0, kv[1] += sgv * g1, kv[2] += sgv * g2;
  const double c0 = coef * g0, c1 = coef * g1, c2 = coef * g2;
  b[0] += c0 * g0, b[1] += c0 * g1, b[2] += c0 * g2;
  b[3] += c1 * g0, b[4] += c1 * g1, b[5] += c1 * g2;
  b[6] += c2 * g0, b[7] += c2 * g1, b[8] += c2 * g2;
}

// ---- The same force evaluation as a scatter, for large systems (kernels/implicit_passes.h,
// "scatter or gather"): each element's function above, its results added to its nodes' rows at
// once by the gather functions above. Element order is each node's ascending order, so the sums
// are those of the gather, bit for bit.

// Node i (rows of the nnode x 3 arrays f, kv, x, x0, v, ext; diag nnode x 9) of mass m and anchor (return) stiffness ka, with mass damping alpha: its external,
// anchor and damping force into f (row i), its anchor share of K v into kv and, when `implicit`,
// its diagonal block (1 + h alpha) m I + h² ka I into diag. Starts the node's rows (assigns).
inline void assemble_node(int32_t i, double m, double ka, double alpha, const double* ext, const double* x,
                          const double* x0, const double* v, double h, double h2, bool implicit, double* f,
                          double* kv, double* diag) {
  init_node(m, ka, alpha, ext + 3 * i, x + 3 * i, x0 + 3 * i, v + 3 * i, h, h2, implicit, f + 3 * i, kv + 3 * i,
            diag + 9 * i);
}

// The spring (i, j) of stiffness k, damping d and rest length l0 at positions x and velocities v:
// paper eq. (1) with the damper of Fig. 1(B), f_i = (−k (l − l0) − d (vi − vj)·n) n, into f. When
// `implicit`, also its share of K v into kv, its system block B = h d n nᵀ + h² (k n nᵀ + kt (I −
// n nᵀ)) = c1 n nᵀ + c2 I into both nodes' diagonal blocks, with kt = max(0, k (1 − l0 / l)) (the
// compressive transverse stiffness dropped, so the system stays positive definite). Writes the
// unit direction n (3) and c1, c2 (0 for coincident nodes, which get no force).
inline void assemble_spring(int32_t i, int32_t j, double k, double damping, double l0, const double* x,
                            const double* v, double h, double h2, bool implicit, double* n, double& c1_out,
                            double& c2_out, double* f, double* kv, double* diag) {
  double fs = 0.0, y[3] = {}, block[6] = {};
  spring_element(i, j, k, damping, l0, x, v, h, h2, implicit, n, fs, y, block, c1_out, c2_out);
  gather_spring_force(1.0, n, fs, y, block, implicit, f + 3 * i, kv + 3 * i, diag + 9 * i);
  gather_spring_force(-1.0, n, fs, y, block, implicit, f + 3 * j, kv + 3 * j, diag + 9 * j);
}

// A four-node term (tet volume, hinge bending) on nodes tv with gradient g (4 x 3) of its
// measure q: f_a = −c g_a with c = force_factor (dE/dq) plus the damper term_damping s (g·v), s =
// stiffness (d²E/dq²), into f. When `implicit`, also s (g·v) g into kv and the Gauss–Newton block
// (h² + h term_damping) s g gᵀ into the diagonal blocks; returns that coefficient (0 otherwise).
inline double assemble_four_node_term(const int32_t* tv, const double* g, double force_factor, double stiffness,
                                      double term_damping, const double* v, double h, double h2, bool implicit,
                                      double* f, double* kv, double* diag) {
  // The gradient into locals: the stores below may alias nothing they read, but the compiler
  // cannot know (it reloaded g after every store).
  double gl[12];
  for (int k = 0; k < 12; ++k) gl[k] = g[k];
  double fc, sgv, coef;
  term_element(tv, gl, force_factor, stiffness, term_damping, v, h, h2, implicit, fc, sgv, coef);
  for (int a = 0; a < 4; ++a)  // each node's rows are separate sums: node by node is the same bits
    gather_term_force(gl + 3 * a, fc, sgv, coef, implicit, f + 3 * tv[a], kv + 3 * tv[a], diag + 9 * tv[a]);
  return coef;
}

// Inverts a symmetric positive definite 3x3 block (row-major, 9) in place, by cofactors.
inline void invert_spd_block(double* b) {
  const double c00 = b[4] * b[8] - b[5] * b[7];
  const double c01 = b[5] * b[6] - b[3] * b[8];
  const double c02 = b[3] * b[7] - b[4] * b[6];
  const double det = b[0] * c00 + b[1] * c01 + b[2] * c02;
  const double id = 1.0 / det;
  const double i00 = c00 * id, i01 = (b[2] * b[7] - b[1] * b[8]) * id, i02 = (b[1] * b[5] - b[2] * b[4]) * id;
  const double i11 = (b[0] * b[8] - b[2] * b[6]) * id, i12 = (b[2] * b[3] - b[0] * b[5]) * id;
  const double i22 = (b[0] * b[4] - b[1] * b[3]) * id;
  b[0] = i00, b[1] = i01, b[2] = i02;
  b[3] = i01, b[4] = i11, b[5] = i12;
  b[6] = i02, b[7] = i12, b[8] = i22;
}

// z_i = B_i r_i for node i's (inverted) diagonal block B_i: the block-Jacobi preconditioner.
inline void apply_diagonal_block(int32_t i, const double* blocks, const double* r, double* z) {
  const double* b = blocks + 9 * i;
  const double* ri = r + 3 * i;
  double* zi = z + 3 * i;
  zi[0] = b[0] * ri[0] + b[1] * ri[1] + b[2] * ri[2];
  zi[1] = b[3] * ri[0] + b[4] * ri[1] + b[5] * ri[2];
  zi[2] = b[6] * ri[0] + b[7] * ri[1] + b[8] * ri[2];
}

// out += the spring's block applied to q: y = c1 n (n·(qi − qj)) + c2 (qi − qj) at i, −y at j.
inline void apply_spring_block(int32_t i, int32_t j, const double* n, double c1, double c2, const double* q,
                               double* out) {
  const double q0 = q[3 * i] - q[3 * j];
  const double q1 = q[3 * i + 1] - q[3 * j + 1];
  const double q2 = q[3 * i + 2] - q[3 * j + 2];
  const double a = c1 * (n[0] * q0 + n[1] * q1 + n[2] * q2);
  const double y0 = a * n[0] + c2 * q0, y1 = a * n[1] + c2 * q1, y2 = a * n[2] + c2 * q2;
  out[3 * i] += y0;
  out[3 * i + 1] += y1;
  out[3 * i + 2] += y2;
  out[3 * j] -= y0;
  out[3 * j + 1] -= y1;
  out[3 * j + 2] -= y2;
}

// out += the four-node term's block applied to q: coef (g·q) g_a at each node a. (The gradient is
// read into locals first: out may alias nothing it reads, but the compiler cannot know.)
inline void apply_term_block(const int32_t* tv, const double* g, double coef, const double* q, double* out) {
  const int32_t i0 = 3 * tv[0], i1 = 3 * tv[1], i2 = 3 * tv[2], i3 = 3 * tv[3];
  double gl[12];
  for (int k = 0; k < 12; ++k) gl[k] = g[k];
  double gq = 0.0;
  gq += gl[0] * q[i0] + gl[1] * q[i0 + 1] + gl[2] * q[i0 + 2];
  gq += gl[3] * q[i1] + gl[4] * q[i1 + 1] + gl[5] * q[i1 + 2];
  gq += gl[6] * q[i2] + gl[7] * q[i2 + 1] + gl[8] * q[i2 + 2];
  gq += gl[9] * q[i3] + gl[10] * q[i3 + 1] + gl[11] * q[i3 + 2];
  const double c = coef * gq;
  double y[12];
  for (int k = 0; k < 12; ++k) y[k] = c * gl[k];
  out[i0] += y[0], out[i0 + 1] += y[1], out[i0 + 2] += y[2];
  out[i1] += y[3], out[i1 + 1] += y[4], out[i1 + 2] += y[5];
  out[i2] += y[6], out[i2 + 1] += y[7], out[i2 + 2] += y[8];
  out[i3] += y[9], out[i3 + 1] += y[10], out[i3 + 2] += y[11];
}

}  // namespace vessel::runtime::kernels
