// Quality figures of a tet mesh for the prep report (issue 3, stage 5). Units: mm, degrees.
#pragma once

#include <array>
#include <cstdint>

#include "common/types.h"

namespace vessel::prep {

// A tet is degenerate when |6 V| <= kDegenerateVolumeRatio * L^3, L its longest edge: flat to
// within rounding (a regular tet has 6 V / L^3 = 1/sqrt(2); Mesh_3's worst slivers measured
// here are above 1e-4). Shared by tet_quality and read_tet_mesh.
constexpr double kDegenerateVolumeRatio = 1e-10;

// 6 V / L^3 of one tet (signed; 0.707 for a regular tet), L its longest edge. 0 when L = 0.
double tet_shape_ratio(const Vector3d& p0, const Vector3d& p1, const Vector3d& p2,
                       const Vector3d& p3);

struct TetQuality {
  int64_t tets = 0;
  int64_t nodes = 0;                 // nodes used by at least one tet
  double min_dihedral_deg = 0.0;     // over all 6 interior dihedral angles of every tet
  double max_dihedral_deg = 0.0;
  int64_t inverted_tets = 0;         // signed volume < 0 (and not degenerate)
  int64_t degenerate_tets = 0;       // |6 V| <= kDegenerateVolumeRatio * L^3
  double min_shape_ratio = 0.0;      // smallest 6 V / L^3 (0.707 regular)
  double tet_volume_mm3 = 0.0;       // sum of signed tet volumes
  double surface_volume_mm3 = 0.0;   // enclosed volume of the reference surface (0 if none given)
  double volume_ratio = 0.0;         // tet_volume / surface_volume (0 if no surface given)
  double min_edge_mm = 0.0;          // over the unique edges
  double mean_edge_mm = 0.0;
  double max_edge_mm = 0.0;
  // Histogram of the dihedral angles in 10-degree bins: bin b counts angles in [10b, 10b+10)
  // (180 falls in the last bin) (18).
  std::array<int64_t, 18> dihedral_histogram{};
};

// Computes the figures above. `reference_surface`, if given, is the closed, outward surface
// whose enclosed volume the tets should fill (the capped input surface).
TetQuality tet_quality(const TetMesh& mesh, const SurfaceMesh* reference_surface = nullptr);

// Volume enclosed by a closed, outward-oriented triangle surface, mm^3 (divergence theorem:
// sum over triangles of a·(b×c)/6). Negative if the surface points inward.
double enclosed_volume(const SurfaceMesh& surface);

}  // namespace vessel::prep
