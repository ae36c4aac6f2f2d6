// Local patch stepping; see local_patch.h for the rules. The implicit step restates
// runtime/integrator.cpp's forces_and_linearization / apply_system (or the assembled product,
// kernels/system_matrix.h) / solve_cg over the awake nodes and the active elements, in the same
// order and with the same arithmetic, so that a patch holding every free node reproduces the
// full step exactly (the test checks it bit for bit).
#include "runtime/local_patch.h"

#include <algorithm>
#include <cmath>

#include "runtime/integrator.h"
#include "runtime/kernels/bending.h"
#include "runtime/kernels/implicit_assembly.h"
#include "runtime/kernels/implicit_passes.h"
#include "runtime/kernels/spring.h"
#include "runtime/kernels/system_matrix.h"
#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime {
namespace {

inline double squared3(const double* a) { return a[0] * a[0] + a[1] * a[1] + a[2] * a[2]; }
inline double squared_diff3(const double* a, const double* b) {
  const double d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
  return d0 * d0 + d1 * d1 + d2 * d2;
}
inline void zero3(double* a) { a[0] = a[1] = a[2] = 0.0; }

bool is_free(const MassSpringSystem& sys, const MassSpringState& st, int32_t i) {
  return sys.inv_mass[i] != 0.0 && st.held[size_t(i)] == 0;
}

// Whether a node awake in the last step must stay awake: it is fast, or out of balance (its net
// force at the start of the last step, st.force), or, with no load, still away from rest. NaN
// counts as moving (the guard then sees it).
bool moving(const MassSpringSystem& sys, const MassSpringState& st, const LocalPatchOptions& o, bool loaded,
            int32_t i) {
  const double v2 = squared3(st.velocity.data() + 3 * i);
  const double f2 = squared3(st.force.data() + 3 * i);
  if (!(v2 <= o.wake_speed_mm_per_s * o.wake_speed_mm_per_s && f2 <= o.wake_force_mN * o.wake_force_mN)) return true;
  if (loaded) return false;
  const double d2 = squared_diff3(st.position.data() + 3 * i, sys.rest_position.data() + 3 * i);
  return !(d2 <= o.wake_distance_mm * o.wake_distance_mm);
}

void freeze(MassSpringState& st, int32_t i) {
  zero3(st.velocity.data() + 3 * i);
  zero3(st.dv.data() + 3 * i);
}

// Builds the step's awake set into patch.next, then swaps it into patch.awake. Returns the count.
int32_t select_awake(const MassSpringSystem& sys, const LocalPatchTopology& topo, const LocalPatchOptions& o,
                     MassSpringState& st, LocalPatchState& p, const int32_t* loaded, int32_t nloaded) {
  const int32_t n = sys.nnode;
  const int32_t* off = topo.neighbour_offsets.data();
  const int32_t* nb = topo.neighbours.data();
  std::fill(p.next.begin(), p.next.end(), uint8_t(0));
  // Kept and grown: last step's awake nodes that still move, and their free neighbours.
  for (int32_t i = 0; i < n; ++i) {
    if (!p.awake[size_t(i)]) continue;
    if (!is_free(sys, st, i) || !moving(sys, st, o, nloaded > 0, i)) continue;
    p.next[size_t(i)] = 1;
    for (int32_t k = off[i]; k < off[i + 1]; ++k)
      if (is_free(sys, st, nb[k])) p.next[size_t(nb[k])] = 1;
  }
  // The core: free nodes within core_radius_mm of each loaded node, through springs.
  const double r2 = o.core_radius_mm * o.core_radius_mm;
  int32_t* queue = p.queue.data();
  for (int32_t l = 0; l < nloaded; ++l) {
    const int32_t seed = loaded[l];
    if (seed < 0 || seed >= n || !is_free(sys, st, seed)) continue;
    const double* x0 = sys.rest_position.data() + 3 * seed;
    // touched marks the nodes queued for this seed (cleared after the search).
    int32_t head = 0, tail = 0;
    queue[tail++] = seed;
    p.touched[size_t(seed)] = 1;
    while (head < tail) {
      const int32_t i = queue[head++];
      p.next[size_t(i)] = 1;
      for (int32_t k = off[i]; k < off[i + 1]; ++k) {
        const int32_t j = nb[k];
        if (p.touched[size_t(j)] || !is_free(sys, st, j)) continue;
        if (squared_diff3(sys.rest_position.data() + 3 * j, x0) > r2) continue;
        p.touched[size_t(j)] = 1;
        queue[tail++] = j;  // each node enters once per seed: tail <= nnode
      }
    }
    for (int32_t q = 0; q < tail; ++q) p.touched[size_t(queue[q])] = 0;
  }
  p.awake.swap(p.next);  // same sizes: no allocation; p.next keeps the last step's set (freeze_dropped)
  int32_t count = 0;
  for (int32_t i = 0; i < n; ++i) count += p.awake[size_t(i)];
  return count;
}

// Holds the nodes awake in the last step and not in this one: zero velocity, so they stay put.
void freeze_dropped(const MassSpringSystem& sys, MassSpringState& st, const LocalPatchState& p) {
  for (int32_t i = 0; i < sys.nnode; ++i)
    if (p.next[size_t(i)] && !p.awake[size_t(i)]) freeze(st, i);
}

// The awake list (ascending), the active elements (an awake node), and the held nodes they touch.
void build_lists(const MassSpringSystem& sys, const LocalPatchTopology& topo, LocalPatchState& p) {
  const int32_t n = sys.nnode;
  p.nawake = 0;
  for (int32_t i = 0; i < n; ++i) {
    p.touched[size_t(i)] = p.awake[size_t(i)];
    if (p.awake[size_t(i)]) p.awake_nodes[p.nawake++] = i;
  }
  p.nfrontier = 0;
  auto touch = [&p](int32_t i) {
    if (p.touched[size_t(i)]) return;
    p.touched[size_t(i)] = 2;
    p.frontier_nodes[p.nfrontier++] = i;
  };
  // The elements of the awake nodes, from the node lists, then sorted: ascending like the full
  // step's loops (same sums in the same order), at a cost that follows the patch, not the surface.
  p.nactive_spring = 0;
  p.nactive_term = 0;
  for (int32_t k = 0; k < p.nawake; ++k) {
    const int32_t i = p.awake_nodes[k];
    for (int32_t e = topo.spring_offsets[i]; e < topo.spring_offsets[i + 1]; ++e) {
      const int32_t s = topo.springs[e];
      if (p.spring_listed[size_t(s)]) continue;
      p.spring_listed[size_t(s)] = 1;
      p.active_springs[p.nactive_spring++] = s;
    }
    for (int32_t e = topo.term_offsets[i]; e < topo.term_offsets[i + 1]; ++e) {
      const int32_t t = topo.terms[e];
      if (p.term_listed[size_t(t)]) continue;
      p.term_listed[size_t(t)] = 1;
      p.active_terms[p.nactive_term++] = t;
    }
  }
  std::sort(p.active_springs.data(), p.active_springs.data() + p.nactive_spring);  // in place: no allocation
  std::sort(p.active_terms.data(), p.active_terms.data() + p.nactive_term);
  const int32_t* ends = sys.spring_node.data();
  for (int32_t a = 0; a < p.nactive_spring; ++a) {
    const int32_t s = p.active_springs[a];
    p.spring_listed[size_t(s)] = 0;
    touch(ends[2 * s]), touch(ends[2 * s + 1]);
  }
  const int32_t* nodes = sys.term_node.data();
  for (int32_t a = 0; a < p.nactive_term; ++a) {
    const int32_t t = p.active_terms[a];
    p.term_listed[size_t(t)] = 0;
    for (int c = 0; c < 4; ++c) touch(nodes[4 * t + c]);
  }
  for (int32_t k = 0; k < p.nfrontier; ++k) p.touched[size_t(p.frontier_nodes[k])] = 0;
  for (int32_t k = 0; k < p.nawake; ++k) p.touched[size_t(p.awake_nodes[k])] = 0;
}

// Σ over the awake rows of a·b (the full step's dot_all: held rows are zero there).
double dot_awake(const LocalPatchState& p, const MatrixX3d& a, const MatrixX3d& b) {
  const double* pa = a.data();
  const double* pb = b.data();
  double s = 0.0;
  for (int32_t k = 0; k < p.nawake; ++k) {
    const int32_t i = 3 * p.awake_nodes[k];
    s += pa[i] * pb[i];
    s += pa[i + 1] * pb[i + 1];
    s += pa[i + 2] * pb[i + 2];
  }
  return s;
}

void precondition_awake(const LocalPatchState& p, const MassSpringState& st, const MatrixX3d& r, MatrixX3d& z) {
  const double* pp = st.precond.data();
  const double* pr = r.data();
  double* pz = z.data();
  for (int32_t k = 0; k < p.nawake; ++k) kernels::apply_diagonal_block(p.awake_nodes[k], pp, pr, pz);
}

// Forces on the awake nodes, the implicit linearisation of the active elements, the right-hand
// side and the inverted diagonal blocks (integrator.cpp forces_and_linearization, h > 0): the
// element passes over the active elements, the node gather over the awake nodes (every element
// of an awake node is active). The held rows are not written (never read).
void patch_forces_and_linearization(const MassSpringSystem& sys, MassSpringState& st, const LocalPatchState& p,
                                    double h) {
  kernels::spring_force_pass(sys, st, h, p.active_springs.data(), p.nactive_spring);
  kernels::term_force_pass(sys, st, h, p.active_terms.data(), p.nactive_term);
  kernels::node_force_pass(sys, st, h, p.awake_nodes.data(), p.nawake);
}

// out = A q on the awake rows (integrator.cpp apply_system); q is zero on the held rows.
void patch_apply_system(const MassSpringSystem& sys, const MassSpringState& st, const LocalPatchState& p, double h,
                        const MatrixX3d& q, MatrixX3d& out) {
  const double mass_factor = 1.0 + h * sys.mass_damping;
  const double h2 = h * h;
  const double* pp = q.data();
  double* po = out.data();
  for (int32_t k = 0; k < p.nawake; ++k) {
    const int32_t i = p.awake_nodes[k];
    const double diag = mass_factor * sys.mass[i] + h2 * sys.anchor_stiffness[i];
    po[3 * i] = diag * pp[3 * i];
    po[3 * i + 1] = diag * pp[3 * i + 1];
    po[3 * i + 2] = diag * pp[3 * i + 2];
  }
  for (int32_t k = 0; k < p.nfrontier; ++k) zero3(po + 3 * p.frontier_nodes[k]);
  const int32_t* ends = sys.spring_node.data();
  const double* dir = st.spring_direction.data();
  const double* c1 = st.spring_coef_nn.data();
  const double* c2 = st.spring_coef_id.data();
  for (int32_t a = 0; a < p.nactive_spring; ++a) {
    const int32_t s = p.active_springs[a];
    kernels::apply_spring_block(ends[2 * s], ends[2 * s + 1], dir + 3 * s, c1[s], c2[s], pp, po);
  }
  const int32_t* nodes = sys.term_node.data();
  const double* grad = st.term_gradient.data();
  const double* coef = st.term_coef.data();
  for (int32_t a = 0; a < p.nactive_term; ++a) {
    const int32_t t = p.active_terms[a];
    kernels::apply_term_block(nodes + 4 * t, grad + 12 * t, coef[t], pp, po);
  }
}

// The assembled system matrix's rows of the awake nodes (kernels/system_matrix.h): the rows of the
// awake and frontier nodes start from their diagonal, then the active springs and terms add in
// ascending order, so each awake row holds the full step's blocks bit for bit (every element of
// an awake node is active). Frontier rows get partial sums, never read.
void patch_fill_system_matrix(const MassSpringSystem& sys, MassSpringState& st, const LocalPatchState& p, double h) {
  kernels::system_matrix_init_rows(sys, st, h, p.awake_nodes.data(), p.nawake);
  kernels::system_matrix_init_rows(sys, st, h, p.frontier_nodes.data(), p.nfrontier);
  kernels::system_matrix_add_springs(sys, st, p.active_springs.data(), p.nactive_spring);
  kernels::system_matrix_add_terms(sys, st, p.active_terms.data(), p.nactive_term);
}

// Preconditioned CG over the awake rows from Δv = 0 (integrator.cpp solve_cg without the warm
// start). Returns the iterations used.
int patch_solve_cg(const MassSpringSystem& sys, MassSpringState& st, const LocalPatchState& p, double h,
                   const IntegratorSettings& settings, StepStats& stats) {
  // The held rows of Δv, of the search direction and of z must be zero: the products read them.
  for (int32_t k = 0; k < p.nfrontier; ++k) {
    const int32_t i = p.frontier_nodes[k];
    zero3(st.dv.data() + 3 * i), zero3(st.direction.data() + 3 * i), zero3(st.z.data() + 3 * i);
  }
  precondition_awake(p, st, st.rhs, st.z);
  const double b_norm = dot_awake(p, st.rhs, st.z);
  for (int32_t k = 0; k < p.nawake; ++k) zero3(st.dv.data() + 3 * p.awake_nodes[k]);
  if (!std::isfinite(b_norm) || b_norm <= 0.0) {
    stats.last_cg_residual = std::isfinite(b_norm) ? 0.0 : b_norm;
    return 0;
  }
  const double abs_stop = double(std::max(1, p.nawake)) * (h * settings.cg_force_tolerance_mN) *
                          (h * settings.cg_force_tolerance_mN);
  double* dv = st.dv.data();
  double* r = st.residual.data();
  double* z = st.z.data();
  double* d = st.direction.data();
  const double* ap = st.product.data();
  const double* rhs = st.rhs.data();
  for (int32_t k = 0; k < p.nawake; ++k) {
    const int32_t i = 3 * p.awake_nodes[k];
    for (int c = 0; c < 3; ++c) r[i + c] = rhs[i + c], d[i + c] = z[i + c];
  }
  double rz = dot_awake(p, st.residual, st.z);
  double rr = dot_awake(p, st.residual, st.residual);
  const double rel_stop = settings.cg_tolerance * settings.cg_tolerance * b_norm;
  int iteration = 0;
  // The assembled product as in integrator.cpp solve_cg: filled when CG reaches
  // settings.assemble_from_iteration.
  const bool assembled = uses_system_matrix(sys, settings.product) &&
                         st.matrix_block.rows() == system_matrix_value_rows(sys);
  const int fill_at = assemble_from_iteration(st, settings);
  bool filled = false;
  while (iteration < settings.cg_max_iterations && rz > rel_stop && rr > abs_stop) {
    if (assembled && !filled && iteration >= fill_at) {
      patch_fill_system_matrix(sys, st, p, h);
      filled = true;
    }
    if (filled)
      kernels::system_matrix_product_rows(sys, st, p.awake_nodes.data(), p.nawake, st.direction.data(),
                                          st.product.data());
    else
      patch_apply_system(sys, st, p, h, st.direction, st.product);
    const double pap = dot_awake(p, st.direction, st.product);
    if (!(pap > 0.0)) break;
    const double alpha = rz / pap;
    // One pass (integrator.cpp cg_update): dv += alpha d, r −= alpha A d, z = P r, r·z, r·r.
    const double* pc = st.precond.data();
    double rz_new = 0.0, rr_new = 0.0;
    for (int32_t k = 0; k < p.nawake; ++k) {
      const int32_t i = 3 * p.awake_nodes[k];
      for (int c = 0; c < 3; ++c) dv[i + c] += alpha * d[i + c], r[i + c] -= alpha * ap[i + c];
      kernels::apply_diagonal_block(p.awake_nodes[k], pc, r, z);
      for (int c = 0; c < 3; ++c) rz_new += r[i + c] * z[i + c];
      for (int c = 0; c < 3; ++c) rr_new += r[i + c] * r[i + c];
    }
    rr = rr_new;
    const double beta = rz_new / rz;
    for (int32_t k = 0; k < p.nawake; ++k) {
      const int32_t i = 3 * p.awake_nodes[k];
      for (int c = 0; c < 3; ++c) d[i + c] = z[i + c] + beta * d[i + c];
    }
    rz = rz_new;
    ++iteration;
  }
  stats.last_cg_residual = std::sqrt(std::max(0.0, rz) / b_norm);
  if (rz > rel_stop && rr > abs_stop) ++stats.cg_unconverged;
  return iteration;
}

void patch_implicit_euler_step(const MassSpringSystem& sys, MassSpringState& st, const LocalPatchState& p,
                               double h, const IntegratorSettings& settings, StepStats& stats) {
  patch_forces_and_linearization(sys, st, p, h);
  ++stats.relinearizations;
  // The patch step relinearises its active elements and refills their rows of the assembled
  // matrix: the full step's kept linearisation (ModelOptions::relinearize_fraction) is gone, and
  // the patch itself always relinearises (runtime/README.md, "Lagged linearisation").
  st.lag_h = 0.0;
  const int iterations = patch_solve_cg(sys, st, p, h, settings, stats);
  stats.last_cg_iterations = iterations;
  stats.cg_iterations += iterations;
  st.last_cg_iterations = iterations;
  double* x = st.position.data();
  double* v = st.velocity.data();
  const double* dv = st.dv.data();
  for (int32_t k = 0; k < p.nawake; ++k) {
    const int32_t i = p.awake_nodes[k];
    for (int c = 0; c < 3; ++c) {
      v[3 * i + c] += dv[3 * i + c];
      x[3 * i + c] += h * v[3 * i + c];
    }
  }
}

// integrator.cpp guard_nodes on the awake nodes (the others did not change).
void patch_guard(const MassSpringSystem& sys, MassSpringState& st, const LocalPatchState& p,
                 const IntegratorSettings& settings, StepStats& stats) {
  const double vmax2 = settings.max_speed_mm_per_s * settings.max_speed_mm_per_s;
  const double dmax2 = settings.max_displacement_mm * settings.max_displacement_mm;
  for (int32_t k = 0; k < p.nawake; ++k) {
    const int32_t i = p.awake_nodes[k];
    double* x = st.position.data() + 3 * i;
    const double* x0 = sys.rest_position.data() + 3 * i;
    const double v2 = squared3(st.velocity.data() + 3 * i);
    const double d2 = squared_diff3(x, x0);
    if (v2 <= vmax2 && d2 <= dmax2) continue;  // NaN fails both: reset
    x[0] = x0[0], x[1] = x0[1], x[2] = x0[2];
    freeze(st, i);
    ++stats.node_resets;
  }
}

// Whether the load moved away from the one the frozen nodes settled under (resync_load_fraction);
// if so, remembers the current load as the new reference.
bool load_changed(const MassSpringState& st, LocalPatchState& p, const LocalPatchOptions& o, const int32_t* loaded,
                  int32_t nloaded) {
  if (!std::isfinite(o.resync_load_fraction)) return false;  // never: the patch grows from its core
  nloaded = std::min(nloaded, kLocalPatchMaxLoads);
  const double* ext = st.external.data();
  double reference = 0.0, change = 0.0;
  for (int32_t k = 0; k < p.nreference; ++k) {
    const int32_t i = p.reference_nodes[k];
    const double d0 = ext[3 * i] - p.reference_force(k, 0), d1 = ext[3 * i + 1] - p.reference_force(k, 1),
                 d2 = ext[3 * i + 2] - p.reference_force(k, 2);
    change += std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
    reference += p.reference_force.row(k).norm();
  }
  for (int32_t l = 0; l < nloaded; ++l) {
    const int32_t i = loaded[l];
    bool known = false;
    for (int32_t k = 0; k < p.nreference && !known; ++k) known = p.reference_nodes[k] == i;
    for (int32_t m = 0; m < l && !known; ++m) known = loaded[m] == i;  // counted once
    if (!known) change += std::sqrt(squared3(ext + 3 * i));
  }
  if (!(change > o.resync_load_fraction * reference)) return false;  // NaN: no resync (the guard handles it)
  p.nreference = 0;
  for (int32_t l = 0; l < nloaded; ++l) {
    const int32_t i = loaded[l];
    bool known = false;
    for (int32_t k = 0; k < p.nreference && !known; ++k) known = p.reference_nodes[k] == i;
    if (known) continue;
    p.reference_nodes[p.nreference] = i;
    p.reference_force.row(p.nreference) = st.external.row(i);
    ++p.nreference;
  }
  return true;
}

// Whether the full-surface step is expected to cost less than a patch step over `count` nodes
// (LocalPatchOptions::compare_work). Work in units of one full force evaluation with its
// linearisation (Integrator, runtime/README.md: ~1.6e6 instructions on the artificial surface
// since session 11's lanes, one matrix-free CG iteration ~0.8e6, i.e. 0.49 of it; 0.27 before
// the lanes; the assembled product, filled from iteration 5, is cheaper per iteration but pays
// its fill, so 0.49 holds for the few iterations the choice turns on); a patch step over every
// node costs ~1.28 x the full step (its loops go through index lists: 459 against 359 us
// measured in session 10, not re-measured since). The CG counts are the
// last ones seen for each kind: under a trembling probe the patch (block Jacobi, held boundary)
// needed ~8 iterations where the full step's two-level preconditioner needed 2, so half-awake
// patches cost more than the full step. The patch's count is only measured by a patch step, so
// each full step the rule chooses lowers it by one (advance_local_patch): within k_p such steps
// the patch is tried again (at k_p = 0 it costs 1.28 a < 1 for any a below the 0.6 capacity)
// and measured afresh. Before the first full step of a run (last_full_cg < 0) the full step is
// priced at kTypicalFullCg iterations, the two-level CG's usual count on Table 1's loads.
bool full_step_is_cheaper(const LocalPatchOptions& o, const LocalPatchState& p, int32_t count, int32_t nnode) {
  if (!o.compare_work || nnode <= 0) return false;
  constexpr double kCgIterationPerEvaluation = 0.49, kPatchListOverhead = 1.28;
  constexpr int32_t kTypicalFullCg = 2;
  const double fraction = double(count) / double(nnode);
  const double patch = kPatchListOverhead * fraction * (1.0 + kCgIterationPerEvaluation * p.last_patch_cg);
  const int32_t full_cg = p.last_full_cg >= 0 ? p.last_full_cg : kTypicalFullCg;
  const double full = 1.0 + kCgIterationPerEvaluation * full_cg;
  return full < patch;
}

}  // namespace

LocalPatchTopology build_local_patch_topology(const MassSpringSystem& sys) {
  LocalPatchTopology topo;
  topo.nnode = sys.nnode;
  topo.neighbour_offsets = VectorXi::Zero(sys.nnode + 1);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    ++topo.neighbour_offsets[sys.spring_node(s, 0) + 1];
    ++topo.neighbour_offsets[sys.spring_node(s, 1) + 1];
  }
  for (int32_t i = 0; i < sys.nnode; ++i) topo.neighbour_offsets[i + 1] += topo.neighbour_offsets[i];
  // Node -> springs uses the same offsets (one entry per spring end); filled in spring order,
  // so each node's springs are ascending. Its neighbours are then sorted.
  topo.spring_offsets = topo.neighbour_offsets;
  topo.neighbours.resize(2 * sys.nspring);
  topo.springs.resize(2 * sys.nspring);
  VectorXi fill = topo.neighbour_offsets.head(sys.nnode);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = sys.spring_node(s, 0), j = sys.spring_node(s, 1);
    topo.springs[fill[i]] = s;
    topo.neighbours[fill[i]++] = j;
    topo.springs[fill[j]] = s;
    topo.neighbours[fill[j]++] = i;
  }
  for (int32_t i = 0; i < sys.nnode; ++i)
    std::sort(topo.neighbours.data() + topo.neighbour_offsets[i], topo.neighbours.data() + topo.neighbour_offsets[i + 1]);
  // Node -> four-node terms (ascending, a node listed once per term).
  const int32_t nterm = sys.nterm();
  topo.term_offsets = VectorXi::Zero(sys.nnode + 1);
  for (int32_t t = 0; t < nterm; ++t)
    for (int c = 0; c < 4; ++c) ++topo.term_offsets[sys.term_node(t, c) + 1];
  for (int32_t i = 0; i < sys.nnode; ++i) topo.term_offsets[i + 1] += topo.term_offsets[i];
  topo.terms.resize(4 * nterm);
  fill = topo.term_offsets.head(sys.nnode);
  for (int32_t t = 0; t < nterm; ++t)
    for (int c = 0; c < 4; ++c) topo.terms[fill[sys.term_node(t, c)]++] = t;
  return topo;
}

void make_local_patch_state(const MassSpringSystem& sys, const LocalPatchOptions& options, LocalPatchState& p) {
  const int32_t n = sys.nnode;
  const double fraction = std::clamp(std::isfinite(options.max_awake_fraction) ? options.max_awake_fraction : 0.0, 0.0, 1.0);
  p.capacity = std::min(n, int32_t(std::ceil(fraction * n)));
  p.awake.assign(size_t(n), 0);
  p.next.assign(size_t(n), 0);
  p.touched.assign(size_t(n), 0);
  p.spring_listed.assign(size_t(sys.nspring), 0);
  p.term_listed.assign(size_t(sys.nterm()), 0);
  p.awake_nodes.setZero(std::max(1, p.capacity));
  p.frontier_nodes.setZero(std::max(1, n));
  p.active_springs.setZero(std::max(1, sys.nspring));
  p.active_terms.setZero(std::max(1, sys.nterm()));
  p.queue.setZero(std::max(1, n));
  p.reference_nodes.setZero(kLocalPatchMaxLoads);
  p.reference_force.setZero(kLocalPatchMaxLoads, 3);
  reset_local_patch_state(p);
}

void reset_local_patch_state(LocalPatchState& p) {
  std::fill(p.awake.begin(), p.awake.end(), uint8_t(0));
  p.nawake = p.nfrontier = p.nactive_spring = p.nactive_term = 0;
  p.nreference = 0;
  p.last_full = false;
  p.last_patch_cg = 0;
  p.last_full_cg = -1;  // not measured yet
}

void advance_local_patch(const MassSpringSystem& sys, const LocalPatchTopology& topo, const LocalPatchOptions& options,
                         MassSpringState& st, LocalPatchState& p, const int32_t* loaded, int32_t nloaded,
                         const IntegratorSettings& settings, double dt, StepStats& stats) {
  const bool sized = topo.nnode == sys.nnode && int32_t(p.awake.size()) == sys.nnode &&
                     int32_t(p.spring_listed.size()) == sys.nspring && int32_t(p.term_listed.size()) == sys.nterm() &&
                     has_node_incidence(sys);
  if (!sized || settings.kind != Integrator::implicit_euler || settings.warm_start) {
    advance_mass_spring(sys, st, settings, dt, stats);
    ++p.full_steps;
    p.last_full = true;
    return;
  }
  int32_t count = select_awake(sys, topo, options, st, p, loaded, nloaded);
  if (load_changed(st, p, options, loaded, nloaded)) {
    ++p.resyncs;
    count = 0;
    for (int32_t i = 0; i < sys.nnode; ++i) count += (p.awake[size_t(i)] = is_free(sys, st, i));
  }
  const bool over_capacity = count > p.capacity || p.capacity == 0;
  if (over_capacity || full_step_is_cheaper(options, p, count, sys.nnode)) {
    // Too large or too costly a patch: the full step, after which every free node counts as awake.
    advance_mass_spring(sys, st, settings, dt, stats);
    for (int32_t i = 0; i < sys.nnode; ++i) p.awake[size_t(i)] = is_free(sys, st, i);
    p.nawake = 0;
    ++p.full_steps;
    if (!over_capacity) {
      ++p.work_full_steps;
      p.last_patch_cg = std::max(0, p.last_patch_cg - 1);  // so the patch is tried again (above)
    }
    p.last_full_cg = stats.last_cg_iterations;
    p.last_full = true;
    return;
  }
  p.last_full = false;
  ++p.patch_steps;
  freeze_dropped(sys, st, p);
  if (count == 0) {
    // Nothing moves and nothing is loaded: every node is within wake_distance_mm of rest.
    if (nloaded == 0) {
      st.position = sys.rest_position;
      st.velocity.setZero();
      st.dv.setZero();
    }
    p.nawake = 0;
    return;
  }
  build_lists(sys, topo, p);
  p.max_awake = std::max(p.max_awake, p.nawake);
  const int substeps = std::max(1, settings.substeps);
  const double h = dt / substeps;
  for (int k = 0; k < substeps; ++k) {
    patch_implicit_euler_step(sys, st, p, h, settings, stats);
    patch_guard(sys, st, p, settings, stats);
  }
  p.last_patch_cg = stats.last_cg_iterations;
}

}  // namespace vessel::runtime
