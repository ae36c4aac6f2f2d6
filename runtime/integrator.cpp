// Implicit and semi-implicit Euler for mass-spring systems; see integrator.h for the scheme.
// The hot loops use raw pointers into the row-major (n x 3) arrays: no Eigen temporaries, no
// allocation.
#include "runtime/integrator.h"

#include <algorithm>
#include <cmath>

#include "runtime/kernels/bending.h"
#include "runtime/kernels/spring.h"
#include "runtime/kernels/tet_volume.h"

namespace vessel::runtime {
namespace {

using Vec3 = Eigen::Vector3d;
using Map3 = Eigen::Map<Vec3>;
using CMap3 = Eigen::Map<const Vec3>;

inline Map3 row3(MatrixX3d& m, Eigen::Index i) { return Map3(m.data() + 3 * i); }
inline CMap3 row3(const MatrixX3d& m, Eigen::Index i) { return CMap3(m.data() + 3 * i); }

// Σ a_k b_k over all entries of two same-sized arrays.
inline double dot_all(const MatrixX3d& a, const MatrixX3d& b) {
  const double* pa = a.data();
  const double* pb = b.data();
  const Eigen::Index n = a.size();
  double s = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) s += pa[k] * pb[k];
  return s;
}

inline void zero_held(const std::vector<uint8_t>& held, MatrixX3d& m) {
  const Eigen::Index n = m.rows();
  for (Eigen::Index i = 0; i < n; ++i)
    if (held[size_t(i)]) row3(m, i).setZero();
}

// z = P r with P the block-Jacobi preconditioner (inverse 3x3 diagonal blocks).
void apply_preconditioner(const MatrixX9dRow& precond, const MatrixX3d& r, MatrixX3d& z) {
  const Eigen::Index n = r.rows();
  const double* pp = precond.data();
  const double* pr = r.data();
  double* pz = z.data();
  for (Eigen::Index i = 0; i < n; ++i) {
    const double* p = pp + 9 * i;
    const double* ri = pr + 3 * i;
    double* zi = pz + 3 * i;
    zi[0] = p[0] * ri[0] + p[1] * ri[1] + p[2] * ri[2];
    zi[1] = p[3] * ri[0] + p[4] * ri[1] + p[5] * ri[2];
    zi[2] = p[6] * ri[0] + p[7] * ri[1] + p[8] * ri[2];
  }
}

// out = A p with A = (1 + h alpha) M + h² K_anchor + Σ spring blocks + Σ term blocks, from the
// linearisation stored by forces_and_linearization(). Held rows are zeroed.
void apply_system(const MassSpringSystem& sys, const MassSpringState& st, double h,
                  const MatrixX3d& p, MatrixX3d& out) {
  const double mass_factor = 1.0 + h * sys.mass_damping;
  const double h2 = h * h;
  const double* pp = p.data();
  double* po = out.data();
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    const double diag = mass_factor * sys.mass[i] + h2 * sys.anchor_stiffness[i];
    po[3 * i] = diag * pp[3 * i];
    po[3 * i + 1] = diag * pp[3 * i + 1];
    po[3 * i + 2] = diag * pp[3 * i + 2];
  }
  const int32_t* ends = sys.spring_node.data();
  const double* dir = st.spring_direction.data();
  const double* c1 = st.spring_coef_nn.data();
  const double* c2 = st.spring_coef_id.data();
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = ends[2 * s], j = ends[2 * s + 1];
    const double* n = dir + 3 * s;
    const double q0 = pp[3 * i] - pp[3 * j];
    const double q1 = pp[3 * i + 1] - pp[3 * j + 1];
    const double q2 = pp[3 * i + 2] - pp[3 * j + 2];
    const double a = c1[s] * (n[0] * q0 + n[1] * q1 + n[2] * q2);
    const double b = c2[s];
    const double y0 = a * n[0] + b * q0, y1 = a * n[1] + b * q1, y2 = a * n[2] + b * q2;
    po[3 * i] += y0;
    po[3 * i + 1] += y1;
    po[3 * i + 2] += y2;
    po[3 * j] -= y0;
    po[3 * j + 1] -= y1;
    po[3 * j + 2] -= y2;
  }
  const int32_t nterm = sys.nterm();
  const int32_t* nodes = sys.term_node.data();
  const double* grad = st.term_gradient.data();
  const double* coef = st.term_coef.data();
  for (int32_t t = 0; t < nterm; ++t) {
    const double* g = grad + 12 * t;
    const int32_t* v = nodes + 4 * t;
    double gp = 0.0;
    for (int a = 0; a < 4; ++a)
      gp += g[3 * a] * pp[3 * v[a]] + g[3 * a + 1] * pp[3 * v[a] + 1] + g[3 * a + 2] * pp[3 * v[a] + 2];
    const double c = coef[t] * gp;
    for (int a = 0; a < 4; ++a) {
      po[3 * v[a]] += c * g[3 * a];
      po[3 * v[a] + 1] += c * g[3 * a + 1];
      po[3 * v[a] + 2] += c * g[3 * a + 2];
    }
  }
  zero_held(st.held, out);
}

// Forces at (x, v) into st.force. When h > 0 also the implicit-Euler linearisation, the
// right-hand side rhs = h f − h² K v (K = −∂f/∂x, clamped as in kernels/spring.h) and the
// inverted diagonal blocks of the system matrix (st.precond).
void forces_and_linearization(const MassSpringSystem& sys, MassSpringState& st, double h) {
  const bool implicit = h > 0.0;
  const double h2 = h * h;
  const double alpha = sys.mass_damping;
  const double* x = st.position.data();
  const double* v = st.velocity.data();
  const double* x0 = sys.rest_position.data();
  const double* ext = st.external.data();
  double* f = st.force.data();
  double* kv = st.product.data();    // K v accumulates here (a CG buffer, free at this point)
  double* diag = st.precond.data();  // diagonal blocks, inverted at the end

  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    const double ka = sys.anchor_stiffness[i];
    const double m = sys.mass[i];
    for (int c = 0; c < 3; ++c) {
      const Eigen::Index k = 3 * i + c;
      f[k] = ext[k] - ka * (x[k] - x0[k]) - alpha * m * v[k];
      kv[k] = ka * v[k];
    }
    if (implicit) {
      double* d = diag + 9 * i;
      const double dd = (1.0 + h * alpha) * m + h2 * ka;
      d[0] = dd, d[1] = 0, d[2] = 0, d[3] = 0, d[4] = dd, d[5] = 0, d[6] = 0, d[7] = 0, d[8] = dd;
    }
  }

  const int32_t* ends = sys.spring_node.data();
  double* dir = st.spring_direction.data();
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = ends[2 * s], j = ends[2 * s + 1];
    const double d0 = x[3 * i] - x[3 * j], d1 = x[3 * i + 1] - x[3 * j + 1], d2 = x[3 * i + 2] - x[3 * j + 2];
    const double length = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
    double* n = dir + 3 * s;
    if (!(length > kernels::kDegenerateLengthMm)) {
      // Coincident nodes: no direction, no force (kernels::spring_force), no stiffness.
      n[0] = n[1] = n[2] = 0.0;
      if (implicit) st.spring_coef_nn[s] = st.spring_coef_id[s] = 0.0;
      continue;
    }
    const double inv = 1.0 / length;
    n[0] = d0 * inv, n[1] = d1 * inv, n[2] = d2 * inv;
    const double k = sys.spring_stiffness[s];
    const double damping = sys.spring_damping[s];
    const double l0 = sys.spring_rest_length[s];
    const double q0 = v[3 * i] - v[3 * j], q1 = v[3 * i + 1] - v[3 * j + 1], q2 = v[3 * i + 2] - v[3 * j + 2];
    const double nq = n[0] * q0 + n[1] * q1 + n[2] * q2;
    // Paper eq. (1) with the damper of Fig. 1(B): f_i = (−k (l − l0) − d (vi − vj)·n) n.
    const double fs = -k * (length - l0) - damping * nq;
    f[3 * i] += fs * n[0], f[3 * i + 1] += fs * n[1], f[3 * i + 2] += fs * n[2];
    f[3 * j] -= fs * n[0], f[3 * j + 1] -= fs * n[1], f[3 * j + 2] -= fs * n[2];
    if (!implicit) continue;
    const double kt = std::max(0.0, k * (1.0 - l0 * inv));
    // K v of this spring: (k − kt) n (n·q) + kt q, q = vi − vj.
    const double a = (k - kt) * nq;
    const double y0 = a * n[0] + kt * q0, y1 = a * n[1] + kt * q1, y2 = a * n[2] + kt * q2;
    kv[3 * i] += y0, kv[3 * i + 1] += y1, kv[3 * i + 2] += y2;
    kv[3 * j] -= y0, kv[3 * j + 1] -= y1, kv[3 * j + 2] -= y2;
    // System block B = h d n nᵀ + h² (k n nᵀ + kt (I − n nᵀ)) = c1 n nᵀ + c2 I.
    const double c1 = h * damping + h2 * (k - kt);
    const double c2 = h2 * kt;
    st.spring_coef_nn[s] = c1;
    st.spring_coef_id[s] = c2;
    const double b00 = c1 * n[0] * n[0] + c2, b01 = c1 * n[0] * n[1], b02 = c1 * n[0] * n[2];
    const double b11 = c1 * n[1] * n[1] + c2, b12 = c1 * n[1] * n[2], b22 = c1 * n[2] * n[2] + c2;
    for (const int32_t node : {i, j}) {
      double* b = diag + 9 * node;
      b[0] += b00, b[1] += b01, b[2] += b02;
      b[3] += b01, b[4] += b11, b[5] += b12;
      b[6] += b02, b[7] += b12, b[8] += b22;
    }
  }

  // Four-node terms (tet volume, hinge bending): f_a = −c g_a with c = dE/dq (q the volume or
  // the dihedral angle) plus the damper beta s (g·v); for the implicit step the Gauss–Newton
  // block s g gᵀ with s = d²E/dq² (damping adds beta s g gᵀ / h).
  const int32_t* nodes = sys.term_node.data();
  double* grad = st.term_gradient.data();
  double* coef_out = st.term_coef.data();
  auto accumulate_term = [&](int32_t t, const double* g, double force_factor, double stiffness) {
    const int32_t* tv = nodes + 4 * t;
    double gv = 0.0;
    for (int a = 0; a < 4; ++a)
      gv += g[3 * a] * v[3 * tv[a]] + g[3 * a + 1] * v[3 * tv[a] + 1] + g[3 * a + 2] * v[3 * tv[a] + 2];
    const double fc = force_factor + sys.term_damping * stiffness * gv;
    for (int a = 0; a < 4; ++a) {
      double* fa = f + 3 * tv[a];
      fa[0] -= fc * g[3 * a], fa[1] -= fc * g[3 * a + 1], fa[2] -= fc * g[3 * a + 2];
    }
    if (!implicit) return;
    const double coef = (h2 + h * sys.term_damping) * stiffness;
    coef_out[t] = coef;
    const double sgv = stiffness * gv;
    for (int a = 0; a < 4; ++a) {
      const double g0 = g[3 * a], g1 = g[3 * a + 1], g2 = g[3 * a + 2];
      double* kva = kv + 3 * tv[a];
      kva[0] += sgv * g0, kva[1] += sgv * g1, kva[2] += sgv * g2;
      double* b = diag + 9 * tv[a];
      const double c0 = coef * g0, c1 = coef * g1, c2 = coef * g2;
      b[0] += c0 * g0, b[1] += c0 * g1, b[2] += c0 * g2;
      b[3] += c1 * g0, b[4] += c1 * g1, b[5] += c1 * g2;
      b[6] += c2 * g0, b[7] += c2 * g1, b[8] += c2 * g2;
    }
  };
  for (int32_t t = 0; t < sys.ntet; ++t) {
    const int32_t* tv = nodes + 4 * t;
    const CMap3 p0(x + 3 * tv[0]), p1(x + 3 * tv[1]), p2(x + 3 * tv[2]), p3(x + 3 * tv[3]);
    double* g = grad + 12 * t;
    // ∂V/∂x (kernels::tet_volume_gradient), written straight into the state's gradient row.
    const Vec3 e1 = p1 - p0, e2 = p2 - p0, e3 = p3 - p0;
    const Vec3 g1 = e2.cross(e3) / 6.0, g2 = e3.cross(e1) / 6.0, g3 = e1.cross(e2) / 6.0;
    const Vec3 g0 = -(g1 + g2 + g3);
    for (int c = 0; c < 3; ++c) g[c] = g0[c], g[3 + c] = g1[c], g[6 + c] = g2[c], g[9 + c] = g3[c];
    const double volume = e1.dot(g1);  // e1·(e2 × e3)/6 (kernels::tet_volume)
    const double strain = volume / sys.tet_rest_volume[t] - 1.0;
    accumulate_term(t, g, sys.tet_force_coef[t] * strain, sys.tet_hessian_coef[t]);
  }
  for (int32_t hh = 0; hh < sys.nhinge; ++hh) {
    const int32_t t = sys.ntet + hh;
    const int32_t* tv = nodes + 4 * t;
    double* g = grad + 12 * t;
    double sin_diff, cos_diff;
    kernels::evaluate_hinge(x + 3 * tv[0], x + 3 * tv[1], x + 3 * tv[2], x + 3 * tv[3], sys.hinge_rest_cos[hh],
                            sys.hinge_rest_sin[hh], g, sin_diff, cos_diff);
    const double k = sys.hinge_stiffness[hh];
    accumulate_term(t, g, k * sin_diff, k);
  }

  if (!implicit) return;
  double* rhs = st.rhs.data();
  const Eigen::Index n3 = 3 * Eigen::Index(sys.nnode);
  for (Eigen::Index k = 0; k < n3; ++k) rhs[k] = h * f[k] - h2 * kv[k];
  // Invert the diagonal blocks: symmetric positive definite (mass plus PSD terms), by cofactors.
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    double* b = diag + 9 * i;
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
}

// Filtered preconditioned conjugate gradients on A dv = rhs (held rows fixed at 0), from the
// previous step's dv (settings.warm_start) or from 0. Stops when the preconditioned residual falls below
// cg_tolerance relative to the right-hand side, or when the residual force per free node (RMS)
// falls below cg_force_tolerance_mN, whichever comes first. Returns the iterations used.
int solve_cg(const MassSpringSystem& sys, MassSpringState& st, double h,
             const IntegratorSettings& settings, StepStats& stats) {
  zero_held(st.held, st.rhs);
  apply_preconditioner(st.precond, st.rhs, st.z);
  const double b_norm = dot_all(st.rhs, st.z);
  if (!std::isfinite(b_norm) || b_norm <= 0.0) {  // nothing drives the system, or NaN input
    st.dv.setZero();
    stats.last_cg_residual = std::isfinite(b_norm) ? 0.0 : b_norm;
    return 0;
  }
  int nfree = 0;
  for (int32_t i = 0; i < sys.nnode; ++i) nfree += st.held[size_t(i)] == 0;
  // The residual is a momentum error (mN·s); per node it must stay below h x the force tolerance.
  const double abs_stop = double(std::max(1, nfree)) * (h * settings.cg_force_tolerance_mN) *
                          (h * settings.cg_force_tolerance_mN);
  // Warm start from the previous step's Δv (still in st.dv; zero after a reset, sleep or guard):
  // under a steady or slowly varying load Δv changes little from one step to the next, so the
  // start is already close. It is kept only when it lowers the step's quadratic model
  // q(Δv) = ½ Δvᵀ A Δv − bᵀ Δv below q(0) = 0, so it is never a worse start than zero.
  bool warm = false;
  if (settings.warm_start) {
    zero_held(st.held, st.dv);
    apply_system(sys, st, h, st.dv, st.product);
    const double q = 0.5 * dot_all(st.dv, st.product) - dot_all(st.rhs, st.dv);
    warm = std::isfinite(q) && q < 0.0;
  }
  if (warm) {
    st.residual = st.rhs - st.product;
    apply_preconditioner(st.precond, st.residual, st.z);
  } else {
    st.dv.setZero();
    st.residual = st.rhs;  // dv = 0: the residual is the right-hand side, z = P rhs already
  }
  st.direction = st.z;
  double rz = dot_all(st.residual, st.z);
  double rr = dot_all(st.residual, st.residual);
  const double rel_stop = settings.cg_tolerance * settings.cg_tolerance * b_norm;
  int iteration = 0;
  while (iteration < settings.cg_max_iterations && rz > rel_stop && rr > abs_stop) {
    apply_system(sys, st, h, st.direction, st.product);
    const double pap = dot_all(st.direction, st.product);
    if (!(pap > 0.0)) break;  // cannot happen for SPD A; guards against round-off and NaN
    const double alpha = rz / pap;
    st.dv += alpha * st.direction;
    st.residual -= alpha * st.product;
    apply_preconditioner(st.precond, st.residual, st.z);
    const double rz_new = dot_all(st.residual, st.z);
    rr = dot_all(st.residual, st.residual);
    st.direction = st.z + (rz_new / rz) * st.direction;
    rz = rz_new;
    ++iteration;
  }
  stats.last_cg_residual = std::sqrt(std::max(0.0, rz) / b_norm);
  if (rz > rel_stop && rr > abs_stop) ++stats.cg_unconverged;
  return iteration;
}

// Puts back at rest every node that is non-finite, too fast or too far from rest.
void guard_nodes(const MassSpringSystem& sys, MassSpringState& st, const IntegratorSettings& settings,
                 StepStats& stats) {
  const double vmax2 = settings.max_speed_mm_per_s * settings.max_speed_mm_per_s;
  const double dmax2 = settings.max_displacement_mm * settings.max_displacement_mm;
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    const CMap3 x(st.position.data() + 3 * i);
    const CMap3 v(st.velocity.data() + 3 * i);
    const double v2 = v.squaredNorm();
    const double d2 = (x - row3(sys.rest_position, i)).squaredNorm();
    // Written so that NaN fails both comparisons and lands in the reset branch.
    if (v2 <= vmax2 && d2 <= dmax2) continue;
    row3(st.position, i) = row3(sys.rest_position, i);
    row3(st.velocity, i).setZero();
    row3(st.dv, i).setZero();
    ++stats.node_resets;
  }
}

void implicit_euler_step(const MassSpringSystem& sys, MassSpringState& st, double h,
                         const IntegratorSettings& settings, StepStats& stats) {
  forces_and_linearization(sys, st, h);
  const int iterations = solve_cg(sys, st, h, settings, stats);
  stats.last_cg_iterations = iterations;
  stats.cg_iterations += iterations;
  double* x = st.position.data();
  double* v = st.velocity.data();
  const double* dv = st.dv.data();
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    if (st.held[size_t(i)]) {
      v[3 * i] = v[3 * i + 1] = v[3 * i + 2] = 0.0;
      continue;
    }
    for (int c = 0; c < 3; ++c) {
      v[3 * i + c] += dv[3 * i + c];
      x[3 * i + c] += h * v[3 * i + c];
    }
  }
}

void semi_implicit_euler_step(const MassSpringSystem& sys, MassSpringState& st, double h) {
  forces_and_linearization(sys, st, 0.0);
  double* x = st.position.data();
  double* v = st.velocity.data();
  const double* f = st.force.data();
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    if (st.held[size_t(i)]) {
      v[3 * i] = v[3 * i + 1] = v[3 * i + 2] = 0.0;
      continue;
    }
    const double w = h * sys.inv_mass[i];
    for (int c = 0; c < 3; ++c) {
      v[3 * i + c] += w * f[3 * i + c];
      x[3 * i + c] += h * v[3 * i + c];
    }
  }
}

}  // namespace

IntegratorSettings integrator_settings(const ModelOptions& options) {
  IntegratorSettings s;
  s.kind = options.integrator;
  s.substeps = std::max(1, options.substeps);
  s.cg_max_iterations = std::max(0, options.cg_max_iterations);
  s.cg_tolerance = options.cg_tolerance;
  s.cg_force_tolerance_mN = options.cg_force_tolerance_mN;
  s.warm_start = options.cg_warm_start;
  s.max_speed_mm_per_s = options.max_speed_mm_per_s;
  s.max_displacement_mm = options.max_displacement_mm;
  return s;
}

void make_mass_spring_state(const MassSpringSystem& sys, MassSpringState& st) {
  const Eigen::Index n = sys.nnode;
  for (MatrixX3d* m : {&st.position, &st.velocity, &st.force, &st.external, &st.rhs, &st.dv,
                       &st.residual, &st.z, &st.direction, &st.product})
    m->setZero(n, 3);
  st.held.assign(size_t(n), 0);
  st.spring_direction.setZero(sys.nspring, 3);
  st.spring_coef_nn.setZero(sys.nspring);
  st.spring_coef_id.setZero(sys.nspring);
  st.term_gradient.setZero(sys.nterm(), 12);
  st.term_coef.setZero(sys.nterm());
  st.precond.setZero(n, 9);
  reset_mass_spring_state(sys, st);
}

void reset_mass_spring_state(const MassSpringSystem& sys, MassSpringState& st) {
  st.position = sys.rest_position;
  for (MatrixX3d* m : {&st.velocity, &st.force, &st.external, &st.dv}) m->setZero();
  for (Eigen::Index i = 0; i < sys.nnode; ++i) st.held[size_t(i)] = sys.inv_mass[i] == 0.0;
  st.asleep = true;
}

void advance_mass_spring(const MassSpringSystem& sys, MassSpringState& st,
                         const IntegratorSettings& settings, double dt, StepStats& stats) {
  const int substeps = std::max(1, settings.substeps);
  const double h = dt / substeps;
  for (int k = 0; k < substeps; ++k) {
    if (settings.kind == Integrator::implicit_euler)
      implicit_euler_step(sys, st, h, settings, stats);
    else
      semi_implicit_euler_step(sys, st, h);
    guard_nodes(sys, st, settings, stats);
  }
}

void compute_mass_spring_forces(const MassSpringSystem& sys, MassSpringState& st) {
  forces_and_linearization(sys, st, 0.0);
}

MassSpringEnergy mass_spring_energy(const MassSpringSystem& sys, const MassSpringState& st) {
  MassSpringEnergy e;
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    e.kinetic += 0.5 * sys.mass[i] * row3(st.velocity, i).squaredNorm();
    e.anchor += kernels::anchor_energy(row3(st.position, i), row3(sys.rest_position, i),
                                       sys.anchor_stiffness[i]);
  }
  for (int32_t s = 0; s < sys.nspring; ++s)
    e.spring += kernels::spring_energy(row3(st.position, sys.spring_node(s, 0)),
                                       row3(st.position, sys.spring_node(s, 1)),
                                       sys.spring_stiffness[s], sys.spring_rest_length[s]);
  for (int32_t t = 0; t < sys.nterm(); ++t) {
    const int32_t* tv = sys.term_node.data() + 4 * t;
    const CMap3 p0 = row3(st.position, tv[0]), p1 = row3(st.position, tv[1]),
                p2 = row3(st.position, tv[2]), p3 = row3(st.position, tv[3]);
    if (t < sys.ntet)
      e.volume += kernels::tet_volume_energy(kernels::tet_volume(p0, p1, p2, p3), sys.tet_rest_volume[t],
                                             sys.tet_stiffness[t]);
    else  // hinge_stiffness already holds k ℓ²
      e.bending += kernels::hinge_energy(kernels::dihedral_angle(p0, p1, p2, p3),
                                         sys.hinge_rest_angle[t - sys.ntet], sys.hinge_stiffness[t - sys.ntet], 1.0);
  }
  return e;
}

}  // namespace vessel::runtime
