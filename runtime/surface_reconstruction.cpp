#include "runtime/surface_reconstruction.h"

#include <algorithm>
#include <cmath>

#include "common/spoke_geometry.h"
#include "runtime/deformable_centerline.h"
#include "runtime/kernels/spoke_reconstruction.h"

namespace vessel::runtime {

namespace {

using Vec3 = Eigen::Vector3d;

template <typename M>
inline Vec3 row3(const M& m, Eigen::Index i) { return Vec3(m(i, 0), m(i, 1), m(i, 2)); }

inline void set_row(MatrixX3d& m, Eigen::Index i, const Vec3& v) {
  m(i, 0) = v[0]; m(i, 1) = v[1]; m(i, 2) = v[2];
}

inline Vec3 unit_or(const Vec3& v, const Vec3& fallback) {
  const double n = v.norm();
  return n > 1e-12 ? Vec3(v / n) : fallback;
}

}  // namespace

void update_spoke_axes(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism) {
  using Quat = Eigen::Quaterniond;
  auto quat_row = [](const auto& m, Eigen::Index i) { return Quat(m(i, 3), m(i, 0), m(i, 1), m(i, 2)); };
  update_atom_frames(model, state);
  // Spoke axes: turn with the hub's frame, then by the smallest rotation onto the axis's own
  // current direction (u for the basic mechanism, the bisector tangent for the advanced one).
  for (int32_t g = 0; g < model.naxis; ++g) {
    const int32_t hb = model.axis_atoms(g, 0), ha = model.axis_atoms(g, 1), hd = model.axis_atoms(g, 2);
    const Vec3 b = row3(state.position, hb);
    const Vec3 a = ha >= 0 ? row3(state.position, ha) : spoke::mirrored_neighbour(b, row3(state.position, hd));
    const Vec3 d = hd >= 0 ? row3(state.position, hd) : spoke::mirrored_neighbour(b, a);
    const Quat qa = quat_row(state.atom_rotation, hb);
    const Vec3 u0 = row3(model.axis_rest_u, g);
    const Vec3 u = unit_or(a - b, qa * u0);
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

void reconstruct_surface(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism,
                         bool respace) {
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
    return;
  }
  // Spokes are sorted by axis: the axis data is loaded once per run of spokes. Two passes per
  // run, each a plain loop over contiguous arrays that the compiler vectorises: (1) the spoke's
  // coordinates (tn, tb, t) in its axis frame, by the small-change rotation (valid for
  // |delta| < 0.1, the common case); (2) the rare spokes outside it again with the full
  // kernels::spoke_advanced; then the frame is applied and the node written.
  double* coef_n = state.spoke_coef_tn.data();
  double* coef_b = state.spoke_coef_tb.data();
  double* coef_t = state.spoke_coef_t.data();
  const double* cos_phi = model.spoke_cos_phi.data();
  const double* sin_phi = model.spoke_sin_phi.data();
  const double* inv_room0 = model.spoke_inv_room0.data();
  const double* beta0 = model.spoke_beta0.data();
  const double* rc0 = model.spoke_r_cos_beta0.data();
  const double* rs0 = model.spoke_r_sin_beta0.data();
  constexpr double i6 = 1.0 / 6, i20 = 1.0 / 20, i42 = 1.0 / 42, i12 = 1.0 / 12, i30 = 1.0 / 30;
  int32_t s = 0;
  while (s < model.nspoke) {
    const int32_t g = model.spoke_axis[s];
    int32_t end = s;
    while (end < model.nspoke && model.spoke_axis[end] == g) ++end;
    const Vec3 hub = row3(state.position, model.axis_atoms(g, 0));
    const Vec3 t = row3(state.axis_t, g), tn = row3(state.axis_tn, g);
    const Vec3 tb = t.cross(tn);
    const double kn = state.axis_k(g, 0), kb = state.axis_k(g, 1), bend = state.axis_k(g, 2);
    int32_t outside = 0;  // any spoke of the run outside the small-change formula's range
    for (int32_t i = s; i < end; ++i) {
      const double ratio = (kernels::kSpokePi - bend * (cos_phi[i] * kn + sin_phi[i] * kb)) * inv_room0[i];
      const double delta = beta0[i] * (ratio - 1.0);
      const double d2 = delta * delta;
      const double sd = delta * (1.0 - d2 * i6 * (1.0 - d2 * i20 * (1.0 - d2 * i42)));
      const double cd = 1.0 - 0.5 * d2 * (1.0 - d2 * i12 * (1.0 - d2 * i30));
      const double radial = rc0[i] * cd - rs0[i] * sd;
      coef_n[i] = radial * cos_phi[i];
      coef_b[i] = radial * sin_phi[i];
      coef_t[i] = rs0[i] * cd + rc0[i] * sd;
      outside |= int32_t(!(std::abs(delta) < 0.1)) | int32_t(std::abs(beta0[i] * ratio) > 0.5 * kernels::kSpokePi);
    }
    if (outside) {
      for (int32_t i = s; i < end; ++i) {
        const double ratio = (kernels::kSpokePi - bend * (cos_phi[i] * kn + sin_phi[i] * kb)) * inv_room0[i];
        const double delta = beta0[i] * (ratio - 1.0);
        if (std::abs(delta) < 0.1 && std::abs(beta0[i] * ratio) <= 0.5 * kernels::kSpokePi) continue;
        const Vec3 c = kernels::spoke_advanced(Vec3::Zero(), Vec3::UnitZ(), Vec3::UnitX(), Vec3::UnitY(),
                                               model.spoke_r[i], cos_phi[i], sin_phi[i], beta0[i], inv_room0[i],
                                               kn, kb, bend);
        coef_n[i] = c[0];
        coef_b[i] = c[1];
        coef_t[i] = c[2];
      }
    }
    for (int32_t i = s; i < end; ++i)
      set_row(state.surface_base, model.spoke_vertex[i], hub + coef_n[i] * tn + coef_b[i] * tb + coef_t[i] * t);
    s = end;
  }
  if (respace) {
    respace_crossed_spokes(model, state);
  } else {
    state.last_crossings = 0;
    state.last_respaced = 0;
  }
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

int32_t respace_crossed_spokes(const CenterlineModel& model, CenterlineState& state) {
  std::fill(state.spoke_respaced.begin(), state.spoke_respaced.end(), uint8_t(0));
  int32_t first_scan_crossings = 0, respaced = 0, left = 0;
  const MatrixX3d& atoms = state.position;
  MatrixX3d& surface = state.surface_base;
  for (int32_t l = 0; l < model.nline; ++l) {
    const int32_t begin = model.line_offsets[l], end = model.line_offsets[l + 1];
    const int32_t* q = model.line_spokes.data() + begin;
    const int32_t len = end - begin;
    bool ever_changed = false;
    int32_t line_crossings = 0;
    for (int pass = 0; pass < 8; ++pass) {
      bool changed = false;
      int32_t k = 0;
      while (k + 1 < len) {
        if (!pair_crosses(model, atoms, surface, begin + k, begin + k + 1)) { ++k; continue; }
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
          set_row(surface, model.line_vertex[begin + i], c1 + f * (c2 - c1));
          if (!state.spoke_respaced[q[i]]) { state.spoke_respaced[q[i]] = 1; ++respaced; }
        }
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
      if (pair_crosses(model, atoms, surface, begin + i, begin + i + 1)) ++left;
  }
  state.last_crossings = first_scan_crossings;
  state.last_respaced = respaced;
  return left;
}

}  // namespace vessel::runtime
