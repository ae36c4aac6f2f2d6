// Stage 2 of issue 3: the filled signed distance field of a closed vessel surface (OpenVDB).
// Units: millimetres, seconds.
#pragma once

#include <cstdint>
#include <string>

#include "common/types.h"
#include "prep/distance_field.h"

namespace vessel::prep {

struct VoxelizeOptions {
  // Voxel edge, mm. 0 = automatic: smallest_radius / voxels_per_radius, where smallest_radius
  // is the smaller of estimate_vessel_radius's 5% quantile and smallest_radius_hint_mm.
  double voxel_size_mm = 0.0;
  double voxels_per_radius = 6.0;
  // Smallest vessel radius known to the caller (e.g. the smallest cap radius), mm. 0 = none.
  double smallest_radius_hint_mm = 0.0;
  // Memory guard: refuse when the estimated number of active voxels exceeds this. ~40 bytes
  // per voxel are used by voxelize and extract_centerline together, so 40 M is ~1.6 GB.
  int64_t max_voxels = 40'000'000;
  double exterior_band_voxels = 3.0;  // exterior narrow band, voxels
  std::string source_name;            // file name for error messages
};

struct VoxelizeReport {
  double voxel_size_mm = 0.0;             // the voxel size used
  bool voxel_size_automatic = false;
  double estimated_smallest_radius_mm = 0.0;  // from estimate_vessel_radius
  double estimated_median_radius_mm = 0.0;
  int64_t bounding_box_voxels = 0;        // bounding box (plus band) / voxel_size^3
  int64_t estimated_voxels = 0;           // enclosed volume / h^3 + area x band / h^2
  int64_t active_voxels = 0;              // actually made
  int64_t interior_voxels = 0;
  double enclosed_volume_mm3 = 0.0;       // from the surface (divergence theorem)
  double surface_area_mm2 = 0.0;
  double estimate_seconds = 0.0;          // radius estimate
  double voxelize_seconds = 0.0;          // meshToVolume
};

// Voxelizes a CLOSED surface (every edge shared by at least two triangles) into a filled signed
// distance field: OpenVDB's meshToVolume, i.e. meshToSignedDistanceField with an unbounded
// interior band (FLT_MAX: every interior voxel holds its distance) and the closest-triangle
// index grid kept for exact distance queries.
//
// Refuses, with InputError naming options.source_name and the fix:
// - an empty surface, NaN/Inf coordinates, a triangle index out of range;
// - an open surface (boundary edges): OpenVDB gives no signed interior on it, so it must be
//   capped first (cap_holes);
// - a voxel size that makes the smallest vessel thinner than two voxels (estimated radius <
//   voxel size), naming the --voxel-size that would work;
// - an estimated voxel count over options.max_voxels, naming the smallest --voxel-size that
//   fits;
// - a surface that encloses no voxel centre.
DistanceField voxelize(const SurfaceMesh& surface, const VoxelizeOptions& options = {},
                       VoxelizeReport* report = nullptr);

// The automatic voxel size for a surface: smallest radius estimate / voxels_per_radius, mm.
double default_voxel_size(const SurfaceMesh& surface, const VoxelizeOptions& options = {});

}  // namespace vessel::prep
