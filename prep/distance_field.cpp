#include "prep/distance_field.h"

#include "common/closest_point_on_triangle.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <openvdb/tools/Interpolation.h>
#include <Eigen/Geometry>

#include "prep/distance_field_impl.h"

namespace vessel::prep {

namespace {

using FloatAccessor = openvdb::tree::ValueAccessor<const openvdb::FloatTree, /*IsSafe=*/false>;
using IndexAccessor = openvdb::tree::ValueAccessor<const openvdb::Int32Tree, /*IsSafe=*/false>;

// Closest point to p on triangle (a, b, c) (common/closest_point_on_triangle.h).
Vector3d closest_point_on_triangle(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                   const Vector3d& c) {
  const Vector3d w = closest_point_weights_on_triangle(p, a, b, c);
  return w[0] * a + w[1] * b + w[2] * c;
}

}  // namespace

DistanceField::DistanceField() : impl_(std::make_unique<Impl>()) {}
DistanceField::DistanceField(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DistanceField::~DistanceField() = default;
DistanceField::DistanceField(DistanceField&&) noexcept = default;
DistanceField& DistanceField::operator=(DistanceField&&) noexcept = default;

bool DistanceField::empty() const { return !impl_ || !impl_->sdf; }
double DistanceField::voxel_size() const { return impl_->voxel_size; }
Vector3d DistanceField::bounds_min() const { return impl_->bounds_min; }
Vector3d DistanceField::bounds_max() const { return impl_->bounds_max; }
int64_t DistanceField::active_voxel_count() const { return impl_->active_voxels; }
int64_t DistanceField::interior_voxel_count() const { return impl_->interior_voxels; }
double DistanceField::max_interior_distance() const { return impl_->max_interior_distance; }
const SurfaceMesh& DistanceField::surface() const { return impl_->surface; }

double DistanceField::signed_distance(const Vector3d& p) const {
  FloatAccessor acc(impl_->sdf->tree());
  const double s = 1.0 / impl_->voxel_size;
  const openvdb::Vec3d ijk(p.x() * s, p.y() * s, p.z() * s);
  return openvdb::tools::BoxSampler::sample(acc, ijk);
}

Vector3d DistanceField::gradient(const Vector3d& p) const {
  const double e = 0.5 * impl_->voxel_size;
  Vector3d g;
  for (int a = 0; a < 3; ++a) {
    Vector3d d = Vector3d::Zero();
    d[a] = e;
    g[a] = (signed_distance(p + d) - signed_distance(p - d)) / (2.0 * e);
  }
  return g;
}

double DistanceField::surface_distance(const Vector3d& p) const {
  return surface_distance(p, nullptr);
}

double DistanceField::surface_distance(const Vector3d& p, Vector3d* closest) const {
  const Impl& f = *impl_;
  const MatrixX3d& V = f.surface.vertices;
  const MatrixX3i& F = f.surface.triangles;
  // Candidate triangles: those named by the 8 voxels of the cell around p, and their edge
  // neighbours (the closest triangle of p may be a neighbour of a voxel's closest one).
  int32_t candidates[8 * 4];
  int ncand = 0;
  {
    IndexAccessor acc(f.triangle->tree());
    const double s = 1.0 / f.voxel_size;
    const openvdb::Coord base(static_cast<int>(std::floor(p.x() * s)),
                              static_cast<int>(std::floor(p.y() * s)),
                              static_cast<int>(std::floor(p.z() * s)));
    for (int corner = 0; corner < 8; ++corner) {
      const openvdb::Coord c = base.offsetBy(corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
      int32_t t = 0;
      if (!acc.probeValue(c, t) || t < 0 || t >= F.rows()) continue;
      candidates[ncand++] = t;
      for (int32_t n : f.edge_neighbours[static_cast<size_t>(t)])
        if (n >= 0) candidates[ncand++] = n;
    }
  }
  auto distance_to = [&](int32_t t, Vector3d* q) {
    const Vector3d c = closest_point_on_triangle(p, V.row(F(t, 0)).transpose(),
                                                 V.row(F(t, 1)).transpose(),
                                                 V.row(F(t, 2)).transpose());
    if (q) *q = c;
    return (p - c).squaredNorm();
  };
  double best = std::numeric_limits<double>::infinity();
  Vector3d best_point = p;
  if (ncand == 0) {  // outside the band: every triangle
    for (Eigen::Index t = 0; t < F.rows(); ++t) {
      Vector3d q;
      const double d2 = distance_to(static_cast<int32_t>(t), &q);
      if (d2 < best) { best = d2; best_point = q; }
    }
  } else {
    std::sort(candidates, candidates + ncand);
    ncand = static_cast<int>(std::unique(candidates, candidates + ncand) - candidates);
    for (int i = 0; i < ncand; ++i) {
      Vector3d q;
      const double d2 = distance_to(candidates[i], &q);
      if (d2 < best) { best = d2; best_point = q; }
    }
  }
  if (closest) *closest = best_point;
  return std::sqrt(best);
}

}  // namespace vessel::prep
