// A cheap estimate of a vessel's radii from its surface alone, made before voxelizing so that
// the voxel size can be a fraction of the smallest vessel radius (issue 3, stage 2).
// Units: millimetres.
#pragma once

#include <cstdint>
#include <string>

#include "common/types.h"

namespace vessel::prep {

struct VesselRadiusEstimate {
  double smallest_radius_mm = 0.0;  // the `percentile` quantile of the half-thicknesses, mm
  double median_radius_mm = 0.0;    // their median, mm
  int64_t rays = 0;                 // vertices with a usable normal, each shooting one ray
  int64_t hits = 0;                 // rays that hit the opposite wall
};

// Shape-diameter estimate: from every vertex, a ray along the inward (area-weighted) vertex
// normal to the first triangle it hits, skipping the vertex's own triangles (CGAL AABB tree).
// Half that distance is the local radius for a tube wall vertex: for a round tube of radius r
// the ray crosses the cross-section through the axis, length 2r. Vertices of flat caps and
// junctions shoot along the vessel and give longer rays, never shorter ones, so a low quantile
// (default 5%) estimates the smallest vessel's radius while ignoring a few stray short rays
// from scan noise. The surface must be outward-oriented (a flipped mesh shoots outward and
// mostly misses: then the inward direction is retried with the opposite sign).
// Cost: ~10 ms for the 12,932-triangle aorta.
// Throws InputError (naming `source_name`) when no ray hits anything (not a closed solid).
VesselRadiusEstimate estimate_vessel_radius(const SurfaceMesh& surface, double percentile = 0.05,
                                            const std::string& source_name = "");

}  // namespace vessel::prep
