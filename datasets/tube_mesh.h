// Tubes swept along a centre curve: rings of points in the curve's normal planes, carried along
// by a rotation-minimizing (parallel-transport) frame, optionally closed by flat caps.
// The building block of every synthetic vessel except the Y-bifurcation. Units: mm.
#pragma once

#include <functional>
#include <string>

#include <Eigen/Geometry>

#include "datasets/synthetic_vessels.h"

namespace vessel::datasets {

// A centre curve parameterized by arc length s in [0, length], mm.
struct TubeCurve {
  std::function<Vector3d(double)> point;    // centre at arc length s, mm
  std::function<Vector3d(double)> tangent;  // unit tangent at s; empty = central differences
  double length = 0.0;                      // mm
};

// Cross-section radius R(s) of the tube at arc length s, mm. The tube is regular only where
// R(s) < 1 / curvature(s) and |R'(s)| < 1; every shape in this library keeps well inside that.
using RadiusProfile = std::function<double(double)>;

enum class CapStyle {
  concentric,  // concentric rings of about the side's edge length, then a small fan: ~isotropic
  fan,         // one fan from the cap centre to the end ring (the paper vessel's 2 x 30 triangles)
};

struct SweepOptions {
  int ring_points = 48;      // points around each ring
  int ring_count = 0;        // rings along the tube; 0 = spaced so that triangles are ~equilateral
  double max_edge_mm = 0.0;  // > 0: raise ring_points until the widest ring's edges are <= this
  bool capped = true;
  CapStyle cap_style = CapStyle::concentric;
};

// Unit tangent of `curve` at s (the analytic one, or a central difference).
Vector3d curve_tangent(const TubeCurve& curve, double s);

// Sweeps a tube. Vertex layout: ring k (k = 0 .. rings-1, from s = 0 to s = length) holds
// vertices k*ring_points .. (k+1)*ring_points - 1; alternate rings are turned by half a point
// spacing so the side triangles are near-equilateral. Capped: the start cap's vertices, ending
// with its centre, follow the rings, then the end cap's, ending with its centre. The caps lie in
// the end rings' planes (normal to the curve), so the cap centres are exactly the curve's ends.
// The truth is the curve itself, sampled by sample_true_branch. `volume` is the exact enclosed
// volume, the integral of pi R(s)^2 ds (the tube formula; holds while the tube is regular).
SyntheticVessel sweep_tube(const std::string& name, const TubeCurve& curve,
                           const RadiusProfile& radius, const SweepOptions& options);

// The curve sampled at spacing <= max_spacing_mm, with the true maximal-inscribed-sphere radius
// at each sample: the distance from the centre point to the swept surface (minimum over the
// rings of all s', not just R(s), so it is right where the radius changes). The cap planes are
// ignored: at the ends the radius is the tube's, as a distance field of the uncapped tube gives.
TrueBranch sample_true_branch(const TubeCurve& curve, const RadiusProfile& radius,
                              double max_spacing_mm);

}  // namespace vessel::datasets
