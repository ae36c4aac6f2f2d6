#include "prep/estimate_vessel_radius.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/AABB_triangle_primitive.h>
#include <CGAL/Simple_cartesian.h>
#include <Eigen/Geometry>

#include "common/error.h"

namespace vessel::prep {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using Ray = Kernel::Ray_3;
using Iterator = std::vector<Triangle>::const_iterator;
using Primitive = CGAL::AABB_triangle_primitive<Kernel, Iterator>;
using Tree = CGAL::AABB_tree<CGAL::AABB_traits<Kernel, Primitive>>;

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

VesselRadiusEstimate estimate_vessel_radius(const SurfaceMesh& surface, double percentile,
                                            const std::string& source_name) {
  const MatrixX3d& V = surface.vertices;
  const MatrixX3i& F = surface.triangles;
  VesselRadiusEstimate out;
  if (V.rows() == 0 || F.rows() == 0)
    throw InputError(source_name, "radius estimate", "the surface is empty");

  std::vector<Triangle> triangles;
  triangles.reserve(static_cast<size_t>(F.rows()));
  MatrixX3d normal = MatrixX3d::Zero(V.rows(), 3);  // area-weighted vertex normals (#V x 3)
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    triangles.emplace_back(Point(a.x(), a.y(), a.z()), Point(b.x(), b.y(), b.z()),
                           Point(c.x(), c.y(), c.z()));
    const Vector3d n = (b - a).cross(c - a);  // |n| = 2 x area
    for (int k = 0; k < 3; ++k) normal.row(F(f, k)) += n.transpose();
  }
  // Vertex -> incident triangles (CSR), to skip a ray's own triangles.
  std::vector<int32_t> start(static_cast<size_t>(V.rows()) + 1, 0), incident;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) ++start[static_cast<size_t>(F(f, k)) + 1];
  for (size_t i = 1; i < start.size(); ++i) start[i] += start[i - 1];
  incident.resize(static_cast<size_t>(start.back()));
  {
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        incident[static_cast<size_t>(fill[static_cast<size_t>(F(f, k))]++)] = static_cast<int32_t>(f);
  }

  Tree tree(triangles.cbegin(), triangles.cend());
  tree.accelerate_distance_queries();

  auto shoot = [&](double sign, std::vector<double>* half) {
    int64_t rays = 0;
    half->clear();
    for (Eigen::Index v = 0; v < V.rows(); ++v) {
      const Vector3d n = normal.row(v);
      const double len = n.norm();
      if (!(len > 0.0) || start[v] == start[v + 1]) continue;
      const Vector3d d = -sign * n / len;
      ++rays;
      const Point o(V(v, 0), V(v, 1), V(v, 2));
      const Ray ray(o, Kernel::Vector_3(d.x(), d.y(), d.z()));
      const int32_t* first = incident.data() + start[v];
      const int32_t* last = incident.data() + start[v + 1];
      auto skip = [&](const Iterator& id) {
        const int32_t t = static_cast<int32_t>(id - triangles.cbegin());
        return std::find(first, last, t) != last;
      };
      const auto hit = tree.first_intersection(ray, skip);
      if (!hit) continue;
      double dist = 0.0;
      if (const Point* p = boost::get<Point>(&hit->first)) {
        dist = std::sqrt(CGAL::squared_distance(o, *p));
      } else if (const Kernel::Segment_3* s = boost::get<Kernel::Segment_3>(&hit->first)) {
        dist = std::sqrt(std::min(CGAL::squared_distance(o, s->source()),
                                  CGAL::squared_distance(o, s->target())));
      }
      if (dist > 0.0) half->push_back(0.5 * dist);
    }
    return rays;
  };

  std::vector<double> half;
  out.rays = shoot(+1.0, &half);
  // An inward-oriented surface shoots outward: most rays then miss. Retry the other way.
  if (static_cast<double>(half.size()) < 0.5 * static_cast<double>(out.rays)) {
    std::vector<double> flipped;
    shoot(-1.0, &flipped);
    if (flipped.size() > half.size()) half.swap(flipped);
  }
  out.hits = static_cast<int64_t>(half.size());
  if (half.empty())
    throw InputError(source_name, "radius estimate",
                     "no ray from the surface hits its opposite wall: it does not bound a solid");
  out.smallest_radius_mm = quantile(half, percentile);
  out.median_radius_mm = quantile(half, 0.5);
  return out;
}

}  // namespace vessel::prep
