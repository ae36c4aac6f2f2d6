#include "prep/tetrahedralize_keeping_surface.h"

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Delaunay_triangulation_3.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Triangulation_vertex_base_with_info_3.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <vector>

#include "common/error.h"

namespace vessel::prep {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;
using Inside = CGAL::Side_of_triangle_mesh<Mesh, Kernel>;
using Tree = Inside::AABB_tree;
using VertexBase = CGAL::Triangulation_vertex_base_with_info_3<int32_t, Kernel>;
using Tds = CGAL::Triangulation_data_structure_3<VertexBase>;
using Delaunay = CGAL::Delaunay_triangulation_3<Kernel, Tds>;

std::array<int32_t, 3> sorted_face(int32_t a, int32_t b, int32_t c) {
  std::array<int32_t, 3> f = {a, b, c};
  std::sort(f.begin(), f.end());
  return f;
}

}  // namespace

TetMesh tetrahedralize_keeping_surface(const SurfaceMesh& surface, const KeepSurfaceOptions& options,
                                       const std::string& source_name, KeepSurfaceStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  const int32_t nsurf = int32_t(surface.vertices.rows());
  if (nsurf < 4 || surface.triangles.rows() < 4) throw InputError(source_name, "surface", "too small to tetrahedralize");
  if (!(options.interior_spacing_mm > 0) || !std::isfinite(options.interior_spacing_mm))
    throw InputError(source_name, "--tet-size", "the interior spacing must be a positive number of mm");

  Mesh mesh;
  for (int32_t v = 0; v < nsurf; ++v)
    mesh.add_vertex(Point(surface.vertices(v, 0), surface.vertices(v, 1), surface.vertices(v, 2)));
  for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f) {
    const auto face = mesh.add_face(Mesh::Vertex_index(Mesh::size_type(surface.triangles(f, 0))),
                                    Mesh::Vertex_index(Mesh::size_type(surface.triangles(f, 1))),
                                    Mesh::Vertex_index(Mesh::size_type(surface.triangles(f, 2))));
    if (face == Mesh::null_face())
      throw InputError(source_name, "surface", "triangle " + std::to_string(f) + " makes the surface non-manifold");
  }
  Tree tree(faces(mesh).first, faces(mesh).second, mesh);
  tree.accelerate_distance_queries();
  const Inside inside(tree);

  // Interior points: a body-centred cubic lattice, kept clear of the surface so that no interior
  // point sits in a surface triangle's Delaunay ball.
  const double h = options.interior_spacing_mm;
  const Eigen::RowVector3d lo = surface.vertices.colwise().minCoeff(), hi = surface.vertices.colwise().maxCoeff();
  const Eigen::RowVector3d cells = ((hi - lo) / h).array().ceil();
  if (cells.prod() > 2e8)
    throw InputError(source_name, "--tet-size", "an interior spacing of " + std::to_string(h) +
                                                    " mm would need over 4e8 lattice points: use a larger one");
  const double clearance2 = std::pow(options.surface_clearance * h, 2);
  std::vector<std::pair<Point, int32_t>> points;
  points.reserve(size_t(nsurf));
  for (int32_t v = 0; v < nsurf; ++v) points.push_back({mesh.point(Mesh::Vertex_index(Mesh::size_type(v))), v});
  int32_t next = nsurf;
  for (int offset = 0; offset < 2; ++offset)
    for (int k = 0; k <= int(cells(2)); ++k)
      for (int j = 0; j <= int(cells(1)); ++j)
        for (int i = 0; i <= int(cells(0)); ++i) {
          const double s = offset * 0.5;
          const Point p(lo(0) + (i + s) * h, lo(1) + (j + s) * h, lo(2) + (k + s) * h);
          if (inside(p) != CGAL::ON_BOUNDED_SIDE) continue;
          if (tree.squared_distance(p) < clearance2) continue;
          points.push_back({p, next++});
        }

  const Delaunay dt(points.begin(), points.end());
  // Keep the tets inside the surface; flat boundary tets (coplanar cap points) have their centroid
  // on the surface and fall out here.
  std::vector<std::array<int32_t, 4>> kept;
  int64_t slivers = 0, outside_cells = 0;
  for (auto c = dt.finite_cells_begin(); c != dt.finite_cells_end(); ++c) {
    const Point centroid = CGAL::centroid(c->vertex(0)->point(), c->vertex(1)->point(), c->vertex(2)->point(),
                                          c->vertex(3)->point());
    if (inside(centroid) != CGAL::ON_BOUNDED_SIDE) {
      ++outside_cells;
      continue;
    }
    std::array<int32_t, 4> t = {c->vertex(0)->info(), c->vertex(1)->info(), c->vertex(2)->info(), c->vertex(3)->info()};
    const Eigen::Vector3d p0(c->vertex(0)->point().x(), c->vertex(0)->point().y(), c->vertex(0)->point().z());
    auto at = [&](int m) -> Eigen::Vector3d {
      const Point& q = c->vertex(m)->point();
      return Eigen::Vector3d(q.x(), q.y(), q.z()) - p0;
    };
    const double six_volume = at(1).dot(at(2).cross(at(3)));
    double longest = 0;
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) {
        const Point& pa = c->vertex(a)->point();
        const Point& pb = c->vertex(b)->point();
        longest = std::max(longest, std::sqrt(CGAL::squared_distance(pa, pb)));
      }
    if (std::abs(six_volume) < options.min_shape_ratio * longest * longest * longest) {
      ++slivers;
      continue;
    }
    if (six_volume < 0) std::swap(t[2], t[3]);
    kept.push_back(t);
  }

  // The boundary of the kept tets must be exactly the input surface.
  std::map<std::array<int32_t, 3>, int> face_uses;
  static constexpr int kFaces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  for (const auto& t : kept)
    for (const auto& f : kFaces) ++face_uses[sorted_face(t[f[0]], t[f[1]], t[f[2]])];
  std::set<std::array<int32_t, 3>> boundary;
  for (const auto& [f, uses] : face_uses)
    if (uses == 1) boundary.insert(f);
  int64_t missing = 0;
  std::set<std::array<int32_t, 3>> input;
  for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f) {
    const auto key = sorted_face(surface.triangles(f, 0), surface.triangles(f, 1), surface.triangles(f, 2));
    input.insert(key);
    if (!boundary.count(key)) ++missing;
  }
  int64_t extra = 0;
  for (const auto& f : boundary)
    if (!input.count(f)) ++extra;
  if (missing > 0 || extra > 0)
    throw InputError(source_name, "--keep-surface",
                     std::to_string(missing) + " of " + std::to_string(surface.triangles.rows()) +
                         " surface triangles are not boundary faces of the Delaunay tetrahedralization (and " +
                         std::to_string(extra) +
                         " other faces are; " + std::to_string(kept.size()) + " tets kept of " + std::to_string(dt.number_of_finite_cells()) + ", " + std::to_string(outside_cells) + " outside, " + std::to_string(slivers) + " slivers, " + std::to_string(next) + " points): the surface is not Delaunay-conforming; prep it without --keep-surface "
                         "(Mesh_3 re-samples the boundary) or with a larger --tet-size");

  // Compact the interior nodes that some tet uses; surface vertices keep their indices.
  std::vector<int32_t> remap(size_t(next), -1);
  for (int32_t v = 0; v < nsurf; ++v) remap[size_t(v)] = v;
  int32_t count = nsurf;
  for (const auto& t : kept)
    for (int32_t v : t)
      if (remap[size_t(v)] < 0) remap[size_t(v)] = count++;
  TetMesh out;
  out.nodes.resize(count, 3);
  for (const auto& [p, id] : points)
    if (remap[size_t(id)] >= 0) out.nodes.row(remap[size_t(id)]) << p.x(), p.y(), p.z();
  out.tets.resize(Eigen::Index(kept.size()), 4);
  for (size_t i = 0; i < kept.size(); ++i)
    for (int k = 0; k < 4; ++k) out.tets(Eigen::Index(i), k) = remap[size_t(kept[i][size_t(k)])];
  if (stats) {
    stats->interior_points = count - nsurf;
    stats->dropped_slivers = slivers;
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return out;
}

}  // namespace vessel::prep
