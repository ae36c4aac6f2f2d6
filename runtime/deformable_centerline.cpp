#include "runtime/deformable_centerline.h"

#include <algorithm>
#include <cmath>

#include "runtime/kernels/angular_spring.h"
#include "runtime/kernels/return_spring.h"
#include "runtime/kernels/spoke_reconstruction.h"
#include "runtime/kernels/spring.h"

namespace vessel::runtime {

namespace {

using Vec3 = Eigen::Vector3d;

inline Vec3 row(const MatrixX3d& m, Eigen::Index i) { return m.row(i).transpose(); }

int32_t live_nodes(const CenterlineModel& model, const CenterlineState& state) {
  return state.dal_active ? model.natom + model.nvirtual_capacity : model.natom;
}

bool all_finite(const Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

}  // namespace

Vec3 atom_tangent(const CenterlineModel& model, const MatrixX3d& positions, int32_t a) {
  const Vec3 x = row(positions, a);
  const int32_t prev = model.atom_axis(a, 0), next = model.atom_axis(a, 1);
  const Vec3 fallback(model.rest_frame(a, 0), model.rest_frame(a, 1), model.rest_frame(a, 2));
  Vec3 t = fallback;
  if (prev >= 0 && next >= 0) t = row(positions, next) - row(positions, prev);
  else if (next >= 0) t = row(positions, next) - x;
  else if (prev >= 0) t = x - row(positions, prev);
  const double len = t.norm();
  return len > 1e-12 ? Vec3(t / len) : fallback;
}

namespace {

// Adds the force of spring (i, j) of stiffness k and rest length l0 to both nodes (eq. (1)
// without the damper: the centerline's damping is the mass-proportional d_i, applied by the
// integrator). Flat rows of the row-major (n x 3) arrays; kernels::spring_force's rule for
// coincident nodes (no force). (Measured: a structure-of-arrays version with packed sqrt and
// division was slower, 2.1 against 1.9 µs for the artificial vessel's forces.)
// kStale: also returns whether x_i − x_j moved from `reference` by more than sqrt(tol2) (NaN:
// moved), the implicit step's stale test on the differences at hand (else returns false).
template <bool kStale>
inline bool add_spring_force(const double* x, double* f, int32_t i, int32_t j, double k, double l0,
                             const double* reference, double tol2) {
  const double d0 = x[3 * i] - x[3 * j], d1 = x[3 * i + 1] - x[3 * j + 1], d2 = x[3 * i + 2] - x[3 * j + 2];
  bool moved = false;
  if constexpr (kStale) {
    const double m0 = d0 - reference[0], m1 = d1 - reference[1], m2 = d2 - reference[2];
    moved = !(m0 * m0 + m1 * m1 + m2 * m2 <= tol2);
  }
  const double length = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
  if (!(length > kernels::kDegenerateLengthMm)) return moved;
  const double c = -k * (length - l0) / length;
  f[3 * i] += c * d0, f[3 * i + 1] += c * d1, f[3 * i + 2] += c * d2;
  f[3 * j] -= c * d0, f[3 * j + 1] -= c * d1, f[3 * j + 2] -= c * d2;
  return moved;
}

template <bool kStale>
bool centerline_forces_impl(const CenterlineModel& model, CenterlineState& state, const double* reference,
                            const double* tol2) {
  const int32_t nlive = live_nodes(model, state);
  double* f = state.force.data();
  const double* x = state.position.data();
  for (int32_t k = 0; k < 3 * nlive; ++k) f[k] = 0.0;
  bool stale = false;

  // Centerline springs, eq. (1).
  const int32_t* ends = model.spring_atoms.data();  // row-major (nspring x 2)
  for (int32_t s = 0; s < model.nspring; ++s)
    stale |= add_spring_force<kStale>(x, f, ends[2 * s], ends[2 * s + 1], model.spring_stiffness[s],
                                      model.spring_rest_length[s], kStale ? reference + 3 * s : nullptr,
                                      kStale ? tol2[s] : 0.0);
  // Angular springs (directional form: the target turns with the hub's frame).
  for (int32_t g = 0; g < model.nangular; ++g) {
    const int32_t a = model.angular_atoms(g, 0), b = model.angular_atoms(g, 1), c = model.angular_atoms(g, 2);
    const kernels::AngularSpringForce fg =
        model.angular_directional[g]
            ? kernels::directional_angular_force(row(state.position, a), row(state.position, b), row(state.position, c),
                                                 model.angular_stiffness[g], row(state.angular_target, g),
                                                 /*with_angle=*/false)
            : kernels::cosine_angular_force(row(state.position, a), row(state.position, b), row(state.position, c),
                                            model.angular_stiffness[g], model.angular_rest_angle[g]);
    for (int k = 0; k < 3; ++k) {
      f[3 * a + k] += fg.fa[k];
      f[3 * b + k] += fg.fb[k];
      f[3 * c + k] += fg.fc[k];
    }
  }
  // Return springs (kernels::return_spring_force: −k (x − x0)) and the global force.
  const double* x0 = model.rest_position.data();
  const double* ext = state.external.data();
  for (int32_t a = 0; a < model.natom; ++a) {
    const double kr = model.return_stiffness[a];
    for (int k = 0; k < 3; ++k) f[3 * a + k] += ext[3 * a + k] - kr * (x[3 * a + k] - x0[3 * a + k]);
  }
  // DAL springs.
  if (state.dal_active) {
    const int32_t* dal = state.dal_spring_nodes.data();  // row-major (capacity x 2)
    const int32_t row0 = model.nspring;
    for (int32_t s = 0; s < state.ndal_spring; ++s)
      stale |= add_spring_force<kStale>(x, f, dal[2 * s], dal[2 * s + 1], model.dal_spring_stiffness,
                                        state.dal_rest_length[s], kStale ? reference + 3 * (row0 + s) : nullptr,
                                        kStale ? tol2[row0 + s] : 0.0);
  }
  return stale;
}

}  // namespace

void centerline_forces(const CenterlineModel& model, CenterlineState& state) {
  centerline_forces_impl<false>(model, state, nullptr, nullptr);
}

bool centerline_forces_and_stale_test(const CenterlineModel& model, CenterlineState& state, const double* reference,
                                      const double* tol2) {
  return centerline_forces_impl<true>(model, state, reference, tol2);
}

double centerline_stable_substep(const CenterlineModel& model, const CenterlineState& state) {
  // Gershgorin bound on the largest eigenvalue of M⁻¹K, taken element by element so that no
  // per-node scratch is needed: a node's row sum is at most (number of elements at the node) x
  // (the largest row sum one element puts there), and that product over the element's lightest
  // node bounds the node's Gershgorin disc. A spring's blocks are
  // k [n nᵀ + (1 − l0/l)(I − n nᵀ)], of norm ≤ k max(1, |1 − l0/l|), twice in each of its rows.
  auto spring_row = [](double k, double l0, double l) {
    if (!(l > 1e-12)) return 2.0 * k;
    return 2.0 * k * std::max(1.0, std::abs(1.0 - l0 / l));
  };
  auto valence = [&model](int32_t a) { return model.neighbour_offsets[a + 1] - model.neighbour_offsets[a]; };
  // Each kind's worst node is bounded separately and the bounds are added (the maximum of a
  // sum is at most the sum of the maxima).
  double worst_spring = 0.0, worst_angular = 0.0, worst_return = 0.0, worst_dal = 0.0;
  for (int32_t s = 0; s < model.nspring; ++s) {
    const int32_t i = model.spring_atoms(s, 0), j = model.spring_atoms(s, 1);
    const double l = (row(state.position, i) - row(state.position, j)).norm();
    const double rowsum = spring_row(model.spring_stiffness[s], model.spring_rest_length[s], l);
    worst_spring = std::max(worst_spring, rowsum * std::max(valence(i), valence(j)) *
                                              std::max(model.inv_mass[i], model.inv_mass[j]));
  }
  for (int32_t g = 0; g < model.nangular; ++g) {
    const int32_t a = model.angular_atoms(g, 0), b = model.angular_atoms(g, 1), c = model.angular_atoms(g, 2);
    const Vec3 xa = row(state.position, a), xb = row(state.position, b), xc = row(state.position, c);
    double rowsum = 0;
    if (model.angular_directional[g]) {
      const kernels::CurvatureBinormal kb = kernels::curvature_binormal(xa, xb, xc);
      rowsum = kernels::directional_angular_stiffness_bound(model.angular_stiffness[g], (xb - xa).norm(),
                                                            (xc - xb).norm(), kb.denominator,
                                                            (kb.kb - row(state.angular_target, g)).norm());
    } else {
      const Vec3 p = xa - xb, q = xc - xb;
      const double lp = p.norm(), lq = q.norm();
      const double cosphi = lp > 0 && lq > 0 ? p.dot(q) / (lp * lq) : 1.0;
      rowsum = kernels::cosine_angular_stiffness_bound(model.angular_stiffness[g], lp, lq, cosphi, model.angular_rest_angle[g]);
    }
    const double count = double(std::max({model.angular_count[a], model.angular_count[b], model.angular_count[c]}));
    const double im = std::max({model.inv_mass[a], model.inv_mass[b], model.inv_mass[c]});
    worst_angular = std::max(worst_angular, rowsum * count * im);
  }
  for (int32_t a = 0; a < model.natom; ++a)
    worst_return = std::max(worst_return, model.return_stiffness[a] * model.inv_mass[a]);
  if (state.dal_active) {
    // A node carries at most 1 + 3 v DAL springs (vertical, line, two diagonals per neighbour).
    for (int32_t s = 0; s < state.ndal_spring; ++s) {
      const int32_t i = state.dal_spring_nodes(s, 0), j = state.dal_spring_nodes(s, 1);
      const double l = (row(state.position, i) - row(state.position, j)).norm();
      const double rowsum = spring_row(model.dal_spring_stiffness, state.dal_rest_length[s], l);
      const int32_t ai = i < model.natom ? i : (i - model.natom) / 2;
      const int32_t aj = j < model.natom ? j : (j - model.natom) / 2;
      const int32_t v = std::max(valence(ai), valence(aj));
      worst_dal = std::max(worst_dal, rowsum * (1 + 3 * v) *
                                          std::max(state.node_inv_mass[i], state.node_inv_mass[j]));
    }
  }
  const double worst = worst_spring + worst_angular + worst_return + worst_dal;
  if (!(worst > 0)) return 1.0;
  return model.options.substep_safety * 2.0 / std::sqrt(worst);
}

namespace {

// Blow-up guard (STYLE.md section 7): a non-finite or runaway centerline goes back to rest.
void guard_centerline(const CenterlineModel& model, CenterlineState& state) {
  const int32_t nlive = live_nodes(model, state);
  const double limit2 = model.blowup_distance_mm * model.blowup_distance_mm;
  // x·0 is ±0 for a finite x and NaN otherwise, so a sum of such products is 0 exactly when every
  // term is finite: one branch-free pass (four independent sums) instead of a test per value.
  const double* x = state.position.data();
  const double* v = state.velocity.data();
  const int32_t n = 3 * nlive;
  double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
  int32_t q = 0;
  for (; q + 1 < n; q += 2) {
    s0 += x[q] * 0.0;
    s1 += x[q + 1] * 0.0;
    s2 += v[q] * 0.0;
    s3 += v[q + 1] * 0.0;
  }
  for (; q < n; ++q) {
    s0 += x[q] * 0.0;
    s2 += v[q] * 0.0;
  }
  bool bad = !((s0 + s1) + (s2 + s3) == 0.0);
  for (int32_t i = 0; i < model.natom && !bad; ++i)
    if ((row(state.position, i) - row(model.rest_position, i)).squaredNorm() > limit2) bad = true;
  if (!bad) return;
  ++state.guard_resets;
  release_dal(model, state);
  for (int32_t a = 0; a < model.natom; ++a) {
    state.position.row(a) = model.rest_position.row(a);
    state.velocity.row(a).setZero();
  }
}

}  // namespace

void update_atom_frames(const CenterlineModel& model, CenterlineState& state) {
  using kernels::Quat4;
  // Q_child = T(t_parent → t_child) Q_parent T_rest(t0_parent → t0_child)⁻¹: I at rest, and R
  // under a rigid rotation R whose axis is normal to the root's tangent.
  // Three passes so that only the quaternion products form a chain along the tree: the tangents
  // and the transports T (a square root and a division each) are independent per atom and
  // overlap; the chain then costs two products and a Newton renormalisation per atom (no square
  // root or division in it). atom_rotation holds T until the chain overwrites it with Q.
  const int32_t natom = model.natom;
  double* tangent = state.tangent.data();        // row-major (natom x 3)
  double* rotation = state.atom_rotation.data();  // row-major (natom x 4), (x, y, z, w)
  for (int32_t a = 0; a < natom; ++a) {
    const Vec3 t = atom_tangent(model, state.position, a);
    tangent[3 * a] = t[0], tangent[3 * a + 1] = t[1], tangent[3 * a + 2] = t[2];
  }
  const int32_t* parent = model.frame_parent.data();
  const double* rest_tangent = model.atom_rest_tangent.data();  // row-major (natom x 3)
  for (int32_t a = 0; a < natom; ++a) {
    const int32_t p = parent[a];
    const Quat4 s = kernels::smallest_rotation_q(p < 0 ? rest_tangent + 3 * a : tangent + 3 * p, tangent + 3 * a);
    rotation[4 * a] = s.x, rotation[4 * a + 1] = s.y, rotation[4 * a + 2] = s.z, rotation[4 * a + 3] = s.w;
  }
  const int32_t* order = model.frame_order.data();
  const double* rest_step = model.frame_rest_step.data();  // row-major (natom x 4)
  for (int32_t i = 0; i < natom; ++i) {
    const int32_t a = order[i];
    const int32_t p = parent[a];
    if (p < 0) continue;  // a root: Q = T(t0 → t), already there
    const double* qp = rotation + 4 * p;
    const double* r = rest_step + 4 * a;
    double* qa = rotation + 4 * a;
    const Quat4 s{qa[0], qa[1], qa[2], qa[3]};
    const Quat4 q = kernels::quat_renormalized(
        kernels::quat_mul(kernels::quat_mul(s, Quat4{qp[0], qp[1], qp[2], qp[3]}), Quat4{r[0], r[1], r[2], r[3]}));
    qa[0] = q.x, qa[1] = q.y, qa[2] = q.z, qa[3] = q.w;
  }
}

// The Eigen form of update_atom_frames (sessions 1-6): the frames at rest come from it, so a
// resting centerline gives the same bits as before (the local mode's results, which ride on
// these frames, are sensitive to their last bit through its CG), and the tests compare the two.
void update_atom_frames_reference(const CenterlineModel& model, CenterlineState& state) {
  using Quat = Eigen::Quaterniond;
  auto quat_row = [](const auto& m, Eigen::Index i) { return Quat(m(i, 3), m(i, 0), m(i, 1), m(i, 2)); };
  // Q_child = T(t_parent → t_child) Q_parent T_rest(t0_parent → t0_child)⁻¹: I at rest, and R
  // under a rigid rotation R whose axis is normal to the root's tangent.
  for (int32_t i = 0; i < model.natom; ++i) {
    const int32_t a = model.frame_order[i];
    const int32_t p = model.frame_parent[a];
    const Vec3 t = atom_tangent(model, state.position, a);
    state.tangent.row(a) = t.transpose();
    Quat q;
    if (p < 0) {
      q = kernels::smallest_rotation(row(model.atom_rest_tangent, a), t);
    } else {
      q = kernels::smallest_rotation(row(state.tangent, p), t) * quat_row(state.atom_rotation, p) *
          quat_row(model.frame_rest_step, a);
      q.normalize();
    }
    state.atom_rotation(a, 0) = q.x();
    state.atom_rotation(a, 1) = q.y();
    state.atom_rotation(a, 2) = q.z();
    state.atom_rotation(a, 3) = q.w();
  }
}

namespace {
void update_angular_targets(const CenterlineModel& model, CenterlineState& state) {
  for (int32_t g = 0; g < model.nangular; ++g) {
    const int32_t b = model.angular_atoms(g, 1);
    const Eigen::Quaterniond q(state.atom_rotation(b, 3), state.atom_rotation(b, 0), state.atom_rotation(b, 1),
                               state.atom_rotation(b, 2));
    state.angular_target.row(g) = (q * row(model.angular_rest_binormal, g)).transpose();
  }
}
}  // namespace

int32_t advance_centerline(const CenterlineModel& model, CenterlineState& state, double dt, bool refresh_frames) {
  if (!(dt > 0) || !std::isfinite(dt)) return 0;
  if (refresh_frames) update_atom_frames(model, state);
  update_angular_targets(model, state);
  if (model.options.centerline_integrator == CenterlineIntegrator::implicit_euler) {
    // Equal steps of at most max_implicit_step_s (one at the haptic rate); equal, so that BDF2
    // keeps its history from one call to the next.
    const double cap = model.options.max_implicit_step_s;
    const double n_real = cap > 0 ? std::ceil(dt / cap - 1e-9) : 1.0;
    const int32_t n = n_real <= 1.0 ? 1 : int32_t(std::min(n_real, double(model.options.max_substeps)));
    if (n_real > double(model.options.max_substeps)) ++state.clamped_steps;
    for (int32_t k = 0; k < n; ++k) advance_centerline_implicit(model, state, dt / n);
    state.substeps += n;
    state.last_substeps = n;
    guard_centerline(model, state);
    return n;
  }
  // The bound uses the current configuration: evaluate the forces (the first substep's) first.
  // It is re-evaluated every kReboundEvery substeps, because a large step can change the
  // stiffness a lot (compressed arms stiffen the angular springs).
  constexpr int32_t kReboundEvery = 4;
  centerline_forces(model, state);
  const int32_t nlive = live_nodes(model, state);
  const double damping = model.damping_per_s;
  double remaining = dt;
  int32_t nsub = 0;
  bool clamped = false;
  while (remaining > 0) {
    const double h_stable = centerline_stable_substep(model, state);
    const int32_t budget = model.options.max_substeps - nsub;
    double n_real = std::ceil(remaining / h_stable - 1e-9);
    int32_t n = 1;
    if (!(n_real <= double(budget))) { n = budget; clamped = true; }
    else n = std::max(1, int32_t(n_real));
    const double h = remaining / n;
    const int32_t run = std::min(n, kReboundEvery);
    const double damp = 1.0 / (1.0 + h * damping);
    for (int32_t k = 0; k < run; ++k) {
      if (nsub > 0 || k > 0) centerline_forces(model, state);
      for (int32_t i = 0; i < nlive; ++i) {
        const double im = state.node_inv_mass[i];
        if (im == 0.0) continue;
        state.velocity.row(i) = (state.velocity.row(i) + (h * im) * state.force.row(i)) * damp;
        state.position.row(i) += h * state.velocity.row(i);
      }
    }
    nsub += run;
    remaining = run == n ? 0.0 : remaining - run * h;
    if (nsub >= model.options.max_substeps) break;
  }
  if (clamped) ++state.clamped_steps;
  state.substeps += nsub;
  state.last_substeps = nsub;
  guard_centerline(model, state);
  return nsub;
}

int32_t distribute_global_forces(const CenterlineModel& model, CenterlineState& state,
                                 const MMForces& forces) {
  for (int32_t a = 0; a < model.natom; ++a) state.external.row(a).setZero();
  int32_t applied = 0;
  for (int32_t f = 0; f < forces.count; ++f) {
    const PointForce& pf = forces.forces[f];
    if (pf.vertex < 0 || pf.vertex >= model.nvert || !all_finite(pf.force_mN)) continue;
    const int32_t spoke = model.vertex_spoke[pf.vertex];
    const int32_t hub = model.axis_atoms(model.spoke_axis[spoke], 0);
    const Vec3 p = row(state.surface_base, pf.vertex);
    // The three nearest candidates (insertion into a sorted triple), ranked by squared distance
    // (the same order: no square root per candidate, only for the three kept).
    int32_t best[3] = {-1, -1, -1};
    double bestd[3] = {INFINITY, INFINITY, INFINITY};
    for (int32_t c = model.load_candidate_offsets[hub]; c < model.load_candidate_offsets[hub + 1]; ++c) {
      const int32_t a = model.load_candidates[c];
      const double d = (row(state.position, a) - p).squaredNorm();
      int32_t slot = 3;
      while (slot > 0 && d < bestd[slot - 1]) --slot;
      if (slot == 3) continue;
      for (int32_t m = 2; m > slot; --m) { best[m] = best[m - 1]; bestd[m] = bestd[m - 1]; }
      best[slot] = a;
      bestd[slot] = d;
    }
    double wsum = 0.0, w[3] = {0, 0, 0};
    for (int m = 0; m < 3; ++m) {
      if (best[m] < 0) continue;
      w[m] = 1.0 / std::max(std::sqrt(bestd[m]), 1e-6);
      wsum += w[m];
    }
    if (!(wsum > 0)) continue;
    for (int m = 0; m < 3; ++m) {
      if (best[m] < 0) continue;
      state.external.row(best[m]) += (w[m] / wsum) * pf.force_mN.transpose();
    }
    ++applied;
  }
  return applied;
}

void build_dal(const CenterlineModel& model, CenterlineState& state, const Vec3& direction) {
  release_dal(model, state);
  const double len = direction.norm();
  state.solver_pattern_dirty = true;
  state.factor_valid = false;
  state.history_valid = false;
  if (!(len > 0) || !std::isfinite(len)) return;
  const Vec3 f = direction / len;
  state.dal_direction = f;
  state.dal_active = true;
  int32_t ns = 0;
  auto add_spring = [&](int32_t i, int32_t j) {
    state.dal_spring_nodes(ns, 0) = i;
    state.dal_spring_nodes(ns, 1) = j;
    state.dal_rest_length[ns] = (row(state.position, i) - row(state.position, j)).norm();
    ++ns;
  };
  auto vnode = [&model](int32_t a, int side) { return model.natom + 2 * a + side; };
  // Which atoms get virtual atoms: those within dal_reach_springs of a loaded atom (breadth-first
  // over the springs from every atom with a force), or all.
  const int32_t reach = model.options.dal_reach_springs;
  int32_t head = 0, tail = 0;
  for (int32_t a = 0; a < model.natom; ++a) {
    state.dal_hops[a] = -1;
    if (reach > 0 && state.external.row(a).squaredNorm() > 0) {
      state.dal_hops[a] = 0;
      state.dal_queue[tail++] = a;
    }
  }
  if (tail == 0) {
    for (int32_t a = 0; a < model.natom; ++a) state.dal_hops[a] = 0;
  } else {
    while (head < tail) {
      const int32_t x = state.dal_queue[head++];
      if (state.dal_hops[x] >= reach) continue;
      for (int32_t c = model.neighbour_offsets[x]; c < model.neighbour_offsets[x + 1]; ++c) {
        const int32_t y = model.neighbours[c];
        if (state.dal_hops[y] < 0) {
          state.dal_hops[y] = state.dal_hops[x] + 1;
          state.dal_queue[tail++] = y;
        }
      }
    }
  }
  for (int32_t a = 0; a < model.natom; ++a) {
    for (int side = 0; side < 2; ++side) state.node_inv_mass[vnode(a, side)] = 0.0;
    if (state.dal_hops[a] < 0) continue;
    const Vec3 t = atom_tangent(model, state.position, a);
    Vec3 e = f - f.dot(t) * t;
    const double el = e.norm();
    if (el < 0.2) continue;  // force (nearly) along the centerline: no layer here
    e /= el;
    const double offset = model.options.dal_offset_radius_factor * model.radius[a];
    for (int side = 0; side < 2; ++side) {
      const int32_t v = vnode(a, side);
      const double sign = side == 0 ? 1.0 : -1.0;
      state.position.row(v) = state.position.row(a) + (sign * offset) * e.transpose();
      state.velocity.row(v) = state.velocity.row(a);
      state.force.row(v).setZero();
      state.node_inv_mass[v] = 1.0 / (model.options.dal_mass_factor * model.mass[a]);
      add_spring(a, v);
    }
  }
  for (int32_t s = 0; s < model.nspring; ++s) {
    const int32_t i = model.spring_atoms(s, 0), j = model.spring_atoms(s, 1);
    for (int side = 0; side < 2; ++side) {
      const int32_t vi = vnode(i, side), vj = vnode(j, side);
      const bool has_i = state.node_inv_mass[vi] > 0, has_j = state.node_inv_mass[vj] > 0;
      if (has_i && has_j) add_spring(vi, vj);
      if (has_j) add_spring(i, vj);
      if (has_i) add_spring(j, vi);
    }
  }
  state.ndal_spring = ns;
}

void release_dal(const CenterlineModel& model, CenterlineState& state) {
  state.solver_pattern_dirty = true;
  state.factor_valid = false;
  state.history_valid = false;
  state.dal_active = false;
  state.ndal_spring = 0;
  state.dal_direction.setZero();
  for (int32_t v = model.natom; v < model.natom + model.nvirtual_capacity; ++v) {
    state.node_inv_mass[v] = 0.0;
    state.velocity.row(v).setZero();
    state.force.row(v).setZero();
  }
}

CenterlineEnergy centerline_energy(const CenterlineModel& model, const CenterlineState& state) {
  CenterlineEnergy e;
  const int32_t nlive = live_nodes(model, state);
  for (int32_t i = 0; i < nlive; ++i) {
    const double im = state.node_inv_mass[i];
    if (im > 0) e.kinetic += 0.5 / im * state.velocity.row(i).squaredNorm();
  }
  for (int32_t s = 0; s < model.nspring; ++s)
    e.spring += kernels::spring_energy(row(state.position, model.spring_atoms(s, 0)),
                                       row(state.position, model.spring_atoms(s, 1)),
                                       model.spring_stiffness[s], model.spring_rest_length[s]);
  for (int32_t g = 0; g < model.nangular; ++g) {
    const Vec3 xa = row(state.position, model.angular_atoms(g, 0)), xb = row(state.position, model.angular_atoms(g, 1)),
               xc = row(state.position, model.angular_atoms(g, 2));
    e.angular += model.angular_directional[g]
                     ? kernels::directional_angular_energy(xa, xb, xc, model.angular_stiffness[g], row(state.angular_target, g))
                     : kernels::cosine_angular_energy(xa, xb, xc, model.angular_stiffness[g], model.angular_rest_angle[g]);
  }
  for (int32_t a = 0; a < model.natom; ++a)
    e.ret += kernels::return_spring_energy(row(state.position, a), row(model.rest_position, a),
                                           model.return_stiffness[a]);
  if (state.dal_active)
    for (int32_t s = 0; s < state.ndal_spring; ++s)
      e.dal += kernels::spring_energy(row(state.position, state.dal_spring_nodes(s, 0)),
                                      row(state.position, state.dal_spring_nodes(s, 1)),
                                      model.dal_spring_stiffness, state.dal_rest_length[s]);
  return e;
}

}  // namespace vessel::runtime
