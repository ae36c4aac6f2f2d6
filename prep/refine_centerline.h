// Internal to prep/ (used by extract_centerline): steps 6-7 of extract_centerline, from the
// voxel skeleton to the sub-voxel centerline graph with radii. Units: mm.
#pragma once

#include "common/package.h"
#include "prep/distance_field.h"
#include "prep/trace_skeleton.h"

namespace vessel::prep {

// Moves p to the maximum of the exact surface distance in the plane through p normal to
// `tangent` (pattern search, starting at one voxel and ending below 1/256 voxel), never more
// than `max_move` from p. Returns the new point.
Vector3d maximize_in_normal_plane(const DistanceField& field, const Vector3d& p,
                                  const Vector3d& tangent, double max_move);

// Same in 3-D (for junctions: the centre of the largest inscribed sphere near p).
Vector3d maximize_in_space(const DistanceField& field, const Vector3d& p, double max_move);

// Radius of the largest circle centred at p in the plane normal to `tangent` that stays inside
// the surface (16 rays, sphere-traced with the exact distance), mm.
double in_plane_radius(const DistanceField& field, const Vector3d& p, const Vector3d& tangent);

// The centerline graph from the skeleton, with `spacing` between output points (mm).
CenterlineSection refine_centerline(const DistanceField& field,
                                    const skeleton::VoxelSkeleton& skeleton, double spacing);

}  // namespace vessel::prep
