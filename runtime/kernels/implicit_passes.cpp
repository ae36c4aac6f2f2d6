// Element passes and per-node gathers of the implicit Euler step; see implicit_passes.h.
#include "runtime/kernels/implicit_passes.h"

#include "runtime/kernels/bending.h"
#include "runtime/kernels/implicit_assembly.h"
#include "runtime/kernels/system_matrix.h"
#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime {

void build_node_incidence(MassSpringSystem& sys) {
  const int32_t n = sys.nnode;
  // Filled in element order, so each node's entries are ascending.
  sys.node_spring_offsets = VectorXi::Zero(n + 1);
  for (int32_t s = 0; s < sys.nspring; ++s)
    for (int e = 0; e < 2; ++e) ++sys.node_spring_offsets[sys.spring_node(s, e) + 1];
  for (int32_t i = 0; i < n; ++i) sys.node_spring_offsets[i + 1] += sys.node_spring_offsets[i];
  sys.node_spring_entry.resize(2 * sys.nspring);
  VectorXi fill = sys.node_spring_offsets.head(n);
  for (int32_t s = 0; s < sys.nspring; ++s)
    for (int e = 0; e < 2; ++e) sys.node_spring_entry[fill[sys.spring_node(s, e)]++] = 2 * s + e;
  const int32_t nterm = sys.nterm();
  sys.node_term_offsets = VectorXi::Zero(n + 1);
  for (int32_t t = 0; t < nterm; ++t)
    for (int a = 0; a < 4; ++a) ++sys.node_term_offsets[sys.term_node(t, a) + 1];
  for (int32_t i = 0; i < n; ++i) sys.node_term_offsets[i + 1] += sys.node_term_offsets[i];
  sys.node_term_entry.resize(4 * nterm);
  fill = sys.node_term_offsets.head(n);
  for (int32_t t = 0; t < nterm; ++t)
    for (int a = 0; a < 4; ++a) sys.node_term_entry[fill[sys.term_node(t, a)]++] = 4 * t + a;
  build_system_matrix_pattern(sys);
}

bool has_node_incidence(const MassSpringSystem& sys) {
  return sys.node_spring_offsets.size() == sys.nnode + 1 && sys.node_term_offsets.size() == sys.nnode + 1 &&
         sys.node_spring_entry.size() == 2 * Eigen::Index(sys.nspring) &&
         sys.node_term_entry.size() == 4 * Eigen::Index(sys.nterm()) &&
         sys.node_spring_offsets[sys.nnode] == 2 * sys.nspring && sys.node_term_offsets[sys.nnode] == 4 * sys.nterm();
}

namespace kernels {
namespace {

// The spring pass over every spring or over a list.
struct SpringForceArgs {
  const int32_t* ends;
  const double *k, *damping, *l0, *x, *v;
  double h, h2;
  bool implicit;
  double *n, *fs, *y, *block, *c1, *c2;
  void run(int32_t s) const {
    spring_element(ends[2 * s], ends[2 * s + 1], k[s], damping[s], l0[s], x, v, h, h2, implicit, n + 3 * s, fs[s],
                   y + 3 * s, block + 6 * s, c1[s], c2[s]);
  }
};

void spring_force_all(const SpringForceArgs& a, int32_t count) {
  for (int32_t s = 0; s < count; ++s) a.run(s);
}

struct TermForceArgs {
  const int32_t* nodes;
  const double *x, *v;
  const double *tet_rest_volume, *tet_force_coef, *tet_hessian_coef;
  const double *hinge_rest_cos, *hinge_rest_sin, *hinge_stiffness;
  int32_t ntet;
  double term_damping, h, h2;
  bool implicit;
  double *grad, *fc, *sgv, *coef;
  void run(int32_t t) const {
    const int32_t* tv = nodes + 4 * t;
    double* g = grad + 12 * t;
    double force_factor, stiffness;
    if (t < ntet) {
      const double volume = tet_volume_gradient_flat(x, tv, g);
      force_factor = tet_force_coef[t] * (volume / tet_rest_volume[t] - 1.0);
      stiffness = tet_hessian_coef[t];
    } else {
      const int32_t hh = t - ntet;
      double sin_diff, cos_diff;
      evaluate_hinge(x + 3 * tv[0], x + 3 * tv[1], x + 3 * tv[2], x + 3 * tv[3], hinge_rest_cos[hh],
                     hinge_rest_sin[hh], g, sin_diff, cos_diff);
      stiffness = hinge_stiffness[hh];
      force_factor = stiffness * sin_diff;
    }
    term_element(tv, g, force_factor, stiffness, term_damping, v, h, h2, implicit, fc[t], sgv[t], coef[t]);
  }
};

void term_force_all(const TermForceArgs& a, int32_t count) {
  for (int32_t t = 0; t < count; ++t) a.run(t);
}

struct NodeForceArgs {
  const MassSpringSystem* sys;
  const double *ext, *x, *x0, *v;
  const int32_t *spring_offsets, *spring_entry, *term_offsets, *term_entry;
  const double *n, *fs, *y, *block, *grad, *fc, *sgv, *coef;
  double alpha, h, h2;
  bool implicit;
  double *force, *rhs, *precond;
  void run(int32_t i) const {
    double f[3], kv[3], b[9];
    init_node(sys->mass[i], sys->anchor_stiffness[i], alpha, ext + 3 * i, x + 3 * i, x0 + 3 * i, v + 3 * i, h, h2,
              implicit, f, kv, b);
    for (int32_t k = spring_offsets[i]; k < spring_offsets[i + 1]; ++k) {
      const int32_t e = spring_entry[k];
      const int32_t s = e >> 1;
      gather_spring_force((e & 1) ? -1.0 : 1.0, n + 3 * s, fs[s], y + 3 * s, block + 6 * s, implicit, f, kv, b);
    }
    for (int32_t k = term_offsets[i]; k < term_offsets[i + 1]; ++k) {
      const int32_t e = term_entry[k];
      const int32_t t = e >> 2;
      gather_term_force(grad + 12 * t + 3 * (e & 3), fc[t], sgv[t], coef[t], implicit, f, kv, b);
    }
    double* fi = force + 3 * i;
    fi[0] = f[0], fi[1] = f[1], fi[2] = f[2];
    if (!implicit) return;
    double* ri = rhs + 3 * i;
    for (int c = 0; c < 3; ++c) ri[c] = h * f[c] - h2 * kv[c];
    // Symmetric positive definite (mass plus PSD terms).
    invert_spd_block(b);
    double* pi = precond + 9 * i;
    for (int c = 0; c < 9; ++c) pi[c] = b[c];
  }
};

}  // namespace

void spring_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                       int32_t count) {
  const SpringForceArgs a{sys.spring_node.data(),       sys.spring_stiffness.data(), sys.spring_damping.data(),
                          sys.spring_rest_length.data(), st.position.data(),         st.velocity.data(),
                          h,                             h * h,                      h > 0.0,
                          st.spring_direction.data(),    st.spring_force.data(),     st.spring_kv.data(),
                          st.spring_block.data(),        st.spring_coef_nn.data(),   st.spring_coef_id.data()};
  if (!list) return spring_force_all(a, count);
  for (int32_t k = 0; k < count; ++k) a.run(list[k]);
}

void term_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                     int32_t count) {
  const TermForceArgs a{sys.term_node.data(),       st.position.data(),         st.velocity.data(),
                        sys.tet_rest_volume.data(), sys.tet_force_coef.data(),  sys.tet_hessian_coef.data(),
                        sys.hinge_rest_cos.data(),  sys.hinge_rest_sin.data(),  sys.hinge_stiffness.data(),
                        sys.ntet,                   sys.term_damping,           h,
                        h * h,                      h > 0.0,                    st.term_gradient.data(),
                        st.term_force.data(),       st.term_kv.data(),          st.term_coef.data()};
  if (!list) return term_force_all(a, count);
  for (int32_t k = 0; k < count; ++k) a.run(list[k]);
}

void node_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                     int32_t count) {
  const NodeForceArgs a{&sys,
                        st.external.data(),
                        st.position.data(),
                        sys.rest_position.data(),
                        st.velocity.data(),
                        sys.node_spring_offsets.data(),
                        sys.node_spring_entry.data(),
                        sys.node_term_offsets.data(),
                        sys.node_term_entry.data(),
                        st.spring_direction.data(),
                        st.spring_force.data(),
                        st.spring_kv.data(),
                        st.spring_block.data(),
                        st.term_gradient.data(),
                        st.term_force.data(),
                        st.term_kv.data(),
                        st.term_coef.data(),
                        sys.mass_damping,
                        h,
                        h * h,
                        h > 0.0,
                        st.force.data(),
                        st.rhs.data(),
                        st.precond.data()};
  if (!list) {
    for (int32_t i = 0; i < count; ++i) a.run(i);
    return;
  }
  for (int32_t k = 0; k < count; ++k) a.run(list[k]);
}

bool gather_force_evaluation(const MassSpringSystem& sys) {
  // Bytes of element results the gather reads: per spring n, fs, y, block (13 doubles), per term
  // g, fc, sgv, coef (15).
  const double bytes = 8.0 * (13.0 * sys.nspring + 15.0 * sys.nterm());
  return bytes <= kGatherMaxElementBytes;
}

void scatter_force_evaluation(const MassSpringSystem& sys, MassSpringState& st, double h) {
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

  for (int32_t i = 0; i < sys.nnode; ++i)
    assemble_node(i, sys.mass[i], sys.anchor_stiffness[i], alpha, ext, x, x0, v, h, h2, implicit, f, kv, diag);

  const int32_t* ends = sys.spring_node.data();
  double* dir = st.spring_direction.data();
  for (int32_t s = 0; s < sys.nspring; ++s)
    assemble_spring(ends[2 * s], ends[2 * s + 1], sys.spring_stiffness[s], sys.spring_damping[s],
                             sys.spring_rest_length[s], x, v, h, h2, implicit, dir + 3 * s, st.spring_coef_nn[s],
                             st.spring_coef_id[s], f, kv, diag);

  // Four-node terms (tet volume, hinge bending): f_a = −c g_a with c = dE/dq (q the volume or
  // the dihedral angle) plus the damper beta s (g·v); for the implicit step the Gauss–Newton
  // block s g gᵀ with s = d²E/dq² (damping adds beta s g gᵀ / h).
  const int32_t* nodes = sys.term_node.data();
  double* grad = st.term_gradient.data();
  double* coef_out = st.term_coef.data();
  auto accumulate_term = [&](int32_t t, const double* g, double force_factor, double stiffness) {
    const double coef = assemble_four_node_term(nodes + 4 * t, g, force_factor, stiffness, sys.term_damping, v,
                                                         h, h2, implicit, f, kv, diag);
    if (implicit) coef_out[t] = coef;
  };
  for (int32_t t = 0; t < sys.ntet; ++t) {
    double* g = grad + 12 * t;
    const double volume = tet_volume_gradient_flat(x, nodes + 4 * t, g);
    const double strain = volume / sys.tet_rest_volume[t] - 1.0;
    accumulate_term(t, g, sys.tet_force_coef[t] * strain, sys.tet_hessian_coef[t]);
  }
  for (int32_t hh = 0; hh < sys.nhinge; ++hh) {
    const int32_t t = sys.ntet + hh;
    const int32_t* tv = nodes + 4 * t;
    double* g = grad + 12 * t;
    double sin_diff, cos_diff;
    evaluate_hinge(x + 3 * tv[0], x + 3 * tv[1], x + 3 * tv[2], x + 3 * tv[3], sys.hinge_rest_cos[hh],
                            sys.hinge_rest_sin[hh], g, sin_diff, cos_diff);
    const double k = sys.hinge_stiffness[hh];
    accumulate_term(t, g, k * sin_diff, k);
  }

  if (!implicit) return;
  double* rhs = st.rhs.data();
  const Eigen::Index n3 = 3 * Eigen::Index(sys.nnode);
  for (Eigen::Index k = 0; k < n3; ++k) rhs[k] = h * f[k] - h2 * kv[k];
  // Invert the diagonal blocks: symmetric positive definite (mass plus PSD terms).
  for (Eigen::Index i = 0; i < sys.nnode; ++i) invert_spd_block(diag + 9 * i);
}

}  // namespace kernels
}  // namespace vessel::runtime
