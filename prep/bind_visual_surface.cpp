#include "prep/bind_visual_surface.h"

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>

#include "common/error.h"

namespace vessel::prep {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Triangles = std::vector<Kernel::Triangle_3>;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, Triangles::const_iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

// Barycentric coordinates of p's projection onto the plane of (a, b, c), and the signed offset
// of p along the unit normal. Solves the 2x2 normal equations of q - a = lb (b-a) + lc (c-a).
void project_onto_plane(const Vector3d& p, const Vector3d& a, const Vector3d& b, const Vector3d& c,
                        Vector3d& barycentric, double& offset) {
  const Vector3d e1 = b - a, e2 = c - a, d = p - a;
  const Vector3d n = e1.cross(e2).normalized();
  offset = d.dot(n);
  const Vector3d q = d - offset * n;  // in-plane part, relative to a
  const double d11 = e1.dot(e1), d12 = e1.dot(e2), d22 = e2.dot(e2);
  const double q1 = q.dot(e1), q2 = q.dot(e2);
  const double det = d11 * d22 - d12 * d12;
  const double lb = (d22 * q1 - d12 * q2) / det;
  const double lc = (d11 * q2 - d12 * q1) / det;
  barycentric = Vector3d(1.0 - lb - lc, lb, lc);
}

}  // namespace

VisualSurfaceSection bind_visual_surface(const SurfaceMesh& visual, const SurfaceSection& simulation,
                                         const std::string& file, BindVisualStats* stats) {
  const Eigen::Index nsim = simulation.vertices.rows();
  const Eigen::Index ntri = simulation.triangles.rows();
  if (ntri == 0) throw InputError(file, "simulation surface", "has no triangles");
  if (!simulation.vertices.allFinite())
    throw InputError(file, "simulation surface", "has NaN or infinite coordinates");
  if (!visual.vertices.allFinite())
    throw InputError(file, "visual surface", "has NaN or infinite coordinates");
  for (Eigen::Index f = 0; f < visual.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (visual.triangles(f, k) < 0 || visual.triangles(f, k) >= visual.vertices.rows())
        throw InputError(file, "visual triangle " + std::to_string(f),
                         "names vertex " + std::to_string(visual.triangles(f, k)) +
                             " but the visual surface has " + std::to_string(visual.vertices.rows()));

  Triangles triangles;
  triangles.reserve(size_t(ntri));
  for (Eigen::Index f = 0; f < ntri; ++f) {
    Kernel::Point_3 corner[3];
    for (int k = 0; k < 3; ++k) {
      const int32_t v = simulation.triangles(f, k);
      if (v < 0 || v >= nsim)
        throw InputError(file, "simulation triangle " + std::to_string(f),
                         "names vertex " + std::to_string(v) + " but the surface has " +
                             std::to_string(nsim));
      corner[k] = Kernel::Point_3(simulation.vertices(v, 0), simulation.vertices(v, 1),
                                  simulation.vertices(v, 2));
    }
    triangles.emplace_back(corner[0], corner[1], corner[2]);
    if (triangles.back().is_degenerate())
      throw InputError(file, "simulation triangle " + std::to_string(f),
                       "is degenerate (zero area); cannot bind to it");
  }
  Tree tree(triangles.begin(), triangles.end());
  tree.accelerate_distance_queries();

  VisualSurfaceSection out;
  const Eigen::Index nvis = visual.vertices.rows();
  out.vertices = visual.vertices;
  out.triangles = visual.triangles;
  out.bound_triangle.resize(nvis);
  out.barycentric.resize(nvis, 3);
  out.normal_offset.resize(nvis);
  BindVisualStats local;
  double sum_abs = 0.0;
  for (Eigen::Index i = 0; i < nvis; ++i) {
    const Vector3d p = visual.vertices.row(i);
    const auto closest = tree.closest_point_and_primitive(Kernel::Point_3(p.x(), p.y(), p.z()));
    const Eigen::Index f = Eigen::Index(closest.second - triangles.cbegin());
    Vector3d bary;
    double offset = 0.0;
    project_onto_plane(p, simulation.vertices.row(simulation.triangles(f, 0)),
                       simulation.vertices.row(simulation.triangles(f, 1)),
                       simulation.vertices.row(simulation.triangles(f, 2)), bary, offset);
    out.bound_triangle(i) = int32_t(f);
    out.barycentric.row(i) = bary;
    out.normal_offset(i) = offset;
    local.max_abs_offset_mm = std::max(local.max_abs_offset_mm, std::abs(offset));
    sum_abs += std::abs(offset);
    if (bary.minCoeff() < 0.0) ++local.outside_projections;
  }
  local.mean_abs_offset_mm = nvis > 0 ? sum_abs / double(nvis) : 0.0;
  if (stats) *stats = local;
  return out;
}

MatrixX3d place_visual_vertices(const VisualSurfaceSection& binding,
                                const MatrixX3d& simulation_vertices,
                                const MatrixX3i& simulation_triangles) {
  const Eigen::Index nvis = binding.bound_triangle.size();
  MatrixX3d out(nvis, 3);
  for (Eigen::Index i = 0; i < nvis; ++i) {
    const auto tri = simulation_triangles.row(binding.bound_triangle(i));
    const Vector3d a = simulation_vertices.row(tri(0)), b = simulation_vertices.row(tri(1)),
                   c = simulation_vertices.row(tri(2));
    const Vector3d n = (b - a).cross(c - a).normalized();
    out.row(i) = binding.barycentric(i, 0) * a + binding.barycentric(i, 1) * b +
                 binding.barycentric(i, 2) * c + binding.normal_offset(i) * n;
  }
  return out;
}

}  // namespace vessel::prep
