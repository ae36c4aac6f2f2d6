// Test helpers: topology and geometry of a triangle mesh, computed from scratch here (not with
// the generators' own code) so that the tests check the generators independently.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <map>
#include <numeric>
#include <set>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "common/types.h"

namespace vessel::test {

struct MeshProperties {
  int vertices_used = 0;          // vertices named by some triangle
  int edges = 0;                  // undirected
  int boundary_edges = 0;         // in exactly one triangle
  int nonmanifold_edges = 0;      // in three or more triangles
  int misoriented_edges = 0;      // two triangles traversing the edge the same way
  int boundary_loops = 0;         // closed chains of boundary edges
  int nonmanifold_vertices = 0;   // vertices whose triangles do not form one fan
  int components = 0;             // connected by shared vertices
  int euler = 0;                  // V - E + F
  double signed_volume = 0.0;     // mm^3, positive if outward
  double min_angle_deg = 180.0;
  double min_area = 1e300;        // mm^2
  double mean_edge = 0.0;         // mm
};

inline Vector3d row(const MatrixX3d& m, int32_t i) { return m.row(i).transpose(); }

inline MeshProperties analyze(const SurfaceMesh& mesh) {
  MeshProperties p;
  const int64_t nv = mesh.vertices.rows();
  const int64_t nf = mesh.triangles.rows();
  std::map<std::pair<int32_t, int32_t>, int> directed;
  std::vector<char> used(size_t(nv), 0);
  double edge_sum = 0.0;
  int64_t edge_count = 0;
  for (int64_t t = 0; t < nf; ++t) {
    for (int k = 0; k < 3; ++k) {
      const int32_t a = mesh.triangles(t, k), b = mesh.triangles(t, (k + 1) % 3);
      directed[{a, b}] += 1;
      used[size_t(a)] = 1;
      edge_sum += (row(mesh.vertices, a) - row(mesh.vertices, b)).norm();
      ++edge_count;
    }
    const Vector3d a = row(mesh.vertices, mesh.triangles(t, 0));
    const Vector3d b = row(mesh.vertices, mesh.triangles(t, 1));
    const Vector3d c = row(mesh.vertices, mesh.triangles(t, 2));
    p.signed_volume += a.dot(b.cross(c)) / 6.0;
    p.min_area = std::min(p.min_area, 0.5 * (b - a).cross(c - a).norm());
    const std::array<Vector3d, 3> q = {a, b, c};
    for (int k = 0; k < 3; ++k) {
      const Vector3d u = q[size_t((k + 1) % 3)] - q[size_t(k)], v = q[size_t((k + 2) % 3)] - q[size_t(k)];
      const double angle = std::atan2(u.cross(v).norm(), u.dot(v)) * 180.0 / 3.14159265358979323846;
      p.min_angle_deg = std::min(p.min_angle_deg, angle);
    }
  }
  p.mean_edge = edge_count ? edge_sum / double(edge_count) : 0.0;
  p.vertices_used = int(std::count(used.begin(), used.end(), 1));

  std::map<std::pair<int32_t, int32_t>, std::pair<int, int>> undirected;  // (forward, backward)
  for (const auto& [e, n] : directed) {
    if (e.first < e.second) undirected[e].first += n; else undirected[{e.second, e.first}].second += n;
  }
  std::map<int32_t, std::vector<int32_t>> boundary_next;
  for (const auto& [e, fb] : undirected) {
    const int total = fb.first + fb.second;
    ++p.edges;
    if (total == 1) {
      ++p.boundary_edges;
      if (fb.first == 1) boundary_next[e.first].push_back(e.second); else boundary_next[e.second].push_back(e.first);
    } else if (total > 2) {
      ++p.nonmanifold_edges;
    } else if (fb.first != 1 || fb.second != 1) {
      ++p.misoriented_edges;
    }
  }
  p.euler = p.vertices_used - p.edges + int(nf);

  // Boundary loops: follow next pointers (a vertex with two outgoing boundary edges is a pinch,
  // counted as non-manifold below).
  std::set<int32_t> visited;
  for (const auto& [start, nexts] : boundary_next) {
    if (visited.count(start)) continue;
    int32_t v = start;
    bool closed = false;
    for (size_t steps = 0; steps <= boundary_next.size(); ++steps) {
      visited.insert(v);
      const auto it = boundary_next.find(v);
      if (it == boundary_next.end()) break;
      v = it->second.front();
      if (v == start) { closed = true; break; }
      if (visited.count(v)) break;
    }
    if (closed) ++p.boundary_loops;
  }

  // Vertex fans: the link edges (a -> b for each triangle (v, a, b)) must chain into one cycle
  // (interior vertex) or one path (boundary vertex).
  std::vector<std::vector<std::pair<int32_t, int32_t>>> link(static_cast<size_t>(nv));
  for (int64_t t = 0; t < nf; ++t) {
    for (int k = 0; k < 3; ++k) {
      link[size_t(mesh.triangles(t, k))].emplace_back(mesh.triangles(t, (k + 1) % 3), mesh.triangles(t, (k + 2) % 3));
    }
  }
  for (int64_t v = 0; v < nv; ++v) {
    const auto& l = link[size_t(v)];
    if (l.empty()) continue;
    std::map<int32_t, int32_t> next;
    std::map<int32_t, int> in_degree;
    bool bad = false;
    for (const auto& [a, b] : l) {
      if (next.count(a)) bad = true;
      next[a] = b;
      in_degree[b] += 1;
      if (in_degree[b] > 1) bad = true;
    }
    if (bad) { ++p.nonmanifold_vertices; continue; }
    // Start at a link vertex with no incoming edge (boundary) or anywhere (interior).
    int32_t start = l.front().first;
    for (const auto& [a, b] : l) if (!in_degree.count(a)) { start = a; break; }
    size_t steps = 0;
    int32_t w = start;
    while (next.count(w) && steps <= l.size()) {
      w = next[w];
      ++steps;
      if (w == start) break;
    }
    if (steps != l.size()) ++p.nonmanifold_vertices;
  }

  // Components by union-find over vertices.
  std::vector<int32_t> parent(static_cast<size_t>(nv));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int32_t x) {
    while (parent[size_t(x)] != x) x = parent[size_t(x)] = parent[size_t(parent[size_t(x)])];
    return x;
  };
  for (int64_t t = 0; t < nf; ++t) {
    const int32_t r0 = find(mesh.triangles(t, 0));
    parent[size_t(find(mesh.triangles(t, 1)))] = r0;
    parent[size_t(find(mesh.triangles(t, 2)))] = r0;
  }
  std::set<int32_t> roots;
  for (int64_t v = 0; v < nv; ++v) if (used[size_t(v)]) roots.insert(find(int32_t(v)));
  p.components = int(roots.size());
  return p;
}

// Do two triangles intersect (touching counts)? Separating-axis test over the two normals, the
// nine edge-edge cross products and, for the coplanar case, the in-plane edge normals.
inline bool triangles_intersect(const std::array<Vector3d, 3>& a, const std::array<Vector3d, 3>& b) {
  std::vector<Vector3d> axes;
  const Vector3d na = (a[1] - a[0]).cross(a[2] - a[0]), nb = (b[1] - b[0]).cross(b[2] - b[0]);
  axes.push_back(na);
  axes.push_back(nb);
  for (int i = 0; i < 3; ++i) {
    const Vector3d ea = a[size_t((i + 1) % 3)] - a[size_t(i)], eb = b[size_t((i + 1) % 3)] - b[size_t(i)];
    for (int j = 0; j < 3; ++j) axes.push_back(ea.cross(b[size_t((j + 1) % 3)] - b[size_t(j)]));
    axes.push_back(na.cross(ea));
    axes.push_back(nb.cross(eb));
  }
  for (const Vector3d& axis : axes) {
    const double length = axis.norm();
    if (length < 1e-14) continue;
    const Vector3d u = axis / length;
    double amin = 1e300, amax = -1e300, bmin = 1e300, bmax = -1e300;
    for (int k = 0; k < 3; ++k) {
      amin = std::min(amin, a[size_t(k)].dot(u));
      amax = std::max(amax, a[size_t(k)].dot(u));
      bmin = std::min(bmin, b[size_t(k)].dot(u));
      bmax = std::max(bmax, b[size_t(k)].dot(u));
    }
    if (amax < bmin - 1e-12 || bmax < amin - 1e-12) return false;
  }
  return true;
}

// Pairs of triangles sharing no vertex that intersect, found through a uniform grid of their
// bounding boxes. Returns the number of such pairs.
inline int count_self_intersections(const SurfaceMesh& mesh, double cell) {
  const int64_t nf = mesh.triangles.rows();
  std::unordered_map<int64_t, std::vector<int32_t>> grid;
  auto key = [](int64_t i, int64_t j, int64_t k) { return (i + (1 << 20)) + ((j + (1 << 20)) << 21) + ((k + (1 << 20)) << 42); };
  std::vector<std::array<Vector3d, 3>> tri(static_cast<size_t>(nf));
  for (int64_t t = 0; t < nf; ++t) {
    for (int k = 0; k < 3; ++k) tri[size_t(t)][size_t(k)] = row(mesh.vertices, mesh.triangles(t, k));
    Vector3d lo = tri[size_t(t)][0].cwiseMin(tri[size_t(t)][1]).cwiseMin(tri[size_t(t)][2]);
    Vector3d hi = tri[size_t(t)][0].cwiseMax(tri[size_t(t)][1]).cwiseMax(tri[size_t(t)][2]);
    for (int64_t i = int64_t(std::floor(lo.x() / cell)); i <= int64_t(std::floor(hi.x() / cell)); ++i)
      for (int64_t j = int64_t(std::floor(lo.y() / cell)); j <= int64_t(std::floor(hi.y() / cell)); ++j)
        for (int64_t k = int64_t(std::floor(lo.z() / cell)); k <= int64_t(std::floor(hi.z() / cell)); ++k)
          grid[key(i, j, k)].push_back(int32_t(t));
  }
  std::set<std::pair<int32_t, int32_t>> hits;
  for (const auto& [k, list] : grid) {
    for (size_t x = 0; x < list.size(); ++x) {
      for (size_t y = x + 1; y < list.size(); ++y) {
        const int32_t s = std::min(list[x], list[y]), t = std::max(list[x], list[y]);
        bool shares = false;
        for (int i = 0; i < 3; ++i) for (int j = 0; j < 3; ++j) shares = shares || mesh.triangles(s, i) == mesh.triangles(t, j);
        if (shares) continue;
        if (triangles_intersect(tri[size_t(s)], tri[size_t(t)])) hits.insert({s, t});
      }
    }
  }
  return int(hits.size());
}

// Triangles sharing an edge whose normals are nearly opposite: a fold, which the vertex-disjoint
// test above cannot see.
inline int count_folds(const SurfaceMesh& mesh) {
  std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> edge_tris;
  for (int64_t t = 0; t < mesh.triangles.rows(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int32_t a = mesh.triangles(t, k), b = mesh.triangles(t, (k + 1) % 3);
      edge_tris[{std::min(a, b), std::max(a, b)}].push_back(int32_t(t));
    }
  }
  auto normal = [&](int32_t t) {
    const Vector3d a = row(mesh.vertices, mesh.triangles(t, 0));
    return Vector3d((row(mesh.vertices, mesh.triangles(t, 1)) - a).cross(row(mesh.vertices, mesh.triangles(t, 2)) - a).normalized());
  };
  int folds = 0;
  for (const auto& [e, ts] : edge_tris) {
    if (ts.size() == 2 && normal(ts[0]).dot(normal(ts[1])) < -0.5) ++folds;
  }
  return folds;
}

}  // namespace vessel::test
