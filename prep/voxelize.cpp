#include "prep/voxelize.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

#include <openvdb/tools/MeshToVolume.h>
#include <Eigen/Geometry>

#include "common/error.h"
#include "prep/distance_field_impl.h"
#include "prep/estimate_vessel_radius.h"
#include "prep/mesh_topology.h"

namespace vessel::prep {

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// A length for a message, with 2 significant digits, rounded up (`up`) or down.
double round_2sig(double x, bool up) {
  if (!(x > 0.0)) return x;
  const double e = std::pow(10.0, std::floor(std::log10(x)) - 1.0);
  return (up ? std::ceil(x / e - 1e-9) : std::floor(x / e + 1e-9)) * e;
}

std::string mm(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

std::string millions(double n) {
  char buf[64];
  if (n >= 1e6) std::snprintf(buf, sizeof buf, "%.1f M", n / 1e6);
  else std::snprintf(buf, sizeof buf, "%.0f", n);
  return buf;
}

void check_surface(const SurfaceMesh& s, const std::string& file) {
  if (s.vertices.rows() == 0 || s.triangles.rows() == 0)
    throw InputError(file, "voxelize", "the surface is empty");
  if (!s.vertices.allFinite())
    throw InputError(file, "voxelize", "the surface has a NaN or infinite coordinate");
  if (s.triangles.minCoeff() < 0 || s.triangles.maxCoeff() >= s.vertices.rows())
    throw InputError(file, "voxelize", "a triangle names a vertex that does not exist");
}

}  // namespace

double default_voxel_size(const SurfaceMesh& surface, const VoxelizeOptions& options) {
  const VesselRadiusEstimate est = estimate_vessel_radius(surface, 0.05, options.source_name);
  double r = est.smallest_radius_mm;
  if (options.smallest_radius_hint_mm > 0.0) r = std::min(r, options.smallest_radius_hint_mm);
  return r / options.voxels_per_radius;
}

DistanceField voxelize(const SurfaceMesh& surface, const VoxelizeOptions& options,
                       VoxelizeReport* report) {
  const std::string& file = options.source_name;
  VoxelizeReport rep;
  check_surface(surface, file);
  const MatrixX3d& V = surface.vertices;
  const MatrixX3i& F = surface.triangles;

  // Closed? Every edge must be used by at least two triangles: OpenVDB's sign classification
  // leaks through any hole (an open tube measured 4% of its volume in 8 pieces).
  auto impl = std::make_unique<DistanceField::Impl>();
  impl->edge_neighbours.assign(static_cast<size_t>(F.rows()), {-1, -1, -1});
  {
    const auto uses = topology::sorted_edge_uses(F);
    int64_t boundary_edges = 0;
    // Triangle `tri`'s neighbour across its edge {a, b} is `other`.
    auto link_across = [&](int32_t tri, int32_t a, int32_t b, int32_t other) {
      for (int k = 0; k < 3; ++k) {
        const int32_t p = F(tri, k), q = F(tri, (k + 1) % 3);
        if ((p == a && q == b) || (p == b && q == a)) {
          impl->edge_neighbours[static_cast<size_t>(tri)][static_cast<size_t>(k)] = other;
          return;
        }
      }
    };
    topology::for_each_edge(uses, [&](size_t first, size_t last) {
      if (last - first == 1) { ++boundary_edges; return; }
      // Link consecutive uses (a manifold edge has exactly two).
      for (size_t i = first; i + 1 < last; ++i) {
        const topology::EdgeUse& u = uses[i];
        const topology::EdgeUse& w = uses[i + 1];
        link_across(u.triangle, u.a, u.b, w.triangle);
        link_across(w.triangle, w.a, w.b, u.triangle);
      }
    });
    if (boundary_edges > 0)
      throw InputError(file, "voxelize",
                       "the surface is open (" + std::to_string(boundary_edges) +
                           " boundary edges): OpenVDB needs a closed surface, cap the open ends "
                           "first");
  }

  // Enclosed volume (divergence theorem) and area, for the voxel-count estimate.
  double volume6 = 0.0, area2 = 0.0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    volume6 += a.dot(b.cross(c));
    area2 += (b - a).cross(c - a).norm();
  }
  rep.enclosed_volume_mm3 = std::abs(volume6) / 6.0;
  rep.surface_area_mm2 = area2 / 2.0;

  // Voxel size: a fraction of the smallest vessel radius (estimated from the surface).
  auto t0 = std::chrono::steady_clock::now();
  const VesselRadiusEstimate est = estimate_vessel_radius(surface, 0.05, file);
  rep.estimate_seconds = seconds_since(t0);
  rep.estimated_smallest_radius_mm = est.smallest_radius_mm;
  rep.estimated_median_radius_mm = est.median_radius_mm;
  double r_small = est.smallest_radius_mm;
  if (options.smallest_radius_hint_mm > 0.0) r_small = std::min(r_small, options.smallest_radius_hint_mm);
  if (!(options.voxels_per_radius > 0.0))
    throw InputError(file, "voxelize", "voxels_per_radius must be positive");
  const double auto_h = r_small / options.voxels_per_radius;
  rep.voxel_size_automatic = !(options.voxel_size_mm > 0.0);
  const double h = rep.voxel_size_automatic ? auto_h : options.voxel_size_mm;
  if (!std::isfinite(h) || !(h > 0.0))
    throw InputError(file, "voxelize", "the voxel size must be a positive number of mm");
  rep.voxel_size_mm = h;
  if (r_small < h)
    throw InputError(file, "voxelize",
                     "the thinnest vessel (radius ~" + mm(r_small) +
                         " mm) is thinner than two voxels of " + mm(h) +
                         " mm: use --voxel-size " + mm(round_2sig(auto_h, false)) +
                         " (the default for this mesh) or at most " +
                         mm(round_2sig(r_small, false)));

  // Voxel count before allocating anything.
  const Vector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
  const double band = options.exterior_band_voxels;
  auto bbox_count = [&](double hh) {
    double n = 1.0;
    for (int a = 0; a < 3; ++a) n *= std::ceil((hi[a] - lo[a]) / hh) + 2.0 * band + 1.0;
    return n;
  };
  auto tight_count = [&](double hh) {
    return rep.enclosed_volume_mm3 / (hh * hh * hh) + rep.surface_area_mm2 * band / (hh * hh);
  };
  rep.bounding_box_voxels = static_cast<int64_t>(std::min(bbox_count(h), 9e18));
  const double estimated = tight_count(h);
  rep.estimated_voxels = static_cast<int64_t>(std::min(estimated, 9e18));
  if (estimated > static_cast<double>(options.max_voxels)) {
    double a = h, b = std::max(h, (hi - lo).norm());
    for (int it = 0; it < 100; ++it) {
      const double m = std::sqrt(a * b);
      (tight_count(m) > static_cast<double>(options.max_voxels) ? a : b) = m;
    }
    throw InputError(file, "voxelize",
                     "voxel size " + mm(h) + " mm needs ~" + millions(estimated) +
                         " voxels, over the memory guard of " +
                         millions(static_cast<double>(options.max_voxels)) +
                         ": use --voxel-size " + mm(round_2sig(b, true)) + " or larger");
  }

  // Filled SDF: meshToVolume is what meshToSignedDistanceField calls, with the closest-triangle
  // grid kept. Points go to index space (voxel centres at integer coordinates).
  t0 = std::chrono::steady_clock::now();
  openvdb::initialize();
  const openvdb::math::Transform::Ptr xform = openvdb::math::Transform::createLinearTransform(h);
  std::vector<openvdb::Vec3s> points(static_cast<size_t>(V.rows()));
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    points[static_cast<size_t>(v)] = openvdb::Vec3s(static_cast<float>(V(v, 0) / h),
                                                    static_cast<float>(V(v, 1) / h),
                                                    static_cast<float>(V(v, 2) / h));
  std::vector<openvdb::Vec3I> triangles(static_cast<size_t>(F.rows()));
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    triangles[static_cast<size_t>(f)] = openvdb::Vec3I(static_cast<uint32_t>(F(f, 0)),
                                                       static_cast<uint32_t>(F(f, 1)),
                                                       static_cast<uint32_t>(F(f, 2)));
  openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3s, openvdb::Vec3I> mesh(points, triangles);
  impl->triangle = openvdb::Int32Grid::create(-1);
  impl->sdf = openvdb::tools::meshToVolume<openvdb::FloatGrid>(
      mesh, *xform, static_cast<float>(band), std::numeric_limits<float>::max(), 0,
      impl->triangle.get());
  rep.voxelize_seconds = seconds_since(t0);

  impl->voxel_size = h;
  impl->surface = surface;
  int64_t active = 0, interior = 0;
  double max_inside = 0.0;
  for (auto it = impl->sdf->tree().cbeginValueOn(); it; ++it) {
    const int64_t n = it.isVoxelValue() ? 1 : static_cast<int64_t>(it.getVoxelCount());
    active += n;
    const float value = *it;
    if (value < 0.0f) {
      interior += n;
      if (it.isVoxelValue()) max_inside = std::max(max_inside, -static_cast<double>(value));
    }
  }
  impl->active_voxels = active;
  impl->interior_voxels = interior;
  impl->max_interior_distance = max_inside;
  const openvdb::CoordBBox box = impl->sdf->evalActiveVoxelBoundingBox();
  impl->bounds_min = voxel_centre(*impl, box.min());
  impl->bounds_max = voxel_centre(*impl, box.max());
  rep.active_voxels = active;
  rep.interior_voxels = interior;
  if (report) *report = rep;
  if (interior == 0)
    throw InputError(file, "voxelize",
                     "the surface encloses no voxel centre at voxel size " + mm(h) +
                         " mm: use --voxel-size " + mm(round_2sig(auto_h, false)));
  return DistanceField(std::move(impl));
}

}  // namespace vessel::prep
