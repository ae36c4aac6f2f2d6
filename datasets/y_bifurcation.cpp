// The Y-bifurcation: a trunk splitting into two daughters, as one watertight manifold.
//
// Shape (also in datasets/README.md): the junction J is the origin. The trunk (radius 5) runs
// along +z from its cap centre (0, 0, -40) to J; the two daughters (radius 4, Murray's law
// 2 x 4^3 ~ 5^3) run from J for 40 mm at +-30 degrees from +z in the xz-plane. The solid is the
// smooth union (polynomial smooth minimum, blend width 2 mm) of the three capsules round the
// branch segments, cut flat by the three cap planes normal to the branches through the cap
// centres.
//
// Meshing, all in this library so that it needs no CGAL or OpenVDB:
//   1. marching tetrahedra of the union with the branches prolonged past the cap planes: a
//      closed, embedded 2-manifold by construction (datasets/marching_tetrahedra.h);
//   2. isotropic remeshing on the implicit surface (datasets/isotropic_remesh.h);
//   3. cutting by the three cap planes, the new boundaries put exactly on the cap circles (the
//      planes are 40 mm from J, where the surface is a plain cylinder);
//   4. remeshing again with the boundary vertices held on their circles;
//   5. capped: a flat cap of concentric rings in each plane, with a centre vertex.
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <stdexcept>

#include "datasets/isotropic_remesh.h"
#include "datasets/marching_tetrahedra.h"
#include "datasets/synthetic_vessels.h"

namespace vessel::datasets {
namespace {

constexpr double kPi = 3.14159265358979323846;

constexpr double kTrunkRadius = 5.0;     // mm
constexpr double kDaughterRadius = 4.0;  // mm
constexpr double kBranchLength = 40.0;   // from J to each cap centre, mm
constexpr double kHalfAngleDeg = 30.0;   // each daughter's angle from the trunk axis
constexpr double kBlend = 2.0;           // smooth-minimum width, mm

double segment_distance(const Vector3d& p, const Vector3d& a, const Vector3d& b) {
  const Vector3d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - (a + t * ab)).norm();
}

// Polynomial smooth minimum (Quilez): equals min(a, b) where |a - b| >= k; a convex
// combination of the two gradients elsewhere, so 1-Lipschitz like its arguments.
double smooth_min(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - h * h * k * 0.25;
}

struct Branch {
  Vector3d cap_centre;  // mm
  Vector3d direction;   // unit, from J towards the cap (the cap's outward normal)
  double radius;        // mm
};

std::array<Branch, 3> branches() {
  const double angle = kHalfAngleDeg * kPi / 180.0;
  const Vector3d trunk_dir(0.0, 0.0, -1.0);
  const Vector3d right_dir(std::sin(angle), 0.0, std::cos(angle));
  const Vector3d left_dir(-std::sin(angle), 0.0, std::cos(angle));
  return {{{kBranchLength * trunk_dir, trunk_dir, kTrunkRadius},
           {kBranchLength * right_dir, right_dir, kDaughterRadius},
           {kBranchLength * left_dir, left_dir, kDaughterRadius}}};
}

// The smooth union of the three capsules, each branch segment prolonged `extension` mm past its
// cap centre (the part past the cap plane is cut away later).
detail::ImplicitFunction union_of_capsules(double extension) {
  const std::array<Branch, 3> b = branches();
  return [b, extension](const Vector3d& p) {
    const Vector3d j = Vector3d::Zero();
    double f = segment_distance(p, j, b[0].cap_centre + extension * b[0].direction) - b[0].radius;
    for (int i = 1; i < 3; ++i) {
      const double fi = segment_distance(p, j, b[size_t(i)].cap_centre + extension * b[size_t(i)].direction) - b[size_t(i)].radius;
      f = smooth_min(f, fi, kBlend);
    }
    return f;
  };
}

// Boundary loops of a mesh whose boundary vertices carry a circle index: the directed boundary
// edges of each circle chained into a loop.
std::vector<std::vector<int32_t>> boundary_loops(const detail::MeshBuilder& mesh, int circles) {
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (const auto& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) directed[{t[size_t(k)], t[size_t((k + 1) % 3)]}] += 1;
  }
  std::map<int32_t, int32_t> next;  // boundary edge a -> b
  for (const auto& [edge, count] : directed) {
    if (directed.find({edge.second, edge.first}) == directed.end()) next[edge.first] = edge.second;
  }
  std::vector<std::vector<int32_t>> loops;
  std::map<int32_t, bool> used;
  for (const auto& [start, unused] : next) {
    if (used[start]) continue;
    std::vector<int32_t> loop;
    int32_t v = start;
    while (!used[v]) {
      used[v] = true;
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end()) throw std::logic_error("y_bifurcation: open boundary chain");
      v = it->second;
    }
    if (v != start) throw std::logic_error("y_bifurcation: boundary is not a set of simple loops");
    loops.push_back(std::move(loop));
  }
  if (int(loops.size()) != circles) {
    throw std::logic_error("y_bifurcation: expected " + std::to_string(circles) + " boundary loops, got " +
                           std::to_string(loops.size()));
  }
  return loops;
}

TrueBranch straight_true_branch(const Vector3d& from, const Vector3d& to, double radius) {
  const double length = (to - from).norm();
  const int intervals = int(std::ceil(length / (0.08 * radius)));
  TrueBranch branch;
  branch.points.resize(intervals + 1, 3);
  branch.radius = VectorXd::Constant(intervals + 1, radius);
  for (int i = 0; i <= intervals; ++i) {
    branch.points.row(i) = from + (to - from) * (double(i) / double(intervals));
  }
  return branch;
}

}  // namespace

SyntheticVessel y_bifurcation(const TubeOptions& options) {
  if (options.ring_points < 8) throw std::invalid_argument("y_bifurcation: ring_points must be >= 8");
  // Edge length: the daughters get `ring_points` edges around, like a swept tube of their radius.
  double edge = 2.0 * kPi * kDaughterRadius / options.ring_points;
  if (options.max_edge_mm > 0.0) edge = std::min(edge, options.max_edge_mm);

  const std::array<Branch, 3> b = branches();
  const double extension = 2.0 * edge + 1.0;
  const detail::ImplicitFunction f = union_of_capsules(extension);

  // Bounding box of the prolonged capsules, plus two grid cells.
  Vector3d lower = Vector3d::Constant(-kTrunkRadius), upper = Vector3d::Constant(kTrunkRadius);
  for (const Branch& br : b) {
    const Vector3d end = br.cap_centre + (extension + br.radius) * br.direction;
    lower = lower.cwiseMin(end - Vector3d::Constant(br.radius));
    upper = upper.cwiseMax(end + Vector3d::Constant(br.radius));
  }
  lower -= Vector3d::Constant(2.0 * edge);
  upper += Vector3d::Constant(2.0 * edge);

  detail::MeshBuilder mesh = detail::marching_tetrahedra(f, lower, upper, 1.5 * edge);
  std::vector<int32_t> vertex_circle(mesh.vertices.size(), -1);
  detail::isotropic_remesh(mesh, vertex_circle, {}, f, edge, 6);

  std::vector<detail::BoundaryCircle> circles;
  for (int i = 0; i < 3; ++i) {
    circles.push_back({b[size_t(i)].cap_centre, b[size_t(i)].direction, b[size_t(i)].radius});
    detail::clip_by_plane(mesh, vertex_circle, circles.back(), i, 0.15 * edge);
  }
  detail::isotropic_remesh(mesh, vertex_circle, circles, f, edge, 4);

  // Loops in circle order (each loop's vertices all carry its circle index).
  std::vector<std::vector<int32_t>> loops = boundary_loops(mesh, 3);
  std::vector<std::vector<int32_t>> loop_of_circle(3);
  for (auto& loop : loops) {
    const int32_t c = vertex_circle[size_t(loop[0])];
    for (int32_t v : loop) {
      if (vertex_circle[size_t(v)] != c) throw std::logic_error("y_bifurcation: loop leaves its circle");
    }
    loop_of_circle[size_t(c)] = std::move(loop);
  }

  SyntheticVessel vessel;
  vessel.name = options.capped ? "y-bifurcation" : "y-bifurcation-open";
  vessel.capped = options.capped;
  if (options.capped) {
    for (int i = 0; i < 3; ++i) {
      detail::append_planar_cap(mesh, loop_of_circle[size_t(i)], b[size_t(i)].cap_centre,
                                b[size_t(i)].direction, edge, CapStyle::concentric);
    }
  }
  vessel.surface = mesh.to_surface_mesh();

  // Truth: each branch from its cap centre to J, at its capsule radius (which is the inscribed
  // radius away from the junction blend).
  vessel.truth.branches.reserve(3);
  vessel.truth.end_points.resize(3, 3);
  vessel.truth.end_normals.resize(3, 3);
  for (int i = 0; i < 3; ++i) {
    vessel.truth.branches.push_back(straight_true_branch(b[size_t(i)].cap_centre, Vector3d::Zero(), b[size_t(i)].radius));
    vessel.truth.end_points.row(i) = b[size_t(i)].cap_centre;
    vessel.truth.end_normals.row(i) = b[size_t(i)].direction;
  }
  vessel.truth.junctions = MatrixX3d::Zero(1, 3);

  // Volume of the capped solid: the union cut by the three cap half-spaces.
  const detail::ImplicitFunction capped_solid = [f, b](const Vector3d& p) {
    double v = f(p);
    for (const Branch& br : b) v = std::max(v, (p - br.cap_centre).dot(br.direction));
    return v;
  };
  vessel.volume = detail::volume_inside(capped_solid, lower, upper, 0.1);
  return vessel;
}

}  // namespace vessel::datasets
