// Flat end caps already present in a closed surface (the VMTK aorta's ends, the paper vessel's
// fans), so that the centerline ends at their centres as it does at caps that prep adds itself.
#pragma once

#include <string>
#include <vector>

#include "common/types.h"
#include "prep/cap_holes.h"

namespace vessel::prep {

struct FlatCapOptions {
  double max_normal_angle_deg = 2.0;   // a cap's triangles face within this of its first triangle
  double max_plane_distance = 0.02;    // and lie this close to its plane, x the cap's radius
  double min_roundness = 0.5;          // isoperimetric quotient 4 pi A / P^2 (1 = disk): rejects wall strips
  double min_rim_angle_deg = 45.0;     // the wall meets the cap at a sharp rim, at least this much on average
  double min_area_fraction = 0.002;    // of the whole surface's area
};

// `closed_surface`: closed, manifold, outward (#V by 3 mm, #F by 3). Returns the flat caps found
// (centre = area centroid of the cap's triangles, normal outward, radius sqrt(area / pi)), largest
// first; caps[0] is the inlet and the others outlets, as cap_holes records them. `loop` holds the
// rim's vertices in order; first_triangle and ntriangles are 0 (the cap's triangles need not be
// contiguous).
std::vector<Cap> find_flat_caps(const SurfaceMesh& closed_surface, const FlatCapOptions& options = {});

}  // namespace vessel::prep
