// The swept-tube shapes, the paper's artificial vessel, and the registry by name.
// The Y-bifurcation is in datasets/y_bifurcation.cpp. Units: mm.
//
// Sizes (also in datasets/README.md), chosen like a medium artery:
//   straight-tube    radius 4, length 80, along +x from the origin
//   curved-tube      radius 4, a 120 degree arc of radius 40 in the xy-plane (length 83.8)
//   helix            radius 3, 1.5 turns of a helix of radius 8 and pitch 16 about z (length 79.1)
//   stenosis         radius 4, length 80, narrowing to 40% (1.6) at s = 40 (Gaussian, sigma 6)
//   aneurysm         radius 4, length 80, bulging to 175% (7.0) at s = 40 (Gaussian, sigma 8)
//   paper-artificial radius 4, a 1 rad arc of radius 60 (length 60), 38 rings of 30 + 2 centres
#include "datasets/synthetic_vessels.h"

#include <cmath>
#include <stdexcept>

#include "datasets/tube_mesh.h"

namespace vessel::datasets {
namespace {

constexpr double kPi = 3.14159265358979323846;

SweepOptions sweep_options(const TubeOptions& options) {
  SweepOptions sweep;
  sweep.ring_points = options.ring_points;
  sweep.max_edge_mm = options.max_edge_mm;
  sweep.capped = options.capped;
  return sweep;
}

std::string variant_name(const std::string& base, bool capped) {
  return capped ? base : base + "-open";
}

// Straight axis along +x from the origin.
TubeCurve straight_curve(double length) {
  TubeCurve curve;
  curve.point = [](double s) { return Vector3d(s, 0.0, 0.0); };
  curve.tangent = [](double) { return Vector3d(1.0, 0.0, 0.0); };
  curve.length = length;
  return curve;
}

// Circular arc of radius `bend` in the xy-plane, starting at the origin heading +x, turning
// towards +y.
TubeCurve arc_curve(double bend, double angle) {
  TubeCurve curve;
  curve.point = [bend](double s) {
    return Vector3d(bend * std::sin(s / bend), bend * (1.0 - std::cos(s / bend)), 0.0);
  };
  curve.tangent = [bend](double s) { return Vector3d(std::cos(s / bend), std::sin(s / bend), 0.0); };
  curve.length = bend * angle;
  return curve;
}

// Gaussian bump of height `amplitude` (relative) at the middle of a straight tube.
RadiusProfile gaussian_profile(double nominal, double amplitude, double centre, double sigma) {
  return [=](double s) {
    const double u = (s - centre) / sigma;
    return nominal * (1.0 + amplitude * std::exp(-0.5 * u * u));
  };
}

RadiusProfile constant_profile(double r) {
  return [r](double) { return r; };
}

}  // namespace

SyntheticVessel straight_tube(const TubeOptions& options) {
  return sweep_tube(variant_name("straight-tube", options.capped), straight_curve(80.0),
                    constant_profile(4.0), sweep_options(options));
}

SyntheticVessel curved_tube(const TubeOptions& options) {
  return sweep_tube(variant_name("curved-tube", options.capped), arc_curve(40.0, 2.0 * kPi / 3.0),
                    constant_profile(4.0), sweep_options(options));
}

SyntheticVessel helix(const TubeOptions& options) {
  // Helix of radius a and pitch 2 pi b about +z, by arc length: curvature a / (a^2 + b^2)
  // = 0.114 / mm, so the tube radius 3 is well under the 8.8 mm radius of curvature, and turns
  // 16 mm apart never touch.
  const double a = 8.0, b = 16.0 / (2.0 * kPi), c = std::sqrt(a * a + b * b);
  TubeCurve curve;
  curve.point = [=](double s) {
    return Vector3d(a * std::cos(s / c), a * std::sin(s / c), b * s / c);
  };
  curve.tangent = [=](double s) {
    return Vector3d(-a * std::sin(s / c) / c, a * std::cos(s / c) / c, b / c);
  };
  curve.length = 1.5 * 2.0 * kPi * c;
  return sweep_tube(variant_name("helix", options.capped), curve, constant_profile(3.0),
                    sweep_options(options));
}

SyntheticVessel stenosis(const TubeOptions& options) {
  return sweep_tube(variant_name("stenosis", options.capped), straight_curve(80.0),
                    gaussian_profile(4.0, -0.6, 40.0, 6.0), sweep_options(options));
}

SyntheticVessel aneurysm(const TubeOptions& options) {
  return sweep_tube(variant_name("aneurysm", options.capped), straight_curve(80.0),
                    gaussian_profile(4.0, 0.75, 40.0, 8.0), sweep_options(options));
}

namespace {

// The paper's section 4 vessel: 38 rings of 30 points on a gentle arc; the caps are single fans
// so that the counts come out at exactly 1,142 points and 2,280 triangles.
SyntheticVessel paper_vessel(bool capped) {
  SweepOptions sweep;
  sweep.ring_points = 30;
  sweep.ring_count = 38;
  sweep.capped = capped;
  sweep.cap_style = CapStyle::fan;
  return sweep_tube(variant_name("paper-artificial", capped), arc_curve(60.0, 1.0),
                    constant_profile(4.0), sweep);
}

}  // namespace

SyntheticVessel paper_artificial_vessel() { return paper_vessel(true); }

std::vector<std::string> synthetic_vessel_names() {
  return {"straight-tube", "curved-tube", "helix", "stenosis", "aneurysm", "y-bifurcation",
          "paper-artificial"};
}

namespace {

[[noreturn]] void unknown_name(const std::string& name) {
  std::string known;
  for (const std::string& n : synthetic_vessel_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown synthetic vessel '" + name + "' (known: " + known + ")");
}

}  // namespace

SyntheticVessel make_synthetic_vessel(const std::string& name, bool capped) {
  TubeOptions options;
  options.capped = capped;
  return make_synthetic_vessel(name, options);
}

SyntheticVessel make_synthetic_vessel(const std::string& name, const TubeOptions& options) {
  if (name == "straight-tube") return straight_tube(options);
  if (name == "curved-tube") return curved_tube(options);
  if (name == "helix") return helix(options);
  if (name == "stenosis") return stenosis(options);
  if (name == "aneurysm") return aneurysm(options);
  if (name == "y-bifurcation") return y_bifurcation(options);
  // The open paper vessel (1,140 points, 2,220 triangles) is the capped one without its fans.
  if (name == "paper-artificial") return paper_vessel(options.capped);
  unknown_name(name);
}

std::string synthetic_vessel_description(const std::string& name) {
  if (name == "straight-tube") return "straight tube, radius 4 mm, length 80 mm, along +x";
  if (name == "curved-tube") return "torus arc, radius 4 mm, 120 deg of a 40 mm bend radius (83.8 mm)";
  if (name == "helix") return "helix, radius 3 mm, 1.5 turns of radius 8 mm and pitch 16 mm (79.1 mm)";
  if (name == "stenosis") return "straight tube, radius 4 mm, length 80 mm, narrowing to 40% (1.6 mm) mid-way";
  if (name == "aneurysm") return "straight tube, radius 4 mm, length 80 mm, bulging to 175% (7 mm) mid-way";
  if (name == "y-bifurcation") return "trunk radius 5 mm splitting at 60 deg into two daughters of radius 4 mm, 40 mm each";
  if (name == "paper-artificial") return "paper section 4 vessel: radius 4 mm, 60 mm arc, 1,142 points, 2,280 triangles";
  unknown_name(name);
}

}  // namespace vessel::datasets
