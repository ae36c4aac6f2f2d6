// Tetrahedralization that keeps the input surface as the tet mesh's boundary, vertex for vertex
// and triangle for triangle (`vessel-prep --keep-surface`). Mesh_3 (prep/tetrahedralize.h) always
// re-samples the boundary; this is for inputs whose surface must stay the simulation surface, such
// as the paper's artificial vessel with its 1,142 surface points.
//
// Method: the 3D Delaunay triangulation (CGAL) of the surface vertices plus interior points on a
// body-centred cubic lattice of spacing `interior_spacing_mm` (points closer than
// `surface_clearance` x spacing to the surface are dropped), keeping the tets whose centroid is
// inside. This recovers the surface exactly when each surface triangle is a Delaunay facet, which
// holds for well-shaped tube meshes (rings staggered, caps as fans); otherwise it refuses with the
// number of missing triangles rather than returning a different boundary.
#pragma once

#include <cstdint>
#include <string>

#include "common/types.h"

namespace vessel::prep {

struct KeepSurfaceOptions {
  double interior_spacing_mm = 1.5;  // BCC lattice cell edge, mm
  double surface_clearance = 0.6;    // drop lattice points closer than this x spacing to the surface
  double min_shape_ratio = 1e-4;     // 6V/L^3 below which a boundary sliver is dropped (flat tets on the hull)
};

struct KeepSurfaceStats {
  int64_t interior_points = 0;       // lattice points inserted
  int64_t dropped_slivers = 0;       // flat tets removed between boundary facets
  double seconds = 0.0;
};

// `closed_surface`: closed, manifold, outward (#V by 3 mm, #F by 3). Returns nodes whose first #V
// rows are the surface vertices in their input order, and positively oriented tets. Throws
// InputError naming `source_name` when a surface triangle is not recovered.
TetMesh tetrahedralize_keeping_surface(const SurfaceMesh& closed_surface, const KeepSurfaceOptions& options,
                                       const std::string& source_name = "", KeepSurfaceStats* stats = nullptr);

}  // namespace vessel::prep
