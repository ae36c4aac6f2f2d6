#include "prep/cap_holes.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "common/error.h"
#include "prep/analyze_mesh.h"
#include "prep/mesh_format.h"

namespace vessel::prep {

CapResult cap_holes(const SurfaceMesh& mesh, const std::string& file, const CapOptions& options) {
  const MeshReport before = analyze_mesh(mesh);
  CapResult result;
  if (!before.is_manifold)
    throw InputError(file, "", "cannot cap a non-manifold surface (repair it first)");
  if (before.boundary_loops.empty()) {
    result.mesh = mesh;
    return result;
  }
  const auto& V = mesh.vertices;
  auto at = [&V](int32_t v) -> Vector3d { return V.row(v).transpose(); };

  std::vector<Cap> caps;
  std::vector<std::vector<std::array<int32_t, 3>>> fans;
  const int32_t nv = static_cast<int32_t>(V.rows());
  for (size_t l = 0; l < before.boundary_loops.size(); ++l) {
    const std::vector<int32_t>& loop = before.boundary_loops[l];
    const size_t n = loop.size();
    const std::string where = "boundary loop " + std::to_string(l) + " (" + std::to_string(n) + " vertices)";

    // Plane: weighted centroid and the covariance's smallest eigenvector.
    std::vector<double> weight(n, 0.0);
    for (size_t i = 0; i < n; ++i) {
      const double length = (at(loop[(i + 1) % n]) - at(loop[i])).norm();
      weight[i] += 0.5 * length;
      weight[(i + 1) % n] += 0.5 * length;
    }
    const double total = std::accumulate(weight.begin(), weight.end(), 0.0);
    Vector3d mean = Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) mean += weight[i] * at(loop[i]);
    mean /= total;
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const Vector3d d = at(loop[i]) - mean;
      covariance += weight[i] * d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(covariance);
    Vector3d normal = eigen.eigenvectors().col(0);

    // Orient the normal like the fan: the fan triangle (b, a, o) about o = mean has the area
    // vector 0.5 (a - b) x (o - b) = -0.5 a x b (with a, b relative to o).
    Vector3d area_vector = Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const Vector3d a = at(loop[i]) - mean, b = at(loop[(i + 1) % n]) - mean;
      area_vector -= 0.5 * a.cross(b);
    }
    if (area_vector.dot(normal) < 0) normal = -normal;

    // Area centroid of the loop projected on the plane (signed fan areas about `mean`).
    auto project = [&](const Vector3d& p) -> Vector3d { return p - (p - mean).dot(normal) * normal; };
    double signed_area = 0.0;
    Vector3d moment = Vector3d::Zero();
    for (size_t i = 0; i < n; ++i) {
      const Vector3d a = project(at(loop[i])), b = project(at(loop[(i + 1) % n]));
      const double area = 0.5 * (b - a).cross(mean - a).dot(-normal);  // signed, positive for the fan orientation
      signed_area += area;
      moment += area * (a + b + mean) / 3.0;
    }
    const Vector3d centre = std::abs(signed_area) > 0 ? Vector3d(moment / signed_area) : mean;

    Cap cap;
    cap.centre = centre;
    cap.normal = normal;
    cap.loop = loop;
    cap.centre_vertex = nv + static_cast<int32_t>(l);
    std::vector<std::array<int32_t, 3>> fan;
    for (size_t i = 0; i < n; ++i) {
      const int32_t a = loop[i], b = loop[(i + 1) % n];
      const Vector3d pa = at(a), pb = at(b);
      const Vector3d vector_area = 0.5 * (pa - pb).cross(centre - pb);
      cap.area += vector_area.norm();
      // In the plane, each fan triangle must turn the same way as the cap: else the fan folds.
      const Vector3d qa = project(pa), qb = project(pb);
      if ((qa - qb).cross(centre - qb).dot(normal) <= 0)
        throw InputError(file, where,
                         "at " + format_point(centre) + " mm is not star-shaped around its centre, so a flat fan cap would fold");
      fan.push_back({b, a, cap.centre_vertex});
    }
    cap.radius = std::sqrt(cap.area / M_PI);
    for (int32_t v : loop) cap.max_deviation = std::max(cap.max_deviation, std::abs((at(v) - mean).dot(normal)));
    const double limit = options.max_deviation_ratio * cap.radius;
    if (cap.max_deviation > limit)
      throw InputError(file, where,
                       "at " + format_point(centre) + " mm is too far from planar to cap flat: a vertex lies " +
                           format_number(cap.max_deviation) + " mm off its best-fit plane (limit " +
                           format_number(options.max_deviation_ratio) + " x its radius " + format_number(cap.radius) +
                           " mm = " + format_number(limit) + " mm)");
    caps.push_back(std::move(cap));
    fans.push_back(std::move(fan));
  }

  // Assemble: input, then centre vertices, then the fans in cap order (largest first).
  std::vector<size_t> order(caps.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return caps[x].area > caps[y].area; });
  size_t added = 0;
  for (const auto& fan : fans) added += fan.size();
  result.mesh.vertices.resize(nv + static_cast<Eigen::Index>(caps.size()), 3);
  result.mesh.vertices.topRows(nv) = V;
  for (size_t c = 0; c < caps.size(); ++c) result.mesh.vertices.row(nv + static_cast<Eigen::Index>(c)) = caps[c].centre.transpose();
  result.mesh.triangles.resize(mesh.triangles.rows() + static_cast<Eigen::Index>(added), 3);
  result.mesh.triangles.topRows(mesh.triangles.rows()) = mesh.triangles;
  Eigen::Index row = mesh.triangles.rows();
  for (size_t k = 0; k < order.size(); ++k) {
    Cap& cap = caps[order[k]];
    cap.kind = k == 0 ? CapKind::inlet : CapKind::outlet;
    cap.first_triangle = static_cast<int32_t>(row);
    cap.ntriangles = static_cast<int32_t>(fans[order[k]].size());
    for (const auto& t : fans[order[k]]) result.mesh.triangles.row(row++) << t[0], t[1], t[2];
    result.caps.push_back(cap);
  }

  const MeshReport after = analyze_mesh(result.mesh);
  if (!after.is_closed || !after.is_manifold || !after.consistently_oriented || after.signed_volume <= 0) {
    std::string problems;
    for (const std::string& line : after.summary()) problems += (problems.empty() ? "" : "; ") + line;
    throw InputError(file, "", "capping the open ends did not give a closed, manifold, outward surface (" +
                                   (problems.empty() ? std::string("signed volume ") + format_number(after.signed_volume) + " mm^3"
                                                     : problems) + "); repair the mesh first");
  }
  return result;
}

}  // namespace vessel::prep
