// The implicit step of the deformable centerline (MMOptions::centerline_integrator =
// implicit_euler, the default): one linearised implicit step per call, as the mass-spring models
// do (Baraff and Witkin 1998), but solved directly, since the system is small and narrow.
// Backward Euler on the first step of a run, then BDF2 (MMOptions::centerline_bdf2):
//
//   backward Euler: (M (1 + h d) + h² K) v⁺ = M v + h f(x),                 x⁺ = x + h v⁺
//   BDF2 (h' = 2h/3): (M (1 + h' d) + h'² K) v⁺ = M v̂ + h' (f(x) − K (x − x₋)/3),
//                     v̂ = (4 v − v₋)/3,  x⁺ = (4 x − x₋)/3 + h' v⁺
//
// f the centerline's forces (springs eq. (1), angular, return and DAL springs, the global load),
// d the mass-proportional damping of eq. (1) and K a positive semi-definite approximation of
// −∂f/∂x: each spring's k [n nᵀ + max(0, 1 − l0/l)(I − n nᵀ)] (the compressive transverse term
// dropped, as in runtime/integrator.cpp), the Gauss–Newton part k JᵀJ of each angular spring
// (J = ∂kb/∂x for the directional form, ∂cos φ/∂x for the cosine form; the residual's curvature
// term dropped) and k_r I for each return spring. The matrix is symmetric positive definite.
//
// Ordering and solver: one 3-vector unknown (a 3x3 block row) per live, unpinned node, grouped
// atom by atom along CenterlineModel::solve_order (a reverse Cuthill–McKee order of the atom
// graph whose edges are the springs and the ends of the angular springs), each atom's live
// virtual atoms before it. An element couples only atoms at most two springs apart, so a block
// row's profile reaches back at most about two atom groups. A block profile LDLᵀ
// (kernels/profile_ldlt.h) has no fill outside that profile, so the factor lives in a buffer
// sized once (CenterlineModel::envelope_capacity, the profile with every virtual atom live). The
// pattern (which nodes are unknowns, the profile, where each element's blocks go) is rebuilt
// only when a DAL is built or dropped (CenterlineState::solver_pattern_dirty).
//
// Lagged Jacobian: K is re-assembled and the matrix re-factorized only when some spring has moved
// more than its tolerance since the last assembly (the stale test, done in the force pass:
// centerline_forces_and_stale_test) or h' changed; the forces
// f(x) are exact every step, so equilibria are exact. No allocation, no throw.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "runtime/avx2_clone.h"
#include "runtime/deformable_centerline.h"
#include "runtime/kernels/angular_spring.h"
#include "runtime/kernels/profile_ldlt.h"
#include "runtime/kernels/spring.h"

namespace vessel::runtime {

namespace {

// The live unknowns (one 3x3 block row per live, unpinned node) and the block profile for the
// given node masses and DAL springs. node_slot (nnode), first (nnode), start (nnode + 1).
// Returns the number of block rows; start[nslot] is the profile size in blocks. No allocation.
int32_t build_pattern(const CenterlineModel& model, const double* node_inv_mass, bool dal_active,
                      const int32_t* dal_pairs, int32_t ndal, int32_t* node_slot, int32_t* first, int32_t* start) {
  const int32_t nnode = model.natom + model.nvirtual_capacity;
  for (int32_t i = 0; i < nnode; ++i) node_slot[i] = -1;
  int32_t nslot = 0;
  for (int32_t o = 0; o < model.natom; ++o) {
    const int32_t a = model.solve_order[o];
    if (dal_active)
      for (int side = 0; side < 2; ++side) {
        const int32_t v = model.natom + 2 * a + side;
        if (node_inv_mass[v] > 0) node_slot[v] = nslot++;
      }
    if (node_inv_mass[a] > 0) node_slot[a] = nslot++;
  }
  for (int32_t r = 0; r < nslot; ++r) first[r] = r;
  auto couple = [&](int32_t p, int32_t q) {
    const int32_t sp = node_slot[p], sq = node_slot[q];
    if (sp < 0 || sq < 0) return;
    const int32_t hi = std::max(sp, sq);
    first[hi] = std::min(first[hi], std::min(sp, sq));
  };
  for (int32_t s = 0; s < model.nspring; ++s) couple(model.spring_atoms(s, 0), model.spring_atoms(s, 1));
  for (int32_t g = 0; g < model.nangular; ++g) {
    const int32_t a = model.angular_atoms(g, 0), b = model.angular_atoms(g, 1), c = model.angular_atoms(g, 2);
    couple(a, b);
    couple(b, c);
    couple(a, c);
  }
  if (dal_active)
    for (int32_t s = 0; s < ndal; ++s) couple(dal_pairs[2 * s], dal_pairs[2 * s + 1]);
  start[0] = 0;
  for (int32_t r = 0; r < nslot; ++r) start[r + 1] = start[r] + (r - first[r] + 1);
  return nslot;
}

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// The solve with the factor below also gets an AVX2 clone (runtime/avx2_clone.h), as the
// reconstruction's loops do: the same bits as the SSE2 one.

#if defined(__GNUC__) || defined(__clang__)
// kernels::block_profile_ldlt_solve with the three components of a block row as the lanes of one
// 4-double vector (GCC/Clang vector extensions; two SSE2 registers in the default clone, one AVX
// register in the AVX2 clone), so a 3x3 block costs 3 vector products and 3 sums instead of 9
// and 9. Every lane does the scalar kernel's operations in its order ((a0 y0 + a1 y1) + a2 y2,
// then the subtraction; no reassociation, no FMA), so the result is the kernel's bit for bit.
// `columns` holds each factor block transposed (its columns contiguous: the forward and diagonal
// passes need a column per component of y), `rows` the factor as factorized (rows contiguous:
// the backward pass); both are read 4 doubles at a time from 3-double offsets, so each has at
// least 3 readable doubles past its last block (the 4th lane is never used). x4 (4 per block
// row, lane 3 scratch) holds b on entry and the solution on return.
constexpr int kRhsStride = 4;  // values per block row of the solve's right-hand side
typedef double Lane4 __attribute__((vector_size(32)));
// The same vector at any double's address (unaligned; may alias the doubles it overlays).
typedef double Lane4At __attribute__((vector_size(32), aligned(8), may_alias));
#define VESSEL_LANES(p) (*reinterpret_cast<const Lane4At*>(p))
VESSEL_AVX2_CLONE void lane_profile_solve(int32_t n, const int32_t* __restrict first, const int32_t* __restrict start,
                                          const double* __restrict columns, const double* __restrict rows,
                                          double* __restrict x4) {
  for (int32_t r = 0; r < n; ++r) {  // L y = b, then z = D⁻¹ y
    const int32_t fr = first[r];
    const double* c = columns + 9 * start[r];
    Lane4 s = VESSEL_LANES(x4 + 4 * r);
    for (int32_t k = fr; k < r; ++k, c += 9) {
      const double* y = x4 + 4 * k;
      s -= VESSEL_LANES(c) * y[0] + VESSEL_LANES(c + 3) * y[1] + VESSEL_LANES(c + 6) * y[2];
    }
    *reinterpret_cast<Lane4At*>(x4 + 4 * r) = s;
  }
  for (int32_t r = 0; r < n; ++r) {
    const double* dinv = columns + 9 * (start[r + 1] - 1);
    const double* y = x4 + 4 * r;
    const Lane4 z = VESSEL_LANES(dinv) * y[0] + VESSEL_LANES(dinv + 3) * y[1] + VESSEL_LANES(dinv + 6) * y[2];
    *reinterpret_cast<Lane4At*>(x4 + 4 * r) = z;
  }
  for (int32_t r = n - 1; r >= 0; --r) {  // Lᵀ x = z
    const int32_t fr = first[r];
    const double* l = rows + 9 * start[r];
    const double x0 = x4[4 * r], x1 = x4[4 * r + 1], x2 = x4[4 * r + 2];
    for (int32_t k = fr; k < r; ++k, l += 9) {
      *reinterpret_cast<Lane4At*>(x4 + 4 * k) =
          VESSEL_LANES(x4 + 4 * k) - (VESSEL_LANES(l) * x0 + VESSEL_LANES(l + 3) * x1 + VESSEL_LANES(l + 6) * x2);
    }
  }
}
#undef VESSEL_LANES
#else
constexpr int kRhsStride = 3;
#endif

// Solves with the factor in state.solver_envelope (and its transposed copy), in place on rhs
// (kRhsStride values per block row: state.solver_lanes for the vector solve, lane 3 unused):
// kernels::block_profile_ldlt_solve's result bit for bit.
void solve_with_factor(CenterlineState& state, double* rhs) {
#if defined(__GNUC__) || defined(__clang__)
  lane_profile_solve(state.nslot, state.slot_first.data(), state.slot_start.data(), state.solver_factor_columns.data(),
                     state.solver_envelope.data(), rhs);
#else
  kernels::block_profile_ldlt_solve(state.nslot, state.slot_first.data(), state.slot_start.data(),
                                    state.solver_envelope.data(), rhs);
#endif
}

inline Vec3 node(const double* x, int32_t i) { return Vec3(x[3 * i], x[3 * i + 1], x[3 * i + 2]); }
inline Mat3 cross_matrix(const Vec3& v) {
  Mat3 m;
  m << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return m;
}

// Block location code of element_block for the block (rows of node p, columns of node q).
inline int32_t block_code(const int32_t* node_slot, const int32_t* first, const int32_t* start, int32_t p, int32_t q) {
  const int32_t sp = node_slot[p], sq = node_slot[q];
  if (sp < 0 || sq < 0) return -1;
  if (sp >= sq) return (9 * (start[sp] + sq - first[sp])) << 1;
  return ((9 * (start[sq] + sp - first[sq])) << 1) | 1;
}

// Adds scale · B (B(i, j) = b[3 i + j]) at a block code (transposed when the code says so).
inline void add_block(double* blocks, int32_t code, const double* b, double scale) {
  if (code < 0) return;
  double* out = blocks + (code >> 1);
  if (code & 1) {
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) out[3 * i + j] += scale * b[3 * j + i];
  } else {
    for (int k = 0; k < 9; ++k) out[k] += scale * b[k];
  }
}

// h² K of a spring of eq. (1) between nodes i and j into its three blocks (ii, jj, ij; K
// symmetric so no transposition is needed).
inline void spring_element(const double* x, double* blocks, const int32_t* code, double h2, int32_t i, int32_t j,
                           double k, double l0) {
  const double d0 = x[3 * i] - x[3 * j], d1 = x[3 * i + 1] - x[3 * j + 1], d2 = x[3 * i + 2] - x[3 * j + 2];
  const double length = std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
  if (!(length > kernels::kDegenerateLengthMm)) return;
  const double inv = 1.0 / length;
  const double n[3] = {d0 * inv, d1 * inv, d2 * inv};
  const double alpha = std::max(0.0, 1.0 - l0 * inv);  // transverse term, tension only
  const double axial = k * (1.0 - alpha), transverse = k * alpha;
  // K = axial n nᵀ + transverse I.
  double b[9];
  for (int r = 0; r < 3; ++r) {
    for (int q = 0; q < 3; ++q) b[3 * r + q] = h2 * axial * n[r] * n[q];
    b[4 * r] += h2 * transverse;
  }
  if (code[0] >= 0) { double* o = blocks + (code[0] >> 1); for (int q = 0; q < 9; ++q) o[q] += b[q]; }
  if (code[1] >= 0) { double* o = blocks + (code[1] >> 1); for (int q = 0; q < 9; ++q) o[q] += b[q]; }
  if (code[2] >= 0) { double* o = blocks + (code[2] >> 1); for (int q = 0; q < 9; ++q) o[q] -= b[q]; }
}

// An angular spring on (a, b, c) with the 3x9 Jacobian J = [Ja Jb Jc] of its residual:
// Gauss–Newton stiffness h² k JᵀJ into its six blocks (aa, bb, cc, ba, ca, cb).
inline void gauss_newton_element(double* blocks, const int32_t* code, double h2, const Mat3 (&jac)[3], double k) {
  constexpr int kPairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {1, 0}, {2, 0}, {2, 1}};
  for (int e = 0; e < 6; ++e) {
    if (code[e] < 0) continue;
    const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> jtj = jac[kPairs[e][0]].transpose() * jac[kPairs[e][1]];
    add_block(blocks, code[e], jtj.data(), h2 * k);
  }
}

// Directional angular spring (kernels::directional_angular_force): J = ∂kb/∂x, with
// J1 = ∂kb/∂e1 = −(2/D)[e2]× − kb ∂D/∂e1ᵀ/D and J2 = ∂kb/∂e2 = (2/D)[e1]× − kb ∂D/∂e2ᵀ/D,
// Ja = −J1, Jb = J1 − J2, Jc = J2 (independent of the target, so of the force's residual).
inline void directional_element(const double* x, double* blocks, const int32_t* code, double h2, int32_t a,
                                int32_t b, int32_t c, double k) {
  const Vec3 e1 = node(x, b) - node(x, a), e2 = node(x, c) - node(x, b);
  const double l1 = e1.norm(), l2 = e2.norm();
  if (!(l1 > kernels::kAngularDegenerateArmMm) || !(l2 > kernels::kAngularDegenerateArmMm)) return;
  const Vec3 cr = e1.cross(e2);
  const double raw = l1 * l2 + e1.dot(e2);
  const bool floored = raw < kernels::kFoldFloor * l1 * l2;
  const double den = floored ? kernels::kFoldFloor * l1 * l2 : raw;
  const Vec3 kb = (2.0 / den) * cr;
  const Vec3 dd1 = floored ? Vec3(kernels::kFoldFloor * l2 / l1 * e1) : Vec3(l2 / l1 * e1 + e2);
  const Vec3 dd2 = floored ? Vec3(kernels::kFoldFloor * l1 / l2 * e2) : Vec3(l1 / l2 * e2 + e1);
  const Mat3 j1 = (-2.0 / den) * cross_matrix(e2) - (1.0 / den) * kb * dd1.transpose();
  const Mat3 j2 = (2.0 / den) * cross_matrix(e1) - (1.0 / den) * kb * dd2.transpose();
  const Mat3 jac[3] = {-j1, j1 - j2, j2};
  gauss_newton_element(blocks, code, h2, jac, k);
}

// Cosine angular spring (kernels::cosine_angular_force): the rank-one Gauss–Newton stiffness
// (k/s0²) ∇cos ∇cosᵀ.
inline void cosine_element(const double* x, double* blocks, const int32_t* code, double h2, int32_t a, int32_t b,
                           int32_t c, double k, double phi0) {
  const Vec3 pa = node(x, a) - node(x, b), pc = node(x, c) - node(x, b);
  const double la = pa.norm(), lc = pc.norm();
  if (!(la > kernels::kAngularDegenerateArmMm) || !(lc > kernels::kAngularDegenerateArmMm)) return;
  const Vec3 ua = pa / la, uc = pc / lc;
  const double cosphi = ua.dot(uc);
  const double s0 = std::max(std::sin(phi0) * std::sin(phi0), 0.01);
  const double ks = k / s0;
  const Vec3 ga = (uc - cosphi * ua) / la, gc = (ua - cosphi * uc) / lc, gb = -ga - gc;
  // Rank one: J has the single row ∇cos, stored as the first row of each 3x3 block.
  Mat3 jac[3] = {Mat3::Zero(), Mat3::Zero(), Mat3::Zero()};
  jac[0].row(0) = ga.transpose();
  jac[1].row(0) = gb.transpose();
  jac[2].row(0) = gc.transpose();
  gauss_newton_element(blocks, code, h2, jac, ks);
}

// Block codes of every element (CenterlineState::element_block) for the current pattern.
void locate_element_blocks(const CenterlineModel& model, CenterlineState& state) {
  const int32_t* slot = state.node_slot.data();
  const int32_t* first = state.slot_first.data();
  const int32_t* start = state.slot_start.data();
  int32_t* code = state.element_block.data();
  auto pair3 = [&](int32_t* out, int32_t i, int32_t j) {
    out[0] = block_code(slot, first, start, i, i);
    out[1] = block_code(slot, first, start, j, j);
    out[2] = block_code(slot, first, start, i, j);
  };
  for (int32_t s = 0; s < model.nspring; ++s) pair3(code + 3 * s, model.spring_atoms(s, 0), model.spring_atoms(s, 1));
  int32_t* ang = code + 3 * model.nspring;
  for (int32_t g = 0; g < model.nangular; ++g) {
    const int32_t n[3] = {model.angular_atoms(g, 0), model.angular_atoms(g, 1), model.angular_atoms(g, 2)};
    constexpr int kPairs[6][2] = {{0, 0}, {1, 1}, {2, 2}, {1, 0}, {2, 0}, {2, 1}};
    for (int e = 0; e < 6; ++e) ang[6 * g + e] = block_code(slot, first, start, n[kPairs[e][0]], n[kPairs[e][1]]);
  }
  int32_t* dal = ang + 6 * model.nangular;
  for (int32_t s = 0; s < state.ndal_spring; ++s)
    pair3(dal + 3 * s, state.dal_spring_nodes(s, 0), state.dal_spring_nodes(s, 1));
  int32_t* diag = dal + 3 * model.ndal_spring_capacity;
  for (int32_t i = 0; i < model.natom + model.nvirtual_capacity; ++i) diag[i] = block_code(slot, first, start, i, i);
}

}  // namespace

std::vector<int32_t> centerline_solve_order(const CenterlineModel& model) {
  const int32_t n = model.natom;
  // Atom graph: springs and angular-spring ends (the couplings of the matrix between atoms).
  std::vector<std::vector<int32_t>> adj(size_t(std::max(n, 0)));
  auto link = [&](int32_t p, int32_t q) {
    if (p == q) return;
    adj[size_t(p)].push_back(q);
    adj[size_t(q)].push_back(p);
  };
  for (int32_t s = 0; s < model.nspring; ++s) link(model.spring_atoms(s, 0), model.spring_atoms(s, 1));
  for (int32_t g = 0; g < model.nangular; ++g) link(model.angular_atoms(g, 0), model.angular_atoms(g, 2));
  for (auto& l : adj) {
    std::sort(l.begin(), l.end());
    l.erase(std::unique(l.begin(), l.end()), l.end());
  }
  // Reverse Cuthill–McKee per connected component, from a pseudo-peripheral atom (the last atom
  // reached by a breadth-first search, twice).
  std::vector<int32_t> order, level(size_t(n), -1);
  std::vector<char> placed(size_t(n), 0);
  auto bfs_last = [&](int32_t root) {
    std::fill(level.begin(), level.end(), -1);
    std::vector<int32_t> queue{root};
    level[size_t(root)] = 0;
    for (size_t h = 0; h < queue.size(); ++h)
      for (int32_t y : adj[size_t(queue[h])])
        if (level[size_t(y)] < 0) { level[size_t(y)] = level[size_t(queue[h])] + 1; queue.push_back(y); }
    return queue.back();
  };
  for (int32_t seed = 0; seed < n; ++seed) {
    if (placed[size_t(seed)]) continue;
    const int32_t start = bfs_last(bfs_last(seed));
    std::vector<int32_t> component{start};
    placed[size_t(start)] = 1;
    for (size_t h = 0; h < component.size(); ++h) {
      std::vector<int32_t> next;
      for (int32_t y : adj[size_t(component[h])])
        if (!placed[size_t(y)]) { placed[size_t(y)] = 1; next.push_back(y); }
      std::sort(next.begin(), next.end(), [&](int32_t p, int32_t q) {
        return adj[size_t(p)].size() != adj[size_t(q)].size() ? adj[size_t(p)].size() < adj[size_t(q)].size() : p < q;
      });
      component.insert(component.end(), next.begin(), next.end());
    }
    order.insert(order.end(), component.rbegin(), component.rend());
  }
  return order;
}

int32_t centerline_envelope_capacity(const CenterlineModel& model) {
  const int32_t nnode = model.natom + model.nvirtual_capacity;
  std::vector<double> inv_mass(size_t(nnode), 1.0);
  // Every DAL spring build_dal can make (CenterlineModel::ndal_spring_capacity).
  std::vector<int32_t> pairs;
  auto vnode = [&model](int32_t a, int side) { return model.natom + 2 * a + side; };
  for (int32_t a = 0; a < model.natom; ++a)
    for (int side = 0; side < 2; ++side) pairs.insert(pairs.end(), {a, vnode(a, side)});
  for (int32_t s = 0; s < model.nspring; ++s) {
    const int32_t i = model.spring_atoms(s, 0), j = model.spring_atoms(s, 1);
    for (int side = 0; side < 2; ++side)
      pairs.insert(pairs.end(), {vnode(i, side), vnode(j, side), i, vnode(j, side), j, vnode(i, side)});
  }
  std::vector<int32_t> node_slot(static_cast<size_t>(nnode)), first(static_cast<size_t>(nnode)),
      start(static_cast<size_t>(nnode + 1));
  const int32_t nslot = build_pattern(model, inv_mass.data(), true, pairs.data(), int32_t(pairs.size() / 2),
                                      node_slot.data(), first.data(), start.data());
  return 9 * start[size_t(nslot)];
}

namespace {

// K (the stiffness approximation, without mass or h) into state.solver_stiffness, at the
// current positions.
void assemble_stiffness(const CenterlineModel& model, CenterlineState& state) {
  double* blocks = state.solver_stiffness.data();
  const int32_t nvalues = 9 * state.slot_start[state.nslot];
  for (int32_t k = 0; k < nvalues; ++k) blocks[k] = 0.0;
  const double* x = state.position.data();
  const int32_t* code = state.element_block.data();
  const int32_t* angular_code = code + 3 * model.nspring;
  const int32_t* dal_code = angular_code + 6 * model.nangular;
  const int32_t* diag_code = dal_code + 3 * model.ndal_spring_capacity;
  const int32_t* ends = model.spring_atoms.data();  // row-major (nspring x 2)
  for (int32_t s = 0; s < model.nspring; ++s)
    spring_element(x, blocks, code + 3 * s, 1.0, ends[2 * s], ends[2 * s + 1], model.spring_stiffness[s],
                   model.spring_rest_length[s]);
  for (int32_t g = 0; g < model.nangular; ++g) {
    const int32_t a = model.angular_atoms(g, 0), b = model.angular_atoms(g, 1), c = model.angular_atoms(g, 2);
    if (model.angular_directional[g])
      directional_element(x, blocks, angular_code + 6 * g, 1.0, a, b, c, model.angular_stiffness[g]);
    else
      cosine_element(x, blocks, angular_code + 6 * g, 1.0, a, b, c, model.angular_stiffness[g],
                     model.angular_rest_angle[g]);
  }
  if (state.dal_active) {
    const int32_t* dal = state.dal_spring_nodes.data();  // row-major (capacity x 2)
    for (int32_t s = 0; s < state.ndal_spring; ++s)
      spring_element(x, blocks, dal_code + 3 * s, 1.0, dal[2 * s], dal[2 * s + 1], model.dal_spring_stiffness,
                     state.dal_rest_length[s]);
  }
  for (int32_t a = 0; a < model.natom; ++a) {
    if (diag_code[a] < 0) continue;
    double* block = blocks + (diag_code[a] >> 1);
    block[0] += model.return_stiffness[a];
    block[4] += model.return_stiffness[a];
    block[8] += model.return_stiffness[a];
  }
  double* reference = state.factor_spring_vector.data();  // row-major
  auto keep_vector = [&](int32_t row, int32_t i, int32_t j) {
    for (int q = 0; q < 3; ++q) reference[3 * row + q] = x[3 * i + q] - x[3 * j + q];
  };
  for (int32_t s = 0; s < model.nspring; ++s) keep_vector(s, ends[2 * s], ends[2 * s + 1]);
  if (state.dal_active) {
    const int32_t* dal = state.dal_spring_nodes.data();
    for (int32_t s = 0; s < state.ndal_spring; ++s) keep_vector(model.nspring + s, dal[2 * s], dal[2 * s + 1]);
  }
}

// The factor of M (1 + h' d) + h'² K into state.solver_envelope.
void factorize(const CenterlineModel& model, CenterlineState& state, double hp) {
  const int32_t nnode = state.dal_active ? model.natom + model.nvirtual_capacity : model.natom;
  const int32_t nvalues = 9 * state.slot_start[state.nslot];
  const double* k = state.solver_stiffness.data();
  double* a = state.solver_envelope.data();
  const double h2 = hp * hp;
  for (int32_t q = 0; q < nvalues; ++q) a[q] = h2 * k[q];
  const int32_t* diag_code =
      state.element_block.data() + 3 * model.nspring + 6 * model.nangular + 3 * model.ndal_spring_capacity;
  for (int32_t i = 0; i < nnode; ++i) {
    if (state.node_slot[i] < 0) continue;
    const double m = (1.0 / state.node_inv_mass[i]) * (1.0 + hp * model.damping_per_s);
    double* block = a + (diag_code[i] >> 1);
    block[0] += m;
    block[4] += m;
    block[8] += m;
  }
  state.pivot_fixes += kernels::block_profile_ldlt_factor(state.nslot, state.slot_first.data(), state.slot_start.data(), a);
  // Each block transposed, for solve_with_factor's forward and diagonal passes.
  double* columns = state.solver_factor_columns.data();
  for (int32_t b = 0; b < nvalues; b += 9)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) columns[b + 3 * j + i] = a[b + 3 * i + j];
  state.factor_h = hp;
  state.factor_valid = true;
  ++state.refactorizations;
}

// Has any spring turned or stretched by more than its tolerance since K was assembled? A lagged
// K is stable while the stiffness it misses stays small against the mass term (for one spring of
// stiffness k turned by θ the error has eigenvalues ≈ ±k θ, against m/h'² on the diagonal), so
// the tolerance on |Δ(x_i − x_j)|/l0 is strain · min(1, m/(k h'²)), m the lighter node's mass:
// `strain` for the vessel's springs at 1 ms, much less for very stiff springs or large steps
// (measured: tests/runtime/mm_centerline_test.cpp StiffnessRatioOf1e4BetweenSprings kept
// ringing with the plain strain rule). The DAL's springs have their own, looser strain
// (MMOptions::dal_jacobian_refresh_strain).
//
// The tolerances depend only on the springs, the node masses and h', so they are computed once
// per pattern and h' (update_refresh_tolerances) and the test per step is a squared distance
// against a stored square (the same numbers as computing them each step).
void update_refresh_tolerances(const CenterlineModel& model, CenterlineState& state, double strain, double hp) {
  const double* im = state.node_inv_mass.data();
  const double h2 = hp * hp;
  auto tolerance2 = [&](int32_t i, int32_t j, double l0, double k, double strain_limit) {
    const double stiffness = k * h2 * std::max(im[i], im[j]);
    const double tolerance = strain_limit * l0 * (stiffness > 1.0 ? 1.0 / stiffness : 1.0);
    return tolerance * tolerance;
  };
  double* tol2 = state.refresh_tolerance2.data();
  const int32_t* ends = model.spring_atoms.data();
  for (int32_t s = 0; s < model.nspring; ++s)
    tol2[s] = tolerance2(ends[2 * s], ends[2 * s + 1], model.spring_rest_length[s], model.spring_stiffness[s], strain);
  if (state.dal_active) {
    const double dal_strain = std::max(0.0, model.options.dal_jacobian_refresh_strain);
    const int32_t* dal = state.dal_spring_nodes.data();
    for (int32_t s = 0; s < state.ndal_spring; ++s)
      tol2[model.nspring + s] =
          tolerance2(dal[2 * s], dal[2 * s + 1], state.dal_rest_length[s], model.dal_spring_stiffness, dal_strain);
  }
  state.refresh_tolerance_h = hp;
}

}  // namespace

void advance_centerline_implicit(const CenterlineModel& model, CenterlineState& state, double h) {
  if (state.solver_pattern_dirty) {
    state.nslot = build_pattern(model, state.node_inv_mass.data(), state.dal_active, state.dal_spring_nodes.data(),
                                state.ndal_spring, state.node_slot.data(), state.slot_first.data(),
                                state.slot_start.data());
    locate_element_blocks(model, state);
    // Node masses of the step's mass terms (the same 1/m each step; inf for a node that is no
    // unknown, never read).
    for (int32_t i = 0; i < model.natom + model.nvirtual_capacity; ++i)
      state.node_mass[i] = 1.0 / state.node_inv_mass[i];
    state.solver_pattern_dirty = false;
    state.factor_valid = false;
    state.history_valid = false;
    state.refresh_tolerance_h = 0.0;  // the masses or the DAL springs changed
  }
  const int32_t nnode = state.dal_active ? model.natom + model.nvirtual_capacity : model.natom;
  const int32_t* slot = state.node_slot.data();
  double* x = state.position.data();
  double* v = state.velocity.data();
  double* xp = state.previous_position.data();
  double* vp = state.previous_velocity.data();

  // BDF2 needs the previous step of the same run: same dt, and the positions as that step left
  // them (a snap to rest, a guard reset or a caller's edit restarts with backward Euler).
  bool bdf2 = model.options.centerline_bdf2 && state.history_valid && std::abs(state.previous_h - h) <= 1e-9 * h;
  if (bdf2) {
    const double* xs = state.stepped_position.data();
    // Bitwise (the positions were copied from x): memcmp is vectorised, the element loop was not.
    bdf2 = std::memcmp(x, xs, sizeof(double) * size_t(3 * nnode)) == 0;
  }
  const double hp = bdf2 ? 2.0 * h / 3.0 : h;  // BDF2: x+ = (4 x − x₋)/3 + (2h/3) v+

  // Lagged Jacobian (MMOptions::jacobian_refresh_strain). The forces at x_n (needed below) do not
  // depend on the factor, so they come first, and their pass over the springs also does the
  // stale test (the test the separate pass did before session 10, on the differences the
  // forces form anyway; the same decision, ~2.5k instructions fewer per update on the aorta,
  // ~1.5k on the artificial vessel).
  const double strain = model.options.jacobian_refresh_strain;
  if (strain > 0 && state.refresh_tolerance_h != hp) update_refresh_tolerances(model, state, strain, hp);
  const bool need_stale_test = state.factor_valid && strain > 0;
  bool stale = false;
  if (need_stale_test)
    stale = centerline_forces_and_stale_test(model, state, state.factor_spring_vector.data(),
                                             state.refresh_tolerance2.data());
  else
    centerline_forces(model, state);
  if (!state.factor_valid || !(strain > 0) || stale) {
    assemble_stiffness(model, state);
    factorize(model, state, hp);
  } else if (state.factor_h != hp) {
    factorize(model, state, hp);
  }

  // The right-hand side (forces at x_n above):
  //   backward Euler: (M (1 + h d) + h² K) v+ = M v + h f
  //   BDF2:           (M (1 + h' d) + h'² K) v+ = M v̂ + h' (f − K w),  v̂ = (4 v − v₋)/3, w = (x − x₋)/3
  // (K linearises f about x_n: f(x+) ≈ f − K (x+ − x_n), x+ − x_n = w + h' v+). With
  // A = M (1 + h' d) + h'² K, the matrix factorized, h' K w = (A − M (1 + h' d)) w / h', so
  //   v+ = A⁻¹ (M v̂ + h' f + M (1 + h' d) w / h') − w / h'
  // the same step without the product K w (exact algebra; the result differs by round-off).
  const double* f = state.force.data();
  double* rhs = kRhsStride == 4 ? state.solver_lanes.data() : state.solver_rhs.data();
  const double inv_hp = 1.0 / hp;
  const double* mass = state.node_mass.data();
  double* shift = state.bdf2_shift.data();  // w, kept for the update below
  // Multiplications by 1/3 and by (1 + h' d)/h' instead of divisions (~650 divisions per update
  // with a DAL: ~1 µs of divider throughput; the results change by round-off only).
  constexpr double third = 1.0 / 3.0;
  const double damping_over_hp = (1.0 + hp * model.damping_per_s) * inv_hp;  // md / (m h')
  // The right-hand side goes straight into the vector solve's lanes (kRhsStride values per
  // block row, the 4th 0), and Δv comes back there. Backward Euler and BDF2 in separate loops
  // (no per-value selects).
  for (int32_t i = 0; i < nnode; ++i) {
    const int32_t si = slot[i];
    if (si < 0) continue;
    double* ri = rhs + kRhsStride * si;
    if (kRhsStride == 4) ri[kRhsStride - 1] = 0.0;
    const double m = mass[i];
    if (bdf2) {
      const double m_third = m * third, md_hp = m * damping_over_hp;  // M/3 and the diagonal of A's mass part / h'
      for (int k = 0; k < 3; ++k) {
        const int32_t q = 3 * i + k;
        shift[q] = (x[q] - xp[q]) * third;
        ri[k] = m_third * (4.0 * v[q] - vp[q]) + hp * f[q] + md_hp * shift[q];
      }
    } else {
      for (int k = 0; k < 3; ++k) {
        const int32_t q = 3 * i + k;
        ri[k] = m * v[q] + h * f[q];
      }
    }
  }
  solve_with_factor(state, rhs);
  if (bdf2) {
    for (int32_t i = 0; i < nnode; ++i) {
      const int32_t si = slot[i];
      if (si < 0) continue;
      const double* ri = rhs + kRhsStride * si;
      for (int k = 0; k < 3; ++k) {
        const int32_t q = 3 * i + k;
        const double w = shift[q];
        const double x_base = x[q] + w;
        xp[q] = x[q];
        vp[q] = v[q];
        v[q] = ri[k] - w * inv_hp;
        x[q] = x_base + hp * v[q];
      }
    }
  } else {
    for (int32_t i = 0; i < nnode; ++i) {
      const int32_t si = slot[i];
      if (si < 0) continue;
      const double* ri = rhs + kRhsStride * si;
      for (int k = 0; k < 3; ++k) {
        const int32_t q = 3 * i + k;
        xp[q] = x[q];
        vp[q] = v[q];
        v[q] = ri[k];
        x[q] = x[q] + hp * v[q];
      }
    }
  }
  for (int32_t q = 0; q < 3 * nnode; ++q) state.stepped_position.data()[q] = x[q];
  state.previous_h = h;
  state.history_valid = true;
}

}  // namespace vessel::runtime
