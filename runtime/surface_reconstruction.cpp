#include "runtime/surface_reconstruction.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#if defined(__x86_64__)
#include <emmintrin.h>
#endif

#include "common/spoke_geometry.h"
#include "runtime/avx2_clone.h"
#include "runtime/deformable_centerline.h"
#include "runtime/kernels/spoke_reconstruction.h"

// The two flat loops below (spoke ends, crossing candidates) also get an AVX2 clone
// (runtime/avx2_clone.h): the same bits as the SSE2 one.
#if defined(__GNUC__) || defined(__clang__)
#define VESSEL_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define VESSEL_ALWAYS_INLINE inline
#endif

namespace vessel::runtime {

namespace {

using Vec3 = Eigen::Vector3d;

template <typename M>
inline Vec3 row3(const M& m, Eigen::Index i) { return Vec3(m(i, 0), m(i, 1), m(i, 2)); }

inline void set_row(MatrixX3d& m, Eigen::Index i, const Vec3& v) {
  m(i, 0) = v[0]; m(i, 1) = v[1]; m(i, 2) = v[2];
}

// One axis's frame for the advanced reconstruction: hub B, tangent frame (t, tn, tb) and the
// change of the bend vector since rest (dkn, dkb) = bend (kn, kb) − bend0 (kn0, kb0) in the
// tangent frame (kernels::angular_room: room(φ) − room0(φ) = −(cos φ dkn + sin φ dkb)).
struct AxisFrame {
  double hub[3], t[3], tn[3], tb[3];
  double dkn, dkb;
};

// The small-change rotation's Taylor coefficients (kernels::sincos_small).
using kernels::kSmallSin3, kernels::kSmallSin5, kernels::kSmallSin7;
using kernels::kSmallCos2, kernels::kSmallCos4, kernels::kSmallCos6;

// The small-change form of kernels::spoke_advanced for a run of n spokes of one axis, written as
// one loop over flat arrays (restrict: nothing aliases) so that it vectorises:
//   δ = β − β0 = β0 (room/room0 − 1) = −(β0/room0) (cos φ dkn + sin φ dkb)
// (exact algebra on kernels::angular_room, with no π − ... cancellation), sin δ and cos δ by
// the kernel's Taylor polynomials in Horner form, then (cos β, sin β) r = (cos β0, sin β0) r
// rotated by δ, C = B + radial (cos φ tn + sin φ tb) + r sin β t. −β0/room0 is the model's
// spoke_delta_gain (the same product, formed once at build), so 26 multiplications per spoke
// (27 in session 9, 32 before, which differed from this one by round-off only).
// small[i] = 1.0 where the formula holds (|δ| < 0.1 and |β0 + δ| <= π/2), else 0.0 (the caller
// then uses the full kernel).
// kRun: which form.
//  - flagged: the flags are written (the general case);
//  - known_small: the caller has shown (axis_is_small_change) that the formula holds for every
//    spoke of the run: no tests and no flags (small is not written), and n is a multiple of 4
//    (the caller rounds the run up into the next axis's spokes; the extra ends are never
//    read), so there is no scalar remainder loop (an axis has ~31 spokes: 3 of them went
//    through it);
//  - tiny: as known_small, and every |δ| of the axis is below 1e-9 (bound in axis_spoke_run): then
//    the polynomials give sin δ = δ and cos δ = 1 exactly (δ²/2 < 5e-19 is below half an ulp of 1,
//    δ³/6 below half an ulp of δ), so the run skips them with the same bits (16 multiplications
//    per spoke). Rings normal to the centerline (the artificial vessel: β0 = 0 up to round-off on
//    34 of its 36 axes) take this form.
// (The body is a template inlined into plain clone-versioned functions below: clang does not
// multiversion function templates.)
enum class SpokeRun { flagged, known_small, tiny };

template <SpokeRun kRun>
VESSEL_ALWAYS_INLINE void small_change_run_body(int32_t n, const AxisFrame& f, const double* __restrict cos_phi,
                                                const double* __restrict sin_phi, const double* __restrict gain,
                                                const double* __restrict beta0, const double* __restrict rc0,
                                                const double* __restrict rs0, double* __restrict end_x,
                                                double* __restrict end_y, double* __restrict end_z,
                                                double* __restrict small) {
  const double dkn = f.dkn, dkb = f.dkb;
  const double bx = f.hub[0], by = f.hub[1], bz = f.hub[2];
  const double tx = f.t[0], ty = f.t[1], tz = f.t[2];
  const double nx = f.tn[0], ny = f.tn[1], nz = f.tn[2];
  const double mx = f.tb[0], my = f.tb[1], mz = f.tb[2];
  if constexpr (kRun != SpokeRun::flagged) n &= ~int32_t(3);
  for (int32_t i = 0; i < n; ++i) {
    const double delta = gain[i] * (cos_phi[i] * dkn + sin_phi[i] * dkb);  // kernels::spoke_elevation_change
    double radial, ct;
    if constexpr (kRun == SpokeRun::tiny) {
      radial = rc0[i] - rs0[i] * delta;  // rc0 cos δ − rs0 sin δ with (sin δ, cos δ) = (δ, 1)
      ct = rs0[i] + rc0[i] * delta;
    } else {
      // kernels::sincos_small, written out (the vectoriser is given the loop body whole)
      const double d2 = delta * delta;
      const double sd = delta + (delta * d2) * (kSmallSin3 + d2 * (kSmallSin5 + d2 * kSmallSin7));
      const double cd = 1.0 + d2 * (kSmallCos2 + d2 * (kSmallCos4 + d2 * kSmallCos6));
      radial = rc0[i] * cd - rs0[i] * sd;
      ct = rs0[i] * cd + rc0[i] * sd;
    }
    const double cn = radial * cos_phi[i];
    const double cb = radial * sin_phi[i];
    end_x[i] = bx + cn * nx + cb * mx + ct * tx;
    end_y[i] = by + cn * ny + cb * my + ct * ty;
    end_z[i] = bz + cn * nz + cb * mz + ct * tz;
    if constexpr (kRun == SpokeRun::flagged)
      small[i] = (std::abs(delta) < 0.1 ? 1.0 : 0.0) * (std::abs(beta0[i] + delta) <= 0.5 * kernels::kSpokePi ? 1.0 : 0.0);
  }
}

VESSEL_AVX2_CLONE void advanced_small_change_run(int32_t n, const AxisFrame& f, const double* __restrict cos_phi,
                                                const double* __restrict sin_phi, const double* __restrict gain,
                                                const double* __restrict beta0, const double* __restrict rc0,
                                                const double* __restrict rs0, double* __restrict end_x,
                                                double* __restrict end_y, double* __restrict end_z,
                                                double* __restrict small) {
  small_change_run_body<SpokeRun::flagged>(n, f, cos_phi, sin_phi, gain, beta0, rc0, rs0, end_x, end_y, end_z,
                                           small);
}

VESSEL_AVX2_CLONE void advanced_small_change_run_known_small(
    int32_t n, const AxisFrame& f, const double* __restrict cos_phi, const double* __restrict sin_phi,
    const double* __restrict gain, const double* __restrict beta0, const double* __restrict rc0,
    const double* __restrict rs0, double* __restrict end_x, double* __restrict end_y, double* __restrict end_z,
    double* __restrict small) {
  small_change_run_body<SpokeRun::known_small>(n, f, cos_phi, sin_phi, gain, beta0, rc0, rs0, end_x, end_y,
                                               end_z, small);
}

VESSEL_AVX2_CLONE void advanced_tiny_change_run(
    int32_t n, const AxisFrame& f, const double* __restrict cos_phi, const double* __restrict sin_phi,
    const double* __restrict gain, const double* __restrict beta0, const double* __restrict rc0,
    const double* __restrict rs0, double* __restrict end_x, double* __restrict end_y, double* __restrict end_z,
    double* __restrict small) {
  small_change_run_body<SpokeRun::tiny>(n, f, cos_phi, sin_phi, gain, beta0, rc0, rs0, end_x, end_y, end_z,
                                        small);
}

// Does the small-change formula hold for every spoke of axis g (advanced_small_change_run's
// flags all 1.0)? From the bounds of no_crossing_possible_impl: |delta| = |beta0| |ratio − 1|
// ≤ (max |beta0| / min room0) |bend k − bend0 k0| and |beta0 ratio| ≤ (max |beta0| / min room0)
// (π + bend), with margins far above round-off (0.099 for 0.1, 1e-9 relative for π/2).
inline bool axis_is_small_change(const CenterlineModel& model, const CenterlineState& state, int32_t g) {
  const double ratio = model.axis_crossing_bound(g, 3);  // max |beta0| / min room0
  return ratio * state.axis_scratch(g, 0) < 0.099 &&
         ratio * (kernels::kSpokePi + std::abs(state.axis_k(g, 2))) <= 0.5 * kernels::kSpokePi * (1.0 - 1e-9);
}

// Columns 0-2 of state.axis_scratch (free after update_spoke_axes): |bend k − bend0 k0| of each
// axis, the change of its bend vector since rest in its tangent frame, which bounds the change
// of every spoke's angular room (axis_is_small_change, no_crossing_possible_impl), and the
// change's two components (dkn, dkb), from which the spoke runs compute each spoke's δ.
void axis_bend_changes(const CenterlineModel& model, CenterlineState& state) {
  for (int32_t g = 0; g < model.naxis; ++g) {
    const double bend = state.axis_k(g, 2);
    const double dn = bend * state.axis_k(g, 0) - model.axis_crossing_bound(g, 4);
    const double db = bend * state.axis_k(g, 1) - model.axis_crossing_bound(g, 5);
    state.axis_scratch(g, 0) = std::sqrt(dn * dn + db * db);
    state.axis_scratch(g, 1) = dn;
    state.axis_scratch(g, 2) = db;
  }
}

// respace_crossed_spokes on a state.line_scan already filled with every line entry's hub and end
// (reconstruct_surface fills it while it writes the ends); a re-spaced end is also written to
// `mirror` (row-major nvert x 3) unless it is null.
int32_t respace_gathered_lines(const CenterlineModel& model, CenterlineState& state, double* mirror);

inline Vec3 unit_or(const Vec3& v, const Vec3& fallback) {
  const double n = v.norm();
  return n > 1e-12 ? Vec3(v / n) : fallback;
}

// Exact guard for the crossing scan (spoke_crossings_possible): true when no pair of
// consecutive spokes of any surface line can pass the necessary test of kernels::spokes_cross,
// (C2 − C1)·(B2 − B1) < 0, for the spokes the advanced reconstruction is about to build from the
// current axes (so the marks, the scan and the line-scan fill can be skipped: they would find
// nothing). Per pair of axes (g1, g2)
// of the lines (model.line_axis_pairs), with the chord c = B2 − B1 and each spoke as
// s = C − B = radial (cos φ tn + sin φ tb) + ct t in its axis frame:
//   (C2 − C1)·c = |c|² + s2·c − s1·c,   s·c ∈ ct (t·c) ± |radial| |c⊥|,  |radial| ≤ r,
// |c⊥| = |c − (t·c) t|, and ct = r sin β within r |β − β0| of r sin β0, where
// |β − β0| = |β0| |θ_i(φ) − θ_i0(φ)| / θ_i0(φ) ≤ |β0|max · |bend k − bend0 k0| / θ_i0,min
// (θ_i(φ) − θ_i0(φ) = −(cos φ, sin φ)·(bend k − bend0 k0), kernels::angular_room; the clamp to
// ±π/2 only moves β towards β0). The bound must clear a margin far above the round-off of the
// computed ends and of the kernel's dot product (1e-9 of |c| times the coordinates' size; the
// polynomial sin/cos add ≤ 1e-11 r). NaN anywhere fails the test (the full scan then decides).
// Measured: the artificial vessel under GF(400) clears it with ≥ 2.5 mm² to spare on every pair;
// the aorta (oblique rings, spokes longer than the atom spacing) fails it on ~70% of its pairs,
// so there the full scan runs as before.
bool no_crossing_possible_impl(const CenterlineModel& model, const CenterlineState& state) {
  const double* x = state.position.data();    // row-major (n x 3)
  const double* t = state.axis_t.data();      // row-major (naxis x 3)
  const double* bound = model.axis_crossing_bound.data();  // row-major (naxis x 6)
  const int32_t* pairs = model.line_axis_pairs.data();     // row-major (npair x 2)
  // The range [lo, hi] of ct·(t·c) − or + |radial| |c⊥| over the spokes of axis g.
  const double* change = state.axis_scratch.data();  // column 0: |bend k − bend0 k0| (axis_bend_changes)
  auto axis_term = [&](int32_t g, const double* c, double cc, double& low, double& high) {
    const double* tg = t + 3 * g;
    const double* bg = bound + 6 * g;
    const double tc = tg[0] * c[0] + tg[1] * c[1] + tg[2] * c[2];
    const double perp = std::sqrt(std::max(0.0, cc - tc * tc));
    const double spread = bg[2] * (bg[3] * change[8 * g] + 1e-10);  // r_max |β − β0|max + poly error
    const double ct_low = bg[0] - spread, ct_high = bg[1] + spread;
    low = std::min(ct_low * tc, ct_high * tc) - bg[2] * perp;
    high = std::max(ct_low * tc, ct_high * tc) + bg[2] * perp;
  };
  for (int32_t q = 0; q < model.nline_axis_pair; ++q) {
    const int32_t g1 = pairs[2 * q], g2 = pairs[2 * q + 1];
    const double* b1 = x + 3 * model.axis_atoms(g1, 0);
    const double* b2 = x + 3 * model.axis_atoms(g2, 0);
    const double c[3] = {b2[0] - b1[0], b2[1] - b1[1], b2[2] - b1[2]};
    const double cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    double low1, high1, low2, high2;
    axis_term(g1, c, cc, low1, high1);
    axis_term(g2, c, cc, low2, high2);
    const double lower = cc + low2 - high1;  // lower bound of (C2 − C1)·c
    const double size = std::abs(b1[0]) + std::abs(b1[1]) + std::abs(b1[2]) + std::abs(b2[0]) + std::abs(b2[1]) +
                        std::abs(b2[2]) + model.axis_crossing_bound(g1, 2) + model.axis_crossing_bound(g2, 2) + 1.0;
    if (!(lower > 1e-9 * std::sqrt(cc) * (std::sqrt(cc) + size))) return false;
  }
  return true;
}


// out = v / |v| when |v| > 1e-12, else out is left as it is; returns |v| (the caller's test
// `> 1e-12` tells which, and picks its own fallback).
inline double unit_if_long(const double* v, double* out) {
  const double length = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (length > 1e-12) {
    const double inv = 1.0 / length;
    for (int c = 0; c < 3; ++c) out[c] = v[c] * inv;
  }
  return length;
}

bool centerline_exactly_at_rest(const CenterlineModel& model, const CenterlineState& state) {
  const double* x = state.position.data();
  const double* rest = model.rest_position.data();
  for (int32_t q = 0; q < 3 * model.natom; ++q)
    if (x[q] != rest[q]) return false;
  return true;
}

}  // namespace

// The Eigen form of update_spoke_axes (sessions 1-6), equal to it up to round-off: used exactly
// at rest (update_atom_frames_reference says why) and by the tests as the reference.
bool spoke_crossings_possible(const CenterlineModel& model, CenterlineState& state) {
  axis_bend_changes(model, state);
  return !no_crossing_possible_impl(model, state);
}

void update_spoke_axes_reference(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism) {
  using Quat = Eigen::Quaterniond;
  auto quat_row = [](const auto& m, Eigen::Index i) { return Quat(m(i, 3), m(i, 0), m(i, 1), m(i, 2)); };
  update_atom_frames_reference(model, state);
  // Spoke axes: turn with the hub's frame, then by the smallest rotation onto the axis's own
  // current direction (u for the basic mechanism, the bisector tangent for the advanced one).
  for (int32_t g = 0; g < model.naxis; ++g) {
    const int32_t hb = model.axis_atoms(g, 0), ha = model.axis_atoms(g, 1), hd = model.axis_atoms(g, 2);
    const Vec3 b = row3(state.position, hb);
    const Vec3 a = ha >= 0 ? row3(state.position, ha) : spoke::mirrored_neighbour(b, row3(state.position, hd));
    const Vec3 d = hd >= 0 ? row3(state.position, hd) : spoke::mirrored_neighbour(b, a);
    const Quat qa = quat_row(state.atom_rotation, hb);
    const Vec3 u0 = row3(model.axis_rest_u, g);
    const Vec3 ab = a - b;
    const double ab_length = ab.norm();
    const Vec3 u = ab_length > 1e-12 ? Vec3(ab / ab_length) : Vec3(qa * u0);  // unit_or, the fallback only when needed
    set_row(state.axis_u, g, u);
    Quat qg;
    if (mechanism == Reconstruction::basic) {
      qg = kernels::smallest_rotation(qa * u0, u) * qa;
      set_row(state.axis_n, g, qg * row3(model.axis_rest_n, g));
    } else {
      const Vec3 v = unit_or(d - b, Vec3(-u));
      const Vec3 t0 = row3(model.axis_rest_t, g);
      const Vec3 t = unit_or(v - u, qa * t0);
      qg = kernels::smallest_rotation(qa * t0, t) * qa;
      const Vec3 tn = qg * row3(model.axis_rest_tn, g);
      const Vec3 tb = qg * row3(model.axis_rest_tb, g);
      set_row(state.axis_t, g, t);
      set_row(state.axis_tn, g, tn);
      const Vec3 k = u + v;  // points to the inside of the bend
      const double kl = k.norm();
      Vec3 kf = Vec3::Zero();
      if (kl > 1e-12) kf = Vec3(k.dot(tn) / kl, k.dot(tb) / kl, kernels::kSpokePi - spoke::angle_between(u, v));
      set_row(state.axis_k, g, kf);
    }
    const Eigen::Matrix3d rot = qg.toRotationMatrix();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) state.axis_rotation(g, 3 * i + j) = rot(i, j);
  }
}

namespace {

// update_spoke_axes's axes [first, last) in plain doubles (session 7's form), the atom frames
// already updated. The lanes below do the same operations, so both give the same bits.
void update_spoke_axes_plain(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism,
                             int32_t first, int32_t last) {
  using kernels::Quat4;
  // Spoke axes: turn with the hub's frame, then by the smallest rotation onto the axis's own
  // current direction (u for the basic mechanism, the bisector tangent for the advanced one).
  // Plain doubles and the kernels' Quat4 helpers (no Eigen temporaries), in two passes over the
  // axes: every axis is independent, and a pass of ~200 instructions per axis lets the processor
  // overlap the square-root / division chains of neighbouring axes (one pass of ~450 did not
  // fit its window; artificial vessel: 2.8 µs with Eigen, 2.4 in one plain pass, 1.7 in two).
  const double* x = state.position.data();              // row-major (n x 3)
  const double* rotation = state.atom_rotation.data();  // row-major (natom x 4)
  double* scratch = state.axis_scratch.data();          // row-major (naxis x 8)
  const bool basic = mechanism == Reconstruction::basic;
  // Pass 1: u = unit(A − B); advanced: v = unit(D − B) (else −u), t = unit(v − u) (else qa t0),
  // k = u + v, |k|, |v − u| and qa t0 into the scratch row (q t0 x3, k x3, |k|, |v − u|).
  for (int32_t g = first; g < last; ++g) {
    const int32_t hb = model.axis_atoms(g, 0), ha = model.axis_atoms(g, 1), hd = model.axis_atoms(g, 2);
    const double* b = x + 3 * hb;
    double a[3], d[3];
    // spoke::mirrored_neighbour: 2 B − the other neighbour
    for (int c = 0; c < 3; ++c) a[c] = ha >= 0 ? x[3 * ha + c] : 2.0 * b[c] - (hd >= 0 ? x[3 * hd + c] : b[c]);
    for (int c = 0; c < 3; ++c) d[c] = hd >= 0 ? x[3 * hd + c] : 2.0 * b[c] - a[c];
    const Quat4 qa{rotation[4 * hb], rotation[4 * hb + 1], rotation[4 * hb + 2], rotation[4 * hb + 3]};
    const double ab[3] = {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
    double u[3];
    if (!(unit_if_long(ab, u) > 1e-12)) kernels::quat_rotate(qa, &model.axis_rest_u(g, 0), u);
    for (int c = 0; c < 3; ++c) state.axis_u(g, c) = u[c];
    if (basic) continue;
    double* sg = scratch + 8 * g;
    const double db[3] = {d[0] - b[0], d[1] - b[1], d[2] - b[2]};
    double v[3];
    if (!(unit_if_long(db, v) > 1e-12))
      for (int c = 0; c < 3; ++c) v[c] = -u[c];
    kernels::quat_rotate(qa, &model.axis_rest_t(g, 0), sg);
    const double w[3] = {v[0] - u[0], v[1] - u[1], v[2] - u[2]};
    const double w_length = unit_if_long(w, &state.axis_t(g, 0));
    if (!(w_length > 1e-12))
      for (int c = 0; c < 3; ++c) state.axis_t(g, c) = sg[c];
    for (int c = 0; c < 3; ++c) sg[3 + c] = u[c] + v[c];
    sg[6] = std::sqrt(sg[3] * sg[3] + sg[4] * sg[4] + sg[5] * sg[5]);
    sg[7] = w_length;
  }
  // Pass 2: the axis frame qg = T(qa t0 → t) qa (basic: T(qa u0 → u) qa), its rotation matrix,
  // tn = qg tn0 and the bend (kn, kb, π − θ_i).
  for (int32_t g = first; g < last; ++g) {
    const int32_t hb = model.axis_atoms(g, 0);
    const Quat4 qa{rotation[4 * hb], rotation[4 * hb + 1], rotation[4 * hb + 2], rotation[4 * hb + 3]};
    Quat4 qg;
    if (basic) {
      double qu0[3];
      kernels::quat_rotate(qa, &model.axis_rest_u(g, 0), qu0);
      qg = kernels::quat_mul(kernels::smallest_rotation_q(qu0, &state.axis_u(g, 0)), qa);
      kernels::quat_rotate(qg, &model.axis_rest_n(g, 0), &state.axis_n(g, 0));
    } else {
      const double* sg = scratch + 8 * g;
      const double* t = &state.axis_t(g, 0);
      qg = kernels::quat_mul(kernels::smallest_rotation_q(sg, t), qa);
      double tn[3];
      kernels::quat_rotate(qg, &model.axis_rest_tn(g, 0), tn);
      // tb = t x tn: the frame's third axis, as the spoke loop forms it (= qg tb0 up to round-off)
      const double tb[3] = {t[1] * tn[2] - t[2] * tn[1], t[2] * tn[0] - t[0] * tn[2], t[0] * tn[1] - t[1] * tn[0]};
      for (int c = 0; c < 3; ++c) state.axis_tn(g, c) = tn[c];
      // The bend: k = u + v points to the inside; with |u + v| = 2 sin(bend/2) and
      // |v − u| = 2 cos(bend/2) for unit u, v, bend = π − angle(u, v) = 2 atan2(|k|, |v − u|)
      // (the two norms at hand, instead of atan2(|u x v|, u·v) and its cross product).
      const double* k = sg + 3;
      const double kl = sg[6];
      double kf[3] = {0.0, 0.0, 0.0};
      if (kl > 1e-12) {
        const double inv = 1.0 / kl;
        kf[0] = (k[0] * tn[0] + k[1] * tn[1] + k[2] * tn[2]) * inv;
        kf[1] = (k[0] * tb[0] + k[1] * tb[1] + k[2] * tb[2]) * inv;
        kf[2] = 2.0 * std::atan2(kl, sg[7]);
      }
      for (int c = 0; c < 3; ++c) state.axis_k(g, c) = kf[c];
    }
    kernels::quat_matrix(qg, &state.axis_rotation(g, 0));
  }
}

}  // namespace

#if defined(__GNUC__) || defined(__clang__)
#define VESSEL_AXIS_LANES 1

namespace {

// Four axes at a time for the advanced mechanism (session 9): the axes are independent, so each
// of the plain form's operations is done on four axes at once, as a lane of a 4-double GCC/Clang
// vector (two SSE2 registers in the default clone, one AVX register in the AVX2 clone; no FMA).
// Each lane does the plain form's IEEE operations in its order (and the square roots are the
// correctly rounded sqrtpd), so the frames are update_spoke_axes_plain's bit for bit, all but the
// bend angle, which comes from a rational atan instead of libm's atan2 (within ~1 ulp; test
// MMReconstruction.AxisLanesAreThePlainAxes). Rare cases take the plain form for their
// axis: a subsection or the tangent shorter than 1e-12 (or NaN), the turn onto t a half-turn.
typedef double AxisLanes __attribute__((vector_size(32)));
typedef long long AxisMask __attribute__((vector_size(32)));

// (Results through references: a 32-byte vector returned by value changes the ABI between the
// clones, -Wpsabi.)
VESSEL_ALWAYS_INLINE void lanes_sqrt(const AxisLanes& v, AxisLanes& out) {
#if defined(__x86_64__)
  // sqrtpd on each half (std::sqrt would not vectorise: errno).
  const __m128d lo = _mm_sqrt_pd(_mm_set_pd(v[1], v[0])), hi = _mm_sqrt_pd(_mm_set_pd(v[3], v[2]));
  out = AxisLanes{lo[0], lo[1], hi[0], hi[1]};
#else
  out = AxisLanes{std::sqrt(v[0]), std::sqrt(v[1]), std::sqrt(v[2]), std::sqrt(v[3])};
#endif
}

struct LaneQuat {  // one quaternion per lane, for the kernels' quat_* templates
  AxisLanes x, y, z, w;
};

// Every axis of the advanced mechanism, four at a time (the last group repeats its last axis in
// the unused lanes); atom frames already updated.
VESSEL_AVX2_CLONE void advanced_axes_lanes(const CenterlineModel& model, CenterlineState& state) {
  const double* x = state.position.data();              // row-major (n x 3)
  const double* rotation = state.atom_rotation.data();  // row-major (natom x 4)
  const double* rest_t = model.axis_rest_t.data();      // row-major (naxis x 3)
  const double* rest_tn = model.axis_rest_tn.data();    // row-major (naxis x 3)
  for (int32_t first = 0; first < model.naxis; first += 4) {
    const int32_t count = std::min<int32_t>(4, model.naxis - first);
    // Gather: the subsections A − B and D − B (mirrored neighbours as in the plain form), the
    // hub's frame qa and the rest tangent frame.
    AxisLanes ab[3], db[3], t0[3], tn0[3];
    LaneQuat qa;
    for (int l = 0; l < 4; ++l) {
      const int32_t g = first + std::min(l, count - 1);
      const int32_t hb = model.axis_atoms(g, 0), ha = model.axis_atoms(g, 1), hd = model.axis_atoms(g, 2);
      const double* b = x + 3 * hb;
      double a[3], d[3];
      for (int c = 0; c < 3; ++c) a[c] = ha >= 0 ? x[3 * ha + c] : 2.0 * b[c] - (hd >= 0 ? x[3 * hd + c] : b[c]);
      for (int c = 0; c < 3; ++c) d[c] = hd >= 0 ? x[3 * hd + c] : 2.0 * b[c] - a[c];
      for (int c = 0; c < 3; ++c) {
        ab[c][l] = a[c] - b[c];
        db[c][l] = d[c] - b[c];
        t0[c][l] = rest_t[3 * g + c];
        tn0[c][l] = rest_tn[3 * g + c];
      }
      const double* q = rotation + 4 * hb;
      qa.x[l] = q[0], qa.y[l] = q[1], qa.z[l] = q[2], qa.w[l] = q[3];
    }
    // u = unit(A − B), v = unit(D − B), t = unit(v − u), k = u + v (update_spoke_axes_plain's
    // pass 1 without its fallbacks: a lane that would take one is redone by the plain form).
    AxisLanes ab_length;
    lanes_sqrt(ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2], ab_length);
    const AxisLanes ab_inv = 1.0 / ab_length;
    const AxisLanes u[3] = {ab[0] * ab_inv, ab[1] * ab_inv, ab[2] * ab_inv};
    AxisLanes db_length;
    lanes_sqrt(db[0] * db[0] + db[1] * db[1] + db[2] * db[2], db_length);
    const AxisLanes db_inv = 1.0 / db_length;
    const AxisLanes v[3] = {db[0] * db_inv, db[1] * db_inv, db[2] * db_inv};
    AxisLanes qt0[3];
    kernels::quat_rotate(qa, t0, qt0);
    const AxisLanes w[3] = {v[0] - u[0], v[1] - u[1], v[2] - u[2]};
    AxisLanes w_length;
    lanes_sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2], w_length);
    const AxisLanes w_inv = 1.0 / w_length;
    const AxisLanes t[3] = {w[0] * w_inv, w[1] * w_inv, w[2] * w_inv};
    const AxisLanes k[3] = {u[0] + v[0], u[1] + v[1], u[2] + v[2]};
    AxisLanes k_length;
    lanes_sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2], k_length);
    // Pass 2: qg = T(qa t0 → t) qa (kernels::smallest_rotation_q), tn = qg tn0, tb = t x tn and
    // the bend direction (k·tn, k·tb)/|k| (zero where |k| <= 1e-12).
    const AxisLanes cosine = qt0[0] * t[0] + qt0[1] * t[1] + qt0[2] * t[2];
    const AxisLanes sx = qt0[1] * t[2] - qt0[2] * t[1], sy = qt0[2] * t[0] - qt0[0] * t[2],
                    sz = qt0[0] * t[1] - qt0[1] * t[0];
    const AxisLanes s2 = sx * sx + sy * sy + sz * sz;
    const AxisLanes sw = 1.0 + cosine;
    AxisLanes s_root;
    lanes_sqrt(sw * sw + s2, s_root);
    const AxisLanes s_inv = 1.0 / s_root;
    const LaneQuat qg = kernels::quat_mul(LaneQuat{sx * s_inv, sy * s_inv, sz * s_inv, sw * s_inv}, qa);
    AxisLanes tn[3];
    kernels::quat_rotate(qg, tn0, tn);
    const AxisLanes tb[3] = {t[1] * tn[2] - t[2] * tn[1], t[2] * tn[0] - t[0] * tn[2], t[0] * tn[1] - t[1] * tn[0]};
    const AxisMask bent = k_length > 1e-12;
    const AxisLanes k_inv = 1.0 / k_length;
    const AxisLanes kn = (AxisLanes)((AxisMask)((k[0] * tn[0] + k[1] * tn[1] + k[2] * tn[2]) * k_inv) & bent);
    const AxisLanes kb = (AxisLanes)((AxisMask)((k[0] * tb[0] + k[1] * tb[1] + k[2] * tb[2]) * k_inv) & bent);
    // The bend π − θ_i = 2 atan(|k| / |v − u|) (|k| = 2 sin(bend/2), |v − u| = 2 cos(bend/2)), by
    // kernels::atan_rational where |k| <= 0.66 |v − u| (bends up to 66°: every axis of both
    // vessels; the plain form's std::atan2 otherwise), within ~1 ulp of 2 atan2(|k|, |v − u|).
    const AxisLanes half_tan = k_length / w_length;
    AxisLanes half_bend;
    kernels::atan_rational(half_tan, half_bend);
    AxisLanes r[9];
    kernels::quat_matrix(qg, r);
    const AxisMask plain = ~((ab_length > 1e-12) & (db_length > 1e-12) & (w_length > 1e-12)) |
                           ((cosine < 0.0) & (s2 < 1e-24));
    // Scatter.
    for (int l = 0; l < count; ++l) {
      const int32_t g = first + l;
      if (plain[l] != 0) {
        update_spoke_axes_plain(model, state, Reconstruction::advanced, g, g + 1);
        continue;
      }
      double* ug = &state.axis_u(g, 0);
      double* tg = &state.axis_t(g, 0);
      double* ng = &state.axis_tn(g, 0);
      for (int c = 0; c < 3; ++c) ug[c] = u[c][l], tg[c] = t[c][l], ng[c] = tn[c][l];
      double* kg = &state.axis_k(g, 0);
      kg[0] = kn[l], kg[1] = kb[l];
      kg[2] = !(k_length[l] > 1e-12)   ? 0.0
              : half_tan[l] <= 0.66 ? 2.0 * half_bend[l]
                                    : 2.0 * std::atan2(k_length[l], w_length[l]);
      double* rg = &state.axis_rotation(g, 0);
      for (int c = 0; c < 9; ++c) rg[c] = r[c][l];
    }
  }
}

}  // namespace
#else
#define VESSEL_AXIS_LANES 0
#endif

void update_spoke_axes_plain(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism) {
  if (centerline_exactly_at_rest(model, state)) {
    update_spoke_axes_reference(model, state, mechanism);
    return;
  }
  update_atom_frames(model, state);
  update_spoke_axes_plain(model, state, mechanism, 0, model.naxis);
}

void update_spoke_axes(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism) {
  // Exactly at rest (reset, snap to rest): the Eigen form, so that a resting centerline's frames
  // keep their bits (see update_atom_frames_reference). 3 natom compares, exit at the first moved atom.
  if (centerline_exactly_at_rest(model, state)) {
    update_spoke_axes_reference(model, state, mechanism);
    return;
  }
  update_atom_frames(model, state);
#if VESSEL_AXIS_LANES
  if (mechanism == Reconstruction::advanced) {
    advanced_axes_lanes(model, state);
    return;
  }
#endif
  update_spoke_axes_plain(model, state, mechanism, 0, model.naxis);
}

namespace {

// out[3 i + (0, 1, 2)] = (x[i], y[i], z[i]) for i < n, structure of arrays to rows, and the
// same into out2 unless it is null.
VESSEL_AVX2_CLONE void interleave_ends(int32_t n, const double* __restrict x, const double* __restrict y,
                                       const double* __restrict z, double* __restrict out, double* __restrict out2) {
  if (out2 == nullptr) {
    for (int32_t i = 0; i < n; ++i) {
      out[3 * i] = x[i];
      out[3 * i + 1] = y[i];
      out[3 * i + 2] = z[i];
    }
    return;
  }
  for (int32_t i = 0; i < n; ++i) {
    out[3 * i] = out2[3 * i] = x[i];
    out[3 * i + 1] = out2[3 * i + 1] = y[i];
    out[3 * i + 2] = out2[3 * i + 2] = z[i];
  }
}

// Copies surface_base to `mirror` (row-major nvert x 3) unless it is surface_base itself.
inline void mirror_surface(const CenterlineModel& model, const CenterlineState& state, double* mirror) {
  if (mirror == nullptr || mirror == state.surface_base.data()) return;
  const double* __restrict from = state.surface_base.data();
  double* __restrict to = mirror;
  for (int32_t q = 0; q < 3 * model.nvert; ++q) to[q] = from[q];  // vectorised (as Eigen's copy was)
}

// The end of spoke i of axis g by the full kernels::spoke_advanced (a spoke whose small-change
// flag is 0.0), at hub (hx, hy, hz).
inline void full_spoke_end(const CenterlineModel& model, const CenterlineState& state, int32_t g, int32_t i,
                           double hx, double hy, double hz, double& cx, double& cy, double& cz) {
  const Vec3 t = row3(state.axis_t, g), tn = row3(state.axis_tn, g);
  const Vec3 c = kernels::spoke_advanced(Vec3::Zero(), Vec3::UnitZ(), Vec3::UnitX(), Vec3::UnitY(), model.spoke_r[i],
                                         model.spoke_cos_phi[i], model.spoke_sin_phi[i], model.spoke_beta0[i],
                                         model.spoke_inv_room0[i], state.axis_k(g, 0), state.axis_k(g, 1),
                                         state.axis_k(g, 2));
  const Vec3 p = Vec3(hx, hy, hz) + c[0] * tn + c[1] * t.cross(tn) + c[2] * t;
  cx = p[0], cy = p[1], cz = p[2];
}

// The run of axis g's spokes through advanced_small_change_run(_known_small) or
// advanced_tiny_change_run into the spoke
// end scratch. Returns true when the known-small form ran (every flag 1.0; the flags are not
// written then), false when the flags are set. Either way the axis's ends (and flags) are at
// [0, offsets[g + 1] − offsets[g]) of the scratch, which every axis reuses (so they stay in L1).
inline bool axis_spoke_run(const CenterlineModel& model, CenterlineState& state, int32_t g) {
  const int32_t s = model.axis_spoke_offsets[g], end = model.axis_spoke_offsets[g + 1];
  const int32_t hub_atom = model.axis_atoms(g, 0);
  AxisFrame frame;
  for (int c = 0; c < 3; ++c) {
    frame.hub[c] = state.position(hub_atom, c);
    frame.t[c] = state.axis_t(g, c);
    frame.tn[c] = state.axis_tn(g, c);
  }
  const Vec3 tb = Vec3(frame.t[0], frame.t[1], frame.t[2]).cross(Vec3(frame.tn[0], frame.tn[1], frame.tn[2]));
  for (int c = 0; c < 3; ++c) frame.tb[c] = tb[c];
  frame.dkn = state.axis_scratch(g, 1);  // axis_bend_changes
  frame.dkb = state.axis_scratch(g, 2);
  const double* cos_phi = model.spoke_cos_phi.data() + s;
  const double* sin_phi = model.spoke_sin_phi.data() + s;
  const double* gain = model.spoke_delta_gain.data() + s;  // −β0/room0
  const double* beta0 = model.spoke_beta0.data() + s;
  const double* rc0 = model.spoke_r_cos_beta0.data() + s;
  const double* rs0 = model.spoke_r_sin_beta0.data() + s;
  // The axis's ends (and flags) go to the start of the scratch, for every axis: the scatter
  // reads them back from L1 (with a slot per spoke, the scratch was 39 kB per update streamed
  // through the cache on the aorta).
  double* end_x = state.spoke_end_x.data();
  double* end_y = state.spoke_end_y.data();
  double* end_z = state.spoke_end_z.data();
  double* small = state.spoke_small_change.data();
  const int32_t padded = (end - s + 3) & ~int32_t(3);
  if (s + padded <= model.nspoke && axis_is_small_change(model, state, g)) {
    // |δ| <= (max |β0| / min room0) |bend k − bend0 k0| for every spoke (axis_is_small_change)
    if (model.axis_crossing_bound(g, 3) * state.axis_scratch(g, 0) < 1e-9)
      advanced_tiny_change_run(padded, frame, cos_phi, sin_phi, gain, beta0, rc0, rs0, end_x, end_y, end_z,
                               small);
    else
      advanced_small_change_run_known_small(padded, frame, cos_phi, sin_phi, gain, beta0, rc0, rs0, end_x,
                                            end_y, end_z, small);
    return true;
  }
  advanced_small_change_run(end - s, frame, cos_phi, sin_phi, gain, beta0, rc0, rs0, end_x, end_y, end_z, small);
  return false;
}

// The ends of axis g's spokes whose small-change flag is 0.0, by the full kernel
// (full_spoke_end), written back into the spoke end scratch, so that the scatters below copy
// every end the same way (the same values the per-spoke test used to pick).
void fix_flagged_ends(const CenterlineModel& model, CenterlineState& state, int32_t g, double hx, double hy,
                      double hz) {
  const double* small = state.spoke_small_change.data();
  const int32_t first = model.axis_spoke_offsets[g];
  for (int32_t i = first; i < model.axis_spoke_offsets[g + 1]; ++i)
    if (small[i - first] == 0.0)
      full_spoke_end(model, state, g, i, hx, hy, hz, state.spoke_end_x[i - first], state.spoke_end_y[i - first],
                     state.spoke_end_z[i - first]);
}

// n spoke ends (x, y, z) to their nodes' rows of `base` (and of `mirror`, kMirror), and with
// their hub to the crossing scan's columns (scan rows bx, by, bz, cx, cy, cz) at each spoke's
// line entry (none when it is < 0). Every pointer restrict (nothing overlaps), so the loop keeps
// its values in registers: ~22 instructions per spoke (46 in the loop it replaces, which
// reloaded through the state after every store).
template <bool kMirror>
VESSEL_ALWAYS_INLINE void scatter_ends_with_scan(int32_t n, const double* __restrict ex, const double* __restrict ey,
                                                 const double* __restrict ez, const int32_t* __restrict vertex,
                                                 const int32_t* __restrict entry, const double (&hub)[3],
                                                 double* __restrict base, double* __restrict mirror,
                                                 double* const (&scan)[6]) {
  double* __restrict bx = scan[0];
  double* __restrict by = scan[1];
  double* __restrict bz = scan[2];
  double* __restrict cx = scan[3];
  double* __restrict cy = scan[4];
  double* __restrict cz = scan[5];
  const double hx = hub[0], hy = hub[1], hz = hub[2];
  for (int32_t i = 0; i < n; ++i) {
    const double px = ex[i], py = ey[i], pz = ez[i];
    const int32_t v = 3 * vertex[i];
    base[v] = px, base[v + 1] = py, base[v + 2] = pz;
    if constexpr (kMirror) mirror[v] = px, mirror[v + 1] = py, mirror[v + 2] = pz;
    const int32_t j = entry[i];
    if (j < 0) continue;
    bx[j] = hx, by[j] = hy, bz[j] = hz;
    cx[j] = px, cy[j] = py, cz[j] = pz;
  }
}

// The advanced reconstruction into surface_base (and `mirror`, when not null).
void reconstruct_advanced(const CenterlineModel& model, CenterlineState& state, bool respace, double* mirror) {
  // Spokes are sorted by axis: the axis data is loaded once per run of spokes. Per run, one loop
  // over contiguous arrays that the compiler vectorises (advanced_small_change_run): the spoke's
  // coordinates (tn, tb, t) in its axis frame by the small-change rotation (valid for
  // |delta| < 0.1, the common case), then its end C = hub + frame x coordinates, and a flag where
  // the formula holds (none when axis_is_small_change proves it for the whole axis). The ends
  // then go to the surface nodes while still in L1, and the rare flagged spokes are computed
  // again with the full kernels::spoke_advanced. (Measured: writing the ends straight into the
  // surface rows from the vector loop took more instructions and no less time: the interleaved
  // stores do not vectorise.)
  axis_bend_changes(model, state);  // for axis_is_small_change and the crossing guard
  // The crossing scan (and its fill below) only when some pair of spokes could cross at all
  // (the guard reads the axes only, so it is known before the ends are built).
  const bool scan = respace && !no_crossing_possible_impl(model, state);
  double* __restrict base = state.surface_base.data();  // row-major (nvert x 3)
  const int32_t* __restrict vertex = model.spoke_vertex.data();
  const int32_t* __restrict axis_offsets = model.axis_spoke_offsets.data();
  const double* __restrict x = state.position.data();  // row-major (n x 3)
  // (Not restrict: axis_spoke_run writes them.)
  const double* end_x = state.spoke_end_x.data();
  const double* end_y = state.spoke_end_y.data();
  const double* end_z = state.spoke_end_z.data();
  const double* small = state.spoke_small_change.data();
  if (!scan) {
    // Common case: axis by axis, the run, then its ends to their nodes (and the mirror: the
    // caller's output, which saves a copy of the whole surface afterwards).
    if (mirror == base) mirror = nullptr;
    for (int32_t g = 0; g < model.naxis; ++g) {
      const bool known_small = axis_spoke_run(model, state, g);
      const int32_t first = axis_offsets[g], last = axis_offsets[g + 1];
      if (known_small) {
        const int32_t start = model.axis_vertex_start[g];
        if (start >= 0) {  // consecutive nodes (most axes): one block, interleaved by vector shuffles
          interleave_ends(last - first, end_x, end_y, end_z, base + 3 * start,
                          mirror != nullptr ? mirror + 3 * start : nullptr);
          continue;
        }
        for (int32_t i = first; i < last; ++i) {
          double* out = base + 3 * vertex[i];
          out[0] = end_x[i - first], out[1] = end_y[i - first], out[2] = end_z[i - first];
        }
        if (mirror != nullptr)
          for (int32_t i = first; i < last; ++i) {
            double* out = mirror + 3 * vertex[i];
            out[0] = end_x[i - first], out[1] = end_y[i - first], out[2] = end_z[i - first];
          }
        continue;
      }
      const int32_t hub_atom = model.axis_atoms(g, 0);
      const double hx = x[3 * hub_atom], hy = x[3 * hub_atom + 1], hz = x[3 * hub_atom + 2];
      for (int32_t i = first; i < last; ++i) {
        double cx = end_x[i - first], cy = end_y[i - first], cz = end_z[i - first];
        if (small[i - first] == 0.0) full_spoke_end(model, state, g, i, hx, hy, hz, cx, cy, cz);
        double* out = base + 3 * vertex[i];
        out[0] = cx, out[1] = cy, out[2] = cz;
        if (mirror != nullptr) {
          double* m = mirror + 3 * vertex[i];
          m[0] = cx, m[1] = cy, m[2] = cz;
        }
      }
    }
    if (respace) std::fill(state.spoke_respaced.begin(), state.spoke_respaced.end(), uint8_t(0));
    state.last_crossings = 0;
    state.last_respaced = 0;
    return;
  }
  // With the crossing scan: the runs, then axis by axis the ends into surface_base (and the
  // mirror) and, with their hubs, into the scan's columns (state.line_scan, the line entry of
  // each spoke: the same values gather_line_entries would copy, written while they are at
  // hand); then the scan, which writes the ends it re-spaces to both.
  if (mirror == base) mirror = nullptr;
  const Eigen::Index ncol = state.line_scan.cols();
  double* __restrict scan_bx = state.line_scan.data();  // the scan's rows (7 x ncol, row-major)
  double* __restrict scan_by = scan_bx + ncol;
  double* __restrict scan_bz = scan_bx + 2 * ncol;
  double* __restrict scan_cx = scan_bx + 3 * ncol;
  double* __restrict scan_cy = scan_bx + 4 * ncol;
  double* __restrict scan_cz = scan_bx + 5 * ncol;
  const int32_t* __restrict entry = model.spoke_line_entry.data();
  for (int32_t g = 0; g < model.naxis; ++g) {
    const bool known_small = axis_spoke_run(model, state, g);
    const int32_t hub_atom = model.axis_atoms(g, 0);
    const double hx = x[3 * hub_atom], hy = x[3 * hub_atom + 1], hz = x[3 * hub_atom + 2];
    const int32_t first = axis_offsets[g], last = axis_offsets[g + 1];
    if (!known_small) fix_flagged_ends(model, state, g, hx, hy, hz);
    const double hub[3] = {hx, hy, hz};
    double* const scan_rows[6] = {scan_bx, scan_by, scan_bz, scan_cx, scan_cy, scan_cz};
    if (mirror != nullptr)
      scatter_ends_with_scan<true>(last - first, end_x, end_y, end_z, vertex + first,
                                   entry + first, hub, base, mirror, scan_rows);
    else
      scatter_ends_with_scan<false>(last - first, end_x, end_y, end_z, vertex + first,
                                    entry + first, hub, base, nullptr, scan_rows);
  }
  respace_gathered_lines(model, state, mirror);
}

}  // namespace

void reconstruct_surface(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism,
                         bool respace, double* mirror) {
  update_spoke_axes(model, state, mechanism);
  if (mechanism == Reconstruction::basic) {
    // kernels::spoke_basic with the axis frame hoisted out of each axis's run of spokes.
    int32_t s = 0;
    while (s < model.nspoke) {
      const int32_t g = model.spoke_axis[s];
      const Vec3 hub = row3(state.position, model.axis_atoms(g, 0));
      const Vec3 u = row3(state.axis_u, g), n = row3(state.axis_n, g);
      const Vec3 b = u.cross(n);
      for (; s < model.nspoke && model.spoke_axis[s] == g; ++s) {
        const double* coef = model.spoke_basic.data() + 3 * s;
        set_row(state.surface_base, model.spoke_vertex[s], hub + coef[0] * u + coef[1] * n + coef[2] * b);
      }
    }
    state.last_crossings = 0;
    state.last_respaced = 0;
    mirror_surface(model, state, mirror);
    return;
  }
  reconstruct_advanced(model, state, respace, mirror);
}

void reconstruct_surface(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism,
                         bool respace) {
  reconstruct_surface(model, state, mechanism, respace, nullptr);
}

void reconstruct_surface(const CenterlineModel& model, CenterlineState& state, double* mirror) {
  reconstruct_surface(model, state, model.options.reconstruction, model.options.respace_crossings, mirror);
}

void reconstruct_surface(const CenterlineModel& model, CenterlineState& state) {
  reconstruct_surface(model, state, model.options.reconstruction, model.options.respace_crossings);
}

namespace {


// Do the spokes at positions i and j of the flat line arrays cross?
template <typename A, typename S>
inline bool pair_crosses(const CenterlineModel& model, const A& atoms, const S& surface, int32_t i, int32_t j) {
  const int32_t h1 = model.line_hub[i], h2 = model.line_hub[j];
  if (h1 == h2) return false;
  return kernels::spokes_cross(row3(atoms, h1), row3(surface, model.line_vertex[i]), row3(atoms, h2),
                               row3(surface, model.line_vertex[j]));
}

}  // namespace

int32_t count_spoke_crossings(const CenterlineModel& model, const Eigen::Ref<const MatrixX3d>& atom_positions,
                              const Eigen::Ref<const MatrixX3d>& surface) {
  int32_t count = 0;
  for (int32_t l = 0; l < model.nline; ++l)
    for (int32_t i = model.line_offsets[l]; i + 1 < model.line_offsets[l + 1]; ++i)
      if (pair_crosses(model, atom_positions, surface, i, i + 1)) ++count;
  return count;
}

namespace {

// Copies the hubs and spoke ends of the line entries [from, to) into state.line_scan.
void gather_line_entries(const CenterlineModel& model, CenterlineState& state, int32_t from, int32_t to) {
  const double* x = state.position.data();  // row-major (n x 3)
  const double* c = state.surface_base.data();
  const int32_t* hub = model.line_hub.data();
  const int32_t* vertex = model.line_vertex.data();
  double* scan = state.line_scan.data();
  const Eigen::Index n = state.line_scan.cols();
  for (int32_t j = from; j < to; ++j) {
    const double* b = x + 3 * hub[j];
    const double* e = c + 3 * vertex[j];
    for (int k = 0; k < 3; ++k) {
      scan[k * n + j] = b[k];
      scan[(3 + k) * n + j] = e[k];
    }
  }
}

// Marks the pairs (j, j + 1), j in [0, n), that may cross: different hubs and (C2 − C1)·(B2 − B1)
// below a round-off margin (flag 1.0, else 0.0). kernels::spokes_cross rejects every pair whose
// product is >= 0; the differences here are the kernel's bit for bit and only the order of the
// three-term sum may differ, by at most ~2 ulp of |p0| + |p1| + |p2|, far below the margin (1e-12
// of that sum), so every pair the kernel can accept is marked and a scan over the marked pairs
// finds exactly the crossings of the full scan. One loop over contiguous arrays (vectorised).
VESSEL_AVX2_CLONE void mark_crossing_candidates(
    int32_t n, const double* __restrict bx, const double* __restrict by, const double* __restrict bz,
    const double* __restrict cx, const double* __restrict cy, const double* __restrict cz,
    const int32_t* __restrict hub, double* __restrict candidate) {
  for (int32_t j = 0; j < n; ++j) {
    const double p0 = (cx[j + 1] - cx[j]) * (bx[j + 1] - bx[j]);
    const double p1 = (cy[j + 1] - cy[j]) * (by[j + 1] - by[j]);
    const double p2 = (cz[j + 1] - cz[j]) * (bz[j + 1] - bz[j]);
    const double margin = 1e-12 * (std::abs(p0) + std::abs(p1) + std::abs(p2));
    // NaN: a candidate, the kernel decides.
    candidate[j] = (hub[j] != hub[j + 1] ? 1.0 : 0.0) * (p0 + p1 + p2 >= margin ? 0.0 : 1.0);
  }
}

// The same for the pairs [from, to) of the line arrays, from state.line_scan. A short range (the
// few pairs around a re-spaced run) is marked inline: the same expression, and the test is a
// conservative pre-filter in any case (the margin covers any difference of evaluation).
void mark_crossing_candidates(const CenterlineModel& model, CenterlineState& state, int32_t from, int32_t to) {
  if (from >= to) return;
  double* scan = state.line_scan.data();
  const Eigen::Index n = state.line_scan.cols();
  const double *bx = scan, *by = scan + n, *bz = scan + 2 * n, *cx = scan + 3 * n, *cy = scan + 4 * n, *cz = scan + 5 * n;
  double* candidate = scan + 6 * n;
  const int32_t* hub = model.line_hub.data();
  if (to - from > 16) {
    mark_crossing_candidates(to - from, bx + from, by + from, bz + from, cx + from, cy + from, cz + from, hub + from,
                             candidate + from);
    return;
  }
  for (int32_t j = from; j < to; ++j) {
    const double p0 = (cx[j + 1] - cx[j]) * (bx[j + 1] - bx[j]);
    const double p1 = (cy[j + 1] - cy[j]) * (by[j + 1] - by[j]);
    const double p2 = (cz[j + 1] - cz[j]) * (bz[j + 1] - bz[j]);
    const double margin = 1e-12 * (std::abs(p0) + std::abs(p1) + std::abs(p2));
    candidate[j] = (hub[j] != hub[j + 1] ? 1.0 : 0.0) * (p0 + p1 + p2 >= margin ? 0.0 : 1.0);
  }
}

// Is any of the n flags (1.0 or +0.0: products of 1.0 and 0.0, never NaN) non-zero? An OR of
// their bits, which vectorises (a floating-point reduction would not, without reassociation).
inline bool any_candidate(const double* flags, int32_t n) {
  uint64_t bits = 0;
  for (int32_t k = 0; k < n; ++k) {
    uint64_t b;
    std::memcpy(&b, flags + k, sizeof b);
    bits |= b;
  }
  return bits != 0;
}

}  // namespace

int32_t respace_crossed_spokes(const CenterlineModel& model, CenterlineState& state) {
  const int32_t nentry = model.nline > 0 ? model.line_offsets[model.nline] : 0;
  gather_line_entries(model, state, 0, nentry);
  return respace_gathered_lines(model, state, nullptr);
}

namespace {

int32_t respace_gathered_lines(const CenterlineModel& model, CenterlineState& state, double* mirror) {
  std::fill(state.spoke_respaced.begin(), state.spoke_respaced.end(), uint8_t(0));
  int32_t first_scan_crossings = 0, respaced = 0, left = 0;
  const MatrixX3d& atoms = state.position;
  MatrixX3d& surface = state.surface_base;
  // One pass over every consecutive pair of a line marks the few that may cross; the scans below
  // test only those (and re-mark the pairs a re-spacing changed), so they find what the full scan
  // finds.
  const int32_t nentry = model.nline > 0 ? model.line_offsets[model.nline] : 0;
  if (nentry > 1) mark_crossing_candidates(model, state, 0, nentry - 1);  // the last pair of a line is never used
  const Eigen::Index scan_cols = state.line_scan.cols();
  const double* candidate = state.line_scan.data() + 6 * scan_cols;
  for (int32_t l = 0; l < model.nline; ++l) {
    const int32_t begin = model.line_offsets[l], end = model.line_offsets[l + 1];
    const int32_t* q = model.line_spokes.data() + begin;
    const int32_t len = end - begin;
    const double* cand = candidate + begin;
    // A line without a marked pair has no crossing: nothing to scan (most lines).
    if (len < 2 || !any_candidate(cand, len - 1)) continue;
    bool ever_changed = false;
    int32_t line_crossings = 0;
    for (int pass = 0; pass < 8; ++pass) {
      bool changed = false;
      int32_t k = 0;
      while (k + 1 < len) {
        if (cand[k] == 0.0 || !pair_crosses(model, atoms, surface, begin + k, begin + k + 1)) { ++k; continue; }
        if (pass == 0) ++line_crossings;
        // V1 = q[k0]: the first spoke of the crossing pair; on a retry (the chord from V1 still
        // crosses) V1 backs off by one more spoke per pass. Its crossing partner q[k+1] is
        // discarded, and so are the following spokes while they cross V1; V2 = the first that
        // does not.
        const int32_t k0 = std::max(0, k - pass);
        int32_t m = k + 2;
        while (m < len && model.line_hub[begin + m] != model.line_hub[begin + k0] &&
               pair_crosses(model, atoms, surface, begin + k0, begin + m))
          ++m;
        if (m >= len) m = len - 1;  // no clear spoke to the end: the last one is V2
        if (m - k0 < 2) { ++k; continue; }  // nothing between V1 and V2 to move
        const Vec3 c1 = row3(surface, model.line_vertex[begin + k0]);
        const Vec3 c2 = row3(surface, model.line_vertex[begin + m]);
        for (int32_t i = k0 + 1; i < m; ++i) {
          const double f = double(i - k0) / double(m - k0);
          const int32_t v = model.line_vertex[begin + i];
          set_row(surface, v, c1 + f * (c2 - c1));
          if (mirror != nullptr)
            for (int c = 0; c < 3; ++c) mirror[3 * v + c] = surface(v, c);
          if (!state.spoke_respaced[q[i]]) { state.spoke_respaced[q[i]] = 1; ++respaced; }
        }
        gather_line_entries(model, state, begin + k0 + 1, begin + m);  // the moved ends
        mark_crossing_candidates(model, state, begin + k0, begin + m);  // the pairs they belong to
        changed = true;
        k = m;
      }
      if (!changed) break;
      ever_changed = true;
    }
    first_scan_crossings += line_crossings;
    if (!ever_changed) {
      left += line_crossings;  // nothing was moved: what pass 0 found is what is left
      continue;
    }
    for (int32_t i = 0; i + 1 < len; ++i)
      if (cand[i] != 0.0 && pair_crosses(model, atoms, surface, begin + i, begin + i + 1)) ++left;
  }
  state.last_crossings = first_scan_crossings;
  state.last_respaced = respaced;
  return left;
}

}  // namespace

}  // namespace vessel::runtime
