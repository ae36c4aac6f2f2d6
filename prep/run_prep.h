// The whole prep pipeline behind `vessel-prep`: from a vessel surface (or a user's tet mesh) to a
// simulation package. Stages (prep/README.md): import, repair and cap, voxelize, centerline,
// tetrahedralize, medial atoms and spokes, visual binding, package.
#pragma once

#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "common/package.h"

namespace vessel::prep {

struct PrepOptions {
  double voxel_size_mm = 0.0;   // 0 = automatic: a fraction of the smallest vessel radius
  double atom_spacing_mm = 0.0; // 0 = automatic: from the mean radius (prep/place_medial_atoms.h)
  double tet_size_mm = 0.0;     // 0 = automatic: from the smallest vessel radius
  // Keep the input surface as the tet mesh's boundary (prep/tetrahedralize_keeping_surface.h)
  // instead of letting Mesh_3 re-sample it; tet_size_mm is then the interior lattice spacing.
  bool keep_surface = false;
  double max_voxels = 80e6;     // memory guard of the voxelization (about 40 bytes a voxel)
  bool keep_largest_component = true;   // otherwise several components are refused
  bool allow_self_intersections = false;  // refused by default: OpenVDB tolerates them, physics does not
  // Called with one line per stage event ("[3/8] voxelize: 2.0 M voxels at 0.20 mm ... 1.9 s").
  std::function<void(const std::string&)> progress;
};

struct PrepResult {
  Package package;
  // The report of `vessel-prep --report`: total_seconds, peak_rss_mb, stages [{name, seconds}],
  // counts, quality, parameters, warnings.
  nlohmann::json report;
};

// Runs every stage on `input_path`. Throws InputError naming the file and the problem; nothing is
// written here (the caller writes the package atomically).
PrepResult run_prep(const std::string& input_path, const PrepOptions& options);

}  // namespace vessel::prep
