#include "prep/find_flat_caps.h"

#include "prep/triangle_neighbours.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <queue>

namespace vessel::prep {

std::vector<Cap> find_flat_caps(const SurfaceMesh& mesh, const FlatCapOptions& options) {
  const Eigen::Index nf = mesh.triangles.rows();
  const auto& V = mesh.vertices;
  const TriangleGeometry geometry = triangle_geometry(mesh);
  const std::vector<Vector3d>& normal = geometry.normal;
  const std::vector<double>& area = geometry.area;
  double total_area = 0;
  for (const double x : area) total_area += x;
  const TriangleNeighbours triangle_neighbours(mesh);
  auto neighbours = [&](int32_t f, int k) { return triangle_neighbours.across(f, k); };

  const double cos_tol = std::cos(options.max_normal_angle_deg * M_PI / 180.0);
  std::vector<int32_t> region(static_cast<size_t>(nf), -1);
  std::vector<Cap> caps;
  // Seeds in order of decreasing area make the result independent of triangle order ties only
  // through the stable sort: deterministic.
  std::vector<int32_t> order(static_cast<size_t>(nf));
  for (int32_t f = 0; f < int32_t(nf); ++f) order[size_t(f)] = f;
  std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) { return area[size_t(x)] > area[size_t(y)]; });
  int32_t next_region = 0;
  for (int32_t seed : order) {
    if (region[size_t(seed)] >= 0 || area[size_t(seed)] <= 0) continue;
    const Vector3d n0 = normal[size_t(seed)];
    const Vector3d p0 = V.row(mesh.triangles(seed, 0));
    const int32_t id = next_region++;
    std::vector<int32_t> members;
    std::queue<int32_t> todo;
    todo.push(seed);
    region[size_t(seed)] = id;
    double grown_area = 0;
    while (!todo.empty()) {
      const int32_t f = todo.front();
      todo.pop();
      members.push_back(f);
      grown_area += area[size_t(f)];
      const double tol = options.max_plane_distance * std::sqrt(std::max(grown_area, area[size_t(seed)]) / M_PI);
      for (int k = 0; k < 3; ++k) {
        const int32_t g = neighbours(f, k);
        if (g < 0 || region[size_t(g)] >= 0) continue;
        if (normal[size_t(g)].dot(n0) < cos_tol) continue;
        bool coplanar = true;
        for (int m = 0; m < 3; ++m)
          coplanar &= std::abs((Vector3d(V.row(mesh.triangles(g, m))) - p0).dot(n0)) <= tol;
        if (!coplanar) continue;
        region[size_t(g)] = id;
        todo.push(g);
      }
    }
    if (grown_area < options.min_area_fraction * total_area || members.size() < 3) continue;
    // Rim: edges between the region and the rest; sharpness and perimeter.
    double perimeter = 0, rim_angle = 0;
    std::map<int32_t, int32_t> rim_next;  // directed rim edges, in the region's orientation
    Vector3d centroid = Vector3d::Zero(), mean_normal = Vector3d::Zero();
    for (int32_t f : members) {
      const Vector3d a = V.row(mesh.triangles(f, 0)), b = V.row(mesh.triangles(f, 1)), c = V.row(mesh.triangles(f, 2));
      centroid += area[size_t(f)] * (a + b + c) / 3.0;
      mean_normal += area[size_t(f)] * normal[size_t(f)];
      for (int k = 0; k < 3; ++k) {
        const int32_t g = neighbours(f, k);
        if (g >= 0 && region[size_t(g)] == id) continue;
        const int32_t u = mesh.triangles(f, k), w = mesh.triangles(f, (k + 1) % 3);
        const double len = (V.row(u) - V.row(w)).norm();
        perimeter += len;
        if (g >= 0) rim_angle += len * std::acos(std::clamp(normal[size_t(g)].dot(n0), -1.0, 1.0));
        rim_next[u] = w;
      }
    }
    if (perimeter <= 0) continue;
    rim_angle /= perimeter;
    const double roundness = 4 * M_PI * grown_area / (perimeter * perimeter);
    if (roundness < options.min_roundness || rim_angle < options.min_rim_angle_deg * M_PI / 180.0) continue;
    // The rim must be one loop.
    std::vector<int32_t> loop;
    int32_t start = rim_next.begin()->first, at = start;
    do {
      loop.push_back(at);
      auto it = rim_next.find(at);
      if (it == rim_next.end()) break;
      at = it->second;
    } while (at != start && loop.size() <= rim_next.size());
    if (at != start || loop.size() != rim_next.size()) continue;

    Cap cap;
    cap.centre = centroid / grown_area;
    cap.normal = mean_normal.normalized();
    cap.area = grown_area;
    cap.radius = std::sqrt(grown_area / M_PI);
    double deviation = 0;
    for (int32_t f : members)
      for (int m = 0; m < 3; ++m)
        deviation = std::max(deviation, std::abs((Vector3d(V.row(mesh.triangles(f, m))) - cap.centre).dot(cap.normal)));
    cap.max_deviation = deviation;
    cap.loop = loop;
    caps.push_back(cap);
  }
  std::stable_sort(caps.begin(), caps.end(), [](const Cap& a, const Cap& b) { return a.area > b.area; });
  for (size_t i = 0; i < caps.size(); ++i) caps[i].kind = i == 0 ? CapKind::inlet : CapKind::outlet;
  return caps;
}

}  // namespace vessel::prep
