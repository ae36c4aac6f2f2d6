// Element passes and per-node gathers of the implicit Euler step; see implicit_passes.h.
#include "runtime/kernels/implicit_passes.h"

#include <cstring>

#if defined(__x86_64__)
#include <emmintrin.h>
#endif

#include "runtime/avx2_clone.h"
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
  double length_sum = 0.0;
  for (int32_t s = 0; s < sys.nspring; ++s) length_sum += sys.spring_rest_length[s];
  sys.mean_spring_length = sys.nspring > 0 ? length_sum / sys.nspring : 0.0;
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
  bool linearize = true;  // false (implicit only): n, fs and y; block, c1, c2 are not written
  void run(int32_t s) const {
    if (!linearize) {
      double b[6], u1, u2;
      spring_element(ends[2 * s], ends[2 * s + 1], k[s], damping[s], l0[s], x, v, h, h2, implicit, n + 3 * s, fs[s],
                     y + 3 * s, b, u1, u2);
      return;
    }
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
  bool linearize = true;  // false (implicit only): g, fc and sgv; coef is not written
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
    double unused_coef;
    term_element(tv, g, force_factor, stiffness, term_damping, v, h, h2, implicit, fc[t], sgv[t],
                 linearize ? coef[t] : unused_coef);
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
  bool linearize = true;  // false (implicit only): force and rhs; precond is not written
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
    if (!linearize) return;
    // Symmetric positive definite (mass plus PSD terms).
    invert_spd_block(b);
    double* pi = precond + 9 * i;
    for (int c = 0; c < 9; ++c) pi[c] = b[c];
  }
};


#if defined(__GNUC__) || defined(__clang__)
#define VESSEL_ELEMENT_LANES 1
#define VESSEL_LANES_INLINE inline __attribute__((always_inline))

// Lanes (issue 4, session 11): four springs or four-node terms at once, one element per lane of
// a 4-double GCC/Clang vector (two SSE2 registers in the default clone, one AVX register in the
// AVX2 clone, chosen at load time; no FMA in either, and the build does not contract), each lane
// doing the scalar kernel's IEEE operations (implicit_assembly.h, bending.h) in its order, so the
// results are the scalar ones bit for bit. The node gather keeps its scalar order and adds a
// node's f, K v and the three rows of its block as 3-wide vectors (the fourth lane unused): each
// component is still its own sum in its own order. Degenerate elements (a spring shorter than
// kDegenerateLengthMm, a hinge with a degenerate triangle or edge, or a NaN position in either)
// are redone by the scalar form; other NaN (velocity, a tet) stay in the lanes, whose NaN results
// may differ from the scalar form's only in the NaN's sign bit (which operand's NaN propagates is
// the compiler's choice). Lanes compute degenerate elements before redoing them, so they may
// raise FE_DIVBYZERO / FE_INVALID flags the scalar form would not (no FP traps are enabled).
// The explicit step (h = 0) keeps the scalar form throughout. Results leave the
// lane functions through references: a 32-byte vector passed by value changes the ABI between
// the clones (-Wpsabi), so every lane helper is always inlined into its cloned caller.
typedef double Lanes __attribute__((vector_size(32)));
typedef long long LaneMask __attribute__((vector_size(32)));

VESSEL_LANES_INLINE void lanes_sqrt(const Lanes& v, Lanes& out) {
#if defined(__x86_64__)
  // sqrtpd on each half (correctly rounded, as sqrtsd; std::sqrt would not vectorise).
  const __m128d lo = _mm_sqrt_pd(_mm_set_pd(v[1], v[0])), hi = _mm_sqrt_pd(_mm_set_pd(v[3], v[2]));
  out = Lanes{lo[0], lo[1], hi[0], hi[1]};
#else
  out = Lanes{std::sqrt(v[0]), std::sqrt(v[1]), std::sqrt(v[2]), std::sqrt(v[3])};
#endif
}

// p[o[l]] into lane l.
VESSEL_LANES_INLINE void gather_lanes(const double* p, const int32_t* o, Lanes& out) {
  out = Lanes{p[o[0]], p[o[1]], p[o[2]], p[o[3]]};
}

// Bit l set when lane l of the comparison mask is true.
VESSEL_LANES_INLINE int lane_bits(const LaneMask& m) {
  return int(m[0] & 1) | int(m[1] & 1) << 1 | int(m[2] & 1) << 2 | int(m[3] & 1) << 3;
}

// std::max(0.0, t) lane by lane: (0.0 < t) ? t : 0.0 (+0 for NaN and −0, as std::max).
VESSEL_LANES_INLINE void max0_lanes(const Lanes& t, Lanes& out) {
  const LaneMask positive = t > 0.0;
  out = (Lanes)((LaneMask)t & positive);
}

// Lane shuffles: lanes of (u, w) numbered 0-3 (u) and 4-7 (w).
#if defined(__clang__)
#define VESSEL_SHUFFLE2(u, w, i0, i1, i2, i3) __builtin_shufflevector(u, w, i0, i1, i2, i3)
#else
#define VESSEL_SHUFFLE2(u, w, i0, i1, i2, i3) __builtin_shuffle(u, w, LaneMask{i0, i1, i2, i3})
#endif

// The 4x4 transpose: r[l] = (a[l], b[l], c[l], d[l]).
VESSEL_LANES_INLINE void transpose4(const Lanes& a, const Lanes& b, const Lanes& c, const Lanes& d, Lanes* r) {
  const Lanes t0 = VESSEL_SHUFFLE2(a, b, 0, 4, 2, 6), t1 = VESSEL_SHUFFLE2(a, b, 1, 5, 3, 7);
  const Lanes t2 = VESSEL_SHUFFLE2(c, d, 0, 4, 2, 6), t3 = VESSEL_SHUFFLE2(c, d, 1, 5, 3, 7);
  r[0] = VESSEL_SHUFFLE2(t0, t2, 0, 1, 4, 5), r[1] = VESSEL_SHUFFLE2(t1, t3, 0, 1, 4, 5);
  r[2] = VESSEL_SHUFFLE2(t0, t2, 2, 3, 6, 7), r[3] = VESSEL_SHUFFLE2(t1, t3, 2, 3, 6, 7);
}

VESSEL_LANES_INLINE void store4(double* p, const Lanes& v) { std::memcpy(p, &v, sizeof v); }

// out[3 l + j] = v_j[l] for the four lanes l and j < 3 (the rows of three of four consecutive
// elements; stored in order, each 4 wide but the last, so each overlap is rewritten next).
VESSEL_LANES_INLINE void store_rows3(double* out, const Lanes& v0, const Lanes& v1, const Lanes& v2) {
  Lanes r[4];
  transpose4(v0, v1, v2, v2, r);
  store4(out, r[0]), store4(out + 3, r[1]), store4(out + 6, r[2]);
  out[9] = r[3][0], out[10] = r[3][1], out[11] = r[3][2];
}

// spring_element for the four springs s[0..3] (implicit step): the same operations lane by lane.
struct SpringLanes {
  Lanes n[3], fs, y[3], block[6], c1, c2;
  int regular;  // bit l: lane l is not degenerate (else it must be redone by the scalar form)
};
VESSEL_LANES_INLINE void spring_lanes(const SpringForceArgs& a, const int32_t* s, SpringLanes& r) {
  int32_t oi[4], oj[4];
  for (int l = 0; l < 4; ++l) oi[l] = 3 * a.ends[2 * s[l]], oj[l] = 3 * a.ends[2 * s[l] + 1];
  Lanes d[3], q[3];
  for (int c = 0; c < 3; ++c) {
    Lanes xi, xj, vi, vj;
    gather_lanes(a.x + c, oi, xi), gather_lanes(a.x + c, oj, xj);
    gather_lanes(a.v + c, oi, vi), gather_lanes(a.v + c, oj, vj);
    d[c] = xi - xj, q[c] = vi - vj;
  }
  Lanes length;
  lanes_sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2], length);
  r.regular = lane_bits(length > kDegenerateLengthMm);
  const Lanes k{a.k[s[0]], a.k[s[1]], a.k[s[2]], a.k[s[3]]};
  const Lanes damping{a.damping[s[0]], a.damping[s[1]], a.damping[s[2]], a.damping[s[3]]};
  const Lanes l0{a.l0[s[0]], a.l0[s[1]], a.l0[s[2]], a.l0[s[3]]};
  const Lanes inv = 1.0 / length;
  const Lanes n0 = d[0] * inv, n1 = d[1] * inv, n2 = d[2] * inv;
  r.n[0] = n0, r.n[1] = n1, r.n[2] = n2;
  const Lanes nq = n0 * q[0] + n1 * q[1] + n2 * q[2];
  r.fs = -k * (length - l0) - damping * nq;
  Lanes kt;
  max0_lanes(k * (1.0 - l0 * inv), kt);
  const Lanes am = (k - kt) * nq;
  r.y[0] = am * n0 + kt * q[0], r.y[1] = am * n1 + kt * q[1], r.y[2] = am * n2 + kt * q[2];
  const Lanes c1 = a.h * damping + a.h2 * (k - kt);
  const Lanes c2 = a.h2 * kt;
  r.c1 = c1, r.c2 = c2;
  r.block[0] = c1 * n0 * n0 + c2, r.block[1] = c1 * n0 * n1, r.block[2] = c1 * n0 * n2;
  r.block[3] = c1 * n1 * n1 + c2, r.block[4] = c1 * n1 * n2, r.block[5] = c1 * n2 * n2 + c2;
}

// kLinearize = false (the lagged step's right-hand side, SpringForceArgs::linearize): n, fs and
// y only, the same lanes without the block's stores (the compiler drops its arithmetic).
template <bool kLinearize>
VESSEL_LANES_INLINE void spring_lanes_body(const SpringForceArgs& a, const int32_t* list, int32_t count) {
  int32_t k = 0;
  if (!list) {  // four consecutive springs: their rows are stored transposed, 4 wide
    for (; k + 4 <= count; k += 4) {
      const int32_t s[4] = {k, k + 1, k + 2, k + 3};
      SpringLanes r;
      spring_lanes(a, s, r);
      store_rows3(a.n + 3 * k, r.n[0], r.n[1], r.n[2]);
      store_rows3(a.y + 3 * k, r.y[0], r.y[1], r.y[2]);
      store4(a.fs + k, r.fs);
      if (!kLinearize) {
        if (r.regular != 15)
          for (int l = 0; l < 4; ++l)
            if (!((r.regular >> l) & 1)) a.run(s[l]);
        continue;
      }
      Lanes b[4];
      transpose4(r.block[0], r.block[1], r.block[2], r.block[3], b);
      const Lanes t0 = VESSEL_SHUFFLE2(r.block[4], r.block[5], 0, 4, 2, 6);  // (b4, b5) of lanes 0, 2
      const Lanes t1 = VESSEL_SHUFFLE2(r.block[4], r.block[5], 1, 5, 3, 7);  // of lanes 1, 3
      double* out = a.block + 6 * k;
      store4(out, b[0]), store4(out + 6, b[1]), store4(out + 12, b[2]), store4(out + 18, b[3]);
      out[4] = t0[0], out[5] = t0[1], out[10] = t1[0], out[11] = t1[1];
      out[16] = t0[2], out[17] = t0[3], out[22] = t1[2], out[23] = t1[3];
      store4(a.c1 + k, r.c1), store4(a.c2 + k, r.c2);
      if (r.regular != 15)
        for (int l = 0; l < 4; ++l)
          if (!((r.regular >> l) & 1)) a.run(s[l]);
    }
    for (; k < count; ++k) a.run(k);
    return;
  }
  for (; k + 4 <= count; k += 4) {
    const int32_t* s = list + k;
    SpringLanes r;
    spring_lanes(a, s, r);
    // Every lane stored first (no call in between: the lanes stay in registers), then the
    // degenerate ones redone.
    for (int l = 0; l < 4; ++l) {
      const int32_t e = s[l];
      for (int c = 0; c < 3; ++c) a.n[3 * e + c] = r.n[c][l], a.y[3 * e + c] = r.y[c][l];
      a.fs[e] = r.fs[l];
      if (!kLinearize) continue;
      for (int c = 0; c < 6; ++c) a.block[6 * e + c] = r.block[c][l];
      a.c1[e] = r.c1[l], a.c2[e] = r.c2[l];
    }
    if (r.regular != 15)
      for (int l = 0; l < 4; ++l)
        if (!((r.regular >> l) & 1)) a.run(s[l]);
  }
  for (; k < count; ++k) a.run(list[k]);
}

VESSEL_AVX2_CLONE void spring_force_lanes(const SpringForceArgs& a, const int32_t* list, int32_t count) {
  spring_lanes_body<true>(a, list, count);
}
VESSEL_AVX2_CLONE void spring_rhs_lanes(const SpringForceArgs& a, const int32_t* list, int32_t count) {
  spring_lanes_body<false>(a, list, count);
}

// The four-node terms t[0..3] (implicit step): the gradient g (12 lanes: g[3 a + c]) of each
// lane's measure, then term_element's fc, sgv and coef.
struct TermLanes {
  Lanes g[12], fc, sgv, coef;
  int regular;  // bit l: lane l is not degenerate
};

// o[a][l] = 3 × node a of lane l's term.
VESSEL_LANES_INLINE void term_offsets(const TermForceArgs& a, const int32_t* t, int32_t (&o)[4][4]) {
  for (int n = 0; n < 4; ++n)
    for (int l = 0; l < 4; ++l) o[n][l] = 3 * a.nodes[4 * t[l] + n];
}

// term_element lane by lane, given the gradient in r.g.
VESSEL_LANES_INLINE void term_element_lanes(const TermForceArgs& a, const int32_t (&o)[4][4], const Lanes& force_factor,
                                            const Lanes& stiffness, TermLanes& r) {
  Lanes gv = {0.0, 0.0, 0.0, 0.0};
  for (int n = 0; n < 4; ++n) {
    Lanes v0, v1, v2;
    gather_lanes(a.v, o[n], v0), gather_lanes(a.v + 1, o[n], v1), gather_lanes(a.v + 2, o[n], v2);
    gv += r.g[3 * n] * v0 + r.g[3 * n + 1] * v1 + r.g[3 * n + 2] * v2;
  }
  r.fc = force_factor + a.term_damping * stiffness * gv;
  r.sgv = stiffness * gv;
  r.coef = (a.h2 + a.h * a.term_damping) * stiffness;
}

// evaluate_hinge + term_element for four hinges (t >= ntet).
VESSEL_LANES_INLINE void hinge_lanes(const TermForceArgs& a, const int32_t* t, TermLanes& r) {
  int32_t o[4][4];
  term_offsets(a, t, o);
  Lanes p[4][3] = {};  // (initialised: -Wmaybe-uninitialized does not see through gather_lanes)
  for (int n = 0; n < 4; ++n)
    for (int c = 0; c < 3; ++c) gather_lanes(a.x + c, o[n], p[n][c]);
  const Lanes e0 = p[1][0] - p[0][0], e1 = p[1][1] - p[0][1], e2 = p[1][2] - p[0][2];
  const Lanes a0 = p[2][0] - p[0][0], a1 = p[2][1] - p[0][1], a2 = p[2][2] - p[0][2];
  const Lanes b0 = p[3][0] - p[0][0], b1 = p[3][1] - p[0][1], b2 = p[3][2] - p[0][2];
  const Lanes na0 = e1 * a2 - e2 * a1, na1 = e2 * a0 - e0 * a2, na2 = e0 * a1 - e1 * a0;
  const Lanes nb0 = b1 * e2 - b2 * e1, nb1 = b2 * e0 - b0 * e2, nb2 = b0 * e1 - b1 * e0;
  const Lanes na_sq = na0 * na0 + na1 * na1 + na2 * na2;
  const Lanes nb_sq = nb0 * nb0 + nb1 * nb1 + nb2 * nb2;
  const Lanes e_sq = e0 * e0 + e1 * e1 + e2 * e2;
  const Lanes product = na_sq * nb_sq;
  r.regular = lane_bits((na_sq > kDegenerateHingeArea2) & (nb_sq > kDegenerateHingeArea2) & (e_sq > 0.0));
  Lanes el, inv_norms;
  lanes_sqrt(e_sq, el);
  const Lanes inv_el = 1.0 / el;
  const Lanes inv_product = 1.0 / product;
  lanes_sqrt(inv_product, inv_norms);
  int32_t hh[4];
  for (int l = 0; l < 4; ++l) hh[l] = t[l] - a.ntet;
  const Lanes cos_rest{a.hinge_rest_cos[hh[0]], a.hinge_rest_cos[hh[1]], a.hinge_rest_cos[hh[2]],
                       a.hinge_rest_cos[hh[3]]};
  const Lanes sin_rest{a.hinge_rest_sin[hh[0]], a.hinge_rest_sin[hh[1]], a.hinge_rest_sin[hh[2]],
                       a.hinge_rest_sin[hh[3]]};
  const Lanes stiffness{a.hinge_stiffness[hh[0]], a.hinge_stiffness[hh[1]], a.hinge_stiffness[hh[2]],
                        a.hinge_stiffness[hh[3]]};
  const Lanes cos_theta = (na0 * nb0 + na1 * nb1 + na2 * nb2) * inv_norms;
  const Lanes sin_theta = -el * (na0 * b0 + na1 * b1 + na2 * b2) * inv_norms;
  const Lanes sin_diff = sin_theta * cos_rest - cos_theta * sin_rest;
  const Lanes sa = nb_sq * inv_product, sb = na_sq * inv_product;
  const Lanes ua0 = na0 * sa, ua1 = na1 * sa, ua2 = na2 * sa;
  const Lanes ub0 = nb0 * sb, ub1 = nb1 * sb, ub2 = nb2 * sb;
  const Lanes pa = (a0 * e0 + a1 * e1 + a2 * e2) * inv_el;
  const Lanes pb = (b0 * e0 + b1 * e1 + b2 * e2) * inv_el;
  const Lanes qa = el - pa, qb = el - pb;
  Lanes* g = r.g;
  g[0] = qa * ua0 + qb * ub0, g[1] = qa * ua1 + qb * ub1, g[2] = qa * ua2 + qb * ub2;
  g[3] = pa * ua0 + pb * ub0, g[4] = pa * ua1 + pb * ub1, g[5] = pa * ua2 + pb * ub2;
  g[6] = -el * ua0, g[7] = -el * ua1, g[8] = -el * ua2;
  g[9] = -el * ub0, g[10] = -el * ub1, g[11] = -el * ub2;
  term_element_lanes(a, o, stiffness * sin_diff, stiffness, r);
}

// tet_volume_gradient_flat (Eigen's cross and dot, written out in their order) + term_element
// for four tets (t < ntet); never degenerate.
VESSEL_LANES_INLINE void tet_lanes(const TermForceArgs& a, const int32_t* t, TermLanes& r) {
  int32_t o[4][4];
  term_offsets(a, t, o);
  Lanes p[4][3] = {};  // (initialised: -Wmaybe-uninitialized does not see through gather_lanes)
  for (int n = 0; n < 4; ++n)
    for (int c = 0; c < 3; ++c) gather_lanes(a.x + c, o[n], p[n][c]);
  Lanes e1[3], e2[3], e3[3];
  for (int c = 0; c < 3; ++c) e1[c] = p[1][c] - p[0][c], e2[c] = p[2][c] - p[0][c], e3[c] = p[3][c] - p[0][c];
  auto cross6 = [](const Lanes* u, const Lanes* w, Lanes* out) {
    out[0] = (u[1] * w[2] - u[2] * w[1]) / 6.0;
    out[1] = (u[2] * w[0] - u[0] * w[2]) / 6.0;
    out[2] = (u[0] * w[1] - u[1] * w[0]) / 6.0;
  };
  Lanes* g = r.g;
  cross6(e2, e3, g + 3);
  cross6(e3, e1, g + 6);
  cross6(e1, e2, g + 9);
  for (int c = 0; c < 3; ++c) g[c] = -(g[3 + c] + g[6 + c] + g[9 + c]);
  const Lanes volume = e1[0] * g[3] + e1[1] * g[4] + e1[2] * g[5];
  const Lanes force_coef{a.tet_force_coef[t[0]], a.tet_force_coef[t[1]], a.tet_force_coef[t[2]],
                         a.tet_force_coef[t[3]]};
  const Lanes rest{a.tet_rest_volume[t[0]], a.tet_rest_volume[t[1]], a.tet_rest_volume[t[2]],
                   a.tet_rest_volume[t[3]]};
  const Lanes stiffness{a.tet_hessian_coef[t[0]], a.tet_hessian_coef[t[1]], a.tet_hessian_coef[t[2]],
                        a.tet_hessian_coef[t[3]]};
  r.regular = 15;
  term_element_lanes(a, o, force_coef * (volume / rest - 1.0), stiffness, r);
}

template <bool kLinearize>
VESSEL_LANES_INLINE void store_term_lanes(const TermForceArgs& a, const int32_t* t, const TermLanes& r) {
  for (int l = 0; l < 4; ++l) {  // every lane first, then the degenerate ones redone
    const int32_t e = t[l];
    double* g = a.grad + 12 * e;
    for (int k = 0; k < 12; ++k) g[k] = r.g[k][l];
    a.fc[e] = r.fc[l], a.sgv[e] = r.sgv[l];
    if (kLinearize) a.coef[e] = r.coef[l];
  }
  if (r.regular != 15)
    for (int l = 0; l < 4; ++l)
      if (!((r.regular >> l) & 1)) a.run(t[l]);
}

// kLinearize = false (TermForceArgs::linearize): g, fc and sgv, without coef.
template <bool kLinearize>
VESSEL_LANES_INLINE void term_lanes_body(const TermForceArgs& a, const int32_t* list, int32_t count) {
  // Groups of four terms of one kind (tets [0, ntet), hinges after); a group mixing the two, and
  // the tail, take the scalar form.
  int32_t k = 0;
  for (; k + 4 <= count; k += 4) {
    int32_t t[4];
    for (int l = 0; l < 4; ++l) t[l] = list ? list[k + l] : k + l;
    const int tets = (t[0] < a.ntet) + (t[1] < a.ntet) + (t[2] < a.ntet) + (t[3] < a.ntet);
    TermLanes r;
    if (tets == 0) {
      hinge_lanes(a, t, r);
    } else if (tets == 4) {
      tet_lanes(a, t, r);
    } else {
      for (int l = 0; l < 4; ++l) a.run(t[l]);
      continue;
    }
    store_term_lanes<kLinearize>(a, t, r);
  }
  for (; k < count; ++k) a.run(list ? list[k] : k);
}

VESSEL_AVX2_CLONE void term_force_lanes(const TermForceArgs& a, const int32_t* list, int32_t count) {
  term_lanes_body<true>(a, list, count);
}
VESSEL_AVX2_CLONE void term_rhs_lanes(const TermForceArgs& a, const int32_t* list, int32_t count) {
  term_lanes_body<false>(a, list, count);
}

// invert_spd_block for the four blocks b[0..3] (9 each) in place, lane by lane.
VESSEL_LANES_INLINE void invert_spd_lanes(double* const* b) {
  Lanes m[9] = {};
  for (int c = 0; c < 9; ++c) m[c] = Lanes{b[0][c], b[1][c], b[2][c], b[3][c]};
  const Lanes c00 = m[4] * m[8] - m[5] * m[7];
  const Lanes c01 = m[5] * m[6] - m[3] * m[8];
  const Lanes c02 = m[3] * m[7] - m[4] * m[6];
  const Lanes det = m[0] * c00 + m[1] * c01 + m[2] * c02;
  const Lanes id = 1.0 / det;
  const Lanes i00 = c00 * id, i01 = (m[2] * m[7] - m[1] * m[8]) * id, i02 = (m[1] * m[5] - m[2] * m[4]) * id;
  const Lanes i11 = (m[0] * m[8] - m[2] * m[6]) * id, i12 = (m[2] * m[3] - m[0] * m[5]) * id;
  const Lanes i22 = (m[0] * m[4] - m[1] * m[3]) * id;
  const Lanes out[9] = {i00, i01, i02, i01, i11, i12, i02, i12, i22};
  for (int c = 0; c < 9; ++c)
    for (int l = 0; l < 4; ++l) b[l][c] = out[c][l];
}

// (p[0], p[1], p[2], p[2]) (the fourth lane is never used; not 0, whose zero-extending vmovq
// register form valgrind 3.19 cannot decode).
VESSEL_LANES_INLINE void load3(const double* p, Lanes& out) { out = Lanes{p[0], p[1], p[2], p[2]}; }
// (p[0], p[1], p[2], p[3]): one load where p[3] exists (its lane is never used).
VESSEL_LANES_INLINE void load4(const double* p, Lanes& out) { std::memcpy(&out, p, sizeof out); }
// (v[0], v[2], v[3], v[3]), and lane r of v in every lane.
VESSEL_LANES_INLINE void pick023(const Lanes& v, Lanes& out) {
#if defined(__clang__)
  out = __builtin_shufflevector(v, v, 0, 2, 3, 3);
#else
  out = __builtin_shuffle(v, LaneMask{0, 2, 3, 3});
#endif
}
template <int r>
VESSEL_LANES_INLINE void broadcast_lane(const Lanes& v, Lanes& out) {
#if defined(__clang__)
  out = __builtin_shufflevector(v, v, r, r, r, r);
#else
  out = __builtin_shuffle(v, LaneMask{r, r, r, r});
#endif
}

// NodeForceArgs::run for the implicit step with the node's sums as 3-wide vectors: each of the
// 15 sums gets the scalar form's terms in its order.
// kLinearize = false (NodeForceArgs::linearize): f and rhs only (6 of the 15 sums), precond not written.
template <bool kLinearize>
VESSEL_LANES_INLINE void node_lanes(const NodeForceArgs& a, int32_t i) {
  // init_node in lanes: f = ext − ka (x − x0) − (alpha m) v, kv = ka v, the block dd I with its
  // zeros as +0 (masked, as the scalar form's literal zeros).
  const double m = a.sys->mass[i], ka = a.sys->anchor_stiffness[i];
  Lanes E, X, X0, V;
  load3(a.ext + 3 * i, E), load3(a.x + 3 * i, X), load3(a.x0 + 3 * i, X0), load3(a.v + 3 * i, V);
  Lanes F = E - ka * (X - X0) - a.alpha * m * V;
  Lanes KV = ka * V;
  const double dd = (1.0 + a.h * a.alpha) * m + a.h2 * ka;
  const Lanes D{dd, dd, dd, dd};
  Lanes B0 = (Lanes)((LaneMask)D & LaneMask{-1, 0, 0, 0});
  Lanes B1 = (Lanes)((LaneMask)D & LaneMask{0, -1, 0, 0});
  Lanes B2 = (Lanes)((LaneMask)D & LaneMask{0, 0, -1, 0});
  // Rows are read 4 wide where the fourth double exists (all but the last spring's n and y and
  // the last term's last gradient row); the fourth lane is never used.
  const int32_t last_spring = a.sys->nspring - 1;
  const int32_t last_term_entry = 4 * a.sys->nterm() - 1;
  for (int32_t k = a.spring_offsets[i]; k < a.spring_offsets[i + 1]; ++k) {
    const int32_t e = a.spring_entry[k];
    const int32_t s = e >> 1;
    const double sign = (e & 1) ? -1.0 : 1.0;
    const double sfs = sign * a.fs[s];
    Lanes n, y;
    if (s != last_spring) {
      load4(a.n + 3 * s, n), load4(a.y + 3 * s, y);
    } else {
      load3(a.n + 3 * s, n), load3(a.y + 3 * s, y);
    }
    F += sfs * n;
    KV += sign * y;
    if (!kLinearize) continue;
    const double* bl = a.block + 6 * s;
    Lanes r0, r1, r2;
    load4(bl, r0), load4(bl + 1, r1), load4(bl + 2, r2);  // (b00 b01 b02 b11), (b01 b02 b11 b12), (b02 b11 b12 b22)
    pick023(r1, r1), pick023(r2, r2);
    B0 += r0, B1 += r1, B2 += r2;
  }
  for (int32_t k = a.term_offsets[i]; k < a.term_offsets[i + 1]; ++k) {
    const int32_t e = a.term_entry[k];
    const int32_t t = e >> 2;
    Lanes g;
    const double* ga = a.grad + 3 * e;  // g_a of term t = e / 4, slot a = e % 4: 12 t + 3 a
    if (e != last_term_entry)
      load4(ga, g);
    else
      load3(ga, g);
    F -= a.fc[t] * g;
    KV += a.sgv[t] * g;
    if (!kLinearize) continue;
    const Lanes c = a.coef[t] * g;  // c_r = coef g_r, as the scalar form
    Lanes c0, c1, c2;
    broadcast_lane<0>(c, c0), broadcast_lane<1>(c, c1), broadcast_lane<2>(c, c2);
    B0 += c0 * g, B1 += c1 * g, B2 += c2 * g;
  }
  double* fi = a.force + 3 * i;
  fi[0] = F[0], fi[1] = F[1], fi[2] = F[2];
  const Lanes r = a.h * F - a.h2 * KV;
  double* ri = a.rhs + 3 * i;
  ri[0] = r[0], ri[1] = r[1], ri[2] = r[2];
  if (!kLinearize) return;
  double* pi = a.precond + 9 * i;  // inverted after the node loop, four blocks at a time
  pi[0] = B0[0], pi[1] = B0[1], pi[2] = B0[2], pi[3] = B1[0], pi[4] = B1[1], pi[5] = B1[2];
  pi[6] = B2[0], pi[7] = B2[1], pi[8] = B2[2];
}

VESSEL_AVX2_CLONE void node_rhs_lanes(const NodeForceArgs& a, const int32_t* list, int32_t count) {
  if (!list)
    for (int32_t i = 0; i < count; ++i) node_lanes<false>(a, i);
  else
    for (int32_t k = 0; k < count; ++k) node_lanes<false>(a, list[k]);
}

VESSEL_AVX2_CLONE void node_force_lanes(const NodeForceArgs& a, const int32_t* list, int32_t count) {
  if (!list)
    for (int32_t i = 0; i < count; ++i) node_lanes<true>(a, i);
  else
    for (int32_t k = 0; k < count; ++k) node_lanes<true>(a, list[k]);
  // Each node's block is symmetric positive definite (mass plus PSD terms): inverted in place.
  int32_t k = 0;
  for (; k + 4 <= count; k += 4) {
    double* b[4];
    for (int l = 0; l < 4; ++l) b[l] = a.precond + 9 * (list ? list[k + l] : k + l);
    invert_spd_lanes(b);
  }
  for (; k < count; ++k) invert_spd_block(a.precond + 9 * (list ? list[k] : k));
}


// p[0..2] += d[0..2] (or −=): p[0..1] as one 2-wide read, add and write, p[2] alone. Not one
// 4-wide read-modify-write: the next row's read would overlap this row's write, which the CPU
// cannot forward from its store buffer (measured: the volume's update 1.25 -> 2.07 ms CPU).
typedef double Pair __attribute__((vector_size(16)));
VESSEL_LANES_INLINE void add3_rmw(double* p, const Lanes& d) {
  Pair lo;
  std::memcpy(&lo, p, sizeof lo);
  lo += Pair{d[0], d[1]};
  std::memcpy(p, &lo, sizeof lo);
  p[2] += d[2];
}
VESSEL_LANES_INLINE void sub3_rmw(double* p, const Lanes& d) {
  Pair lo;
  std::memcpy(&lo, p, sizeof lo);
  lo -= Pair{d[0], d[1]};
  std::memcpy(p, &lo, sizeof lo);
  p[2] -= d[2];
}

// gather_spring_force into a node's rows of f, kv and diag: n, y (4 each, the fourth unused) and
// the block (b00 b01 b02 b11 b12 b22, 8).
VESSEL_LANES_INLINE void scatter_spring_rows(double sign, const double* n, double fs, const double* y,
                                             const double* block, double* f, double* kv, double* diag) {
  const double sfs = sign * fs;
  Lanes nn, yy, r0, r1, r2;
  load4(n, nn), load4(y, yy);
  add3_rmw(f, sfs * nn);
  add3_rmw(kv, sign * yy);
  load4(block, r0), load4(block + 1, r1), load4(block + 2, r2);
  pick023(r1, r1), pick023(r2, r2);
  add3_rmw(diag, r0), add3_rmw(diag + 3, r1), add3_rmw(diag + 6, r2);
}

// gather_term_force into a node's rows: g (4, the fourth unused).
VESSEL_LANES_INLINE void scatter_term_rows(const Lanes& g, double fc, double sgv, double coef, double* f, double* kv,
                                           double* diag) {
  sub3_rmw(f, fc * g);
  add3_rmw(kv, sgv * g);
  const Lanes c = coef * g;
  Lanes c0, c1, c2;
  broadcast_lane<0>(c, c0), broadcast_lane<1>(c, c1), broadcast_lane<2>(c, c2);
  add3_rmw(diag, c0 * g), add3_rmw(diag + 3, c1 * g), add3_rmw(diag + 6, c2 * g);
}

// The scatter (scatter_force_evaluation, implicit step) with the spring and four-node term
// element work in lanes; each element's results are added to its nodes in element order, as the
// scalar scatter does, so the sums are the same.
// scatter_spring_rows without the block (the lagged step's right-hand side).
VESSEL_LANES_INLINE void scatter_spring_force_rows(double sign, const double* n, double fs, const double* y, double* f,
                                                   double* kv) {
  const double sfs = sign * fs;
  Lanes nn, yy;
  load4(n, nn), load4(y, yy);
  add3_rmw(f, sfs * nn);
  add3_rmw(kv, sign * yy);
}

// scatter_term_rows without the block.
VESSEL_LANES_INLINE void scatter_term_force_rows(const Lanes& g, double fc, double sgv, double* f, double* kv) {
  sub3_rmw(f, fc * g);
  add3_rmw(kv, sgv * g);
}

// kLinearize = false (the lagged step's right-hand side): f and K v only, into st.force and st.rhs;
// the element outputs (spring_direction, coefficients, term_gradient) and st.precond are not
// written, the scalar fallbacks add into a scratch block.
template <bool kLinearize>
VESSEL_LANES_INLINE void scatter_lanes_body(const MassSpringSystem& sys, MassSpringState& st, double h) {
  const double h2 = h * h;
  const double alpha = sys.mass_damping;
  const double* x = st.position.data();
  const double* v = st.velocity.data();
  const double* x0 = sys.rest_position.data();
  const double* ext = st.external.data();
  double* f = st.force.data();
  double* kv = st.product.data();
  double* diag = st.precond.data();
  double scratch_block[9];  // the scalar fallbacks' block when not linearising
  for (int32_t i = 0; i < sys.nnode; ++i)
    if (kLinearize)
      assemble_node(i, sys.mass[i], sys.anchor_stiffness[i], alpha, ext, x, x0, v, h, h2, true, f, kv, diag);
    else
      init_node(sys.mass[i], sys.anchor_stiffness[i], alpha, ext + 3 * i, x + 3 * i, x0 + 3 * i, v + 3 * i, h, h2,
                true, f + 3 * i, kv + 3 * i, scratch_block);

  const int32_t* ends = sys.spring_node.data();
  double* dir = st.spring_direction.data();
  double* coef_nn = st.spring_coef_nn.data();
  double* coef_id = st.spring_coef_id.data();
  const SpringForceArgs sa{ends, sys.spring_stiffness.data(), sys.spring_damping.data(), sys.spring_rest_length.data(),
                           x, v, h, h2, true, nullptr, nullptr, nullptr, nullptr, nullptr, nullptr};
  auto scalar_spring = [&](int32_t s) {
    if (!kLinearize) {  // assemble_spring without its block and stored linearisation
      double n[3], fs, y[3], block[6], c1, c2;
      spring_element(ends[2 * s], ends[2 * s + 1], sys.spring_stiffness[s], sys.spring_damping[s],
                     sys.spring_rest_length[s], x, v, h, h2, true, n, fs, y, block, c1, c2);
      gather_spring_force(1.0, n, fs, y, block, true, f + 3 * ends[2 * s], kv + 3 * ends[2 * s], scratch_block);
      gather_spring_force(-1.0, n, fs, y, block, true, f + 3 * ends[2 * s + 1], kv + 3 * ends[2 * s + 1],
                          scratch_block);
      return;
    }
    assemble_spring(ends[2 * s], ends[2 * s + 1], sys.spring_stiffness[s], sys.spring_damping[s],
                    sys.spring_rest_length[s], x, v, h, h2, true, dir + 3 * s, coef_nn[s], coef_id[s], f, kv, diag);
  };
  int32_t s0 = 0;
  for (; s0 + 4 <= sys.nspring; s0 += 4) {
    const int32_t s[4] = {s0, s0 + 1, s0 + 2, s0 + 3};
    SpringLanes r;
    spring_lanes(sa, s, r);
    // The lanes into memory first (the element outputs and padded rows for the adds), then
    // each spring added to its two nodes in spring order.
    alignas(32) double nl[4][4], yl[4][4], bl[4][8];
    for (int l = 0; l < 4; ++l) {
      double* n = dir + 3 * s[l];
      for (int c = 0; c < 3; ++c) nl[l][c] = r.n[c][l], yl[l][c] = r.y[c][l];
      nl[l][3] = yl[l][3] = 0.0;
      if (!kLinearize) continue;
      for (int c = 0; c < 3; ++c) n[c] = nl[l][c];
      for (int c = 0; c < 6; ++c) bl[l][c] = r.block[c][l];
      bl[l][6] = bl[l][7] = 0.0;
      coef_nn[s[l]] = r.c1[l], coef_id[s[l]] = r.c2[l];
    }
    for (int l = 0; l < 4; ++l) {
      const int32_t e = s[l];
      if (!((r.regular >> l) & 1)) {
        scalar_spring(e);
        continue;
      }
      const double fs = r.fs[l];
      const int32_t i = ends[2 * e], j = ends[2 * e + 1];
      if (kLinearize) {
        scatter_spring_rows(1.0, nl[l], fs, yl[l], bl[l], f + 3 * i, kv + 3 * i, diag + 9 * i);
        scatter_spring_rows(-1.0, nl[l], fs, yl[l], bl[l], f + 3 * j, kv + 3 * j, diag + 9 * j);
      } else {
        scatter_spring_force_rows(1.0, nl[l], fs, yl[l], f + 3 * i, kv + 3 * i);
        scatter_spring_force_rows(-1.0, nl[l], fs, yl[l], f + 3 * j, kv + 3 * j);
      }
    }
  }
  for (; s0 < sys.nspring; ++s0) scalar_spring(s0);

  const int32_t* nodes = sys.term_node.data();
  double* grad = st.term_gradient.data();
  double* coef_out = st.term_coef.data();
  const TermForceArgs ta{nodes, x, v, sys.tet_rest_volume.data(), sys.tet_force_coef.data(), sys.tet_hessian_coef.data(),
                         sys.hinge_rest_cos.data(), sys.hinge_rest_sin.data(), sys.hinge_stiffness.data(), sys.ntet,
                         sys.term_damping, h, h2, true, grad, nullptr, nullptr, nullptr};
  // The scalar scatter of one term (as scatter_force_evaluation).
  auto scalar_term = [&](int32_t t) {
    const int32_t* tv = nodes + 4 * t;
    double g_scratch[12];
    double* g = kLinearize ? grad + 12 * t : g_scratch;
    double force_factor, stiffness;
    if (t < sys.ntet) {
      const double volume = tet_volume_gradient_flat(x, tv, g);
      force_factor = sys.tet_force_coef[t] * (volume / sys.tet_rest_volume[t] - 1.0);
      stiffness = sys.tet_hessian_coef[t];
    } else {
      const int32_t hh = t - sys.ntet;
      double sin_diff, cos_diff;
      evaluate_hinge(x + 3 * tv[0], x + 3 * tv[1], x + 3 * tv[2], x + 3 * tv[3], sys.hinge_rest_cos[hh],
                     sys.hinge_rest_sin[hh], g, sin_diff, cos_diff);
      stiffness = sys.hinge_stiffness[hh];
      force_factor = stiffness * sin_diff;
    }
    if (kLinearize) {
      coef_out[t] =
          assemble_four_node_term(tv, g, force_factor, stiffness, sys.term_damping, v, h, h2, true, f, kv, diag);
      return;
    }
    // assemble_four_node_term without its block
    double fc, sgv, coef;
    term_element(tv, g, force_factor, stiffness, sys.term_damping, v, h, h2, true, fc, sgv, coef);
    for (int a = 0; a < 4; ++a)
      gather_term_force(g + 3 * a, fc, sgv, coef, true, f + 3 * tv[a], kv + 3 * tv[a], scratch_block);
  };
  auto scatter_term_lanes = [&](const int32_t* t, const TermLanes& r) {
    // The gradients into memory first (padded rows for the adds), then each term added to its
    // four nodes in term order.
    alignas(32) double gl[4][16];
    for (int l = 0; l < 4; ++l) {
      double* g = grad + 12 * t[l];
      for (int k = 0; k < 12; ++k) gl[l][k] = r.g[k][l];
      gl[l][12] = 0.0;
      if (!kLinearize) continue;
      for (int k = 0; k < 12; ++k) g[k] = gl[l][k];
      coef_out[t[l]] = r.coef[l];
    }
    for (int l = 0; l < 4; ++l) {
      const int32_t e = t[l];
      if (!((r.regular >> l) & 1)) {
        scalar_term(e);
        continue;
      }
      const double fc = r.fc[l], sgv = r.sgv[l], coef = r.coef[l];
      const int32_t* tv = nodes + 4 * e;
      for (int a = 0; a < 4; ++a) {
        const int32_t i = tv[a];
        Lanes g;
        load4(gl[l] + 3 * a, g);
        if (kLinearize)
          scatter_term_rows(g, fc, sgv, coef, f + 3 * i, kv + 3 * i, diag + 9 * i);
        else
          scatter_term_force_rows(g, fc, sgv, f + 3 * i, kv + 3 * i);
      }
    }
  };
  const int32_t nterm = sys.nterm();
  int32_t t0 = 0;
  for (; t0 + 4 <= sys.ntet; t0 += 4) {
    const int32_t t[4] = {t0, t0 + 1, t0 + 2, t0 + 3};
    TermLanes r;
    tet_lanes(ta, t, r);
    scatter_term_lanes(t, r);
  }
  for (; t0 < sys.ntet; ++t0) scalar_term(t0);
  for (; t0 + 4 <= nterm; t0 += 4) {
    const int32_t t[4] = {t0, t0 + 1, t0 + 2, t0 + 3};
    TermLanes r;
    hinge_lanes(ta, t, r);
    scatter_term_lanes(t, r);
  }
  for (; t0 < nterm; ++t0) scalar_term(t0);

  double* rhs = st.rhs.data();
  const Eigen::Index n3 = 3 * Eigen::Index(sys.nnode);
  for (Eigen::Index k = 0; k < n3; ++k) rhs[k] = h * f[k] - h2 * kv[k];
  if (!kLinearize) return;
  int32_t i = 0;
  for (; i + 4 <= sys.nnode; i += 4) {
    double* const b[4] = {diag + 9 * i, diag + 9 * (i + 1), diag + 9 * (i + 2), diag + 9 * (i + 3)};
    invert_spd_lanes(b);
  }
  for (; i < sys.nnode; ++i) invert_spd_block(diag + 9 * i);
}
VESSEL_AVX2_CLONE void scatter_lanes(const MassSpringSystem& sys, MassSpringState& st, double h) {
  scatter_lanes_body<true>(sys, st, h);
}
VESSEL_AVX2_CLONE void scatter_rhs_lanes(const MassSpringSystem& sys, MassSpringState& st, double h) {
  scatter_lanes_body<false>(sys, st, h);
}
#endif  // lanes

}  // namespace

void spring_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                       int32_t count, bool linearize) {
  SpringForceArgs a{sys.spring_node.data(),       sys.spring_stiffness.data(), sys.spring_damping.data(),
                          sys.spring_rest_length.data(), st.position.data(),         st.velocity.data(),
                          h,                             h * h,                      h > 0.0,
                          st.spring_direction.data(),    st.spring_force.data(),     st.spring_kv.data(),
                          st.spring_block.data(),        st.spring_coef_nn.data(),   st.spring_coef_id.data()};
  a.linearize = linearize || !(h > 0.0);
#ifdef VESSEL_ELEMENT_LANES
  if (h > 0.0) return a.linearize ? spring_force_lanes(a, list, count) : spring_rhs_lanes(a, list, count);
#endif
  if (!list) return spring_force_all(a, count);
  for (int32_t k = 0; k < count; ++k) a.run(list[k]);
}

void term_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                     int32_t count, bool linearize) {
  TermForceArgs a{sys.term_node.data(),       st.position.data(),         st.velocity.data(),
                        sys.tet_rest_volume.data(), sys.tet_force_coef.data(),  sys.tet_hessian_coef.data(),
                        sys.hinge_rest_cos.data(),  sys.hinge_rest_sin.data(),  sys.hinge_stiffness.data(),
                        sys.ntet,                   sys.term_damping,           h,
                        h * h,                      h > 0.0,                    st.term_gradient.data(),
                        st.term_force.data(),       st.term_kv.data(),          st.term_coef.data()};
  a.linearize = linearize || !(h > 0.0);
#ifdef VESSEL_ELEMENT_LANES
  if (h > 0.0) return a.linearize ? term_force_lanes(a, list, count) : term_rhs_lanes(a, list, count);
#endif
  if (!list) return term_force_all(a, count);
  for (int32_t k = 0; k < count; ++k) a.run(list[k]);
}

void node_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                     int32_t count, bool linearize) {
  NodeForceArgs a{&sys,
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
  a.linearize = linearize || !(h > 0.0);
#ifdef VESSEL_ELEMENT_LANES
  if (h > 0.0) return a.linearize ? node_force_lanes(a, list, count) : node_rhs_lanes(a, list, count);
#endif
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

void scatter_force_evaluation(const MassSpringSystem& sys, MassSpringState& st, double h, bool linearize) {
#ifdef VESSEL_ELEMENT_LANES
  if (h > 0.0) return linearize ? scatter_lanes(sys, st, h) : scatter_rhs_lanes(sys, st, h);
#else
  if (h > 0.0 && !linearize) {  // the element passes and the gather (the same sums, the same bits)
    spring_force_pass(sys, st, h, nullptr, sys.nspring, false);
    term_force_pass(sys, st, h, nullptr, sys.nterm(), false);
    return node_force_pass(sys, st, h, nullptr, sys.nnode, false);
  }
#endif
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
