// Spokes from medial atoms to surface nodes; see assign_spokes.h.
#include "prep/assign_spokes.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>
#include <boost/iterator/function_output_iterator.hpp>

#include "common/error.h"
#include "common/spoke_geometry.h"

namespace vessel::prep {
namespace {

using Vec3 = Eigen::Vector3d;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Segment = Kernel::Segment_3;
using Mesh = CGAL::Surface_mesh<Point>;
// CGAL's inside test and our segment queries share one tree of the mesh's faces.
using Inside = CGAL::Side_of_triangle_mesh<Mesh, Kernel>;
using Tree = Inside::AABB_tree;

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Point to_point(const Vec3& v) { return Point(v.x(), v.y(), v.z()); }

void check_inputs(const SurfaceMesh& surface, const PlacedMedialAtoms& placed, const std::string& file) {
  const Eigen::Index nvert = surface.vertices.rows();
  if (nvert == 0 || surface.triangles.rows() == 0)
    throw InputError(file, "surface", "the simulation surface is empty");
  if (!surface.vertices.allFinite()) throw InputError(file, "surface", "a vertex is not finite");
  for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (surface.triangles(f, k) < 0 || surface.triangles(f, k) >= nvert)
        throw InputError(file, "surface",
                         "triangle " + std::to_string(f) + " names vertex " +
                             std::to_string(surface.triangles(f, k)) + " but there are " +
                             std::to_string(nvert));
  const MedialAtomsSection& a = placed.atoms;
  const Eigen::Index natom = a.position.rows();
  if (natom == 0) throw InputError(file, "medial atoms", "there are no atoms");
  if (a.frame.rows() != natom || a.radius.size() != natom)
    throw InputError(file, "medial atoms", "frame or radius count differs from the atom count");
  if (!a.position.allFinite() || !a.frame.allFinite() || !a.radius.allFinite())
    throw InputError(file, "medial atoms", "an atom position, frame or radius is not finite");
  const VectorXi& off = placed.branch_offsets;
  if (off.size() < 2 || off[0] != 0 || off[off.size() - 1] != placed.branch_atoms.size())
    throw InputError(file, "medial atoms", "branch_offsets do not span branch_atoms");
  for (Eigen::Index b = 0; b + 1 < off.size(); ++b)
    if (off[b + 1] - off[b] < 2)
      throw InputError(file, "medial atoms", "branch " + std::to_string(b) + " has fewer than 2 atoms");
  for (Eigen::Index i = 0; i < placed.branch_atoms.size(); ++i)
    if (placed.branch_atoms[i] < 0 || placed.branch_atoms[i] >= natom)
      throw InputError(file, "medial atoms",
                       "branch_atoms names atom " + std::to_string(placed.branch_atoms[i]) +
                           " but there are " + std::to_string(natom));
  // A spoke's axis is the direction to a neighbour atom: consecutive atoms must not coincide.
  for (Eigen::Index b = 0; b + 1 < off.size(); ++b)
    for (int32_t i = off[b] + 1; i < off[b + 1]; ++i)
      if (a.position.row(placed.branch_atoms[i]) == a.position.row(placed.branch_atoms[i - 1]))
        throw InputError(file, "medial atoms",
                         "branch " + std::to_string(b) + " has two consecutive atoms at the same position");
}

// A segment touching the surface within this fraction of the atom radius of B touches it at B.
constexpr double kTouchFraction = 1e-6;
// A segment whose direction makes a sine below this with a triangle's plane lies in that plane.
constexpr double kCoplanarSine = 1e-6;

// A candidate hub: atom B at position `index` of branch `branch`'s atom chain.
struct Candidate {
  int32_t branch = -1;
  int32_t index = -1;
};

}  // namespace

SpokesSection assign_spokes(const SurfaceMesh& surface, const PlacedMedialAtoms& placed,
                            const AssignSpokesOptions& options, const std::string& source_name,
                            AssignSpokesReport* report) {
  check_inputs(surface, placed, source_name);
  AssignSpokesReport local;
  AssignSpokesReport& rep = report ? *report : local;
  rep = AssignSpokesReport{};

  const MedialAtomsSection& atoms = placed.atoms;
  const int32_t natom = int32_t(atoms.position.rows());
  const int32_t nbranch = int32_t(placed.branch_offsets.size() - 1);
  const int32_t nvert = int32_t(surface.vertices.rows());
  auto atom_pos = [&](int32_t a) -> Vec3 { return atoms.position.row(a).transpose(); };
  auto chain_atom = [&](int32_t b, int32_t i) { return placed.branch_atoms[placed.branch_offsets[b] + i]; };
  auto chain_size = [&](int32_t b) { return placed.branch_offsets[b + 1] - placed.branch_offsets[b]; };

  // Every (branch, index) at which each atom sits: a junction atom is on several branches.
  std::vector<std::vector<Candidate>> places(static_cast<size_t>(natom));
  for (int32_t b = 0; b < nbranch; ++b)
    for (int32_t i = 0; i < chain_size(b); ++i) places[size_t(chain_atom(b, i))].push_back({b, i});

  // AABB tree of the surface triangles, shared by the segment queries and CGAL's inside test.
  // Degenerate (zero-area) triangles are left out: nothing can cross one without crossing its
  // neighbours, and CGAL's segment-triangle predicate requires non-degenerate triangles.
  Clock::time_point t0 = Clock::now();
  Mesh mesh;
  mesh.reserve(Mesh::size_type(nvert), Mesh::size_type(3 * surface.triangles.rows() / 2),
               Mesh::size_type(surface.triangles.rows()));
  for (int32_t v = 0; v < nvert; ++v) mesh.add_vertex(to_point(surface.vertices.row(v).transpose()));
  std::vector<Mesh::Face_index> tree_faces;
  for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f) {
    const Mesh::Vertex_index u(Mesh::size_type(surface.triangles(f, 0))), v(Mesh::size_type(surface.triangles(f, 1))),
        w(Mesh::size_type(surface.triangles(f, 2)));
    const Mesh::Face_index face = mesh.add_face(u, v, w);
    if (face == Mesh::null_face())
      throw InputError(source_name, "surface",
                       "triangle " + std::to_string(f) +
                           " makes the surface non-manifold or is repeated (the simulation surface "
                           "must be a closed manifold)");
    if (!CGAL::collinear(mesh.point(u), mesh.point(v), mesh.point(w))) tree_faces.push_back(face);
  }
  // Faces were added in input order, so face index == input triangle index.
  Tree tree(tree_faces.begin(), tree_faces.end(), mesh);
  tree.build();
  const Inside inside(tree);
  rep.seconds_tree = seconds_since(t0);

  // Is segment BC inside the vessel? (see the header for the rule)
  auto lies_in_plane_of = [&](int32_t f, const Vec3& direction) {
    const Vec3 p0 = surface.vertices.row(surface.triangles(f, 0)).transpose();
    const Vec3 p1 = surface.vertices.row(surface.triangles(f, 1)).transpose();
    const Vec3 p2 = surface.vertices.row(surface.triangles(f, 2)).transpose();
    const Vec3 normal = (p1 - p0).cross(p2 - p0);
    return std::abs(normal.dot(direction)) <= kCoplanarSine * normal.norm();
  };
  auto visible = [&](int32_t atom, int32_t vertex) {
    const Vec3 b = atom_pos(atom);
    const Vec3 c = surface.vertices.row(vertex).transpose();
    const double tol = kTouchFraction * atoms.radius[atom];
    const double r = (c - b).norm();
    if (r <= tol) return true;
    const Vec3 direction = (c - b) / r;
    ++rep.visibility_queries;
    const Point pb = to_point(b);
    bool blocked = false;
    tree.all_intersected_primitives(
        Segment(pb, to_point(c)), boost::make_function_output_iterator([&](Mesh::Face_index face) {
          if (blocked) return;
          const int32_t f = int32_t(face.idx());
          const auto tri = surface.triangles.row(f);
          const bool at_c = tri[0] == vertex || tri[1] == vertex || tri[2] == vertex;
          bool at_b = false;
          if (!at_c) {
            const Triangle t(to_point(surface.vertices.row(tri[0]).transpose()),
                             to_point(surface.vertices.row(tri[1]).transpose()),
                             to_point(surface.vertices.row(tri[2]).transpose()));
            at_b = CGAL::squared_distance(pb, t) <= tol * tol;
          }
          // Touching the surface at C (or at B, for an atom on a cap) is allowed; running along
          // it in the triangle's plane is not: that spoke would lie on the surface.
          if ((at_c || at_b) && !lies_in_plane_of(f, direction)) return;
          blocked = true;
        }));
    if (blocked) return false;
    // BC meets the surface only at its ends, so its interior is all on one side: B may be outside
    // (a bad centerline), or BC may leave B outwards. Its midpoint tells.
    return inside(to_point(0.5 * (b + c))) == CGAL::ON_BOUNDED_SIDE;
  };

  SpokesSection spokes;
  spokes.atom.resize(nvert);
  spokes.atom_prev.resize(nvert);
  spokes.atom_next.resize(nvert);
  spokes.vertex.resize(nvert);
  spokes.rest_length.resize(nvert);
  spokes.theta.resize(nvert);
  spokes.azimuth.resize(nvert);
  spokes.lambda.resize(nvert);
  spokes.plane_normal.resize(nvert, 3);

  t0 = Clock::now();
  std::vector<double> branch_distance(static_cast<size_t>(nbranch));  // squared, mm^2
  std::vector<std::pair<double, int32_t>> by_atom;                      // (squared distance, atom)
  std::vector<Candidate> candidates;
  const size_t max_candidates = options.max_candidates > 0 ? size_t(options.max_candidates)
                                                           : std::numeric_limits<size_t>::max();
  for (int32_t v = 0; v < nvert; ++v) {
    const Vec3 c = surface.vertices.row(v).transpose();
    // 1: the cross-section hub: on the branch whose atom polyline passes nearest to C, the nearer
    // end of the nearest segment.
    Candidate first{-1, -1};
    double first_distance = std::numeric_limits<double>::infinity();
    for (int32_t b = 0; b < nbranch; ++b) {
      double best = std::numeric_limits<double>::infinity();
      int32_t index = 0;
      for (int32_t i = 0; i + 1 < chain_size(b); ++i) {
        const Vec3 p = atom_pos(chain_atom(b, i)), q = atom_pos(chain_atom(b, i + 1));
        const Vec3 pq = q - p;
        const double l2 = pq.squaredNorm();
        const double t = l2 > 0.0 ? std::clamp((c - p).dot(pq) / l2, 0.0, 1.0) : 0.0;
        const double d2 = (p + t * pq - c).squaredNorm();
        if (d2 < best) {
          best = d2;
          index = t < 0.5 ? i : i + 1;
        }
      }
      branch_distance[size_t(b)] = best;
      if (best < first_distance) {
        first_distance = best;
        first = {b, index};
      }
    }
    candidates.assign(1, first);
    int32_t chosen = visible(chain_atom(first.branch, first.index), v) ? 0 : -1;
    // 2: every other atom by distance to C (short spokes first: the next atom inwards for a cap
    // rim, the node's own branch for a wall hidden from the nearest branch), each on the branch
    // (of those it lies on) that passes nearest to C.
    if (chosen < 0 && max_candidates > 1) {
      by_atom.clear();
      for (int32_t a = 0; a < natom; ++a) by_atom.emplace_back((atom_pos(a) - c).squaredNorm(), a);
      std::sort(by_atom.begin(), by_atom.end());
      const int32_t first_atom = chain_atom(first.branch, first.index);
      for (const auto& [d2, a] : by_atom) {
        if (candidates.size() >= max_candidates) break;
        if (a == first_atom) continue;
        Candidate best = places[size_t(a)].front();
        for (const Candidate& p : places[size_t(a)])
          if (branch_distance[size_t(p.branch)] < branch_distance[size_t(best.branch)]) best = p;
        candidates.push_back(best);
        if (visible(a, v)) {
          chosen = int32_t(candidates.size() - 1);
          break;
        }
      }
    }
    if (chosen == 0) ++rep.first_choice;
    if (chosen < 0) {
      ++rep.invisible;
      rep.invisible_vertices.push_back(v);
      chosen = 0;
    }
    const Candidate hub = candidates[size_t(chosen)];
    if (hub.branch != first.branch) ++rep.other_branch;

    // Encode (common/spoke_geometry.h), with neighbours along the hub's branch.
    const int32_t atom_b = chain_atom(hub.branch, hub.index);
    const int32_t prev = hub.index > 0 ? chain_atom(hub.branch, hub.index - 1) : -1;
    const int32_t next = hub.index + 1 < chain_size(hub.branch) ? chain_atom(hub.branch, hub.index + 1) : -1;
    const Vec3 b = atom_pos(atom_b);
    const Vec3 a = prev >= 0 ? atom_pos(prev) : spoke::mirrored_neighbour(b, atom_pos(next));
    const Vec3 d = next >= 0 ? atom_pos(next) : spoke::mirrored_neighbour(b, atom_pos(prev));
    const Vec3 u = (a - b).normalized();
    const Vec3 frame_normal = atoms.frame.block<1, 3>(atom_b, 3).transpose();
    const Vec3 frame_binormal = atoms.frame.block<1, 3>(atom_b, 6).transpose();
    const Vec3 n = spoke::reference_normal(u, frame_normal, frame_binormal);
    const spoke::Coords coords = spoke::encode(a, b, n, c);
    const double theta_i = spoke::angle_between(a - b, d - b);
    // A hairpin (D on the side of A) leaves the included angle zero: lambda cannot be formed.
    const double lambda = theta_i > 1e-9 ? coords.theta / theta_i : 1.0;
    const Vec3 e = std::cos(coords.azimuth) * n + std::sin(coords.azimuth) * u.cross(n);

    spokes.atom[v] = atom_b;
    spokes.atom_prev[v] = prev;
    spokes.atom_next[v] = next;
    spokes.vertex[v] = v;
    spokes.rest_length[v] = coords.r;
    spokes.theta[v] = coords.theta;
    spokes.azimuth[v] = coords.azimuth;
    spokes.lambda[v] = lambda;
    spokes.plane_normal.row(v) = u.cross(e).normalized().transpose();

    const Vec3 rebuilt = spoke::decode(a, b, n, coords.r, coords.theta, coords.azimuth);
    const Vec3 rebuilt_lambda = spoke::decode(a, b, n, coords.r, lambda * theta_i, coords.azimuth);
    rep.max_rest_error_mm =
        std::max({rep.max_rest_error_mm, (rebuilt - c).norm(), (rebuilt_lambda - c).norm()});
  }
  rep.nodes = nvert;
  rep.seconds_assign = seconds_since(t0);
  return spokes;
}

}  // namespace vessel::prep
