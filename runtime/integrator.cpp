// Implicit and semi-implicit Euler for mass-spring systems; see integrator.h for the scheme.
// The hot loops use raw pointers into the row-major (n x 3) arrays: no Eigen temporaries, no
// allocation.
#include "runtime/integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "runtime/coarse_correction.h"
#include "runtime/kernels/bending.h"
#include "runtime/kernels/implicit_assembly.h"
#include "runtime/kernels/implicit_passes.h"
#include "runtime/kernels/system_matrix.h"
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
  for (Eigen::Index i = 0; i < n; ++i) kernels::apply_diagonal_block(static_cast<int32_t>(i), pp, pr, pz);
}

// out = A p with A = (1 + h alpha) M + h² K_anchor + Σ spring blocks + Σ term blocks, from the
// linearisation stored by forces_and_linearization(). Held rows are zeroed. Returns p·out (summed
// row by row like dot_all, in the pass that zeroes the held rows). With `update_direction`, p is
// first set to z + beta p (the conjugate-gradient direction update), row by row in the first
// pass: one pass over the nodes fewer.
double apply_system(const MassSpringSystem& sys, const MassSpringState& st, double h, MatrixX3d& p, MatrixX3d& out,
                    bool update_direction = false, const MatrixX3d* z = nullptr, double beta = 0.0) {
  const double mass_factor = 1.0 + h * sys.mass_damping;
  const double h2 = h * h;
  double* pp = p.data();
  double* po = out.data();
  const double* pz = z ? z->data() : nullptr;
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    if (update_direction)
      for (int c = 0; c < 3; ++c) pp[3 * i + c] = pz[3 * i + c] + beta * pp[3 * i + c];
    const double diag = mass_factor * sys.mass[i] + h2 * sys.anchor_stiffness[i];
    po[3 * i] = diag * pp[3 * i];
    po[3 * i + 1] = diag * pp[3 * i + 1];
    po[3 * i + 2] = diag * pp[3 * i + 2];
  }
  const int32_t* ends = sys.spring_node.data();
  const double* dir = st.spring_direction.data();
  const double* c1 = st.spring_coef_nn.data();
  const double* c2 = st.spring_coef_id.data();
  for (int32_t s = 0; s < sys.nspring; ++s)
    kernels::apply_spring_block(ends[2 * s], ends[2 * s + 1], dir + 3 * s, c1[s], c2[s], pp, po);
  const int32_t nterm = sys.nterm();
  const int32_t* nodes = sys.term_node.data();
  const double* grad = st.term_gradient.data();
  const double* coef = st.term_coef.data();
  for (int32_t t = 0; t < nterm; ++t) kernels::apply_term_block(nodes + 4 * t, grad + 12 * t, coef[t], pp, po);
  double pap = 0.0;
  for (Eigen::Index i = 0; i < sys.nnode; ++i) {
    double* o = po + 3 * i;
    if (st.held[size_t(i)]) o[0] = o[1] = o[2] = 0.0;
    pap += pp[3 * i] * o[0];
    pap += pp[3 * i + 1] * o[1];
    pap += pp[3 * i + 2] * o[2];
  }
  return pap;
}

// Fills the assembled system matrix from the step's stored linearisation (kernels/system_matrix.h).
void fill_system_matrix(const MassSpringSystem& sys, MassSpringState& st, double h) {
  kernels::system_matrix_init_rows(sys, st, h, nullptr, sys.nnode);
  kernels::system_matrix_add_springs(sys, st, nullptr, sys.nspring);
  kernels::system_matrix_add_terms(sys, st, nullptr, sys.nterm());
}

}  // namespace

int assemble_from_iteration(const MassSpringState& st, const IntegratorSettings& settings) {
  const int k = std::max(0, settings.assemble_from_iteration);
  return st.last_cg_iterations >= k ? 0 : k;
}

namespace {

// One pass of the CG update: dv += alpha d, r −= alpha A d, z = P r; returns r·z and r·r (each
// summed like dot_all). With the coarse correction, z = D⁻¹ r + P_c (P_cᵀ A P_c)⁻¹ P_cᵀ r needs the
// whole of r first, so r·z is summed in a second pass (coarse_correction.h).
void cg_update(const MassSpringSystem& sys, MassSpringState& st, double alpha, bool coarse, double& rz, double& rr) {
  double* dv = st.dv.data();
  double* r = st.residual.data();
  double* z = st.z.data();
  const double* d = st.direction.data();
  const double* ap = st.product.data();
  const double* pc = st.precond.data();
  double s_rz = 0.0, s_rr = 0.0;
  for (int32_t i = 0; i < sys.nnode; ++i) {
    for (int c = 0; c < 3; ++c) {
      dv[3 * i + c] += alpha * d[3 * i + c];
      r[3 * i + c] -= alpha * ap[3 * i + c];
    }
    kernels::apply_diagonal_block(i, pc, r, z);
    for (int c = 0; c < 3; ++c) s_rz += r[3 * i + c] * z[3 * i + c];
    for (int c = 0; c < 3; ++c) s_rr += r[3 * i + c] * r[3 * i + c];
  }
  rz = s_rz;
  rr = s_rr;
  if (coarse) {
    solve_coarse_system(sys, st, st.residual);
    rz = add_coarse_correction(sys, st, st.residual, st.z);
  }
}

// z = P r with the whole preconditioner (block Jacobi, plus the coarse correction); returns r·z.
double precondition(const MassSpringSystem& sys, MassSpringState& st, bool coarse, const MatrixX3d& r) {
  apply_preconditioner(st.precond, r, st.z);
  if (!coarse) return dot_all(r, st.z);
  solve_coarse_system(sys, st, r);
  return add_coarse_correction(sys, st, r, st.z);
}

// The coarse correction's factor is kept from step to step (any SPD preconditioner keeps CG
// exact; a stale one only converges slower) and rebuilt when dt or the held nodes changed, or
// when the last step needed more than settings.coarse_refresh_iterations iterations.
// Which nodes are held (count and index sum), to see a change of the held set.
int64_t held_key(const MassSpringSystem& sys, const MassSpringState& st) {
  int64_t held_count = 0, held_sum = 0;
  for (int32_t i = 0; i < sys.nnode; ++i)
    if (st.held[size_t(i)]) ++held_count, held_sum += i + 1;
  return (held_count << 40) + held_sum;
}

bool coarse_factor_is_current(const MassSpringState& st, double h, int64_t key, const IntegratorSettings& settings) {
  return st.coarse_h == h && st.coarse_held_key == key &&
         st.coarse_last_iterations <= settings.coarse_refresh_iterations;
}

void refresh_coarse_factor(const MassSpringSystem& sys, MassSpringState& st, double h,
                           const IntegratorSettings& settings, int64_t key) {
  if (coarse_factor_is_current(st, h, key, settings)) return;
  factor_coarse_system(sys, st, h);
  st.coarse_h = h;
  st.coarse_held_key = key;
}

// Forces at (x, v) into st.force. When h > 0 also the implicit-Euler linearisation, the
// right-hand side rhs = h f − h² K v (K = −∂f/∂x, clamped as in kernels/spring.h) and the
// inverted diagonal blocks of the system matrix (st.precond). Four-node terms (tet volume, hinge
// bending): f_a = −c g_a with c = dE/dq (q the volume or the dihedral angle) plus the damper
// beta s (g·v); for the implicit step the Gauss–Newton block s g gᵀ with s = d²E/dq² (damping
// adds beta s g gᵀ / h).
void forces_and_linearization(const MassSpringSystem& sys, MassSpringState& st, double h) {
  if (!kernels::gather_force_evaluation(sys)) return kernels::scatter_force_evaluation(sys, st, h);
  kernels::spring_force_pass(sys, st, h, nullptr, sys.nspring);
  kernels::term_force_pass(sys, st, h, nullptr, sys.nterm());
  kernels::node_force_pass(sys, st, h, nullptr, sys.nnode);
}

// Filtered preconditioned conjugate gradients on A dv = rhs (held rows fixed at 0), from the
// previous step's dv (settings.warm_start) or from 0. Stops when the preconditioned residual falls below
// cg_tolerance relative to the right-hand side, or when the residual force per free node (RMS)
// falls below cg_force_tolerance_mN, whichever comes first. Returns the iterations used.
int solve_cg(const MassSpringSystem& sys, MassSpringState& st, double h,
             const IntegratorSettings& settings, bool coarse, bool prefilled, StepStats& stats) {
  zero_held(st.held, st.rhs);
  const double b_norm = precondition(sys, st, coarse, st.rhs);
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
    const double q = 0.5 * apply_system(sys, st, h, st.dv, st.product) - dot_all(st.rhs, st.dv);
    warm = std::isfinite(q) && q < 0.0;
  }
  double rz = b_norm;  // from zero: r = rhs, so r·z is b_norm
  if (warm) {
    st.residual = st.rhs - st.product;
    rz = precondition(sys, st, coarse, st.residual);
  } else {
    st.dv.setZero();
    st.residual = st.rhs;  // dv = 0: the residual is the right-hand side, z = P rhs already
  }
  st.direction = st.z;
  double rr = dot_all(st.residual, st.residual);
  const double rel_stop = settings.cg_tolerance * settings.cg_tolerance * b_norm;
  int iteration = 0;
  double beta = 0.0;  // the direction update z + beta d is done inside the next product
  // The assembled product (kernels/system_matrix.h), filled when CG reaches
  // settings.assemble_from_iteration; the iterations before run matrix-free.
  const bool assembled = uses_system_matrix(sys, settings.product) &&
                         st.matrix_block.rows() == system_matrix_value_rows(sys);
  const int fill_at = assemble_from_iteration(st, settings);
  bool filled = prefilled;  // a lagged step: the kept matrix, from the first iteration
  while (iteration < settings.cg_max_iterations && rz > rel_stop && rr > abs_stop) {
    if (assembled && !filled && iteration >= fill_at) {
      fill_system_matrix(sys, st, h);
      filled = true;
      st.lag_matrix_filled = true;
    }
    double pap;
    if (filled) {
      if (iteration > 0) {
        double* d = st.direction.data();
        const double* z = st.z.data();
        const Eigen::Index n3 = 3 * Eigen::Index(sys.nnode);
        for (Eigen::Index k = 0; k < n3; ++k) d[k] = z[k] + beta * d[k];
      }
      pap = kernels::system_matrix_product(sys, st, st.direction.data(), st.product.data());
    } else {
      pap = apply_system(sys, st, h, st.direction, st.product, iteration > 0, &st.z, beta);
    }
    if (!(pap > 0.0)) break;  // cannot happen for SPD A; guards against round-off and NaN
    const double alpha = rz / pap;
    double rz_new, rr_new;
    cg_update(sys, st, alpha, coarse, rz_new, rr_new);
    rr = rr_new;
    beta = rz_new / rz;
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

// The largest change of a spring's transverse stiffness kt / k a kept step allows.
constexpr double kKeptTransverseChange = 0.01;
// The largest turn of a spring a kept step allows: cos² of 0.02 rad. The kept block c1 n nᵀ is
// off by about c1 θ across the spring, and c1 ~ h² k is ~60 node masses at h = 1 ms on the
// artificial surface (runtime/README.md, "Coarse correction"), so θ = 0.02 keeps that error near
// one node mass however short the spring (the distance test bounds θ only for springs of about
// the mean length).
constexpr double kKeptTurnCos2 = 0.999600053330489;

// Whether this step may keep the stored linearisation (ModelOptions::relinearize_fraction): one
// is kept for this h and held set, the product is assembled, the coarse factor would not be
// rebuilt (it is assembled from the stored linearisation, which a lagged step partly overwrites),
// no warm start (its test product is matrix-free), and every node is within the distance of its
// position then (NaN fails the test: a non-finite position relinearises).
bool keeps_linearization(const MassSpringSystem& sys, const MassSpringState& st, double h,
                         const IntegratorSettings& settings, bool coarse, int64_t key) {
  if (!(settings.relinearize_fraction > 0.0) || st.lag_h != h || st.lag_held_key != key || settings.warm_start)
    return false;
  if (!uses_system_matrix(sys, settings.product) || st.matrix_block.rows() != system_matrix_value_rows(sys))
    return false;
  if (coarse && !coarse_factor_is_current(st, h, key, settings)) return false;
  // A long solve says the kept matrix is far from the true one (with the coarse correction, its
  // refresh above says the same): relinearise.
  if (st.last_cg_iterations > settings.coarse_refresh_iterations) return false;
  const double d = settings.relinearize_fraction * sys.mean_spring_length;
  const double d2 = d * d;
  if (!(d2 > 0.0) || st.lag_position.rows() != sys.nnode || st.lag_spring_length2.rows() != sys.nspring)
    return false;
  const double* x = st.position.data();
  const double* x0 = st.lag_position.data();
  const Eigen::Index n3 = 3 * Eigen::Index(sys.nnode);
  for (Eigen::Index k = 0; k < n3; k += 3) {
    const double e0 = x[k] - x0[k], e1 = x[k + 1] - x0[k + 1], e2 = x[k + 2] - x0[k + 2];
    if (!(e0 * e0 + e1 * e1 + e2 * e2 <= d2)) return false;
  }
  // A spring whose transverse stiffness kt = max(0, k (1 − l0/l)) moved by more than
  // kKeptTransverseChange k since: its squared length left the interval store_spring_bounds()
  // derived at the relinearisation (kt / k is monotone in the length; no root, no division here).
  // A spring pulled from compression into tension gains a stiffness the kept matrix (c2 = h² kt)
  // lacks, which under large loads grows into a blow-up before the distance test fires
  // (runtime/README.md, "Lagged linearisation").
  // The same loop bounds each spring's turn since (kKeptTurnCos2): (u·u0)² ≥ cos²θ |u|² |u0|² with
  // u0 the spring at the kept positions, whose |u0|² store_spring_bounds() kept (−1 for a spring
  // without stiffness, which never asks; 0 for a coincident one, which always does: its kept
  // block is zero).
  const int32_t* ends = sys.spring_node.data();
  const double* bounds = st.lag_spring_length2.data();
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = 3 * ends[2 * s], j = 3 * ends[2 * s + 1];
    const double d0 = x[i] - x[j], d1 = x[i + 1] - x[j + 1], dd2 = x[i + 2] - x[j + 2];
    const double l2 = d0 * d0 + d1 * d1 + dd2 * dd2;
    const double* b = bounds + 3 * s;
    if (!(l2 >= b[0] && l2 <= b[1])) return false;
    const double dot = d0 * (x0[i] - x0[j]) + d1 * (x0[i + 1] - x0[j + 1]) + dd2 * (x0[i + 2] - x0[j + 2]);
    if (!((dot > 0.0 || b[2] < 0.0) && dot * dot >= kKeptTurnCos2 * l2 * b[2])) return false;
  }
  return true;
}

// The squared spring lengths within which kt / k = max(0, 1 − l0/l) stays within
// kKeptTransverseChange of the kept r = c2 / (h² k): r − τ ≤ 1 − l0/l ≤ r + τ, so
// l ≥ l0 / (1 − r + τ) (when r > τ) and l ≤ l0 / (1 − r − τ) (when r + τ < 1).
void store_spring_bounds(const MassSpringSystem& sys, MassSpringState& st, double h) {
  const double tau = kKeptTransverseChange, h2 = h * h;
  const double* l0 = sys.spring_rest_length.data();
  const double* k = sys.spring_stiffness.data();
  const double* c2 = st.spring_coef_id.data();
  double* bounds = st.lag_spring_length2.data();
  const double* x = st.position.data();
  const int32_t* ends = sys.spring_node.data();
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const double r = k[s] > 0.0 ? c2[s] / (h2 * k[s]) : 0.0;
    const double lo = r > tau ? l0[s] / (1.0 - r + tau) : 0.0;
    const double hi = r + tau < 1.0 ? l0[s] / (1.0 - r - tau) : std::numeric_limits<double>::infinity();
    const int32_t i = 3 * ends[2 * s], j = 3 * ends[2 * s + 1];
    const double d0 = x[i] - x[j], d1 = x[i + 1] - x[j + 1], d2 = x[i + 2] - x[j + 2];
    const double l2 = d0 * d0 + d1 * d1 + d2 * d2;
    double* b = bounds + 3 * s;
    b[0] = k[s] > 0.0 ? lo * lo : 0.0;
    b[1] = k[s] > 0.0 ? hi * hi : std::numeric_limits<double>::infinity();
    b[2] = k[s] > 0.0 ? (l2 > kernels::kDegenerateLengthMm * kernels::kDegenerateLengthMm ? l2 : 0.0) : -1.0;
  }
}

// The lagged step's evaluation: the assembled matrix of the kept linearisation is filled first if
// its step did not fill it (the passes below overwrite the directions and gradients it is
// filled from), then forces and the right-hand side only (st.precond, the coefficients and the
// matrix stay).
void forces_with_kept_linearization(const MassSpringSystem& sys, MassSpringState& st, double h) {
  if (!st.lag_matrix_filled) {
    fill_system_matrix(sys, st, h);
    st.lag_matrix_filled = true;
  }
  if (!kernels::gather_force_evaluation(sys)) return kernels::scatter_force_evaluation(sys, st, h, false);
  kernels::spring_force_pass(sys, st, h, nullptr, sys.nspring, false);
  kernels::term_force_pass(sys, st, h, nullptr, sys.nterm(), false);
  kernels::node_force_pass(sys, st, h, nullptr, sys.nnode, false);
}

void implicit_euler_step(const MassSpringSystem& sys, MassSpringState& st, double h,
                         const IntegratorSettings& settings, StepStats& stats) {
  const bool coarse = settings.coarse_correction && has_coarse_space(sys) && st.coarse_vector.rows() == sys.naggregate;
  const int64_t key = held_key(sys, st);
  const bool lagged = keeps_linearization(sys, st, h, settings, coarse, key);
  if (lagged) {
    forces_with_kept_linearization(sys, st, h);
    ++stats.lagged_steps;
  } else {
    forces_and_linearization(sys, st, h);
    ++stats.relinearizations;
    st.lag_h = 0.0;
    if (settings.relinearize_fraction > 0.0 && st.lag_position.rows() == sys.nnode &&
        st.lag_spring_length2.rows() == sys.nspring) {
      st.lag_position = st.position;  // same size: no allocation
      store_spring_bounds(sys, st, h);
      st.lag_h = h;
      st.lag_held_key = key;
      st.lag_matrix_filled = false;
    }
  }
  if (coarse) refresh_coarse_factor(sys, st, h, settings, key);
  const int iterations = solve_cg(sys, st, h, settings, coarse, lagged, stats);
  // A non-finite right-hand side (solve_cg's guard: no step): relinearise next time.
  if (!std::isfinite(stats.last_cg_residual)) st.lag_h = 0.0;
  if (coarse) st.coarse_last_iterations = iterations;
  stats.last_cg_iterations = iterations;
  stats.cg_iterations += iterations;
  st.last_cg_iterations = iterations;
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
  st.lag_h = 0.0;  // the passes overwrote the stored directions and gradients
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
  s.coarse_correction = options.cg_coarse_correction;
  s.coarse_refresh_iterations = options.cg_coarse_refresh_iterations;
  s.product = options.cg_product;
  s.assemble_from_iteration = std::max(0, options.cg_assemble_from_iteration);
  s.relinearize_fraction = std::isfinite(options.relinearize_fraction) ? options.relinearize_fraction : 0.0;
  s.max_speed_mm_per_s = options.max_speed_mm_per_s;
  s.max_displacement_mm = options.max_displacement_mm;
  return s;
}

void make_mass_spring_state(const MassSpringSystem& sys, MassSpringState& st, CgProduct product) {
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
  st.spring_force.setZero(sys.nspring);
  st.spring_kv.setZero(sys.nspring, 3);
  st.spring_block.setZero(sys.nspring, 6);
  st.term_force.setZero(sys.nterm());
  st.term_kv.setZero(sys.nterm());
  if (uses_system_matrix(sys, product))
    st.matrix_block.setZero(system_matrix_value_rows(sys), 9);
  else
    st.matrix_block.resize(0, 9);
  st.lag_position.setZero(n, 3);
  st.lag_spring_length2.setZero(sys.nspring, 3);
  make_coarse_state(sys, st);
  reset_mass_spring_state(sys, st);
}

void reset_mass_spring_state(const MassSpringSystem& sys, MassSpringState& st) {
  st.position = sys.rest_position;
  for (MatrixX3d* m : {&st.velocity, &st.force, &st.external, &st.dv}) m->setZero();
  for (Eigen::Index i = 0; i < sys.nnode; ++i) st.held[size_t(i)] = sys.inv_mass[i] == 0.0;
  st.coarse_h = 0.0;  // the coarse factor is rebuilt at the next step
  st.coarse_last_iterations = 0;
  st.last_cg_iterations = 0;
  st.lag_h = 0.0;  // the next step relinearises
  st.lag_matrix_filled = false;
  st.asleep = true;
}

void advance_mass_spring(const MassSpringSystem& sys, MassSpringState& st,
                         const IntegratorSettings& settings, double dt, StepStats& stats) {
  if (!has_node_incidence(sys)) {  // a hand-made system without build_node_incidence(): not stepped
    ++stats.rejected_steps;
    return;
  }
  const int substeps = std::max(1, settings.substeps);
  const double h = dt / substeps;
  for (int k = 0; k < substeps; ++k) {
    if (settings.kind == Integrator::implicit_euler)
      implicit_euler_step(sys, st, h, settings, stats);
    else
      semi_implicit_euler_step(sys, st, h);
    const int64_t resets = stats.node_resets;
    guard_nodes(sys, st, settings, stats);
    if (stats.node_resets != resets) st.lag_h = 0.0;  // a node put back at rest: relinearise
  }
}

double apply_implicit_system(const MassSpringSystem& sys, const MassSpringState& st, double h, MatrixX3d& p,
                             MatrixX3d& out) {
  return apply_system(sys, st, h, p, out);
}

double apply_assembled_system(const MassSpringSystem& sys, MassSpringState& st, double h, MatrixX3d& p,
                              MatrixX3d& out) {
  if (!has_system_matrix(sys) || st.matrix_block.rows() != system_matrix_value_rows(sys)) return apply_system(sys, st, h, p, out);
  fill_system_matrix(sys, st, h);
  st.lag_h = 0.0;  // refilled from whatever the last evaluation stored: no longer a kept step's matrix
  return kernels::system_matrix_product(sys, st, p.data(), out.data());
}

void linearize_mass_spring(const MassSpringSystem& sys, MassSpringState& st, double h) {
  if (!has_node_incidence(sys)) return;
  forces_and_linearization(sys, st, h);
  st.lag_h = 0.0;  // not a step's kept linearisation (its positions are not stored)
}

void compute_mass_spring_forces(const MassSpringSystem& sys, MassSpringState& st) {
  if (!has_node_incidence(sys)) return;
  forces_and_linearization(sys, st, 0.0);
  st.lag_h = 0.0;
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
