// Bind the full-resolution input surface to the simulation surface (issue 3, stage 5: "keep the
// input surface too, as a visual surface mapped onto the simulation surface (barycentric)").
// Units: millimetres.
#pragma once

#include <cstdint>
#include <string>

#include "common/package.h"
#include "common/types.h"

namespace vessel::prep {

// How far the visual surface is from the simulation surface, for the prep report.
struct BindVisualStats {
  double max_abs_offset_mm = 0.0;   // largest |normal offset|: the worst visual-vertex deviation
  double mean_abs_offset_mm = 0.0;
  int64_t outside_projections = 0;  // vertices whose projection falls outside their triangle
};

// For each visual vertex p: the closest simulation-surface triangle (a, b, c) (CGAL AABB tree),
// the barycentric coordinates (la, lb, lc) of p's projection onto that triangle's PLANE, and the
// signed offset h along the triangle's unit normal n = (b-a)×(c-a)/|...| (outward, so h > 0 is
// outside the simulation surface). Then, exactly up to rounding,
//     p = la a + lb b + lc c + h n,
// and the same formula on the deformed simulation surface carries the visual vertex along.
// When the closest point is on an edge or corner, the projection lies just outside the triangle
// and one coordinate is slightly negative; that keeps the identity above exact.
// Throws InputError (naming `file`) for an empty or degenerate (zero-area) simulation triangle,
// an index out of range, or NaN coordinates.
VisualSurfaceSection bind_visual_surface(const SurfaceMesh& visual, const SurfaceSection& simulation,
                                         const std::string& file = "",
                                         BindVisualStats* stats = nullptr);

// The visual vertices placed on a (possibly deformed) simulation surface with the formula above
// (nvis x 3, mm). `simulation_vertices` has the simulation surface's vertex count and numbering.
MatrixX3d place_visual_vertices(const VisualSurfaceSection& binding,
                                const MatrixX3d& simulation_vertices,
                                const MatrixX3i& simulation_triangles);

}  // namespace vessel::prep
