// Rounded end caps of a closed surface: ends that were capped flat and then smoothed, so that the
// cap turns into the wall over a millimetre or two instead of at a sharp rim (the VMTK aorta's
// three ends). find_flat_caps misses them, having no rim to find; here each free end of a first
// centerline is looked at instead, and a cap is recorded where the end is one.
#pragma once

#include <vector>

#include "common/package.h"
#include "common/types.h"
#include "prep/cap_holes.h"

namespace vessel::prep {

struct RoundedCapOptions {
  double max_normal_angle_deg = 60.0;  // the cap: triangles facing within this of the end's direction
  double search_radius = 1.5;          // ... connected to the end and within this x the branch radius of it
  double min_rim_radius = 0.6;         // the rim's mean radius, x the branch's median radius
  double max_rim_radius = 1.5;
  double min_roundness = 0.6;          // smallest / largest distance of a rim vertex from the rim's centre
  double min_flatness = 0.8;           // |area-weighted mean normal| of the cap: 1 flat, 0.75 a 60° dome
  double max_tilt_deg = 40.0;          // between that mean normal and the end's direction
  double max_deviation = 0.35;         // rim vertices' distance from the rim's plane, x the rim radius (the rim is a
                                       // jagged triangle boundary: 0.17-0.28 on the aorta)
};

struct RoundedCap {
  int32_t end = -1;  // the centerline end it caps (index into centerline.end_points)
  // centre: the rim's centroid on its least-squares plane (inside the vessel, where the
  // centerline must end); normal: that plane's normal, outward; radius: the rim's mean radius;
  // area: pi radius^2; max_deviation: of the rim from the plane. loop stays empty: the rim is no
  // feature of the surface, so Mesh_3 is not asked to keep it. kind is left to the caller.
  Cap cap;
};

// `closed_surface`: closed, manifold, outward (mm). `centerline`: extracted without caps; only
// its free ends (end_kind 2) are examined. Returns one RoundedCap per free end that is capped, in
// end order.
std::vector<RoundedCap> find_rounded_caps(const SurfaceMesh& closed_surface, const CenterlineSection& centerline,
                                          const RoundedCapOptions& options = {});

}  // namespace vessel::prep
