#include "prep/find_self_intersections.h"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <iterator>
#include <stdexcept>
#include <string>

namespace vessel::prep {

std::vector<std::pair<int32_t, int32_t>> find_self_intersections(const SurfaceMesh& mesh) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using Mesh = CGAL::Surface_mesh<Kernel::Point_3>;
  using face_descriptor = Mesh::Face_index;

  Mesh sm;
  sm.reserve(static_cast<Mesh::size_type>(mesh.vertices.rows()),
             static_cast<Mesh::size_type>(mesh.triangles.rows() * 3 / 2 + 3),
             static_cast<Mesh::size_type>(mesh.triangles.rows()));
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    sm.add_vertex(Kernel::Point_3(mesh.vertices(v, 0), mesh.vertices(v, 1), mesh.vertices(v, 2)));
  // Surface_mesh numbers faces in the order they are added, so face f is triangle f.
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f) {
    const auto& t = mesh.triangles;
    if (t(f, 0) == t(f, 1) || t(f, 1) == t(f, 2) || t(f, 2) == t(f, 0))
      throw std::invalid_argument("find_self_intersections: triangle " + std::to_string(f) +
                                  " has a repeated vertex");
    const face_descriptor face = sm.add_face(Mesh::Vertex_index(t(f, 0)), Mesh::Vertex_index(t(f, 1)),
                                             Mesh::Vertex_index(t(f, 2)));
    if (face == Mesh::null_face() || static_cast<Eigen::Index>(face.idx()) != f)
      throw std::invalid_argument("find_self_intersections: triangle " + std::to_string(f) +
                                  " makes the surface non-manifold or inconsistently oriented");
  }

  std::vector<std::pair<face_descriptor, face_descriptor>> pairs;
  CGAL::Polygon_mesh_processing::self_intersections(sm, std::back_inserter(pairs));

  std::vector<std::pair<int32_t, int32_t>> result;
  result.reserve(pairs.size());
  for (const auto& [f, g] : pairs) {
    const auto i = static_cast<int32_t>(f.idx()), j = static_cast<int32_t>(g.idx());
    result.emplace_back(std::min(i, j), std::max(i, j));
  }
  std::sort(result.begin(), result.end());
  result.erase(std::unique(result.begin(), result.end()), result.end());
  return result;
}

}  // namespace vessel::prep
