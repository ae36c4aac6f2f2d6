// Synthetic vessels whose centerline and radius are known analytically: the accuracy tests of
// prep and the runtime's benchmark scenes are built on them. Units: mm.
#pragma once

#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::datasets {

// One branch of the true centerline, densely sampled (spacing <= 0.1 x radius), in order from
// the branch's start to its end.
struct TrueBranch {
  MatrixX3d points;  // centerline samples, mm (n x 3)
  VectorXd radius;   // true lumen radius at each sample, mm (n)
};

// The analytic answer that prep must find.
struct TrueCenterline {
  std::vector<TrueBranch> branches;
  MatrixX3d end_points;   // where the centerline ends: cap centres, mm (nend x 3)
  MatrixX3d junctions;    // junction positions, mm (njunction x 3)
  MatrixX3d end_normals;  // outward normal of each end's cap plane, unit (nend x 3)
};

struct SyntheticVessel {
  std::string name;        // e.g. "straight-tube", "y-bifurcation-open"
  SurfaceMesh surface;     // closed and outward-oriented if capped; open ends otherwise
  bool capped = true;
  TrueCenterline truth;
  // Volume enclosed by the capped shape, mm^3: analytic for the swept tubes (integral of
  // pi R(s)^2 ds), adaptive quadrature of the implicit shape for the Y-bifurcation. The same
  // number for the open variant (the volume its capping should give back).
  double volume = 0.0;
};

// Shared knobs. Resolution is chosen so that prep at its default voxel size resolves the tube.
struct TubeOptions {
  bool capped = true;
  int ring_points = 48;        // points around each ring
  double max_edge_mm = 0.0;    // 0 = chosen from the radius
};

// The shapes of issue 3's accuracy table. Radii and lengths are fixed, documented in the .cpp
// and in datasets/README.md.
SyntheticVessel straight_tube(const TubeOptions& options = {});
SyntheticVessel curved_tube(const TubeOptions& options = {});   // torus arc
SyntheticVessel helix(const TubeOptions& options = {});
SyntheticVessel stenosis(const TubeOptions& options = {});      // radius narrowing to 40%
SyntheticVessel aneurysm(const TubeOptions& options = {});      // a bulge on a straight tube
SyntheticVessel y_bifurcation(const TubeOptions& options = {});

// The paper's artificial blood vessel (section 4): a curved tube with exactly 1,142 surface
// points (38 rings of 30 plus two cap centres) and 2,280 triangles. Always capped.
SyntheticVessel paper_artificial_vessel();

// Every shape above by name ("straight-tube", "curved-tube", "helix", "stenosis", "aneurysm",
// "y-bifurcation", "paper-artificial"), capped or open. Throws std::invalid_argument on an
// unknown name.
std::vector<std::string> synthetic_vessel_names();
SyntheticVessel make_synthetic_vessel(const std::string& name, bool capped = true);
// The same with the resolution knobs too (options.capped chooses the variant). The paper vessel
// ignores ring_points and max_edge_mm: its counts are fixed.
SyntheticVessel make_synthetic_vessel(const std::string& name, const TubeOptions& options);

// One line describing a shape's size, e.g. "straight tube, radius 4 mm, length 80 mm".
// Throws std::invalid_argument on an unknown name.
std::string synthetic_vessel_description(const std::string& name);

}  // namespace vessel::datasets
