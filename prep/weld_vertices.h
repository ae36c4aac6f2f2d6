// Welding of triangle corners that sit at exactly the same position.
#pragma once

#include "common/types.h"

namespace vessel::prep {

// Merges vertices whose coordinates are exactly equal (bit-for-bit as doubles, except that
// +0.0 and -0.0 count as equal). STL files store one vertex per triangle corner, so their
// corners must be welded before the surface has any connectivity; formats that do index
// their vertices come out of the importer de-indexed too.
//
// Exact equality, not a tolerance: it is deterministic, never merges two distinct points of a
// fine mesh, and the corners of one vertex in a scan-derived file are written from one value.
// Coordinates must be finite (import_mesh refuses NaN and Inf before welding).
//
// Inputs:
//   mesh.vertices   #V by 3, mm
//   mesh.triangles  #F by 3, indices into mesh.vertices (std::invalid_argument if out of range)
// Output: the welded mesh. Its vertices keep the order of their first appearance in
//   mesh.vertices (so the result does not depend on the sort used), triangles keep their order
//   and orientation, and a triangle may become degenerate (two equal indices) if two of its
//   corners coincide. Vertices that no triangle uses are kept (remove them in repair_mesh).
//   If new_index is given, it receives for each input vertex its index in the output (#V).
SurfaceMesh weld_vertices(const SurfaceMesh& mesh, VectorXi* new_index = nullptr);

}  // namespace vessel::prep
