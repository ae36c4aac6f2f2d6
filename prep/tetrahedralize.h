// Tetrahedralize the capped vessel surface with CGAL Mesh_3 (issue 3, stage 5).
// Units: millimetres.
//
// All of CGAL Mesh_3 lives in tetrahedralize.cpp: one translation unit with Mesh_3 costs about
// 90 s and 3.4 GB to compile, so no other file may include its headers.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

struct TetrahedralizeOptions {
  // Target tet size, mm. Sets Mesh_3's facet_size, cell_size and (for the protected cap rims)
  // edge_size. 1.5 mm gives about 18k tets and 4k nodes on the 12,932-triangle aorta.
  double tet_size_mm = 1.5;
  // facet_distance = this fraction of tet_size_mm: how far a boundary facet's circumcentre may
  // be from the input surface. Controls how well the tet volume matches the enclosed volume.
  double facet_distance_fraction = 0.1;
  double facet_angle_deg = 25.0;        // lower bound on boundary facet angles (Mesh_3 criterion)
  double cell_radius_edge_ratio = 3.0;  // upper bound on circumradius / shortest edge
  // Protect sharp edges (the cap rims, 90 degrees between a flat cap and the wall) as polyline
  // features so that caps stay flat and rims stay sharp. An edge is sharp when its two faces'
  // normals differ by more than feature_angle_deg.
  // On the closed aorta (smooth, rounded ends) only 4 of its 19,398 edges exceed 60 degrees, so
  // protection changes little there; flat caps made by repair-and-cap have ~90 degree rims.
  bool protect_sharp_edges = true;
  double feature_angle_deg = 60.0;
  // Polylines to protect instead of detecting sharp edges, e.g. the cap rims that repair-and-cap
  // made: each polyline's points (npoint x 3, mm) on the surface's edges, in order; a closed
  // loop repeats its first point at the end. When non-empty, sharp-edge detection is skipped.
  std::vector<MatrixX3d> protected_polylines;
  // Mesh_3's sliver perturbation: on the aorta at 1.5 mm it raises the smallest dihedral angle
  // from 0.7 to 12 degrees for +0.8 s. Exudation adds about 1 s more and did not raise the
  // smallest angle further (measured in /work/notes/tets.md), so it is off by default.
  bool perturb = true;
  bool exude = false;
  // Seed of CGAL's random generators, so that the same input gives the same mesh.
  uint32_t seed = 0;
};

// What Mesh_3 did, for the prep report.
struct TetrahedralizeStats {
  double seconds = 0.0;              // wall time of domain construction + meshing
  int64_t feature_polylines = 0;     // polylines protected (0 if protection is off)
  int64_t sharp_input_edges = 0;     // input edges found sharp at feature_angle_deg
  int64_t triangulation_vertices = 0;  // vertices of Mesh_3's whole triangulation, incl. far points
  int64_t dropped_nodes = 0;         // triangulation vertices used by no tet in the complex
};

// Meshes the volume enclosed by `closed_surface` (closed, manifold, outward counter-clockwise,
// without self-intersections: the output of repair-and-cap, stage 1).
// Returns the tets of the complex, positively oriented ((v1-v0)·((v2-v0)×(v3-v0)) > 0), with only
// the nodes that a tet uses, numbered in order of first use. Deterministic: the same input and
// options give the same mesh, bit for bit.
// Throws InputError (naming `source_name`) when the options are invalid, the surface is empty,
// not closed or has NaN coordinates, a protected polyline has fewer than two points or NaN, or
// Mesh_3 produces no tets (e.g. tet_size_mm far larger than the vessel).
TetMesh tetrahedralize(const SurfaceMesh& closed_surface, const TetrahedralizeOptions& options,
                       const std::string& source_name = "", TetrahedralizeStats* stats = nullptr);

}  // namespace vessel::prep
