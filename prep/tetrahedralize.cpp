// CGAL Mesh_3 on the capped vessel surface. The only translation unit that includes Mesh_3
// (see tetrahedralize.h for why).

// Boost.Graph, inlined into CGAL's feature-polyline splitting, trips g++ 12's
// -Wmaybe-uninitialized inside <bits/new_allocator.h>. The warning is reported at the header's
// location, which is included before any push/pop region could cover it, hence file-wide.
// (clang, used for the sanitizer build, has no such warning and would warn about the pragma.)
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "prep/tetrahedralize.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_map>
#include <vector>

#include <boost/iterator/function_output_iterator.hpp>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/Polyhedral_mesh_domain_with_features_3.h>
#include <CGAL/Random.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/make_mesh_3.h>

#include "common/error.h"

namespace vessel::prep {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using CgalSurface = CGAL::Surface_mesh<Point>;
// One domain type whether or not sharp edges are protected: without detect_features() it has
// no features and Mesh_3 behaves as with Polyhedral_mesh_domain_3. One instantiation keeps the
// compile time of this file at one Mesh_3's worth.
using Domain = CGAL::Polyhedral_mesh_domain_with_features_3<Kernel, CgalSurface>;
// Sequential (the default concurrency tag): the parallel mesher is not deterministic.
using Triangulation = CGAL::Mesh_triangulation_3<Domain>::type;
using Complex = CGAL::Mesh_complex_3_in_triangulation_3<Triangulation, Domain::Corner_index,
                                                        Domain::Curve_index>;
using Criteria = CGAL::Mesh_criteria_3<Triangulation>;
namespace params = CGAL::parameters;

void check_options(const TetrahedralizeOptions& o, const std::string& file) {
  auto bad = [&](const std::string& what) { throw InputError(file, "tetrahedralize", what); };
  if (!(o.tet_size_mm > 0.0) || !std::isfinite(o.tet_size_mm))
    bad("tet size must be a positive number of mm (--tet-size), got " + std::to_string(o.tet_size_mm));
  if (!(o.facet_distance_fraction > 0.0) || !std::isfinite(o.facet_distance_fraction))
    bad("facet distance fraction must be positive");
  if (!(o.facet_angle_deg > 0.0 && o.facet_angle_deg <= 30.0))
    bad("facet angle must be in (0, 30] degrees (Mesh_3 may not terminate above 30)");
  if (!(o.cell_radius_edge_ratio >= 2.0) || !std::isfinite(o.cell_radius_edge_ratio))
    bad("cell radius-edge ratio must be at least 2 (Mesh_3 may not terminate below)");
  if (!(o.feature_angle_deg > 0.0 && o.feature_angle_deg < 180.0))
    bad("feature angle must be in (0, 180) degrees");
}

CgalSurface to_cgal(const SurfaceMesh& s, const std::string& file) {
  if (s.vertices.rows() == 0 || s.triangles.rows() < 4)
    throw InputError(file, "tetrahedralize", "the surface is empty (needs a closed triangle mesh)");
  CgalSurface mesh;
  std::vector<CgalSurface::Vertex_index> v(size_t(s.vertices.rows()));
  for (Eigen::Index i = 0; i < s.vertices.rows(); ++i) {
    const Vector3d p = s.vertices.row(i);
    if (!p.allFinite())
      throw InputError(file, "vertex " + std::to_string(i), "coordinate is NaN or infinite");
    v[size_t(i)] = mesh.add_vertex(Point(p.x(), p.y(), p.z()));
  }
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f) {
    int32_t a = s.triangles(f, 0), b = s.triangles(f, 1), c = s.triangles(f, 2);
    for (int32_t idx : {a, b, c})
      if (idx < 0 || idx >= s.vertices.rows())
        throw InputError(file, "triangle " + std::to_string(f),
                         "names vertex " + std::to_string(idx) + " but the surface has " +
                             std::to_string(s.vertices.rows()));
    if (mesh.add_face(v[size_t(a)], v[size_t(b)], v[size_t(c)]) == CgalSurface::null_face())
      throw InputError(file, "triangle " + std::to_string(f),
                       "makes the surface non-manifold or is degenerate; repair the surface first");
  }
  if (!CGAL::is_closed(mesh))
    throw InputError(file, "tetrahedralize",
                     "the surface has open ends; cap it before tetrahedralizing");
  return mesh;
}

// Edges whose two faces' normals differ by more than `angle_deg`: what detect_features() will
// protect. Counted here for the report (and to tell whether protection had anything to do).
int64_t count_sharp_edges(const SurfaceMesh& s, double angle_deg) {
  const double cos_limit = std::cos(angle_deg * M_PI / 180.0);
  std::unordered_map<uint64_t, Vector3d> first_normal;  // undirected edge -> normal of first face
  int64_t sharp = 0;
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f) {
    const Vector3d a = s.vertices.row(s.triangles(f, 0)), b = s.vertices.row(s.triangles(f, 1)),
                   c = s.vertices.row(s.triangles(f, 2));
    const Vector3d n = (b - a).cross(c - a).normalized();
    for (int k = 0; k < 3; ++k) {
      uint64_t i = uint32_t(s.triangles(f, k)), j = uint32_t(s.triangles(f, (k + 1) % 3));
      if (i > j) std::swap(i, j);
      const uint64_t key = (i << 32) | j;
      auto it = first_normal.find(key);
      if (it == first_normal.end()) {
        first_normal.emplace(key, n);
      } else if (it->second.dot(n) < cos_limit) {
        ++sharp;
      }
    }
  }
  return sharp;
}

}  // namespace

TetMesh tetrahedralize(const SurfaceMesh& closed_surface, const TetrahedralizeOptions& options,
                       const std::string& source_name, TetrahedralizeStats* stats) {
  check_options(options, source_name);
  const auto start = std::chrono::steady_clock::now();
  const CgalSurface surface = to_cgal(closed_surface, source_name);

  // Determinism: the domain draws its random rays from `domain_random`, and the mesher, the
  // perturber and the initial point shooting use CGAL's default generator.
  CGAL::Random domain_random(options.seed);
  CGAL::get_default_random() = CGAL::Random(options.seed);
  Domain domain(surface, &domain_random);

  TetrahedralizeStats local;
  if (options.protect_sharp_edges) {
    if (!options.protected_polylines.empty()) {
      std::vector<std::vector<Point>> polylines;
      for (size_t l = 0; l < options.protected_polylines.size(); ++l) {
        const MatrixX3d& line = options.protected_polylines[l];
        if (line.rows() < 2 || !line.allFinite())
          throw InputError(source_name, "protected polyline " + std::to_string(l),
                           "needs at least two finite points");
        polylines.emplace_back();
        for (Eigen::Index i = 0; i < line.rows(); ++i)
          polylines.back().emplace_back(line(i, 0), line(i, 1), line(i, 2));
      }
      domain.add_features(polylines.begin(), polylines.end());
    } else {
      local.sharp_input_edges = count_sharp_edges(closed_surface, options.feature_angle_deg);
      if (local.sharp_input_edges > 0) domain.detect_features(options.feature_angle_deg);
    }
    domain.get_curves(boost::make_function_output_iterator(
        [&local](const auto&) { ++local.feature_polylines; }));
  }

  const double s = options.tet_size_mm;
  const Criteria criteria(params::edge_size = s, params::facet_angle = options.facet_angle_deg,
                          params::facet_size = s,
                          params::facet_distance = options.facet_distance_fraction * s,
                          params::cell_radius_edge_ratio = options.cell_radius_edge_ratio,
                          params::cell_size = s);
  // perturb() and no_perturb() (exude() and no_exude()) return the same options type, so the
  // choice can be made at run time. time_limit = 0 means none: by default CGAL 5.5 stops them
  // after as long as the refinement took, which made the mesh depend on the machine's load
  // (measured: 18,172 vs 18,170 tets on the aorta in two runs).
  const auto perturb = options.perturb ? params::perturb(params::time_limit = 0.0)
                                       : params::no_perturb();
  const auto exude = options.exude ? params::exude(params::time_limit = 0.0) : params::no_exude();
  const Complex complex = CGAL::make_mesh_3<Complex>(domain, criteria, perturb, exude);

  // Keep only the vertices that a cell of the complex uses (the triangulation also holds the
  // far points and the vertices outside the domain), numbered in order of first use.
  std::unordered_map<Triangulation::Vertex_handle, int32_t> node_of;
  std::vector<Triangulation::Vertex_handle> used;
  std::vector<std::array<int32_t, 4>> tets;
  tets.reserve(size_t(complex.number_of_cells_in_complex()));
  for (auto c = complex.cells_in_complex_begin(); c != complex.cells_in_complex_end(); ++c) {
    std::array<int32_t, 4> t{};
    for (int k = 0; k < 4; ++k) {
      const auto vh = c->vertex(k);
      auto [it, inserted] = node_of.emplace(vh, int32_t(used.size()));
      if (inserted) used.push_back(vh);
      t[size_t(k)] = it->second;
    }
    tets.push_back(t);
  }
  if (tets.empty())
    throw InputError(source_name, "tetrahedralize",
                     "Mesh_3 produced no tets; the tet size (" + std::to_string(s) +
                         " mm) is probably too large for this vessel (--tet-size)");

  TetMesh mesh;
  mesh.nodes.resize(Eigen::Index(used.size()), 3);
  for (size_t i = 0; i < used.size(); ++i) {
    const auto& p = used[i]->point();  // a weighted point: the protecting balls have weights
    mesh.nodes.row(Eigen::Index(i)) = Vector3d(CGAL::to_double(p.x()), CGAL::to_double(p.y()),
                                               CGAL::to_double(p.z()));
  }
  mesh.tets.resize(Eigen::Index(tets.size()), 4);
  for (size_t t = 0; t < tets.size(); ++t) {
    auto tet = tets[t];
    // CGAL cells are positively oriented in CGAL's sense, which is ours; checked anyway, in
    // double precision, because the contract of TetMesh promises it.
    const Vector3d p0 = mesh.nodes.row(tet[0]), p1 = mesh.nodes.row(tet[1]),
                   p2 = mesh.nodes.row(tet[2]), p3 = mesh.nodes.row(tet[3]);
    if ((p1 - p0).dot((p2 - p0).cross(p3 - p0)) < 0.0) std::swap(tet[2], tet[3]);
    for (int k = 0; k < 4; ++k) mesh.tets(Eigen::Index(t), k) = tet[size_t(k)];
  }

  local.triangulation_vertices = int64_t(complex.triangulation().number_of_vertices());
  local.dropped_nodes = local.triangulation_vertices - int64_t(used.size());
  local.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (stats) *stats = local;
  return mesh;
}

}  // namespace vessel::prep
