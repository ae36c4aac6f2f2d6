#include "prep/find_rounded_caps.h"

#include "prep/triangle_neighbours.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <queue>

namespace vessel::prep {
namespace {

// The branch that ends at centerline point `point`, as the point indices from that end inward.
std::vector<int32_t> branch_from_end(const CenterlineSection& c, int32_t point) {
  for (int b = 0; b < c.branch_count(); ++b) {
    const int32_t first = c.branch_offsets[b], last = c.branch_offsets[b + 1] - 1;
    if (last < first) continue;
    std::vector<int32_t> ids;
    if (c.branch_points[first] == point)
      for (int32_t i = first; i <= last; ++i) ids.push_back(c.branch_points[i]);
    else if (c.branch_points[last] == point)
      for (int32_t i = last; i >= first; --i) ids.push_back(c.branch_points[i]);
    if (!ids.empty()) return ids;
  }
  return {};
}

}  // namespace

std::vector<RoundedCap> find_rounded_caps(const SurfaceMesh& mesh, const CenterlineSection& centerline,
                                          const RoundedCapOptions& options) {
  const auto& V = mesh.vertices;
  const Eigen::Index nf = mesh.triangles.rows();
  const TriangleGeometry geometry = triangle_geometry(mesh);
  const std::vector<Vector3d>& normal = geometry.normal;
  const std::vector<Vector3d>& centroid = geometry.centroid;
  const std::vector<double>& area = geometry.area;
  const TriangleNeighbours neighbours(mesh);
  auto across = [&](int32_t f, int k) { return neighbours.across(f, k); };

  const double cos_max = std::cos(options.max_normal_angle_deg * M_PI / 180.0);
  std::vector<RoundedCap> found;
  for (Eigen::Index e = 0; e < centerline.end_points.size(); ++e) {
    if (e < centerline.end_kind.size() && centerline.end_kind[e] != 2) continue;
    const int32_t end_point = centerline.end_points[e];
    const std::vector<int32_t> branch = branch_from_end(centerline, end_point);
    if (branch.size() < 3) continue;
    std::vector<double> radii;
    for (int32_t p : branch) radii.push_back(centerline.radius[p]);
    std::nth_element(radii.begin(), radii.begin() + Eigen::Index(radii.size() / 2), radii.end());
    const double branch_radius = radii[radii.size() / 2];
    if (!(branch_radius > 0)) continue;
    // The end's outward direction: from the point a branch radius back to the end point.
    const Vector3d tip = centerline.points.row(end_point);
    Vector3d back = tip;
    double arc = 0;
    for (size_t i = 1; i < branch.size() && arc < branch_radius; ++i) {
      arc += (centerline.points.row(branch[i]) - centerline.points.row(branch[i - 1])).norm();
      back = centerline.points.row(branch[i]);
    }
    if ((tip - back).norm() <= 0) continue;
    const Vector3d direction = (tip - back).normalized();

    // The cap: the facing triangles connected to the one nearest the tip.
    int32_t seed = -1;
    double best = 1e300;
    for (Eigen::Index f = 0; f < nf; ++f) {
      const double d = (centroid[size_t(f)] - tip).squaredNorm();
      if (d < best && normal[size_t(f)].dot(direction) >= cos_max) best = d, seed = int32_t(f);
    }
    if (seed < 0 || std::sqrt(best) > 0.5 * branch_radius) continue;
    const double reach = options.search_radius * branch_radius;
    std::vector<char> in_cap(static_cast<size_t>(nf), 0);
    std::vector<int32_t> members;
    std::queue<int32_t> todo;
    todo.push(seed);
    in_cap[size_t(seed)] = 1;
    bool bounded = true;
    while (!todo.empty()) {
      const int32_t f = todo.front();
      todo.pop();
      members.push_back(f);
      for (int k = 0; k < 3; ++k) {
        const int32_t g = across(f, k);
        if (g < 0 || in_cap[size_t(g)] || normal[size_t(g)].dot(direction) < cos_max) continue;
        if ((centroid[size_t(g)] - tip).norm() > reach) {
          bounded = false;  // the facing region runs on along the wall: not a cap
          continue;
        }
        in_cap[size_t(g)] = 1;
        todo.push(g);
      }
    }
    if (!bounded) continue;
    // Close notches in the rim (a triangle between two cap triangles that faces a little too far
    // away), which would pinch the rim loop at a vertex.
    for (bool grew = true; grew;) {
      grew = false;
      for (size_t m = 0; m < members.size(); ++m)
        for (int k = 0; k < 3; ++k) {
          const int32_t g = across(members[m], k);
          if (g < 0 || in_cap[size_t(g)] || (centroid[size_t(g)] - tip).norm() > reach) continue;
          int inside = 0;
          for (int j = 0; j < 3; ++j) {
            const int32_t h = across(g, j);
            inside += h >= 0 && in_cap[size_t(h)];
          }
          if (inside >= 2) {
            in_cap[size_t(g)] = 1;
            members.push_back(g);
            grew = true;
          }
        }
    }
    // Its rim must be one loop.
    std::map<int32_t, int32_t> rim_next;
    double cap_area = 0;
    Vector3d facing = Vector3d::Zero();
    for (int32_t f : members) {
      cap_area += area[size_t(f)];
      facing += area[size_t(f)] * normal[size_t(f)];
      for (int k = 0; k < 3; ++k) {
        const int32_t g = across(f, k);
        if (g >= 0 && in_cap[size_t(g)]) continue;
        rim_next[mesh.triangles(f, k)] = mesh.triangles(f, (k + 1) % 3);
      }
    }
    if (rim_next.size() < 6 || !(cap_area > 0)) continue;
    std::vector<int32_t> loop;
    const int32_t start = rim_next.begin()->first;
    int32_t at = start;
    do {
      loop.push_back(at);
      const auto it = rim_next.find(at);
      if (it == rim_next.end()) break;
      at = it->second;
    } while (at != start && loop.size() <= rim_next.size());
    if (at != start || loop.size() != rim_next.size()) continue;
    // Flat on the whole (a dome or a rounded disk, not a hemisphere or a strip of wall), and facing
    // out of the end (an end cut obliquely faces away from the centerline's last direction).
    if (facing.norm() / cap_area < options.min_flatness || facing.normalized().dot(direction) < std::cos(options.max_tilt_deg * M_PI / 180.0)) continue;

    // The rim's plane (least squares) and its round shape.
    Vector3d centre = Vector3d::Zero();
    for (int32_t v : loop) centre += Vector3d(V.row(v));
    centre /= double(loop.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (int32_t v : loop) {
      const Vector3d d = Vector3d(V.row(v)) - centre;
      cov += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
    Vector3d plane_normal = eig.eigenvectors().col(0);
    if (plane_normal.dot(direction) < 0) plane_normal = -plane_normal;
    double rim_min = 1e300, rim_max = 0, rim_mean = 0, deviation = 0;
    for (int32_t v : loop) {
      const Vector3d d = Vector3d(V.row(v)) - centre;
      const double off = d.dot(plane_normal);
      const double r = (d - off * plane_normal).norm();
      rim_min = std::min(rim_min, r);
      rim_max = std::max(rim_max, r);
      rim_mean += r;
      deviation = std::max(deviation, std::abs(off));
    }
    rim_mean /= double(loop.size());
    if (rim_mean < options.min_rim_radius * branch_radius || rim_mean > options.max_rim_radius * branch_radius) continue;
    if (rim_min < options.min_roundness * rim_max || deviation > options.max_deviation * rim_mean) continue;

    RoundedCap r;
    r.end = int32_t(e);
    r.cap.centre = centre;
    r.cap.normal = plane_normal;
    r.cap.radius = rim_mean;
    r.cap.area = M_PI * rim_mean * rim_mean;
    r.cap.max_deviation = deviation;
    found.push_back(r);
  }
  return found;
}

}  // namespace vessel::prep
