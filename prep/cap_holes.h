// Flat caps on the open ends of a vessel, recorded as inlets and outlets.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

enum class CapKind { inlet, outlet };

// One capped open end. A cap's centre is where the centerline must end (issue 3, stage 1).
struct Cap {
  CapKind kind = CapKind::outlet;
  Vector3d centre = Vector3d::Zero();  // the fan's centre vertex: area centroid of the loop in its plane, mm
  Vector3d normal = Vector3d::Zero();  // outward unit normal of the cap (out of the vessel)
  double area = 0.0;                   // area of the cap triangles, mm^2
  double radius = 0.0;                 // equivalent radius sqrt(area / pi), mm
  double max_deviation = 0.0;          // largest distance of a loop vertex from the fitted plane, mm
  int32_t centre_vertex = -1;          // index of the centre in the capped mesh
  std::vector<int32_t> loop;           // the loop's vertex ids, in order (the same in input and output)
  int32_t first_triangle = 0;          // the cap's triangles in the capped mesh: [first, first + ntriangles)
  int32_t ntriangles = 0;
};

struct CapOptions {
  // A loop is refused when a vertex lies farther than this fraction of the cap's equivalent
  // radius from the least-squares plane: a flat cap would then not keep the cut plane.
  double max_deviation_ratio = 0.25;
};

struct CapResult {
  SurfaceMesh mesh;        // the input plus one centre vertex and one fan per loop: closed, manifold, outward
  std::vector<Cap> caps;   // sorted by area, largest first: caps[0] is the inlet, the rest outlets
};

// Caps each boundary loop of `mesh` flat, keeping the cut plane:
//   1. fit the plane by least squares (loop vertices weighted by their share of the loop's
//      length, so that uneven spacing does not tilt it);
//   2. put the centre at the area centroid of the loop projected on that plane, and add it as a
//      vertex;
//   3. close the loop with a fan of triangles (next, this, centre), oriented like the mesh.
// Loop vertices are not moved. Policy for the kinds: the cap of largest area is the inlet (for
// a vessel tree, the trunk), every other cap an outlet.
//
// Input: a manifold, consistently outward-oriented surface (the output of repair_mesh), vertices
// #V by 3 in mm, triangles #F by 3. A closed surface is returned unchanged with no caps.
// Throws vessel::InputError naming `file` when a loop is too far from planar (the message gives
// the deviation in mm and the limit), when a loop is not star-shaped around its centre (a fan
// would fold), or when the capped surface is not closed, manifold and outward.
CapResult cap_holes(const SurfaceMesh& mesh, const std::string& file = "", const CapOptions& options = {});

}  // namespace vessel::prep
