// A filled signed distance field of a closed vessel surface, made by voxelize (issue 3, stage 2).
// The grid itself (an OpenVDB FloatGrid) stays inside prep/: this header needs only Eigen, so a
// tool that includes it does not need OpenVDB's headers. Units: millimetres.
#pragma once

#include <cstdint>
#include <memory>

#include "common/types.h"

namespace vessel::prep {

// Signed distance to the surface, negative inside, sampled at voxel centres (voxel (i, j, k)
// is centred at (i, j, k) x voxel_size, mm) over the whole interior plus an exterior band.
// Also keeps, for every voxel, the index of its closest triangle (OpenVDB's polygon index grid)
// and a copy of the surface, so that surface_distance() is exact rather than interpolated.
//
// Queries are const and thread-safe (each makes its own unregistered OpenVDB accessor).
// Outside the exterior band signed_distance() returns the band's width (a positive constant).
class DistanceField {
 public:
  DistanceField();
  ~DistanceField();
  DistanceField(DistanceField&&) noexcept;
  DistanceField& operator=(DistanceField&&) noexcept;
  DistanceField(const DistanceField&) = delete;
  DistanceField& operator=(const DistanceField&) = delete;

  bool empty() const;
  double voxel_size() const;  // edge of a voxel, mm

  // Trilinear interpolation of the voxel values, mm (negative inside).
  double signed_distance(const Vector3d& p) const;
  // Gradient of the trilinear field by central differences over half a voxel (1/mm x mm =
  // unitless; about unit length near the surface, and small on the medial axis).
  Vector3d gradient(const Vector3d& p) const;
  bool inside(const Vector3d& p) const { return signed_distance(p) < 0.0; }

  // Exact Euclidean distance from p to the surface, mm (unsigned): the closest point over the
  // triangles that the voxels around p name as closest, and their edge neighbours. Falls back
  // to all triangles when p lies outside the band. On the medial axis this is the maximal
  // inscribed sphere radius, without the trilinear field's flattening of the ridge (up to
  // ~0.7 voxel there).
  double surface_distance(const Vector3d& p) const;
  // Same, also returning the closest surface point, mm.
  double surface_distance(const Vector3d& p, Vector3d* closest) const;

  // Bounding box of the active voxels' centres, mm.
  Vector3d bounds_min() const;
  Vector3d bounds_max() const;
  int64_t active_voxel_count() const;    // interior + exterior band
  int64_t interior_voxel_count() const;  // voxels whose centre is inside (value < 0)
  double max_interior_distance() const;  // largest -value over the voxels, mm

  const SurfaceMesh& surface() const;

  // Implementation (an OpenVDB grid pair), visible to prep/ internals through
  // prep/distance_field_impl.h only.
  struct Impl;
  const Impl& impl() const { return *impl_; }
  explicit DistanceField(std::unique_ptr<Impl> impl);

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace vessel::prep
