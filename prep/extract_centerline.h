// Stage 3 of issue 3: the centerline graph by distance mapping, from a filled distance field.
// Units: millimetres, seconds.
#pragma once

#include <cstdint>
#include <string>

#include "common/package.h"
#include "common/types.h"
#include "prep/distance_field.h"

namespace vessel::prep {

// The caps of the surface, from the repair-and-cap stage (plain arrays, so that this stage
// does not depend on the mesh stage's types). Empty = no caps: every end is a free end.
struct CenterlineCaps {
  MatrixX3d centre;  // centre of each cap, where the centerline must end, mm (ncap x 3)
  MatrixX3d normal;  // outward unit normal of each cap's plane (ncap x 3)
  VectorXi kind;     // 0 = inlet, 1 = outlet (ncap)
};

struct CenterlineOptions {
  // Spacing of the output points along each branch, mm. 0 = min(0.5 mm, a quarter of the
  // smallest branch radius).
  double spacing_mm = 0.0;
  // TEASAR penalty (Bitter et al. 2001; kimimaro's trace.py): the cost of a unit of path length
  // through a voxel is 1 + penalty_scale x (1 - DBF/M)^penalty_power, with DBF the voxel's
  // distance from the boundary and M = 1.01 x the largest DBF.
  // Plus ridge_weight x (M/DBF)^2 (the 1/R^2 of VMTK-style costs): TEASAR's term is flat where
  // DBF > ~M/2, so in a wide or flattened trunk two paths could run side by side; this term
  // keeps every path on the ridge of the distance field there.
  double penalty_scale = 5000.0;
  double penalty_power = 16.0;
  double ridge_weight = 1.0;
  // A free end (an extremity without a cap) becomes a branch only when its excess length (its
  // geodesic distance from the skeleton minus the inscribed radius where it attaches) is at least
  // min_branch_over_parent_radius x that radius and min_branch_over_radius x its own radius.
  // Shorter bumps are spurs and stop the search.
  double min_branch_over_parent_radius = 1.0;
  double min_branch_over_radius = 2.0;
  int max_branches = 256;
  // Tube-likeness: refuse when the median cross-section elongation (widest over narrowest chord
  // in the normal plane) exceeds this (a plate), or when the total centerline length is below
  // min_length_over_radius x the largest radius (a sphere).
  double max_elongation = 3.0;
  double min_length_over_radius = 3.0;
  std::string source_name;  // file name for error messages
};

struct CenterlineReport {
  int64_t interior_voxels = 0;     // voxels the paths run through
  double voxel_size_mm = 0.0;
  double spacing_mm = 0.0;          // output spacing used
  int32_t end_points = 0, junctions = 0, branches = 0;
  int32_t points = 0;
  int32_t free_ends = 0;            // end points found as extremities (no cap)
  int32_t rejected_spurs = 0;       // extremity candidates refused as spurs (0 or 1: the search stops)
  double median_elongation = 0.0;   // of the initial skeleton's cross-sections
  double total_length_mm = 0.0;
  double min_radius_mm = 0.0, max_radius_mm = 0.0;
  double skeleton_seconds = 0.0;    // interior voxels, Dijkstra, tracing, graph
  double refine_seconds = 0.0;      // sub-voxel refinement, smoothing, resampling, radii
};

// Extracts the centerline graph of the vessel whose filled distance field is `field` (from
// voxelize), after Zhou & Toga (1999) and TEASAR (Sato et al. 2000, Bitter et al. 2001):
//  1. DBF = -SDF at the interior voxels (26-connected).
//  2. Source: the first inlet cap (else the first cap; with no caps, TEASAR's root: the voxel
//     geodesically farthest from the deepest voxel).
//  3. Penalized Dijkstra from the source (cost above): its shortest-path tree is the skeleton.
//     Paths from every cap to the source are traced through it; paths that share a trunk share
//     its voxels, so the union is a tree.
//  4. Free ends: repeatedly, the interior voxel that is farthest (geodesically) outside the
//     inscribed spheres of the skeleton so far becomes an end point if it passes the spur test;
//     its path is traced like a cap's.
//  5. Graph: end points are the leaves and the root, junctions the voxels where paths merge
//     (junctions closer than their radius are merged). Each junction is moved to the deepest
//     point of its region (3-D maximum of the exact distance near the merge voxel).
//  6. Geometry per branch: smoothed, resampled at `spacing`, then each point moved to the
//     maximum of the exact distance to the surface in its normal plane (pattern search), twice,
//     with tangents re-estimated; lightly smoothed and resampled again. A capped end ends
//     exactly at the cap centre (within one cap radius the centerline is the cap's axis line);
//     a free end is trimmed by ~2.5 end radii and extended along its tangent to the surface.
//  7. Radius: the exact distance to the surface at each point (the maximal inscribed sphere
//     radius); in the end zones, where the cap limits that sphere, the in-plane inscribed
//     radius instead.
//
// Output: a CenterlineSection. Branches run away from the source. End points list the caps in
// the input order, then the free ends (the root first when it is free). end_kind 0/1 for caps,
// 2 for free ends; end_normals the cap normal, zero for a free end.
//
// Throws InputError (naming options.source_name) when: the caps are malformed, a cap centre is
// not on the vessel, a cap cannot be reached from the source (the interior is split at this
// voxel size), the vessel is thinner than two voxels, or the shape has no tube-like structure
// (cross-sections flat like a plate, or a centerline short against its radius like a sphere).
CenterlineSection extract_centerline(const DistanceField& field, const CenterlineCaps& caps = {},
                                     const CenterlineOptions& options = {},
                                     CenterlineReport* report = nullptr);

}  // namespace vessel::prep
