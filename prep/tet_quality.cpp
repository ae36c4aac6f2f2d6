#include "prep/tet_quality.h"

#include <algorithm>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

namespace vessel::prep {

double tet_shape_ratio(const Vector3d& p0, const Vector3d& p1, const Vector3d& p2,
                       const Vector3d& p3) {
  const double longest = std::sqrt(std::max({(p1 - p0).squaredNorm(), (p2 - p0).squaredNorm(),
                                             (p3 - p0).squaredNorm(), (p2 - p1).squaredNorm(),
                                             (p3 - p1).squaredNorm(), (p3 - p2).squaredNorm()}));
  if (!(longest > 0.0)) return 0.0;
  return (p1 - p0).dot((p2 - p0).cross(p3 - p0)) / (longest * longest * longest);
}

double enclosed_volume(const SurfaceMesh& surface) {
  double six_volume = 0.0;
  for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f) {
    const Vector3d a = surface.vertices.row(surface.triangles(f, 0));
    const Vector3d b = surface.vertices.row(surface.triangles(f, 1));
    const Vector3d c = surface.vertices.row(surface.triangles(f, 2));
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

TetQuality tet_quality(const TetMesh& mesh, const SurfaceMesh* reference_surface) {
  TetQuality q;
  q.tets = mesh.tets.rows();
  // Outward faces of a positive tet, the face opposite local node k in row k (see
  // extract_boundary_surface.cpp), and the edge shared by faces i and j is the pair of nodes
  // other than i and j.
  static constexpr int kFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  double min_dihedral = 180.0, max_dihedral = 0.0, min_shape = std::numeric_limits<double>::max();
  double volume6 = 0.0;
  std::vector<std::pair<int32_t, int32_t>> edges;
  edges.reserve(size_t(q.tets) * 6);
  std::vector<char> used(size_t(mesh.nodes.rows()), 0);

  for (Eigen::Index t = 0; t < q.tets; ++t) {
    std::array<Vector3d, 4> p;
    for (int k = 0; k < 4; ++k) {
      p[size_t(k)] = mesh.nodes.row(mesh.tets(t, k));
      used[size_t(mesh.tets(t, k))] = 1;
      for (int j = k + 1; j < 4; ++j)
        edges.emplace_back(std::min(mesh.tets(t, k), mesh.tets(t, j)),
                           std::max(mesh.tets(t, k), mesh.tets(t, j)));
    }
    const double v6 = (p[1] - p[0]).dot((p[2] - p[0]).cross(p[3] - p[0]));
    volume6 += v6;
    const double shape = tet_shape_ratio(p[0], p[1], p[2], p[3]);
    min_shape = std::min(min_shape, shape);
    if (std::abs(shape) <= kDegenerateVolumeRatio) {
      ++q.degenerate_tets;
      continue;  // its angles are meaningless
    }
    if (v6 < 0.0) ++q.inverted_tets;
    // Outward normals of an inverted tet point inward; the sign flip keeps the angles interior.
    const double orientation = v6 < 0.0 ? -1.0 : 1.0;
    std::array<Vector3d, 4> n;
    for (int k = 0; k < 4; ++k)
      n[size_t(k)] = orientation * (p[size_t(kFace[k][1])] - p[size_t(kFace[k][0])])
                                       .cross(p[size_t(kFace[k][2])] - p[size_t(kFace[k][0])])
                                       .normalized();
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) {
        // Interior dihedral angle = pi - angle between the outward normals.
        const double c = std::clamp(n[size_t(i)].dot(n[size_t(j)]), -1.0, 1.0);
        const double angle = 180.0 - std::acos(c) * 180.0 / M_PI;
        min_dihedral = std::min(min_dihedral, angle);
        max_dihedral = std::max(max_dihedral, angle);
        const int bin = std::clamp(int(angle / 10.0), 0, 17);
        ++q.dihedral_histogram[size_t(bin)];
      }
  }
  if (q.tets > 0 && q.degenerate_tets < q.tets) {
    q.min_dihedral_deg = min_dihedral;
    q.max_dihedral_deg = max_dihedral;
  }
  q.min_shape_ratio = q.tets > 0 ? min_shape : 0.0;
  q.tet_volume_mm3 = volume6 / 6.0;
  q.nodes = std::count(used.begin(), used.end(), char(1));

  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  if (!edges.empty()) {
    double lo = std::numeric_limits<double>::max(), hi = 0.0, sum = 0.0;
    for (const auto& [a, b] : edges) {
      const double len = (mesh.nodes.row(a) - mesh.nodes.row(b)).norm();
      lo = std::min(lo, len);
      hi = std::max(hi, len);
      sum += len;
    }
    q.min_edge_mm = lo;
    q.max_edge_mm = hi;
    q.mean_edge_mm = sum / double(edges.size());
  }
  if (reference_surface) {
    q.surface_volume_mm3 = enclosed_volume(*reference_surface);
    if (q.surface_volume_mm3 != 0.0) q.volume_ratio = q.tet_volume_mm3 / q.surface_volume_mm3;
  }
  return q;
}

}  // namespace vessel::prep
