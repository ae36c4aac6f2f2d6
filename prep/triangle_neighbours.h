// Per-triangle geometry and edge adjacency of a surface mesh, shared by the cap finders
// (find_flat_caps, find_rounded_caps). Internal to prep.
#pragma once

#include <algorithm>
#include <cstdint>
#include <map>
#include <utility>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

// Unit normal (zero for a degenerate triangle), area (mm²) and centroid (mm) of each triangle.
struct TriangleGeometry {
  std::vector<Vector3d> normal;    // (ntri)
  std::vector<double> area;        // (ntri)
  std::vector<Vector3d> centroid;  // (ntri)
};

inline TriangleGeometry triangle_geometry(const SurfaceMesh& mesh) {
  const size_t nf = static_cast<size_t>(mesh.triangles.rows());
  TriangleGeometry g;
  g.normal.resize(nf);
  g.area.resize(nf);
  g.centroid.resize(nf);
  for (size_t f = 0; f < nf; ++f) {
    const Eigen::Index i = static_cast<Eigen::Index>(f);
    const Vector3d a = mesh.vertices.row(mesh.triangles(i, 0)), b = mesh.vertices.row(mesh.triangles(i, 1)),
                   c = mesh.vertices.row(mesh.triangles(i, 2));
    const Vector3d n = (b - a).cross(c - a);
    g.area[f] = 0.5 * n.norm();
    g.normal[f] = n.norm() > 0 ? Vector3d(n.normalized()) : Vector3d::Zero();
    g.centroid[f] = (a + b + c) / 3.0;
  }
  return g;
}

// The triangle across edge k (corners k, k+1) of triangle f, or -1 where the edge is a boundary
// or non-manifold edge.
class TriangleNeighbours {
 public:
  explicit TriangleNeighbours(const SurfaceMesh& mesh) : mesh_(mesh) {
    for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
      for (int k = 0; k < 3; ++k) faces_[key(int32_t(f), k)].push_back(int32_t(f));
  }
  int32_t across(int32_t f, int k) const {
    const auto it = faces_.find(key(f, k));
    if (it == faces_.end() || it->second.size() != 2) return -1;
    return it->second[0] == f ? it->second[1] : it->second[0];
  }

 private:
  std::pair<int32_t, int32_t> key(int32_t f, int k) const {
    const int32_t u = mesh_.triangles(f, k), w = mesh_.triangles(f, (k + 1) % 3);
    return {std::min(u, w), std::max(u, w)};
  }
  const SurfaceMesh& mesh_;
  std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> faces_;
};

}  // namespace vessel::prep
