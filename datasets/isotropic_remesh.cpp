#include "datasets/isotropic_remesh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <map>
#include <stdexcept>
#include <tuple>
#include <utility>

namespace vessel::datasets::detail {

Vector3d project_to_circle(const BoundaryCircle& circle, const Vector3d& x) {
  Vector3d d = x - circle.centre;
  d -= d.dot(circle.normal) * circle.normal;
  const double norm = d.norm();
  if (norm < 1e-12) return x;
  return circle.centre + circle.radius * d / norm;
}

Vector3d project_to_surface(const ImplicitFunction& f, const Vector3d& x0, Vector3d* normal) {
  // Newton steps along the gradient; the gradient (6 evaluations) is refreshed every third step
  // only, since for a distance-like f it hardly turns over the short way to the surface.
  Vector3d x = x0;
  const double h = 1e-5;
  Vector3d g = Vector3d::Zero();
  auto gradient = [&](const Vector3d& p) {
    Vector3d d;
    for (int a = 0; a < 3; ++a) {
      Vector3d e = Vector3d::Zero();
      e[a] = h;
      d[a] = (f(p + e) - f(p - e)) / (2.0 * h);
    }
    return d;
  };
  for (int iteration = 0; iteration < 9; ++iteration) {
    const double v = f(x);
    if (iteration % 3 == 0) g = gradient(x);
    if (std::abs(v) < 1e-11) break;
    const double g2 = g.squaredNorm();
    if (g2 < 1e-12) break;
    x -= v * g / g2;
  }
  if (normal) *normal = g.normalized();
  return x;
}

namespace {

using Triangle = std::array<int32_t, 3>;

class Remesher {
 public:
  Remesher(MeshBuilder& mesh, std::vector<int32_t>& vertex_circle,
           const std::vector<BoundaryCircle>& circles, const ImplicitFunction& f,
           double target_edge)
      : x_(mesh.vertices), tri_(mesh.triangles), circle_(vertex_circle), circles_(circles),
        f_(f), target_(target_edge) {
    if (circle_.size() != x_.size()) throw std::logic_error("isotropic_remesh: vertex_circle size");
    tri_alive_.assign(tri_.size(), 1);
    vertex_alive_.assign(x_.size(), 1);
    vertex_tris_.assign(x_.size(), {});
    for (size_t t = 0; t < tri_.size(); ++t) {
      for (int32_t v : tri_[t]) vertex_tris_[size_t(v)].push_back(int32_t(t));
    }
  }

  void run(int iterations) {
    const double high = 4.0 / 3.0 * target_, low = 4.0 / 5.0 * target_;
    for (int iteration = 0; iteration < iterations; ++iteration) {
      split_long_edges(high);
      collapse_short_edges(low, high);
      flip_for_valence();
      relax(0.5);
    }
    // A last pass that only removes what is clearly too short, then relaxes.
    collapse_short_edges(0.5 * target_, high);
    relax(0.5);
    compact();
  }

 private:
  std::vector<Vector3d>& x_;
  std::vector<Triangle>& tri_;
  std::vector<int32_t>& circle_;
  const std::vector<BoundaryCircle>& circles_;
  const ImplicitFunction& f_;
  const double target_;
  std::vector<char> tri_alive_, vertex_alive_;
  std::vector<std::vector<int32_t>> vertex_tris_;  // alive triangles at each vertex (nvert)

  static bool has(const Triangle& t, int32_t v) { return t[0] == v || t[1] == v || t[2] == v; }
  static int32_t third(const Triangle& t, int32_t a, int32_t b) {
    for (int32_t v : t) if (v != a && v != b) return v;
    return -1;
  }

  // Triangles containing edge (a, b): up to 2 on a manifold.
  int edge_triangles(int32_t a, int32_t b, std::array<int32_t, 2>& out) const {
    int n = 0;
    for (int32_t t : vertex_tris_[size_t(a)]) {
      if (has(tri_[size_t(t)], b)) {
        if (n < 2) out[size_t(n)] = t;
        ++n;
      }
    }
    return n;
  }

  std::vector<int32_t> neighbours(int32_t v) const {
    std::vector<int32_t> n;
    for (int32_t t : vertex_tris_[size_t(v)]) for (int32_t w : tri_[size_t(t)]) if (w != v) n.push_back(w);
    std::sort(n.begin(), n.end());
    n.erase(std::unique(n.begin(), n.end()), n.end());
    return n;
  }

  bool is_boundary(int32_t v) const { return circle_[size_t(v)] >= 0; }

  // Neighbour count: one per incident triangle, plus one for the second boundary edge.
  int valence(int32_t v) const { return int(vertex_tris_[size_t(v)].size()) + (is_boundary(v) ? 1 : 0); }

  Vector3d normal_of(const Triangle& t) const {
    return (x_[size_t(t[1])] - x_[size_t(t[0])]).cross(x_[size_t(t[2])] - x_[size_t(t[0])]);
  }

  // Outward normal of the implicit surface near p (central differences), unit.
  Vector3d surface_normal(const Vector3d& p) const {
    const double h = 1e-4 * target_;
    Vector3d g;
    for (int a = 0; a < 3; ++a) {
      Vector3d e = Vector3d::Zero();
      e[a] = h;
      g[a] = f_(p + e) - f_(p - e);
    }
    return g.normalized();
  }

  // Is the triangle with corners q a decent triangle facing out of the surface? Judged against
  // the implicit surface's normal where the operation happens (`outward`, unit), not the old
  // triangle's, which for a marching-tetrahedra sliver may point anywhere. Triangles are about
  // an edge long, so the surface turns by far less than the 60 degrees allowed across them.
  bool acceptable(const std::array<Vector3d, 3>& q, const Vector3d& outward) const {
    const Vector3d n = (q[1] - q[0]).cross(q[2] - q[0]);
    const double twice_area = n.norm();
    if (twice_area < 1e-4 * target_ * target_) return false;
    return n.dot(outward) > 0.5 * twice_area;  // within 60 degrees
  }

  // Is triangle t, with vertex `moved` (and `replaced`) at `p`, still acceptable?
  bool stays_valid(const Triangle& t, int32_t moved, const Vector3d& p, const Vector3d& outward,
                   int32_t replaced = -1) const {
    std::array<Vector3d, 3> q;
    for (int k = 0; k < 3; ++k) {
      const int32_t v = t[size_t(k)];
      q[size_t(k)] = (v == moved || v == replaced) ? p : x_[size_t(v)];
    }
    return acceptable(q, outward);
  }

  bool inside_half_spaces(const Vector3d& p) const {
    for (const BoundaryCircle& c : circles_) {
      if ((p - c.centre).dot(c.normal) > -1e-3 * target_) return false;
    }
    return true;
  }

  void remove_triangle(int32_t t) {
    tri_alive_[size_t(t)] = 0;
    for (int32_t v : tri_[size_t(t)]) {
      auto& list = vertex_tris_[size_t(v)];
      list.erase(std::remove(list.begin(), list.end(), t), list.end());
    }
  }

  int32_t add_triangle(const Triangle& t) {
    tri_.push_back(t);
    tri_alive_.push_back(1);
    const int32_t index = int32_t(tri_.size() - 1);
    for (int32_t v : t) vertex_tris_[size_t(v)].push_back(index);
    return index;
  }

  int32_t add_vertex(const Vector3d& p, int32_t circle) {
    x_.push_back(p);
    circle_.push_back(circle);
    vertex_alive_.push_back(1);
    vertex_tris_.emplace_back();
    return int32_t(x_.size() - 1);
  }

  // Every alive edge once, as (a, b) with a < b, in triangle order (deterministic). An interior
  // edge is traversed both ways, so it is taken where it runs upwards; a boundary edge running
  // downwards has no upward twin and is taken there.
  std::vector<std::pair<int32_t, int32_t>> edges() const {
    std::vector<std::pair<int32_t, int32_t>> e;
    e.reserve(tri_.size() * 3 / 2 + 16);
    std::array<int32_t, 2> et{};
    for (size_t t = 0; t < tri_.size(); ++t) {
      if (!tri_alive_[t]) continue;
      for (int k = 0; k < 3; ++k) {
        const int32_t a = tri_[t][size_t(k)], b = tri_[t][size_t((k + 1) % 3)];
        if (a < b) {
          e.emplace_back(a, b);
        } else if (is_boundary(a) && is_boundary(b) && edge_triangles(a, b, et) == 1) {
          e.emplace_back(b, a);
        }
      }
    }
    return e;
  }

  double length(int32_t a, int32_t b) const { return (x_[size_t(a)] - x_[size_t(b)]).norm(); }

  void split_long_edges(double high) {
    for (const auto& [a, b] : edges()) {
      if (length(a, b) <= high) continue;
      std::array<int32_t, 2> et{};
      const int n = edge_triangles(a, b, et);
      if (n < 1 || n > 2) continue;
      const Vector3d mid = 0.5 * (x_[size_t(a)] + x_[size_t(b)]);
      int32_t circle = -1;
      Vector3d p;
      if (n == 1) {  // a boundary edge: both ends on the same circle
        circle = circle_[size_t(a)];
        if (circle < 0 || circle != circle_[size_t(b)]) throw std::logic_error("isotropic_remesh: free boundary edge");
        p = project_to_circle(circles_[size_t(circle)], mid);
      } else {
        p = project_to_surface(f_, mid);
      }
      const int32_t m = add_vertex(p, circle);
      for (int q = 0; q < n; ++q) {
        const Triangle t = tri_[size_t(et[size_t(q)])];
        remove_triangle(et[size_t(q)]);
        // Keep the orientation: replace the edge's second vertex, then its first.
        int k = 0;
        while (!((t[size_t(k)] == a && t[size_t((k + 1) % 3)] == b) || (t[size_t(k)] == b && t[size_t((k + 1) % 3)] == a))) ++k;
        const int32_t first = t[size_t(k)], second = t[size_t((k + 1) % 3)], opposite = t[size_t((k + 2) % 3)];
        add_triangle({first, m, opposite});
        add_triangle({m, second, opposite});
      }
    }
  }

  void collapse_short_edges(double low, double high) {
    std::vector<std::tuple<double, int32_t, int32_t>> order;
    for (const auto& [a, b] : edges()) {
      const double l = length(a, b);
      if (l < low) order.emplace_back(l, a, b);
    }
    std::sort(order.begin(), order.end());
    for (const auto& [l0, a, b] : order) {
      if (!vertex_alive_[size_t(a)] || !vertex_alive_[size_t(b)]) continue;
      if (length(a, b) >= low) continue;
      try_collapse(a, b, high);
    }
  }

  bool try_collapse(int32_t a, int32_t b, double high) {
    std::array<int32_t, 2> et{};
    const int n = edge_triangles(a, b, et);
    if (n < 1 || n > 2) return false;
    const bool boundary_edge = n == 1;
    int32_t keep = a, gone = b;
    Vector3d p;
    if (is_boundary(a) && is_boundary(b)) {
      if (!boundary_edge || circle_[size_t(a)] != circle_[size_t(b)]) return false;  // would pinch
      p = project_to_circle(circles_[size_t(circle_[size_t(a)])], 0.5 * (x_[size_t(a)] + x_[size_t(b)]));
    } else if (is_boundary(a)) {
      p = x_[size_t(a)];
    } else if (is_boundary(b)) {
      keep = b;
      gone = a;
      p = x_[size_t(b)];
    } else {
      p = project_to_surface(f_, 0.5 * (x_[size_t(a)] + x_[size_t(b)]));
    }
    // Link condition: the common neighbours are exactly the edge's opposite vertices.
    const std::vector<int32_t> na = neighbours(a), nb = neighbours(b);
    std::vector<int32_t> common;
    std::set_intersection(na.begin(), na.end(), nb.begin(), nb.end(), std::back_inserter(common));
    if (int(common.size()) != n) return false;
    if (boundary_edge) {
      // A boundary loop must keep at least 4 vertices (and the collapsed edge's triangle must
      // not be the only one at the opposite vertex).
      if (valence(third(tri_[size_t(et[0])], a, b)) <= 2) return false;
    }
    // No new long edges, no flipped or squashed triangles, stay inside the cut planes.
    for (int32_t v : na) if (v != b && (p - x_[size_t(v)]).norm() > high) return false;
    for (int32_t v : nb) if (v != a && (p - x_[size_t(v)]).norm() > high) return false;
    if (!circles_.empty() && !is_boundary(keep) && !inside_half_spaces(p)) return false;
    const Vector3d outward = surface_normal(p);
    for (int32_t v : {a, b}) {
      for (int32_t t : vertex_tris_[size_t(v)]) {
        const Triangle& tr = tri_[size_t(t)];
        if (has(tr, a) && has(tr, b)) continue;
        if (!stays_valid(tr, a, p, outward, b)) return false;
      }
    }
    // Collapse gone -> keep.
    for (int q = 0; q < n; ++q) remove_triangle(et[size_t(q)]);
    const std::vector<int32_t> moved = vertex_tris_[size_t(gone)];
    for (int32_t t : moved) {
      for (int32_t& v : tri_[size_t(t)]) if (v == gone) v = keep;
      vertex_tris_[size_t(keep)].push_back(t);
    }
    vertex_tris_[size_t(gone)].clear();
    vertex_alive_[size_t(gone)] = 0;
    x_[size_t(keep)] = p;
    return true;
  }

  void flip_for_valence() {
    for (const auto& [a, b] : edges()) {
      std::array<int32_t, 2> et{};
      if (edge_triangles(a, b, et) != 2) continue;
      const Triangle t1 = tri_[size_t(et[0])], t2 = tri_[size_t(et[1])];
      const int32_t c = third(t1, a, b), d = third(t2, a, b);
      bool adjacent = false;
      for (int32_t t : vertex_tris_[size_t(c)]) adjacent = adjacent || has(tri_[size_t(t)], d);
      if (adjacent) continue;
      auto target = [&](int32_t v) { return is_boundary(v) ? 4 : 6; };
      const int va = valence(a), vb = valence(b), vc = valence(c), vd = valence(d);
      const int before = std::abs(va - target(a)) + std::abs(vb - target(b)) +
                         std::abs(vc - target(c)) + std::abs(vd - target(d));
      const int after = std::abs(va - 1 - target(a)) + std::abs(vb - 1 - target(b)) +
                        std::abs(vc + 1 - target(c)) + std::abs(vd + 1 - target(d));
      if (after >= before) continue;
      // Orient the new pair like the old: (first, d, c) and (d, second, c), where t1 runs
      // first -> second.
      int k = 0;
      while (!(t1[size_t(k)] != c && t1[size_t((k + 1) % 3)] != c)) ++k;
      const int32_t first = t1[size_t(k)], second = t1[size_t((k + 1) % 3)];
      const Triangle n1 = {first, d, c}, n2 = {d, second, c};
      if (!flip_is_sound(n1, n2)) continue;
      remove_triangle(et[0]);
      remove_triangle(et[1]);
      add_triangle(n1);
      add_triangle(n2);
    }
  }

  bool flip_is_sound(const Triangle& n1, const Triangle& n2) const {
    // n1 and n2 share the new diagonal (their vertices 2 and 0/1): judge at its midpoint.
    const Vector3d outward = surface_normal(0.5 * (x_[size_t(n1[1])] + x_[size_t(n1[2])]));
    for (const Triangle& t : {n1, n2}) {
      if (!acceptable({x_[size_t(t[0])], x_[size_t(t[1])], x_[size_t(t[2])]}, outward)) return false;
    }
    return normal_of(n1).normalized().dot(normal_of(n2).normalized()) > 0.5;
  }

  void relax(double step) {
    for (size_t vi = 0; vi < x_.size(); ++vi) {
      const int32_t v = int32_t(vi);
      if (!vertex_alive_[vi] || vertex_tris_[vi].empty()) continue;
      Vector3d p, outward;
      if (is_boundary(v)) {
        // Along the circle, towards the midpoint of the two boundary neighbours.
        std::vector<int32_t> along;
        for (int32_t w : neighbours(v)) {
          std::array<int32_t, 2> et{};
          if (edge_triangles(v, w, et) == 1) along.push_back(w);
        }
        if (along.size() != 2) continue;
        const Vector3d mid = 0.5 * (x_[size_t(along[0])] + x_[size_t(along[1])]);
        p = project_to_circle(circles_[size_t(circle_[vi])], x_[vi] + step * (mid - x_[vi]));
        outward = surface_normal(p);
      } else {
        const std::vector<int32_t> nbr = neighbours(v);
        Vector3d centroid = Vector3d::Zero();
        for (int32_t w : nbr) centroid += x_[size_t(w)];
        centroid /= double(nbr.size());
        // Tangent plane from the area-weighted triangle normals (the projection below puts the
        // vertex back on the surface exactly).
        Vector3d normal = Vector3d::Zero();
        for (int32_t t : vertex_tris_[vi]) normal += normal_of(tri_[size_t(t)]);
        if (normal.squaredNorm() == 0.0) continue;
        normal.normalize();
        Vector3d move = centroid - x_[vi];
        move -= move.dot(normal) * normal;
        p = project_to_surface(f_, x_[vi] + step * move, &outward);
        if (!circles_.empty() && !inside_half_spaces(p)) continue;
      }
      bool ok = true;
      for (int32_t t : vertex_tris_[vi]) ok = ok && stays_valid(tri_[size_t(t)], v, p, outward);
      if (ok) x_[vi] = p;
    }
  }

  void compact() {
    std::vector<int32_t> remap(x_.size(), -1);
    std::vector<Vector3d> x;
    std::vector<int32_t> circle;
    for (size_t v = 0; v < x_.size(); ++v) {
      if (!vertex_alive_[v] || vertex_tris_[v].empty()) continue;
      remap[v] = int32_t(x.size());
      x.push_back(x_[v]);
      circle.push_back(circle_[v]);
    }
    std::vector<Triangle> tris;
    for (size_t t = 0; t < tri_.size(); ++t) {
      if (!tri_alive_[t]) continue;
      tris.push_back({remap[size_t(tri_[t][0])], remap[size_t(tri_[t][1])], remap[size_t(tri_[t][2])]});
    }
    x_ = std::move(x);
    circle_ = std::move(circle);
    tri_ = std::move(tris);
  }
};

}  // namespace

void isotropic_remesh(MeshBuilder& mesh, std::vector<int32_t>& vertex_circle,
                      const std::vector<BoundaryCircle>& circles, const ImplicitFunction& f,
                      double target_edge, int iterations) {
  Remesher remesher(mesh, vertex_circle, circles, f, target_edge);
  remesher.run(iterations);
}

void clip_by_plane(MeshBuilder& mesh, std::vector<int32_t>& vertex_circle,
                   const BoundaryCircle& circle, int32_t circle_index, double separation) {
  auto side = [&](const Vector3d& p) { return (p - circle.centre).dot(circle.normal); };
  std::vector<double> d(mesh.vertices.size());
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    Vector3d& p = mesh.vertices[v];
    double s = side(p);
    if (std::abs(s) < separation && (p - circle.centre).norm() < 2.0 * circle.radius) {
      const double wanted = s >= 0.0 ? separation : -separation;
      p += (wanted - s) * circle.normal;
      s = wanted;
    }
    d[v] = s;
  }
  // One new vertex per cut edge, on the circle.
  std::map<std::pair<int32_t, int32_t>, int32_t> cut_vertex;
  auto cut = [&](int32_t a, int32_t b) {
    const auto key = std::make_pair(std::min(a, b), std::max(a, b));
    const auto it = cut_vertex.find(key);
    if (it != cut_vertex.end()) return it->second;
    const double t = d[size_t(a)] / (d[size_t(a)] - d[size_t(b)]);
    const Vector3d p = mesh.vertices[size_t(a)] + t * (mesh.vertices[size_t(b)] - mesh.vertices[size_t(a)]);
    const int32_t index = mesh.add_vertex(project_to_circle(circle, p));
    vertex_circle.push_back(circle_index);
    cut_vertex.emplace(key, index);
    return index;
  };
  std::vector<Triangle> kept;
  kept.reserve(mesh.triangles.size());
  for (const Triangle& t : mesh.triangles) {
    int inside = 0;
    for (int32_t v : t) inside += d[size_t(v)] < 0.0;
    if (inside == 3) {
      kept.push_back(t);
    } else if (inside == 1) {
      int k = 0;
      while (!(d[size_t(t[size_t(k)])] < 0.0)) ++k;
      const int32_t a = t[size_t(k)], b = t[size_t((k + 1) % 3)], c = t[size_t((k + 2) % 3)];
      kept.push_back({a, cut(a, b), cut(c, a)});
    } else if (inside == 2) {
      int k = 0;
      while (d[size_t(t[size_t(k)])] < 0.0) ++k;  // k is the outside vertex
      const int32_t c = t[size_t(k)], a = t[size_t((k + 1) % 3)], b = t[size_t((k + 2) % 3)];
      const int32_t pbc = cut(b, c), pca = cut(c, a);
      // Quad a, b, pbc, pca: split along the shorter diagonal.
      const auto& V = mesh.vertices;
      if ((V[size_t(a)] - V[size_t(pbc)]).squaredNorm() <= (V[size_t(b)] - V[size_t(pca)]).squaredNorm()) {
        kept.push_back({a, b, pbc});
        kept.push_back({a, pbc, pca});
      } else {
        kept.push_back({a, b, pca});
        kept.push_back({b, pbc, pca});
      }
    }
  }
  // Drop the vertices no kept triangle uses.
  std::vector<int32_t> remap(mesh.vertices.size(), -1);
  MeshBuilder out;
  std::vector<int32_t> out_circle;
  for (Triangle t : kept) {
    for (int32_t& v : t) {
      if (remap[size_t(v)] < 0) {
        remap[size_t(v)] = out.add_vertex(mesh.vertices[size_t(v)]);
        out_circle.push_back(vertex_circle[size_t(v)]);
      }
      v = remap[size_t(v)];
    }
    out.triangles.push_back(t);
  }
  mesh = std::move(out);
  vertex_circle = std::move(out_circle);
}

}  // namespace vessel::datasets::detail
