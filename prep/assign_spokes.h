// Give every simulation-surface node one spoke from one medial atom (issue 3, stage 4; paper
// section 2.2, eq. (2)). The encoding is common/spoke_geometry.h's; the runtime decodes it.
// Units: millimetres, radians.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/package.h"
#include "common/types.h"
#include "prep/place_medial_atoms.h"

namespace vessel::prep {

struct AssignSpokesOptions {
  // Candidate hubs tried per node before falling back (see assign_spokes). 0 = all atoms.
  int max_candidates = 0;
};

// What the assignment did, for the prep report.
struct AssignSpokesReport {
  int64_t nodes = 0;               // surface nodes = spokes
  int64_t first_choice = 0;        // nodes whose cross-section hub could see them
  int64_t other_branch = 0;        // nodes given to a hub on another branch than their nearest one
  int64_t invisible = 0;           // nodes no candidate atom could see: fallback to the nearest hub
  std::vector<int32_t> invisible_vertices;  // those nodes' vertex indices (invisible)
  int64_t visibility_queries = 0;  // segment-vs-surface AABB queries made
  double max_rest_error_mm = 0.0;  // max |rebuilt - node| at rest, through spoke::decode, mm
  double seconds_tree = 0.0;       // wall time building the AABB tree, s
  double seconds_assign = 0.0;     // wall time choosing hubs and encoding, s
};

// For every vertex C of `surface` (closed, outward; the simulation surface), chooses a hub atom B
// and encodes the spoke BC (common/spoke_geometry.h).
//
// Hub choice, in order (the first candidate that can see C wins):
//   1. the cross-section hub: the nearest point to C on the atom polylines of all branches gives
//      a branch and a segment; its nearer atom is the hub;
//   2. every other atom by increasing distance to C (short spokes first: for a cap rim node the
//      next atom inwards, for a wall node near a junction that its nearest branch cannot see, an
//      atom of its own branch), up to options.max_candidates candidates in all.
// Visibility: the segment BC must lie inside the vessel. A CGAL AABB tree of the surface
// triangles finds every triangle the closed segment BC meets (exact predicates). Triangles
// around C are allowed (BC ends there), and so are triangles that pass within 1e-6 x the atom
// radius of B (an end atom sits on its cap's plane), unless BC lies in that triangle's plane
// (sine of the angle below 1e-6): a spoke running along the surface, like one from an end atom
// to a node on its own flat cap, is on the boundary, not inside. Any other triangle means BC
// crosses the surface: not visible. A node at the atom itself (r < 1e-6 x the atom radius, e.g.
// a cap centre vertex where the centerline ends) is visible: its spoke has r = 0 and the node
// follows the atom.
// If no candidate sees C, the cross-section hub is used and the node is counted in
// report.invisible.
//
// Encoding, per spoke: n = spoke::reference_normal(u, hub normal, hub binormal) with
// u = (A - B)/|A - B|; (r, theta, azimuth) = spoke::encode(A, B, n, C); lambda = theta / angle
// ABD; plane_normal = u x e with e = cos(azimuth) n + sin(azimuth) (u x n), the unit normal of
// the plane of BA and BC (well defined even when BC is parallel to BA).
//
// Throws InputError (naming `source_name`) on an empty surface, triangle indices out of range,
// non-finite coordinates, or atoms inconsistent with their branch lists.
SpokesSection assign_spokes(const SurfaceMesh& surface, const PlacedMedialAtoms& atoms,
                            const AssignSpokesOptions& options = {},
                            const std::string& source_name = "",
                            AssignSpokesReport* report = nullptr);

}  // namespace vessel::prep
