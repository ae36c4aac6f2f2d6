// Internal to prep/ (used by extract_centerline): the voxel skeleton, i.e. steps 1-5 of
// extract_centerline (see prep/extract_centerline.h). Units: mm.
#pragma once

#include <cstdint>
#include <vector>

#include "prep/distance_field.h"
#include "prep/extract_centerline.h"

namespace vessel::prep::skeleton {

// An end of the skeleton: a cap or a free end (an extremity of the field).
struct SkeletonEnd {
  int32_t node = -1;           // its node
  int32_t cap = -1;            // index into the caps, -1 for a free end
  int32_t kind = 2;            // 0 inlet cap, 1 outlet cap, 2 free end
  Vector3d position = Vector3d::Zero();  // cap centre, or the extremity voxel's centre, mm
  Vector3d normal = Vector3d::Zero();    // outward cap normal, zero for a free end
};

struct SkeletonNode {
  Vector3d position = Vector3d::Zero();  // voxel centre (a junction: its region's deepest voxel), mm
  double dbf = 0.0;                      // distance from the boundary there, mm
  int32_t end = -1;                      // index into ends, -1 for a junction
};

// A branch between two nodes: voxel centres in order from node_a (the source side) to node_b,
// both included.
struct SkeletonBranch {
  int32_t node_a = -1, node_b = -1;
  std::vector<Vector3d> points;  // mm (n)
  std::vector<double> dbf;       // distance from the boundary at each point, mm (n)
};

struct VoxelSkeleton {
  std::vector<SkeletonNode> nodes;
  std::vector<SkeletonEnd> ends;        // caps in input order, then free ends in discovery order
  std::vector<SkeletonBranch> branches; // in depth-first order from the root
  int32_t root_node = -1;
  int64_t interior_voxels = 0;
  int32_t rejected_spurs = 0;
  double median_elongation = 0.0;
};

VoxelSkeleton trace_skeleton(const DistanceField& field, const CenterlineCaps& caps,
                             const CenterlineOptions& options);

}  // namespace vessel::prep::skeleton
