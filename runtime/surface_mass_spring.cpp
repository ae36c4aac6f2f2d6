#include "runtime/surface_mass_spring.h"

#include <algorithm>
#include <array>
#include <vector>

#include <Eigen/Geometry>

#include "common/error.h"

namespace vessel::runtime {
namespace {

struct HalfEdge {
  int32_t a, b;      // a < b
  int32_t opposite;  // the triangle's third vertex
};

int64_t pair_key(int32_t a, int32_t b) {
  if (a > b) std::swap(a, b);
  return (int64_t(a) << 32) | uint32_t(b);
}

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
      int32_t a = triangles(t, c), b = triangles(t, (c + 1) % 3);
      if (a == b) throw InputError(file, where, "triangle " + std::to_string(t) + " repeats vertex " + std::to_string(a));
      if (a > b) std::swap(a, b);
      half_edges.push_back({a, b, triangles(t, (c + 2) % 3)});
    }
  }
  std::sort(half_edges.begin(), half_edges.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.a != y.a ? x.a < y.a : x.b < y.b;
  });

  std::vector<std::array<int32_t, 2>> edges, bends;
  for (size_t k = 0; k < half_edges.size();) {
    size_t end = k + 1;
    while (end < half_edges.size() && half_edges[end].a == half_edges[k].a && half_edges[end].b == half_edges[k].b) ++end;
    const size_t count = end - k;
    if (count > 2)
      throw InputError(file, where, "edge (" + std::to_string(half_edges[k].a) + ", " +
                                        std::to_string(half_edges[k].b) + ") is shared by " +
                                        std::to_string(count) + " triangles (non-manifold)");
    edges.push_back({half_edges[k].a, half_edges[k].b});
    if (count == 2 && half_edges[k].opposite != half_edges[k + 1].opposite)
      bends.push_back({half_edges[k].opposite, half_edges[k + 1].opposite});
    k = end;
  }
  // Drop bending springs that duplicate an edge or another bending spring (small closed meshes).
  std::vector<int64_t> taken;
  taken.reserve(edges.size() + bends.size());
  for (const auto& e : edges) taken.push_back(pair_key(e[0], e[1]));
  std::sort(taken.begin(), taken.end());
  std::vector<std::array<int32_t, 2>> unique_bends;
  std::vector<int64_t> bend_keys;
  for (const auto& b : bends) {
    const int64_t key = pair_key(b[0], b[1]);
    if (std::binary_search(taken.begin(), taken.end(), key)) continue;
    bend_keys.push_back(key);
    unique_bends.push_back(b);
  }
  {
    std::vector<size_t> order(unique_bends.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return bend_keys[x] < bend_keys[y]; });
    std::vector<std::array<int32_t, 2>> kept;
    for (size_t k = 0; k < order.size(); ++k)
      if (k == 0 || bend_keys[order[k]] != bend_keys[order[k - 1]]) kept.push_back(unique_bends[order[k]]);
    unique_bends.swap(kept);
  }

  SurfaceMassSpring out;
  MassSpringSystem& sys = out.system;
  sys.nnode = nvert;
  sys.rest_position = vertices;
  out.nedge_spring = int32_t(edges.size());
  out.nbend_spring = int32_t(unique_bends.size());
  sys.nspring = out.nedge_spring + out.nbend_spring;
  sys.spring_node.resize(sys.nspring, 2);
  sys.spring_rest_length.resize(sys.nspring);
  sys.spring_stiffness.resize(sys.nspring);
  sys.spring_damping.resize(sys.nspring);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const bool bending = s >= out.nedge_spring;
    const auto& e = bending ? unique_bends[size_t(s - out.nedge_spring)] : edges[size_t(s)];
    sys.spring_node(s, 0) = e[0];
    sys.spring_node(s, 1) = e[1];
    const double length = (vertices.row(e[0]) - vertices.row(e[1])).norm();
    if (!(length > 1e-9))
      throw InputError(file, where, std::string(bending ? "bending spring" : "edge") + " (" +
                                        std::to_string(e[0]) + ", " + std::to_string(e[1]) +
                                        ") has zero rest length (duplicate vertices?)");
    const double k = bending ? material.bending_stiffness_mN_per_mm : material.surface_stiffness_mN_per_mm;
    sys.spring_rest_length[s] = length;
    sys.spring_stiffness[s] = k;
    sys.spring_damping[s] = options.stiffness_damping_s * k;
  }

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
  sys.anchor_stiffness.setConstant(nvert, material.return_stiffness_mN_per_mm);
  sys.mass_damping = material.damping_per_s;
  sys.ntet = 0;
  sys.tet_node.resize(0, 4);
  sys.tet_rest_volume.resize(0);
  sys.tet_stiffness.resize(0);
  return out;
}

}  // namespace vessel::runtime
