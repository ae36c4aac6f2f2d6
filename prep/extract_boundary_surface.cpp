#include "prep/extract_boundary_surface.h"

#include <algorithm>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <unordered_map>
#include <vector>

#include "common/error.h"

namespace vessel::prep {
namespace {

// The outward faces of a positively oriented tet (v0, v1, v2, v3), the face opposite local
// node k first: for k = 0 the face (1, 2, 3) has normal (v2-v1)×(v3-v1), which points away from
// v0 because (v0, v1, v2, v3) is positive (an odd permutation of it, (1, 2, 3, 0), is negative).
constexpr int kOutwardFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};

struct FaceRef {
  std::array<int32_t, 3> sorted;  // node indices, ascending: the key
  int32_t tet;
  int32_t local;  // local index of the node opposite the face
};

std::string face_name(const std::array<int32_t, 3>& f) {
  return "face (" + std::to_string(f[0]) + ", " + std::to_string(f[1]) + ", " +
         std::to_string(f[2]) + ")";
}

double signed_volume6(const Vector3d& a, const Vector3d& b, const Vector3d& c, const Vector3d& d) {
  return (b - a).dot((c - a).cross(d - a));
}

}  // namespace

BoundarySurface extract_boundary_surface(const TetMesh& mesh, const std::string& file) {
  const Eigen::Index node_count = mesh.nodes.rows();
  const Eigen::Index tet_count = mesh.tets.rows();
  if (tet_count == 0) throw InputError(file, "tet mesh", "has no tets");

  for (Eigen::Index t = 0; t < tet_count; ++t) {
    for (int k = 0; k < 4; ++k) {
      const int32_t n = mesh.tets(t, k);
      if (n < 0 || n >= node_count)
        throw InputError(file, "tet " + std::to_string(t),
                         "names node " + std::to_string(n) + " but the mesh has " +
                             std::to_string(node_count) + " nodes");
    }
    const Vector3d p0 = mesh.nodes.row(mesh.tets(t, 0)), p1 = mesh.nodes.row(mesh.tets(t, 1)),
                   p2 = mesh.nodes.row(mesh.tets(t, 2)), p3 = mesh.nodes.row(mesh.tets(t, 3));
    if (signed_volume6(p0, p1, p2, p3) < 0.0)
      throw InputError(file, "tet " + std::to_string(t),
                       "is negatively oriented (the tets must have positive volume)");
  }

  // Pair up equal faces by sorting: deterministic, and no hashing of triples.
  std::vector<FaceRef> faces;
  faces.reserve(size_t(tet_count) * 4);
  for (Eigen::Index t = 0; t < tet_count; ++t)
    for (int k = 0; k < 4; ++k) {
      FaceRef f{};
      for (int j = 0; j < 3; ++j) f.sorted[size_t(j)] = mesh.tets(t, kOutwardFace[k][j]);
      std::sort(f.sorted.begin(), f.sorted.end());
      f.tet = int32_t(t);
      f.local = k;
      faces.push_back(f);
    }
  std::sort(faces.begin(), faces.end(), [](const FaceRef& a, const FaceRef& b) {
    if (a.sorted != b.sorted) return a.sorted < b.sorted;
    return std::tie(a.tet, a.local) < std::tie(b.tet, b.local);
  });

  std::vector<std::pair<int32_t, int32_t>> boundary;  // (tet, local) of each boundary face
  for (size_t i = 0; i < faces.size();) {
    size_t j = i + 1;
    while (j < faces.size() && faces[j].sorted == faces[i].sorted) ++j;
    const size_t users = j - i;
    if (users == 1) {
      boundary.emplace_back(faces[i].tet, faces[i].local);
    } else if (users == 2) {
      // Each tet's opposite node must be on its own side of the face: the second tet's
      // opposite node lies outside the first tet's face, else the two tets overlap.
      const FaceRef& a = faces[i];
      const FaceRef& b = faces[i + 1];
      const auto& fa = kOutwardFace[a.local];
      const Vector3d q0 = mesh.nodes.row(mesh.tets(a.tet, fa[0]));
      const Vector3d q1 = mesh.nodes.row(mesh.tets(a.tet, fa[1]));
      const Vector3d q2 = mesh.nodes.row(mesh.tets(a.tet, fa[2]));
      const Vector3d opposite_b = mesh.nodes.row(mesh.tets(b.tet, b.local));
      if (signed_volume6(q0, q1, q2, opposite_b) < 0.0)
        throw InputError(file, "tets " + std::to_string(a.tet) + " and " + std::to_string(b.tet),
                         "overlap: they share " + face_name(a.sorted) +
                             " and lie on the same side of it (the mesh folds over itself)");
    } else {
      throw InputError(file, face_name(faces[i].sorted),
                       "is shared by " + std::to_string(users) + " tets (" +
                           std::to_string(faces[i].tet) + ", " + std::to_string(faces[i + 1].tet) +
                           ", " + std::to_string(faces[i + 2].tet) +
                           (users > 3 ? ", ..." : "") + "); a face can join at most two");
    }
    i = j;
  }
  std::sort(boundary.begin(), boundary.end());

  BoundarySurface out;
  std::vector<int32_t> vertex_of_node(size_t(node_count), -1);
  std::vector<int32_t> node_of_vertex;
  out.surface.triangles.resize(Eigen::Index(boundary.size()), 3);
  out.face_tet.resize(Eigen::Index(boundary.size()));
  for (size_t f = 0; f < boundary.size(); ++f) {
    const auto [t, k] = boundary[f];
    out.face_tet(Eigen::Index(f)) = t;
    for (int j = 0; j < 3; ++j) {
      const int32_t node = mesh.tets(t, kOutwardFace[k][j]);
      int32_t& v = vertex_of_node[size_t(node)];
      if (v < 0) {
        v = int32_t(node_of_vertex.size());
        node_of_vertex.push_back(node);
      }
      out.surface.triangles(Eigen::Index(f), j) = v;
    }
  }
  const Eigen::Index nvert = Eigen::Index(node_of_vertex.size());
  out.surface.vertices.resize(nvert, 3);
  out.surface_node.resize(nvert);
  for (Eigen::Index v = 0; v < nvert; ++v) {
    out.surface_node(v) = node_of_vertex[size_t(v)];
    out.surface.vertices.row(v) = mesh.nodes.row(node_of_vertex[size_t(v)]);
  }

  // Closed manifold: every directed boundary edge a->b has exactly one twin b->a, and at each
  // vertex the link edges (a->b for each triangle (v, a, b)) form one cycle.
  const Eigen::Index ntri = out.surface.triangles.rows();
  std::unordered_map<uint64_t, int32_t> directed;  // (a << 32 | b) -> triangle
  directed.reserve(size_t(ntri) * 3);
  auto key = [](int32_t a, int32_t b) { return (uint64_t(uint32_t(a)) << 32) | uint32_t(b); };
  auto vertex_name = [&](int32_t v) {
    return "boundary node " + std::to_string(out.surface_node(v));
  };
  for (Eigen::Index f = 0; f < ntri; ++f)
    for (int j = 0; j < 3; ++j) {
      const int32_t a = out.surface.triangles(f, j), b = out.surface.triangles(f, (j + 1) % 3);
      if (!directed.emplace(key(a, b), int32_t(f)).second)
        throw InputError(file, "boundary edge (" + std::to_string(out.surface_node(a)) + ", " +
                                   std::to_string(out.surface_node(b)) + ")",
                         "is used by more than two boundary triangles: the boundary is not manifold");
    }
  for (Eigen::Index f = 0; f < ntri; ++f)
    for (int j = 0; j < 3; ++j) {
      const int32_t a = out.surface.triangles(f, j), b = out.surface.triangles(f, (j + 1) % 3);
      if (!directed.count(key(b, a)))
        throw InputError(file, "boundary edge (" + std::to_string(out.surface_node(a)) + ", " +
                                   std::to_string(out.surface_node(b)) + ")",
                         "has one boundary triangle: the boundary is not closed");
    }
  // Link cycles: next[v] maps a -> b around v; one cycle must visit all of v's triangles.
  std::vector<std::vector<std::pair<int32_t, int32_t>>> link(static_cast<size_t>(nvert));
  for (Eigen::Index f = 0; f < ntri; ++f)
    for (int j = 0; j < 3; ++j)
      link[size_t(out.surface.triangles(f, j))].emplace_back(
          out.surface.triangles(f, (j + 1) % 3), out.surface.triangles(f, (j + 2) % 3));
  std::unordered_map<int32_t, int32_t> next;
  for (int32_t v = 0; v < int32_t(nvert); ++v) {
    const auto& edges = link[size_t(v)];
    next.clear();
    for (const auto& [a, b] : edges) next[a] = b;
    size_t steps = 0;
    int32_t cur = edges.front().first;
    do {
      cur = next.at(cur);  // every link edge's end starts another, since edges are twinned
      ++steps;
    } while (cur != edges.front().first && steps <= edges.size());
    if (steps != edges.size())
      throw InputError(file, vertex_name(v),
                       "joins " + std::to_string(edges.size()) +
                           " boundary triangles that form more than one fan: parts of the volume "
                           "touch at this node (non-manifold boundary)");
  }
  return out;
}

SimulationMesh make_simulation_mesh(const TetMesh& mesh, const std::string& file) {
  const BoundarySurface boundary = extract_boundary_surface(mesh, file);
  const Eigen::Index node_count = mesh.nodes.rows();
  const Eigen::Index nvert = boundary.surface.vertices.rows();

  std::vector<int32_t> new_index(size_t(node_count), -1);
  for (Eigen::Index v = 0; v < nvert; ++v) new_index[size_t(boundary.surface_node(v))] = int32_t(v);
  std::vector<char> used(size_t(node_count), 0);
  for (Eigen::Index t = 0; t < mesh.tets.rows(); ++t)
    for (int k = 0; k < 4; ++k) used[size_t(mesh.tets(t, k))] = 1;
  int32_t next = int32_t(nvert);
  int64_t dropped = 0;
  for (Eigen::Index n = 0; n < node_count; ++n) {
    if (new_index[size_t(n)] >= 0) continue;
    if (used[size_t(n)])
      new_index[size_t(n)] = next++;
    else
      ++dropped;
  }

  SimulationMesh out;
  out.dropped_nodes = dropped;
  out.surface.vertices = boundary.surface.vertices;
  out.surface.triangles = boundary.surface.triangles;
  out.tet_mesh.nodes.resize(next, 3);
  for (Eigen::Index n = 0; n < node_count; ++n)
    if (new_index[size_t(n)] >= 0) out.tet_mesh.nodes.row(new_index[size_t(n)]) = mesh.nodes.row(n);
  out.tet_mesh.tets.resize(mesh.tets.rows(), 4);
  for (Eigen::Index t = 0; t < mesh.tets.rows(); ++t)
    for (int k = 0; k < 4; ++k) out.tet_mesh.tets(t, k) = new_index[size_t(mesh.tets(t, k))];
  out.tet_mesh.surface_node = VectorXi::LinSpaced(nvert, 0, int32_t(nvert) - 1);
  if (nvert == 0) out.tet_mesh.surface_node.resize(0);
  return out;
}

}  // namespace vessel::prep
