#include "prep/repair_mesh.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <deque>
#include <map>
#include <set>

#include "common/error.h"
#include "prep/find_self_intersections.h"
#include "prep/mesh_format.h"
#include "prep/mesh_topology.h"

namespace vessel::prep {
namespace {

using Triangle = std::array<int32_t, 3>;
using topology::EdgeUse;

std::string plural(int64_t n, const std::string& one, const std::string& many) {
  return std::to_string(n) + " " + (n == 1 ? one : many);
}

// The working surface: positions (#V by 3, mm) and a triangle list that the steps edit.
struct Work {
  MatrixX3d vertices;
  std::vector<Triangle> triangles;

  SurfaceMesh mesh() const {
    SurfaceMesh m;
    m.vertices = vertices;
    m.triangles.resize(static_cast<Eigen::Index>(triangles.size()), 3);
    for (size_t f = 0; f < triangles.size(); ++f)
      for (int k = 0; k < 3; ++k) m.triangles(static_cast<Eigen::Index>(f), k) = triangles[f][k];
    return m;
  }
  Vector3d at(int32_t v) const { return vertices.row(v).transpose(); }
  Vector3d centroid(int32_t f) const {
    return (at(triangles[f][0]) + at(triangles[f][1]) + at(triangles[f][2])) / 3.0;
  }
  void drop(const std::vector<char>& remove) {
    std::vector<Triangle> kept;
    kept.reserve(triangles.size());
    for (size_t f = 0; f < triangles.size(); ++f)
      if (!remove[f]) kept.push_back(triangles[f]);
    triangles.swap(kept);
  }
  MatrixX3i matrix() const { return mesh().triangles; }
};

// Removes vertices no triangle uses, keeping the order of the others.
SurfaceMesh compact(const Work& w, int64_t* removed) {
  std::vector<int32_t> remap(static_cast<size_t>(w.vertices.rows()), -1);
  for (const Triangle& t : w.triangles)
    for (int32_t v : t) remap[v] = 0;
  int32_t n = 0;
  for (int32_t& r : remap)
    if (r == 0) r = n++;
  SurfaceMesh m;
  m.vertices.resize(n, 3);
  for (Eigen::Index v = 0; v < w.vertices.rows(); ++v)
    if (remap[v] >= 0) m.vertices.row(remap[v]) = w.vertices.row(v);
  m.triangles.resize(static_cast<Eigen::Index>(w.triangles.size()), 3);
  for (size_t f = 0; f < w.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) m.triangles(static_cast<Eigen::Index>(f), k) = remap[w.triangles[f][k]];
  if (removed) *removed = w.vertices.rows() - n;
  return m;
}

void validate(const SurfaceMesh& mesh, const std::string& file) {
  const Eigen::Index nv = mesh.vertices.rows();
  for (Eigen::Index v = 0; v < nv; ++v)
    if (!mesh.vertices.row(v).allFinite())
      throw InputError(file, "vertex " + std::to_string(v),
                       "non-finite coordinate " + format_point(mesh.vertices.row(v).transpose()));
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.triangles(f, k) < 0 || mesh.triangles(f, k) >= nv)
        throw InputError(file, "triangle " + std::to_string(f),
                         "names vertex " + std::to_string(mesh.triangles(f, k)) + " but the mesh has " +
                             std::to_string(nv) + " vertices");
  if (mesh.triangles.rows() == 0) throw InputError(file, "", "the mesh has no triangles");
}

// Degenerate triangles. One with a repeated index is simply dropped. One with three distinct
// but collinear corners leaves a crack when dropped: its middle corner c lies on its long
// edge {a, b}, whose other triangle (x, y, d) is split at c into (x, c, d) and (c, y, d),
// which closes the crack exactly (the usual fix for a "cap" triangle).
void remove_degenerate(Work& w, const std::vector<int32_t>& degenerate, std::vector<std::string>& warnings) {
  std::vector<char> remove(w.triangles.size(), 0);
  int64_t repeated = 0, flat = 0, split = 0;
  for (int32_t f : degenerate) {
    const Triangle t = w.triangles[f];
    remove[f] = 1;
    if (t[0] == t[1] || t[1] == t[2] || t[2] == t[0]) { ++repeated; continue; }
    ++flat;
    // the long edge is opposite the middle corner
    int middle = 0;
    double longest = -1;
    for (int k = 0; k < 3; ++k) {
      const double length = (w.at(t[(k + 1) % 3]) - w.at(t[(k + 2) % 3])).squaredNorm();
      if (length > longest) { longest = length; middle = k; }
    }
    const int32_t c = t[middle], a = t[(middle + 1) % 3], b = t[(middle + 2) % 3];
    int32_t neighbour = -1, count = 0;
    for (size_t g = 0; g < w.triangles.size(); ++g) {
      if (remove[g] || static_cast<int32_t>(g) == f) continue;
      const Triangle& u = w.triangles[g];
      const bool has_a = std::find(u.begin(), u.end(), a) != u.end();
      const bool has_b = std::find(u.begin(), u.end(), b) != u.end();
      if (has_a && has_b) { neighbour = static_cast<int32_t>(g); ++count; }
    }
    if (count != 1) continue;  // open edge: nothing to close; several: refused later as non-manifold
    Triangle u = w.triangles[neighbour];
    // rotate u so that it reads (x, y, d) with {x, y} = {a, b}
    while (u[2] == a || u[2] == b) std::rotate(u.begin(), u.begin() + 1, u.end());
    w.triangles[neighbour] = {u[0], c, u[2]};
    w.triangles.push_back({c, u[1], u[2]});
    remove.push_back(0);
    ++split;
  }
  w.drop(remove);
  std::string line = "removed " + plural(repeated + flat, "degenerate triangle", "degenerate triangles") + " (" +
                     std::to_string(repeated) + " with a repeated vertex, " + std::to_string(flat) + " of zero area";
  if (split > 0) line += "; split " + plural(split, "neighbouring triangle", "neighbouring triangles") + " to close the gap";
  warnings.push_back(line + ")");
}

// Patches: triangles connected through manifold edges (exactly two uses). Returns the patch of
// each triangle and, per patch, whether it has a boundary edge and touches a non-manifold edge.
struct Patches {
  std::vector<int64_t> of_triangle;
  std::map<int64_t, int64_t> size;
  std::set<int64_t> open, touches_non_manifold;
};

Patches find_patches(const std::vector<EdgeUse>& uses, size_t ntriangle) {
  topology::UnionFind uf(ntriangle);
  topology::for_each_edge(uses, [&](size_t first, size_t last) {
    if (last - first == 2) uf.unite(uses[first].triangle, uses[first + 1].triangle);
  });
  Patches p;
  p.of_triangle.resize(ntriangle);
  for (size_t f = 0; f < ntriangle; ++f) {
    p.of_triangle[f] = uf.find(static_cast<int64_t>(f));
    ++p.size[p.of_triangle[f]];
  }
  topology::for_each_edge(uses, [&](size_t first, size_t last) {
    for (size_t i = first; i < last; ++i) {
      if (last - first == 1) p.open.insert(p.of_triangle[uses[i].triangle]);
      if (last - first > 2) p.touches_non_manifold.insert(p.of_triangle[uses[i].triangle]);
    }
  });
  return p;
}

// A fin is an open patch that hangs off a non-manifold edge and is not the largest patch: a
// flap of triangles left by the segmentation. Removing it makes the edge manifold again.
void remove_fins(Work& w, std::vector<std::string>& warnings) {
  const MatrixX3i F = w.matrix();
  const std::vector<EdgeUse> uses = topology::sorted_edge_uses(F);
  const Patches p = find_patches(uses, w.triangles.size());
  int64_t largest = -1, largest_size = 0;
  for (const auto& [patch, size] : p.size)
    if (size > largest_size) { largest = patch; largest_size = size; }
  std::vector<char> remove(w.triangles.size(), 0);
  int64_t removed = 0, fins = 0;
  Vector3d first_at = Vector3d::Zero();
  for (int64_t patch : p.touches_non_manifold) {
    if (patch == largest || !p.open.count(patch)) continue;
    ++fins;
    for (size_t f = 0; f < w.triangles.size(); ++f)
      if (p.of_triangle[f] == patch) {
        if (removed++ == 0) first_at = w.centroid(static_cast<int32_t>(f));
        remove[f] = 1;
      }
  }
  if (fins == 0) return;
  w.drop(remove);
  warnings.push_back("removed " + plural(fins, "fin", "fins") + " (" + plural(removed, "triangle", "triangles") +
                     " hanging off non-manifold edges), the first at " + format_point(first_at) + " mm");
}

// Gives each fan of a non-manifold vertex but the first its own copy of the vertex.
void split_vertices(Work& w, const std::vector<int32_t>& vertices, std::vector<std::string>& warnings) {
  const MatrixX3i F = w.matrix();
  const std::vector<EdgeUse> uses = topology::sorted_edge_uses(F);
  topology::UnionFind corners(w.triangles.size() * 3);
  auto corner_of = [&w](int32_t f, int32_t v) -> int64_t {
    for (int k = 0; k < 3; ++k)
      if (w.triangles[f][k] == v) return int64_t(3) * f + k;
    return -1;
  };
  topology::for_each_edge(uses, [&](size_t first, size_t last) {
    for (size_t i = first + 1; i < last; ++i)
      for (int32_t v : {uses[first].a, uses[first].b})
        corners.unite(corner_of(uses[first].triangle, v), corner_of(uses[i].triangle, v));
  });
  const std::set<int32_t> targets(vertices.begin(), vertices.end());
  std::map<std::pair<int32_t, int64_t>, int32_t> copy_of_fan;  // (vertex, fan root) -> vertex id
  std::map<int32_t, int64_t> first_fan;
  int64_t copies = 0;
  std::vector<Vector3d> added;
  const int32_t nv = static_cast<int32_t>(w.vertices.rows());
  for (size_t f = 0; f < w.triangles.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int32_t v = w.triangles[f][k];
      if (!targets.count(v)) continue;
      const int64_t fan = corners.find(static_cast<int64_t>(3 * f + k));
      auto [it, inserted] = first_fan.emplace(v, fan);
      if (it->second == fan) continue;
      auto [copy, fresh] = copy_of_fan.emplace(std::make_pair(v, fan), nv + static_cast<int32_t>(added.size()));
      if (fresh) {
        added.push_back(w.at(v));
        ++copies;
      }
      w.triangles[f][k] = copy->second;
    }
  w.vertices.conservativeResize(nv + static_cast<Eigen::Index>(added.size()), 3);
  for (size_t i = 0; i < added.size(); ++i) w.vertices.row(nv + static_cast<Eigen::Index>(i)) = added[i].transpose();
  warnings.push_back("split " + plural(static_cast<int64_t>(vertices.size()), "non-manifold vertex", "non-manifold vertices") +
                     " into one copy per fan of triangles (" + plural(copies, "vertex", "vertices") + " added), the first at " +
                     format_point(w.at(vertices.front())) + " mm");
}

// Makes the orientation consistent inside each edge-connected patch by a breadth-first walk
// from its lowest-numbered triangle. Returns the number of triangles reversed; throws if a
// patch is not orientable.
int64_t orient_consistently(Work& w, const std::string& file) {
  const size_t nf = w.triangles.size();
  const MatrixX3i F = w.matrix();
  const std::vector<EdgeUse> uses = topology::sorted_edge_uses(F);
  // neighbours across manifold edges, with whether the two run the edge the same way
  struct Link { int32_t other; bool same; int32_t a, b; };
  std::vector<std::vector<Link>> links(nf);
  topology::for_each_edge(uses, [&](size_t first, size_t last) {
    if (last - first != 2) return;
    const EdgeUse &x = uses[first], &y = uses[first + 1];
    const bool same = x.forward == y.forward;
    links[x.triangle].push_back({y.triangle, same, x.a, x.b});
    links[y.triangle].push_back({x.triangle, same, x.a, x.b});
  });
  std::vector<int8_t> flip(nf, -1);  // -1 unvisited, 0 keep, 1 reverse
  int64_t reversed = 0;
  for (size_t seed = 0; seed < nf; ++seed) {
    if (flip[seed] >= 0) continue;
    flip[seed] = 0;
    std::deque<int32_t> queue{static_cast<int32_t>(seed)};
    while (!queue.empty()) {
      const int32_t f = queue.front();
      queue.pop_front();
      for (const Link& l : links[f]) {
        // consistent after flipping iff (same XOR flip[f] XOR flip[other]) is false
        const int8_t wanted = static_cast<int8_t>(flip[f] ^ (l.same ? 1 : 0));
        if (flip[l.other] < 0) {
          flip[l.other] = wanted;
          queue.push_back(l.other);
        } else if (flip[l.other] != wanted) {
          throw InputError(file, "edge between vertices " + std::to_string(l.a) + " and " + std::to_string(l.b),
                           "the surface is not orientable (a Moebius-like twist) near " +
                               format_point(0.5 * (w.at(l.a) + w.at(l.b))) + " mm");
        }
      }
    }
  }
  for (size_t f = 0; f < nf; ++f)
    if (flip[f] == 1) {
      std::swap(w.triangles[f][1], w.triangles[f][2]);
      ++reversed;
    }
  return reversed;
}

}  // namespace

RepairResult repair_mesh(const SurfaceMesh& input, const RepairPolicy& policy, const std::string& file) {
  validate(input, file);
  RepairResult result;
  std::vector<std::string>& warnings = result.warnings;

  Work w;
  int64_t unreferenced = 0;
  {
    Work raw;
    raw.vertices = input.vertices;
    for (Eigen::Index f = 0; f < input.triangles.rows(); ++f)
      raw.triangles.push_back({input.triangles(f, 0), input.triangles(f, 1), input.triangles(f, 2)});
    const SurfaceMesh compacted = compact(raw, &unreferenced);
    w.vertices = compacted.vertices;
    w.triangles = raw.triangles;
    for (size_t f = 0; f < w.triangles.size(); ++f)
      for (int k = 0; k < 3; ++k) w.triangles[f][k] = compacted.triangles(static_cast<Eigen::Index>(f), k);
  }
  if (unreferenced > 0) warnings.push_back("removed " + plural(unreferenced, "unreferenced vertex", "unreferenced vertices"));

  // Degenerate triangles.
  MeshReport r = analyze_mesh(w.mesh());
  if (!r.degenerate_triangles.empty()) {
    const int32_t f = r.degenerate_triangles.front();
    if (!policy.remove_degenerate)
      throw InputError(file, "triangle " + std::to_string(f),
                       "degenerate (zero area or a repeated vertex) at " + format_point(w.centroid(f)) + " mm (" +
                           plural(static_cast<int64_t>(r.degenerate_triangles.size()), "such triangle", "such triangles") +
                           "; repair policy: remove_degenerate)");
    remove_degenerate(w, r.degenerate_triangles, warnings);
    r = analyze_mesh(w.mesh());
    if (!r.degenerate_triangles.empty()) {  // made by a split of collinear neighbours: drop them plainly
      std::vector<char> remove(w.triangles.size(), 0);
      for (int32_t g : r.degenerate_triangles) remove[g] = 1;
      w.drop(remove);
      warnings.push_back("removed " + plural(static_cast<int64_t>(r.degenerate_triangles.size()), "more degenerate triangle",
                                             "more degenerate triangles") + " left by the split");
      r = analyze_mesh(w.mesh());
    }
  }

  // Duplicated triangles.
  if (!r.duplicate_triangles.empty()) {
    const int32_t f = r.duplicate_triangles.front();
    if (!policy.remove_duplicate_faces)
      throw InputError(file, "triangle " + std::to_string(f),
                       "duplicates an earlier triangle at " + format_point(w.centroid(f)) + " mm (" +
                           plural(static_cast<int64_t>(r.duplicate_triangles.size()), "duplicated triangle", "duplicated triangles") +
                           "; repair policy: remove_duplicate_faces)");
    std::vector<char> remove(w.triangles.size(), 0);
    for (int32_t g : r.duplicate_triangles) remove[g] = 1;
    w.drop(remove);
    warnings.push_back("removed " + plural(static_cast<int64_t>(r.duplicate_triangles.size()), "duplicated triangle",
                                           "duplicated triangles") + " (kept the first copy of each)");
    r = analyze_mesh(w.mesh());
  }

  // Fins, then non-manifold edges.
  if (!r.non_manifold_edges.empty() && policy.remove_fins) {
    remove_fins(w, warnings);
    r = analyze_mesh(w.mesh());
  }
  if (!r.non_manifold_edges.empty()) {
    const auto [a, b] = r.non_manifold_edges.front();
    int64_t sharing = 0;
    for (const Triangle& t : w.triangles)
      sharing += (std::find(t.begin(), t.end(), a) != t.end()) && (std::find(t.begin(), t.end(), b) != t.end());
    throw InputError(file, "", "non-manifold edge between vertices " + std::to_string(a) + " and " + std::to_string(b) +
                                   " at " + format_point(0.5 * (w.at(a) + w.at(b))) + " mm: " +
                                   std::to_string(sharing) + " triangles share it (" +
                                   plural(static_cast<int64_t>(r.non_manifold_edges.size()), "such edge", "such edges") + ")");
  }
  if (!r.non_manifold_vertices.empty()) {
    if (!policy.split_non_manifold_vertices) {
      const int32_t v = r.non_manifold_vertices.front();
      throw InputError(file, "", "non-manifold vertex " + std::to_string(v) + " at " + format_point(w.at(v)) +
                                     " mm: separate fans of triangles meet there (" +
                                     plural(static_cast<int64_t>(r.non_manifold_vertices.size()), "such vertex", "such vertices") +
                                     "; repair policy: split_non_manifold_vertices)");
    }
    split_vertices(w, r.non_manifold_vertices, warnings);
    r = analyze_mesh(w.mesh());
  }

  // Components.
  if (r.components.size() > 1) {
    if (policy.keep_largest_component) {
      const MeshComponent& kept = r.components.front();
      std::string line = "kept the largest of " + std::to_string(r.components.size()) + " components (" +
                         plural(kept.vertices, "vertex", "vertices") + ", " + plural(kept.triangles, "triangle", "triangles") +
                         "); dropped ";
      const size_t listed = std::min<size_t>(r.components.size(), 6);
      for (size_t c = 1; c < listed; ++c)
        line += std::string(c > 1 ? "; " : "") + "a component of " + plural(r.components[c].vertices, "vertex", "vertices") +
                " at " + format_point(r.components[c].centroid) + " mm";
      if (r.components.size() > listed) line += "; and " + std::to_string(r.components.size() - listed) + " more";
      warnings.push_back(line);
      std::vector<char> remove(w.triangles.size(), 0);
      for (size_t f = 0; f < w.triangles.size(); ++f) remove[f] = r.triangle_component[static_cast<Eigen::Index>(f)] != 0;
      w.drop(remove);
      int64_t dropped_vertices = 0;
      const SurfaceMesh m = compact(w, &dropped_vertices);
      w.vertices = m.vertices;
      for (size_t f = 0; f < w.triangles.size(); ++f)
        for (int k = 0; k < 3; ++k) w.triangles[f][k] = m.triangles(static_cast<Eigen::Index>(f), k);
    } else {
      warnings.push_back("kept all " + std::to_string(r.components.size()) + " components (repair policy: keep_largest_component is off)");
    }
    r = analyze_mesh(w.mesh());
  }

  // Orientation: consistent, then outward per component.
  if (!r.consistently_oriented) {
    if (!policy.fix_orientation) {
      throw InputError(file, "", "inconsistent orientation: " +
                                     plural(r.inconsistent_edges, "edge is", "edges are") +
                                     " run in the same direction by both of its triangles (repair policy: fix_orientation)");
    }
    const int64_t reversed = orient_consistently(w, file);
    warnings.push_back("reversed " + plural(reversed, "triangle", "triangles") + " to make the orientation consistent");
    r = analyze_mesh(w.mesh());
  }
  {
    // signed volume of each component, open ends closed by fans (see analyze_mesh)
    std::vector<int64_t> reverse_component;
    if (r.components.size() == 1) {
      if (r.signed_volume < 0) reverse_component.push_back(0);
    } else {
      for (size_t c = 0; c < r.components.size(); ++c) {
        Work part;
        part.vertices = w.vertices;
        for (size_t f = 0; f < w.triangles.size(); ++f)
          if (r.triangle_component[static_cast<Eigen::Index>(f)] == static_cast<int32_t>(c)) part.triangles.push_back(w.triangles[f]);
        if (analyze_mesh(compact(part, nullptr)).signed_volume < 0) reverse_component.push_back(static_cast<int64_t>(c));
      }
    }
    if (!reverse_component.empty()) {
      if (!policy.fix_orientation)
        throw InputError(file, "", "the surface is oriented inward (signed volume " + format_number(r.signed_volume) +
                                       " mm^3; repair policy: fix_orientation)");
      int64_t reversed = 0;
      for (size_t f = 0; f < w.triangles.size(); ++f)
        if (std::find(reverse_component.begin(), reverse_component.end(),
                      r.triangle_component[static_cast<Eigen::Index>(f)]) != reverse_component.end()) {
          std::swap(w.triangles[f][1], w.triangles[f][2]);
          ++reversed;
        }
      const double before = r.signed_volume;
      r = analyze_mesh(w.mesh());
      warnings.push_back("reversed all " + plural(reversed, "triangle", "triangles") +
                         (reverse_component.size() == r.components.size() ? std::string()
                                                                          : " of " + plural(static_cast<int64_t>(reverse_component.size()), "component", "components")) +
                         ": the surface was oriented inward (signed volume " + format_number(before) + " mm^3, now " +
                         format_number(r.signed_volume) + " mm^3)");
    }
  }

  // Vertices used only by removed triangles go too (the warnings above counted the triangles).
  result.mesh = compact(w, nullptr);
  if (result.mesh.vertices.rows() != w.vertices.rows()) r = analyze_mesh(result.mesh);

  // Self-intersections.
  if (policy.check_self_intersections) {
    result.self_intersections = find_self_intersections(result.mesh);
    if (!result.self_intersections.empty()) {
      const auto [f, g] = result.self_intersections.front();
      Work out;
      out.vertices = result.mesh.vertices;
      out.triangles = {{result.mesh.triangles(f, 0), result.mesh.triangles(f, 1), result.mesh.triangles(f, 2)},
                       {result.mesh.triangles(g, 0), result.mesh.triangles(g, 1), result.mesh.triangles(g, 2)}};
      const Vector3d where = 0.5 * (out.centroid(0) + out.centroid(1));
      const std::string what = "triangles " + std::to_string(f) + " and " + std::to_string(g) + " intersect near " +
                               format_point(where) + " mm (" +
                               plural(static_cast<int64_t>(result.self_intersections.size()), "intersecting pair", "intersecting pairs") + ")";
      if (policy.refuse_self_intersections)
        throw InputError(file, "", "the surface intersects itself: " + what + "; repair policy: refuse_self_intersections");
      warnings.push_back("kept self-intersections: " + what);
    }
  }
  result.report = r;
  return result;
}

}  // namespace vessel::prep
