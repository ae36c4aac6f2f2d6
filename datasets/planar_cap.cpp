#include "datasets/planar_cap.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vessel::datasets::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

// An orthonormal pair (u, v) spanning the plane normal to `axis`, chosen deterministically.
void plane_basis(const Vector3d& axis, Vector3d& u, Vector3d& v) {
  const Vector3d n = axis.normalized();
  const Vector3d helper = std::abs(n.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
  u = (helper - helper.dot(n) * n).normalized();
  v = n.cross(u);
}

// Angles of the loop's points about `centre`, unwrapped so that they increase from the first
// point over one turn. Reverses `loop` first if it runs clockwise.
std::vector<double> unwrapped_angles(const MeshBuilder& mesh, std::vector<int32_t>& loop,
                                     const Vector3d& centre, const Vector3d& u,
                                     const Vector3d& v) {
  auto angle_of = [&](int32_t index) {
    const Vector3d d = mesh.vertices[size_t(index)] - centre;
    return std::atan2(d.dot(v), d.dot(u));
  };
  // Signed area in the (u, v) plane tells the loop's direction.
  double twice_area = 0.0;
  for (size_t i = 0; i < loop.size(); ++i) {
    const Vector3d a = mesh.vertices[size_t(loop[i])] - centre;
    const Vector3d b = mesh.vertices[size_t(loop[(i + 1) % loop.size()])] - centre;
    twice_area += a.dot(u) * b.dot(v) - a.dot(v) * b.dot(u);
  }
  if (twice_area < 0.0) std::reverse(loop.begin(), loop.end());

  std::vector<double> angles(loop.size());
  double previous = angle_of(loop[0]);
  angles[0] = previous;
  for (size_t i = 1; i < loop.size(); ++i) {
    double a = angle_of(loop[i]);
    while (a <= previous) a += 2.0 * kPi;
    while (a - previous > 2.0 * kPi) a -= 2.0 * kPi;
    angles[i] = a;
    previous = a;
  }
  if (angles.back() - angles.front() >= 2.0 * kPi) {
    throw std::logic_error("zip_loops: loop is not star-shaped about its centre");
  }
  return angles;
}

}  // namespace

SurfaceMesh MeshBuilder::to_surface_mesh() const {
  SurfaceMesh mesh;
  mesh.vertices.resize(Eigen::Index(vertices.size()), 3);
  for (size_t i = 0; i < vertices.size(); ++i) mesh.vertices.row(Eigen::Index(i)) = vertices[i];
  mesh.triangles.resize(Eigen::Index(triangles.size()), 3);
  for (size_t i = 0; i < triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) mesh.triangles(Eigen::Index(i), k) = triangles[i][size_t(k)];
  }
  return mesh;
}

void add_oriented_triangle(MeshBuilder& mesh, int32_t a, int32_t b, int32_t c,
                           const Vector3d& outward) {
  const Vector3d& pa = mesh.vertices[size_t(a)];
  const Vector3d normal = (mesh.vertices[size_t(b)] - pa).cross(mesh.vertices[size_t(c)] - pa);
  if (normal.dot(outward) >= 0.0) {
    mesh.add_triangle(a, b, c);
  } else {
    mesh.add_triangle(a, c, b);
  }
}

void zip_loops(MeshBuilder& mesh, const std::vector<int32_t>& outer_in,
               const std::vector<int32_t>& inner_in, const Vector3d& centre,
               const Vector3d& axis, const Vector3d& outward) {
  Vector3d u, v;
  plane_basis(axis, u, v);
  std::vector<int32_t> outer = outer_in, inner = inner_in;
  const std::vector<double> alpha = unwrapped_angles(mesh, outer, centre, u, v);
  std::vector<double> beta = unwrapped_angles(mesh, inner, centre, u, v);

  // Start the inner loop at the point nearest in angle to the outer loop's first point, and
  // shift its angles into [alpha0 - pi, alpha0 + pi) so the two sequences can be merged.
  const size_t na = outer.size(), nb = inner.size();
  size_t start = 0;
  double best = 1e300;
  for (size_t j = 0; j < nb; ++j) {
    const double d = std::abs(std::remainder(beta[j] - alpha[0], 2.0 * kPi));
    if (d < best) {
      best = d;
      start = j;
    }
  }
  std::vector<int32_t> b_loop(nb);
  std::vector<double> b_angle(nb);
  for (size_t j = 0; j < nb; ++j) {
    const size_t src = (start + j) % nb;
    b_loop[j] = inner[src];
    b_angle[j] = beta[src] + (src < start ? 2.0 * kPi : 0.0);
  }
  const double shift = b_angle[0] - (alpha[0] + std::remainder(b_angle[0] - alpha[0], 2.0 * kPi));
  for (double& a : b_angle) a -= shift;

  auto a_at = [&](size_t i) { return i < na ? alpha[i] : alpha[0] + 2.0 * kPi; };
  auto b_at = [&](size_t j) { return j < nb ? b_angle[j] : b_angle[0] + 2.0 * kPi; };
  size_t i = 0, j = 0;
  while (i < na || j < nb) {
    const bool advance_outer = j == nb || (i < na && a_at(i + 1) <= b_at(j + 1));
    if (advance_outer) {
      add_oriented_triangle(mesh, outer[i % na], outer[(i + 1) % na], b_loop[j % nb], outward);
      ++i;
    } else {
      add_oriented_triangle(mesh, outer[i % na], b_loop[(j + 1) % nb], b_loop[j % nb], outward);
      ++j;
    }
  }
}

int32_t append_planar_cap(MeshBuilder& mesh, const std::vector<int32_t>& loop,
                          const Vector3d& centre, const Vector3d& outward_normal,
                          double target_edge, CapStyle style) {
  if (loop.size() < 3) throw std::logic_error("append_planar_cap: loop has fewer than 3 points");
  const Vector3d n = outward_normal.normalized();
  double loop_radius = 0.0;
  for (int32_t index : loop) loop_radius += (mesh.vertices[size_t(index)] - centre).norm();
  loop_radius /= double(loop.size());

  // Concentric rings about one (equilateral) triangle height apart, their point counts shrinking
  // with their circumference, down to a ring of at least 6 points around the centre.
  int ring_intervals = 1;
  if (style == CapStyle::concentric) {
    ring_intervals = std::max(1, int(std::lround(loop_radius / (target_edge * std::sqrt(3.0) / 2.0))));
  }
  Vector3d u, v;
  plane_basis(n, u, v);
  std::vector<int32_t> outer = loop;
  for (int ring = 1; ring < ring_intervals; ++ring) {
    const double fraction = double(ring_intervals - ring) / double(ring_intervals);
    const double r = loop_radius * fraction;
    const int count = std::max(6, int(std::lround(double(loop.size()) * fraction)));
    if (count >= int(outer.size()) && ring > 1) break;  // would not shrink: finish with a fan
    std::vector<int32_t> inner(size_t(count), 0);
    const double offset = (ring % 2) * 0.5;
    for (int k = 0; k < count; ++k) {
      const double phi = 2.0 * kPi * (double(k) + offset) / double(count);
      inner[size_t(k)] = mesh.add_vertex(centre + r * (std::cos(phi) * u + std::sin(phi) * v));
    }
    zip_loops(mesh, outer, inner, centre, n, n);
    outer = std::move(inner);
  }
  const int32_t centre_index = mesh.add_vertex(centre);
  for (size_t k = 0; k < outer.size(); ++k) {
    add_oriented_triangle(mesh, centre_index, outer[k], outer[(k + 1) % outer.size()], n);
  }
  return centre_index;
}

}  // namespace vessel::datasets::detail
