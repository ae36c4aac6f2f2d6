// Internal to prep/: the OpenVDB grids behind DistanceField. Only prep's .cpp files include this.
#pragma once

#include <array>
#include <vector>

#include <openvdb/openvdb.h>

#include "prep/distance_field.h"

namespace vessel::prep {

struct DistanceField::Impl {
  openvdb::FloatGrid::Ptr sdf;        // signed distance, mm, negative inside; world = index x h
  openvdb::Int32Grid::Ptr triangle;   // closest triangle of each active voxel (same topology)
  double voxel_size = 0.0;            // mm
  SurfaceMesh surface;                // the voxelized surface (copy), mm
  std::vector<std::array<int32_t, 3>> edge_neighbours;  // triangles across each edge, -1 = none (ntri)
  Vector3d bounds_min = Vector3d::Zero(), bounds_max = Vector3d::Zero();  // active voxel centres, mm
  int64_t active_voxels = 0;
  int64_t interior_voxels = 0;
  double max_interior_distance = 0.0;  // mm
};

// Index-space coordinate of the voxel whose centre is nearest to p.
inline openvdb::Coord nearest_voxel(const DistanceField::Impl& f, const Vector3d& p) {
  const double s = 1.0 / f.voxel_size;
  return openvdb::Coord(static_cast<int>(std::lround(p.x() * s)),
                        static_cast<int>(std::lround(p.y() * s)),
                        static_cast<int>(std::lround(p.z() * s)));
}

inline Vector3d voxel_centre(const DistanceField::Impl& f, const openvdb::Coord& c) {
  return Vector3d(c.x(), c.y(), c.z()) * f.voxel_size;
}

}  // namespace vessel::prep
