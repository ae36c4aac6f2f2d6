#include "prep/analyze_mesh.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <map>

#include "prep/mesh_topology.h"

namespace vessel::prep {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;

Kernel::Point_3 point(const MatrixX3d& V, int32_t v) { return {V(v, 0), V(v, 1), V(v, 2)}; }

}  // namespace

std::vector<std::string> MeshReport::summary() const {
  std::vector<std::string> lines;
  auto count = [](int64_t n, const char* what) { return std::to_string(n) + " " + what; };
  if (triangles == 0) lines.push_back("no triangles");
  if (unreferenced_vertices) lines.push_back(count(unreferenced_vertices, "unreferenced vertices"));
  if (!degenerate_triangles.empty()) lines.push_back(count(degenerate_triangles.size(), "degenerate triangles"));
  if (!duplicate_triangles.empty()) lines.push_back(count(duplicate_triangles.size(), "duplicated triangles"));
  if (!non_manifold_edges.empty()) lines.push_back(count(non_manifold_edges.size(), "non-manifold edges"));
  if (!non_manifold_vertices.empty()) lines.push_back(count(non_manifold_vertices.size(), "non-manifold vertices"));
  if (!boundary_loops.empty())
    lines.push_back(count(boundary_loops.size(), "boundary loops") + " (" + count(boundary_edges, "boundary edges") + ")");
  if (components.size() > 1) lines.push_back(count(components.size(), "connected components"));
  if (!consistently_oriented) lines.push_back(count(inconsistent_edges, "edges with inconsistent orientation"));
  if (consistently_oriented && triangles > 0 && signed_volume < 0)
    lines.push_back("inward orientation (signed volume " + std::to_string(signed_volume) + " mm^3)");
  return lines;
}

MeshReport analyze_mesh(const SurfaceMesh& mesh) {
  using namespace topology;
  const MatrixX3d& V = mesh.vertices;
  const MatrixX3i& F = mesh.triangles;
  const Eigen::Index nv = V.rows(), nf = F.rows();
  MeshReport r;
  r.vertices = nv;
  r.triangles = nf;

  // Unreferenced vertices.
  std::vector<char> used(static_cast<size_t>(nv), 0);
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) used[F(f, k)] = 1;
  r.unreferenced_vertices = std::count(used.begin(), used.end(), 0);

  // Degenerate and duplicated triangles.
  std::vector<std::array<int32_t, 4>> sorted_triangles;  // (sorted vertex ids, triangle) (nf)
  sorted_triangles.reserve(static_cast<size_t>(nf));
  for (Eigen::Index f = 0; f < nf; ++f) {
    if (has_repeated_index(F, f) ||
        CGAL::collinear(point(V, F(f, 0)), point(V, F(f, 1)), point(V, F(f, 2))))
      r.degenerate_triangles.push_back(static_cast<int32_t>(f));
    std::array<int32_t, 3> s{F(f, 0), F(f, 1), F(f, 2)};
    std::sort(s.begin(), s.end());
    sorted_triangles.push_back({s[0], s[1], s[2], static_cast<int32_t>(f)});
  }
  std::sort(sorted_triangles.begin(), sorted_triangles.end());
  for (size_t i = 1; i < sorted_triangles.size(); ++i)
    if (std::equal(sorted_triangles[i].begin(), sorted_triangles[i].begin() + 3, sorted_triangles[i - 1].begin()))
      r.duplicate_triangles.push_back(sorted_triangles[i][3]);
  std::sort(r.duplicate_triangles.begin(), r.duplicate_triangles.end());

  // Edges: boundary, manifold (orientation), non-manifold. Fans around vertices are the
  // classes of corners (triangle, vertex) joined through the edges they share.
  const std::vector<EdgeUse> uses = sorted_edge_uses(F);
  UnionFind corners(static_cast<size_t>(nf) * 3);
  auto corner_of = [&F](int32_t f, int32_t v) -> int64_t {
    for (int k = 0; k < 3; ++k)
      if (F(f, k) == v) return int64_t(3) * f + k;
    return -1;
  };
  // boundary edges as the triangle runs them: from -> to
  std::vector<std::array<int32_t, 2>> boundary;
  for_each_edge(uses, [&](size_t first, size_t last) {
    const EdgeUse& e = uses[first];
    const size_t n = last - first;
    if (n == 1) {
      ++r.boundary_edges;
      boundary.push_back(e.forward ? std::array<int32_t, 2>{e.a, e.b} : std::array<int32_t, 2>{e.b, e.a});
    } else if (n == 2) {
      if (uses[first].forward == uses[first + 1].forward) ++r.inconsistent_edges;
    } else {
      r.non_manifold_edges.push_back({e.a, e.b});
    }
    for (size_t i = first + 1; i < last; ++i) {
      corners.unite(corner_of(uses[first].triangle, e.a), corner_of(uses[i].triangle, e.a));
      corners.unite(corner_of(uses[first].triangle, e.b), corner_of(uses[i].triangle, e.b));
    }
  });
  r.consistently_oriented = r.inconsistent_edges == 0;

  {
    // fan roots of each vertex: (vertex, root) pairs, sorted and deduplicated
    std::vector<std::pair<int32_t, int64_t>> fans;
    fans.reserve(static_cast<size_t>(nf) * 3);
    for (Eigen::Index f = 0; f < nf; ++f) {
      if (has_repeated_index(F, f)) continue;
      for (int k = 0; k < 3; ++k) fans.emplace_back(F(f, k), corners.find(3 * f + k));
    }
    std::sort(fans.begin(), fans.end());
    fans.erase(std::unique(fans.begin(), fans.end()), fans.end());
    for (size_t i = 1; i < fans.size(); ++i)
      if (fans[i].first == fans[i - 1].first &&
          (r.non_manifold_vertices.empty() || r.non_manifold_vertices.back() != fans[i].first))
        r.non_manifold_vertices.push_back(fans[i].first);
  }

  // Boundary loops: follow from -> to; at a vertex with several outgoing boundary edges take
  // the first unused one (the loops are then still a partition of the boundary edges).
  {
    std::vector<std::array<int32_t, 2>> by_from = boundary;
    std::sort(by_from.begin(), by_from.end());
    std::vector<char> taken(by_from.size(), 0);
    auto next_edge = [&](int32_t from) -> int64_t {
      auto it = std::lower_bound(by_from.begin(), by_from.end(), std::array<int32_t, 2>{from, INT32_MIN});
      for (; it != by_from.end() && (*it)[0] == from; ++it)
        if (!taken[it - by_from.begin()]) return it - by_from.begin();
      return -1;
    };
    for (size_t start = 0; start < by_from.size(); ++start) {
      if (taken[start]) continue;
      std::vector<int32_t> loop;
      int64_t e = static_cast<int64_t>(start);
      while (e >= 0) {
        taken[e] = 1;
        loop.push_back(by_from[e][0]);
        if (by_from[e][1] == by_from[start][0]) break;
        e = next_edge(by_from[e][1]);
      }
      r.boundary_loops.push_back(std::move(loop));
    }
  }

  // Components through shared vertices.
  {
    UnionFind vertices(static_cast<size_t>(nv));
    for (Eigen::Index f = 0; f < nf; ++f) {
      vertices.unite(F(f, 0), F(f, 1));
      vertices.unite(F(f, 0), F(f, 2));
    }
    std::map<int64_t, int32_t> root_index;  // union-find root -> provisional component
    std::vector<MeshComponent> provisional;
    VectorXi provisional_of_triangle(nf);
    for (Eigen::Index f = 0; f < nf; ++f) {
      const int64_t root = vertices.find(F(f, 0));
      auto [it, inserted] = root_index.emplace(root, static_cast<int32_t>(provisional.size()));
      if (inserted) {
        provisional.emplace_back();
        provisional.back().first_triangle = static_cast<int32_t>(f);
      }
      ++provisional[it->second].triangles;
      provisional_of_triangle[f] = it->second;
    }
    for (Eigen::Index v = 0; v < nv; ++v) {
      if (!used[v]) continue;
      MeshComponent& c = provisional[root_index.at(vertices.find(v))];
      ++c.vertices;
      c.centroid += V.row(v).transpose();
    }
    for (MeshComponent& c : provisional) c.centroid /= static_cast<double>(std::max<int64_t>(c.vertices, 1));
    std::vector<int32_t> order(provisional.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) {
      return provisional[x].triangles > provisional[y].triangles;
    });
    std::vector<int32_t> final_index(provisional.size());
    for (size_t i = 0; i < order.size(); ++i) {
      final_index[order[i]] = static_cast<int32_t>(i);
      r.components.push_back(provisional[order[i]]);
    }
    r.triangle_component.resize(nf);
    for (Eigen::Index f = 0; f < nf; ++f) r.triangle_component[f] = final_index[provisional_of_triangle[f]];
  }

  // Signed volume (about the bounding-box centre, for precision) and area.
  if (nv > 0) {
    const Vector3d origin = 0.5 * (V.colwise().minCoeff() + V.colwise().maxCoeff()).transpose();
    auto at = [&](int32_t v) -> Vector3d { return V.row(v).transpose() - origin; };
    double six_volume = 0.0;
    for (Eigen::Index f = 0; f < nf; ++f) {
      const Vector3d a = at(F(f, 0)), b = at(F(f, 1)), c = at(F(f, 2));
      r.area += 0.5 * (b - a).cross(c - a).norm();
      if (!has_repeated_index(F, f)) six_volume += a.dot(b.cross(c));
    }
    for (const std::vector<int32_t>& loop : r.boundary_loops) {
      Vector3d centre = Vector3d::Zero();
      for (int32_t v : loop) centre += at(v);
      centre /= static_cast<double>(loop.size());
      for (size_t i = 0; i < loop.size(); ++i) {
        const Vector3d a = at(loop[i]), b = at(loop[(i + 1) % loop.size()]);
        six_volume += b.dot(a.cross(centre));  // cap triangle (b, a, centre)
      }
    }
    r.signed_volume = six_volume / 6.0;
  }

  r.is_closed = nf > 0 && r.boundary_edges == 0 && r.non_manifold_edges.empty();
  const bool repeated = std::any_of(r.degenerate_triangles.begin(), r.degenerate_triangles.end(),
                                    [&F](int32_t f) { return has_repeated_index(F, f); });
  r.is_manifold = !repeated && r.non_manifold_edges.empty() && r.non_manifold_vertices.empty();
  return r;
}

}  // namespace vessel::prep
