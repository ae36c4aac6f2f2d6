// Repair of a scan-derived surface, under a documented policy: each problem is either fixed,
// with a warning saying exactly what was done, or refused with an InputError.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "common/types.h"
#include "prep/analyze_mesh.h"

namespace vessel::prep {

// What to do with each problem. Defaults suit a segmented vessel: fix what has one obvious
// fix, refuse what would need a guess. Table in prep/README.md ("Mesh repair policy").
//
//   problem                                   flag (default)                     if true / if false
//   NaN / Inf coordinate, index out of range  (none)                             always refused
//   unreferenced vertices                     (none)                             always removed
//   degenerate triangle (repeated index or    remove_degenerate (true)           removed (the crack a zero-area
//     exactly zero area)                                                          one leaves is closed) / refused
//   duplicated triangle (same 3 vertices)     remove_duplicate_faces (true)      later copies removed / refused
//   fin (open patch hanging off a             remove_fins (true)                 removed / refused as non-manifold
//     non-manifold edge)
//   non-manifold edge (> 2 triangles)         (none)                             always refused
//   non-manifold vertex (several fans)        split_non_manifold_vertices (false) split, one copy per fan / refused
//   several connected components              keep_largest_component (true)      largest kept / all kept
//   inconsistent or inward orientation        fix_orientation (true)             made consistent and outward / refused
//   self-intersection                         refuse_self_intersections (true)   refused / kept with a warning
//   open ends (boundary loops)                (none)                             kept: cap_holes closes them
struct RepairPolicy {
  bool remove_degenerate = true;
  bool remove_duplicate_faces = true;
  bool remove_fins = true;
  bool split_non_manifold_vertices = false;
  bool keep_largest_component = true;
  bool fix_orientation = true;
  bool check_self_intersections = true;    // false skips the CGAL test entirely
  bool refuse_self_intersections = true;
};

struct RepairResult {
  SurfaceMesh mesh;                       // repaired: vertices #V by 3 (mm), triangles #F by 3, outward
  std::vector<std::string> warnings;      // what was done, one line each, in order
  MeshReport report;                      // analyze_mesh(mesh)
  // Intersecting triangle pairs of `mesh` (only when they are allowed by the policy), from
  // find_self_intersections.
  std::vector<std::pair<int32_t, int32_t>> self_intersections;
};

// Repairs `mesh` (vertices #V by 3 in mm, triangles #F by 3) following `policy`, in this order:
// validate, drop unreferenced vertices, degenerate triangles, duplicated triangles, fins,
// non-manifold edges and vertices, components, orientation, self-intersections. `file` names
// the input in messages. Open ends are kept (cap_holes closes them).
//
// Orientation: triangles are made consistent by a breadth-first walk over shared edges
// (keeping the lowest-numbered triangle's orientation), then each component is reversed if
// its signed volume (open ends closed by a fan, see analyze_mesh) is negative.
//
// Throws vessel::InputError(file, where, problem) for what the policy refuses, e.g.
//   "aorta.stl: non-manifold edge between vertices 12 and 40 at (1.5, 2, 3) mm: 3 triangles share it (1 such edge)"
RepairResult repair_mesh(const SurfaceMesh& mesh, const RepairPolicy& policy = {},
                         const std::string& file = "");

}  // namespace vessel::prep
