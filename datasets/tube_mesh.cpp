#include "datasets/tube_mesh.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "datasets/planar_cap.h"

namespace vessel::datasets {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Double-reflection step of the rotation-minimizing frame (Wang, Juettler, Zheng and Liu 2008,
// "Computation of rotation minimizing frames", ACM TOG 27(1)): carries the normal `r` from
// (x0, t0) to (x1, t1). Fourth-order accurate in the step, so a fraction of a ring spacing is
// far below a micrometre of drift.
Vector3d transport_normal(const Vector3d& x0, const Vector3d& t0, const Vector3d& r,
                          const Vector3d& x1, const Vector3d& t1) {
  const Vector3d v1 = x1 - x0;
  const double c1 = v1.squaredNorm();
  if (c1 < 1e-30) return r;
  const Vector3d r_left = r - (2.0 / c1) * v1.dot(r) * v1;
  const Vector3d t_left = t0 - (2.0 / c1) * v1.dot(t0) * v1;
  const Vector3d v2 = t1 - t_left;
  const double c2 = v2.squaredNorm();
  Vector3d r1 = c2 < 1e-30 ? r_left : Vector3d(r_left - (2.0 / c2) * v2.dot(r_left) * v2);
  // Re-orthonormalize against rounding.
  r1 = (r1 - r1.dot(t1) * t1).normalized();
  return r1;
}

Vector3d any_normal(const Vector3d& t) {
  const Vector3d helper = std::abs(t.z()) < 0.9 ? Vector3d::UnitZ() : Vector3d::UnitX();
  return (helper - helper.dot(t) * t).normalized();
}

}  // namespace

Vector3d curve_tangent(const TubeCurve& curve, double s) {
  if (curve.tangent) return curve.tangent(s).normalized();
  const double h = 1e-4 * std::max(1.0, curve.length);
  const double a = std::max(0.0, s - h), b = std::min(curve.length, s + h);
  return (curve.point(b) - curve.point(a)).normalized();
}

SyntheticVessel sweep_tube(const std::string& name, const TubeCurve& curve,
                           const RadiusProfile& radius, const SweepOptions& options) {
  if (!(curve.length > 0.0)) throw std::invalid_argument("sweep_tube: curve length must be > 0");
  if (options.ring_points < 3) throw std::invalid_argument("sweep_tube: ring_points must be >= 3");

  // Dense table of the radius along s: for the largest ring, the ring spacing and the volume.
  const int table_intervals = 20000;
  const double ds_table = curve.length / table_intervals;
  std::vector<double> table_radius(table_intervals + 1);
  double largest_radius = 0.0;
  for (int i = 0; i <= table_intervals; ++i) {
    table_radius[size_t(i)] = radius(i * ds_table);
    if (!(table_radius[size_t(i)] > 0.0)) throw std::invalid_argument("sweep_tube: radius must be > 0");
    largest_radius = std::max(largest_radius, table_radius[size_t(i)]);
  }

  int ring_points = options.ring_points;
  if (options.max_edge_mm > 0.0) {
    ring_points = std::max(ring_points, int(std::ceil(2.0 * kPi * largest_radius / options.max_edge_mm)));
  }

  // Ring positions. Near-equilateral side triangles need a ring spacing of one triangle height,
  // (sqrt(3)/2) x the ring's edge 2 pi R(s) / n, so the spacing follows the local radius: ring k
  // sits where the integral of ds / (c R(s)) reaches k (scaled to end exactly at the length).
  const double height_per_radius = std::sqrt(3.0) / 2.0 * 2.0 * kPi / ring_points;
  std::vector<double> cumulative(table_intervals + 1, 0.0);
  for (int i = 1; i <= table_intervals; ++i) {
    cumulative[size_t(i)] = cumulative[size_t(i - 1)] +
        0.5 * ds_table * (1.0 / table_radius[size_t(i - 1)] + 1.0 / table_radius[size_t(i)]) / height_per_radius;
  }
  const int ring_count = options.ring_count > 0
      ? options.ring_count
      : std::max(2, int(std::lround(cumulative.back())) + 1);
  std::vector<double> ring_s(static_cast<size_t>(ring_count));
  for (int k = 0; k < ring_count; ++k) {
    const double target = cumulative.back() * double(k) / double(ring_count - 1);
    if (options.ring_count > 0) {  // a fixed count: evenly spaced in arc length
      ring_s[size_t(k)] = curve.length * double(k) / double(ring_count - 1);
      continue;
    }
    const auto it = std::lower_bound(cumulative.begin(), cumulative.end(), target);
    const size_t hi = std::min(size_t(it - cumulative.begin()), size_t(table_intervals));
    const size_t lo = hi == 0 ? 0 : hi - 1;
    const double span = cumulative[hi] - cumulative[lo];
    const double f = span > 0.0 ? (target - cumulative[lo]) / span : 0.0;
    ring_s[size_t(k)] = (double(lo) + f) * ds_table;
  }
  ring_s.front() = 0.0;
  ring_s.back() = curve.length;

  // Frames carried by parallel transport, in 8 substeps per ring interval.
  std::vector<Vector3d> ring_centre(static_cast<size_t>(ring_count)), ring_tangent(static_cast<size_t>(ring_count)),
      ring_normal(static_cast<size_t>(ring_count));
  Vector3d x = curve.point(0.0), t = curve_tangent(curve, 0.0), r = any_normal(t);
  for (int k = 0; k < ring_count; ++k) {
    if (k > 0) {
      const int substeps = 8;
      for (int q = 1; q <= substeps; ++q) {
        const double s = ring_s[size_t(k - 1)] + (ring_s[size_t(k)] - ring_s[size_t(k - 1)]) * q / substeps;
        const Vector3d x1 = curve.point(s), t1 = curve_tangent(curve, s);
        r = transport_normal(x, t, r, x1, t1);
        x = x1;
        t = t1;
      }
    }
    ring_centre[size_t(k)] = x;
    ring_tangent[size_t(k)] = t;
    ring_normal[size_t(k)] = r;
  }

  detail::MeshBuilder mesh;
  const int n = ring_points;
  for (int k = 0; k < ring_count; ++k) {
    const Vector3d& tk = ring_tangent[size_t(k)];
    const Vector3d& nk = ring_normal[size_t(k)];
    const Vector3d bk = tk.cross(nk);
    const double rk = radius(ring_s[size_t(k)]);
    const double offset = (k % 2) * 0.5;  // alternate rings turned by half a spacing
    for (int j = 0; j < n; ++j) {
      const double phi = 2.0 * kPi * (double(j) + offset) / double(n);
      mesh.add_vertex(ring_centre[size_t(k)] + rk * (std::cos(phi) * nk + std::sin(phi) * bk));
    }
  }
  // Side triangles; with (T, N, B) right-handed, (phi direction) x T points outward.
  for (int k = 0; k + 1 < ring_count; ++k) {
    const int32_t a = k * n, b = (k + 1) * n;
    for (int j = 0; j < n; ++j) {
      const int32_t j1 = (j + 1) % n;
      if (k % 2 == 0) {  // ring k+1 is turned +half: its point j lies between j and j+1 of ring k
        mesh.add_triangle(a + j, a + j1, b + j);
        mesh.add_triangle(a + j1, b + j1, b + j);
      } else {           // ring k is turned +half: ring k+1's point j+1 lies between j and j+1
        mesh.add_triangle(a + j, a + j1, b + j1);
        mesh.add_triangle(a + j, b + j1, b + j);
      }
    }
  }

  SyntheticVessel vessel;
  vessel.name = name;
  vessel.capped = options.capped;
  if (options.capped) {
    const double start_edge = 2.0 * kPi * radius(0.0) / n;
    const double end_edge = 2.0 * kPi * radius(curve.length) / n;
    std::vector<int32_t> start_loop(static_cast<size_t>(n)), end_loop(static_cast<size_t>(n));
    for (int j = 0; j < n; ++j) {
      start_loop[size_t(j)] = j;
      end_loop[size_t(j)] = (ring_count - 1) * n + j;
    }
    detail::append_planar_cap(mesh, start_loop, ring_centre.front(), -ring_tangent.front(),
                              start_edge, options.cap_style);
    detail::append_planar_cap(mesh, end_loop, ring_centre.back(), ring_tangent.back(), end_edge,
                              options.cap_style);
  }
  vessel.surface = mesh.to_surface_mesh();

  // Truth: the curve, sampled at <= 0.1 x the smallest radius (with margin).
  const double smallest_radius = *std::min_element(table_radius.begin(), table_radius.end());
  vessel.truth.branches.push_back(sample_true_branch(curve, radius, 0.08 * smallest_radius));
  vessel.truth.end_points.resize(2, 3);
  vessel.truth.end_points.row(0) = ring_centre.front();
  vessel.truth.end_points.row(1) = ring_centre.back();
  vessel.truth.end_normals.resize(2, 3);
  vessel.truth.end_normals.row(0) = -ring_tangent.front();
  vessel.truth.end_normals.row(1) = ring_tangent.back();
  vessel.truth.junctions.resize(0, 3);

  // Volume: integral of pi R^2 ds (Simpson on the dense table).
  double integral = 0.0;
  for (int i = 0; i < table_intervals; i += 2) {
    const double r0 = table_radius[size_t(i)], r1 = table_radius[size_t(i + 1)], r2 = table_radius[size_t(i + 2)];
    integral += ds_table / 3.0 * (r0 * r0 + 4.0 * r1 * r1 + r2 * r2);
  }
  vessel.volume = kPi * integral;
  return vessel;
}

TrueBranch sample_true_branch(const TubeCurve& curve, const RadiusProfile& radius,
                              double max_spacing_mm) {
  const int intervals = std::max(1, int(std::ceil(curve.length / max_spacing_mm)));
  // The surface as rings: fine samples of the centre, tangent and R at spacing `fine`.
  const double fine = std::min(0.01, max_spacing_mm / 4.0);
  const int fine_intervals = std::max(1, int(std::ceil(curve.length / fine)));
  const double fine_ds = curve.length / fine_intervals;
  std::vector<Vector3d> centre(static_cast<size_t>(fine_intervals + 1)), tangent(static_cast<size_t>(fine_intervals + 1));
  std::vector<double> ring_radius(static_cast<size_t>(fine_intervals + 1));
  double largest = 0.0;
  for (int i = 0; i <= fine_intervals; ++i) {
    const double s = i * fine_ds;
    centre[size_t(i)] = curve.point(s);
    tangent[size_t(i)] = curve_tangent(curve, s);
    ring_radius[size_t(i)] = radius(s);
    largest = std::max(largest, ring_radius[size_t(i)]);
  }

  TrueBranch branch;
  branch.points.resize(intervals + 1, 3);
  branch.radius.resize(intervals + 1);
  for (int i = 0; i <= intervals; ++i) {
    const double s = curve.length * double(i) / double(intervals);
    const Vector3d p = curve.point(s);
    branch.points.row(i) = p;
    // Distance from p to the ring at s': in the ring's frame p is at axial offset a and radial
    // distance q, so the nearest ring point is sqrt(a^2 + (q - R)^2) away. Only rings within a
    // few radii can be nearest.
    const double window = 3.0 * largest;
    const int lo = std::max(0, int(std::floor((s - window) / fine_ds)));
    const int hi = std::min(fine_intervals, int(std::ceil((s + window) / fine_ds)));
    double best = radius(s);
    for (int k = lo; k <= hi; ++k) {
      const Vector3d d = p - centre[size_t(k)];
      const double a = d.dot(tangent[size_t(k)]);
      const double q = std::sqrt(std::max(0.0, d.squaredNorm() - a * a));
      best = std::min(best, std::hypot(a, q - ring_radius[size_t(k)]));
    }
    branch.radius(i) = best;
  }
  return branch;
}

}  // namespace vessel::datasets
