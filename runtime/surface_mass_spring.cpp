#include "runtime/surface_mass_spring.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "common/error.h"
#include "runtime/coarse_correction.h"
#include "runtime/kernels/bending.h"
#include "runtime/kernels/implicit_passes.h"
#include "runtime/local_patch.h"

namespace vessel::runtime {
namespace {

struct HalfEdge {
  int32_t from, to;  // directed as in its triangle (counter-clockwise)
  int32_t opposite;  // the triangle's third vertex
  int32_t lo() const { return std::min(from, to); }
  int32_t hi() const { return std::max(from, to); }
};

}  // namespace

SurfaceMassSpring build_surface_mass_spring(const MatrixX3d& vertices, const MatrixX3i& triangles,
                                            const MaterialSection& material,
                                            const ModelOptions& options, const VectorXi& pinned,
                                            const std::string& file) {
  const std::string where = "section 'surface'";
  const int32_t nvert = int32_t(vertices.rows());
  const int32_t ntri = int32_t(triangles.rows());
  if (nvert == 0 || ntri == 0) throw InputError(file, where, "the surface has no vertices or no triangles");

  std::vector<HalfEdge> half_edges;
  half_edges.reserve(size_t(3) * size_t(ntri));
  for (int32_t t = 0; t < ntri; ++t) {
    for (int c = 0; c < 3; ++c) {
      const int32_t v = triangles(t, c);
      if (v < 0 || v >= nvert)
        throw InputError(file, where, "triangle " + std::to_string(t) + " names vertex " +
                                          std::to_string(v) + " but the surface has " +
                                          std::to_string(nvert));
    }
    for (int c = 0; c < 3; ++c) {
      const int32_t a = triangles(t, c), b = triangles(t, (c + 1) % 3);
      if (a == b) throw InputError(file, where, "triangle " + std::to_string(t) + " repeats vertex " + std::to_string(a));
      half_edges.push_back({a, b, triangles(t, (c + 2) % 3)});
    }
  }
  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.lo() != y.lo() ? x.lo() < y.lo() : (x.hi() != y.hi() ? x.hi() < y.hi() : x.from < y.from);
  });

  // One spring per edge; one hinge per edge shared by two consistently oriented triangles:
  // (x0, x1, x2) holds the directed edge x0 -> x1 and (x1, x0, x3) the opposite one.
  std::vector<std::array<int32_t, 2>> edges;
  std::vector<std::array<int32_t, 4>> hinges;
  for (size_t k = 0; k < half_edges.size();) {
    size_t end = k + 1;
    while (end < half_edges.size() && half_edges[end].lo() == half_edges[k].lo() &&
           half_edges[end].hi() == half_edges[k].hi())
      ++end;
    const size_t count = end - k;
    const HalfEdge& a = half_edges[k];
    const std::string edge_name = "edge (" + std::to_string(a.lo()) + ", " + std::to_string(a.hi()) + ")";
    if (count > 2)
      throw InputError(file, where, edge_name + " is shared by " + std::to_string(count) + " triangles (non-manifold)");
    edges.push_back({a.lo(), a.hi()});
    if (count == 2) {
      const HalfEdge& b = half_edges[k + 1];
      if (a.from == b.from)
        throw InputError(file, where, edge_name + ": its two triangles are oriented inconsistently");
      if (a.opposite != b.opposite) hinges.push_back({a.from, a.to, a.opposite, b.opposite});
    }
    k = end;
  }

  SurfaceMassSpring out;
  MassSpringSystem& sys = out.system;
  sys.nnode = nvert;
  sys.rest_position = vertices;
  sys.nspring = int32_t(edges.size());
  sys.spring_node.resize(sys.nspring, 2);
  sys.spring_rest_length.resize(sys.nspring);
  sys.spring_stiffness.setConstant(sys.nspring, material.surface_stiffness_mN_per_mm);
  sys.spring_damping.setConstant(sys.nspring, options.stiffness_damping_s * material.surface_stiffness_mN_per_mm);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const auto& e = edges[size_t(s)];
    sys.spring_node(s, 0) = e[0];
    sys.spring_node(s, 1) = e[1];
    const double length = (vertices.row(e[0]) - vertices.row(e[1])).norm();
    if (!(length > 1e-9))
      throw InputError(file, where, "edge (" + std::to_string(e[0]) + ", " + std::to_string(e[1]) +
                                        ") has zero rest length (duplicate vertices?)");
    sys.spring_rest_length[s] = length;
  }

  // Hinges: E = ½ k ℓ² (θ − θ0)² with k = bending stiffness and ℓ the rest hinge length.
  sys.ntet = 0;
  sys.tet_rest_volume.resize(0);
  sys.tet_stiffness.resize(0);
  sys.tet_force_coef.resize(0);
  sys.tet_hessian_coef.resize(0);
  sys.nhinge = int32_t(hinges.size());
  sys.term_node.resize(sys.nhinge, 4);
  sys.hinge_rest_angle.resize(sys.nhinge);
  sys.hinge_rest_cos.resize(sys.nhinge);
  sys.hinge_rest_sin.resize(sys.nhinge);
  sys.hinge_stiffness.resize(sys.nhinge);
  for (int32_t h = 0; h < sys.nhinge; ++h) {
    const auto& q = hinges[size_t(h)];
    for (int c = 0; c < 4; ++c) sys.term_node(h, c) = q[size_t(c)];
    const Eigen::Vector3d x0 = vertices.row(q[0]), x1 = vertices.row(q[1]), x2 = vertices.row(q[2]),
                          x3 = vertices.row(q[3]);
    sys.hinge_rest_angle[h] = kernels::dihedral_angle(x0, x1, x2, x3);
    sys.hinge_rest_cos[h] = std::cos(sys.hinge_rest_angle[h]);
    sys.hinge_rest_sin[h] = std::sin(sys.hinge_rest_angle[h]);
    const double l = (x1 - x0).norm();
    sys.hinge_stiffness[h] = material.bending_stiffness_mN_per_mm * l * l;
  }
  sys.term_damping = options.stiffness_damping_s;

  // Lumped masses: wall thickness x density x a third of each incident triangle's area.
  sys.mass.setZero(nvert);
  const double areal_density = material.density_kg_per_mm3 * material.wall_thickness_mm;
  for (int32_t t = 0; t < ntri; ++t) {
    const Eigen::Vector3d a = vertices.row(triangles(t, 0)), b = vertices.row(triangles(t, 1)),
                          c = vertices.row(triangles(t, 2));
    const double area = 0.5 * (b - a).cross(c - a).norm();
    for (int k = 0; k < 3; ++k) sys.mass[triangles(t, k)] += areal_density * area / 3.0;
  }
  const double mean_mass = sys.mass.sum() / nvert;
  sys.inv_mass.resize(nvert);
  for (int32_t v = 0; v < nvert; ++v) {
    const bool unreferenced = !(sys.mass[v] > 0.0);
    if (unreferenced) sys.mass[v] = mean_mass;  // a vertex no triangle uses: keep it still
    const bool pin = unreferenced || (v < pinned.size() && pinned[v] != 0);
    sys.inv_mass[v] = pin ? 0.0 : 1.0 / sys.mass[v];
  }
  sys.anchor_stiffness.setConstant(nvert, options.anchor_stiffness_mN_per_mm);
  sys.mass_damping = material.damping_per_s;
  build_node_incidence(sys);
  build_coarse_space(sys);
  out.patch = build_local_patch_topology(sys);
  return out;
}

}  // namespace vessel::runtime
