// Accuracy of an extracted centerline against an analytic one (issue 3's table): distances
// and radius errors measured away from the ends and junctions (farther than one local radius).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "common/package.h"
#include "datasets/synthetic_vessels.h"

namespace vessel::test {

struct CenterlineAccuracy {
  double mean_distance_over_radius = 0.0;  // extracted point -> true centerline, / true radius
  double max_distance_over_radius = 0.0;
  double max_coverage_over_radius = 0.0;   // true point -> extracted centerline, / true radius
  double radius_mean_abs_error = 0.0;      // |r - r_true| / r_true, mean
  double radius_max_abs_error = 0.0;
  int measured_points = 0;
};

namespace detail {

inline double segment_distance(const Vector3d& p, const Vector3d& a, const Vector3d& b, double* t) {
  const Vector3d ab = b - a;
  const double l2 = ab.squaredNorm();
  double w = l2 > 0.0 ? (p - a).dot(ab) / l2 : 0.0;
  w = std::clamp(w, 0.0, 1.0);
  if (t) *t = w;
  return (p - (a + w * ab)).norm();
}

// Nearest point on the true centerline: distance and the true radius there.
inline double distance_to_truth(const datasets::TrueCenterline& truth, const Vector3d& p, double* r) {
  double best = std::numeric_limits<double>::infinity();
  for (const datasets::TrueBranch& b : truth.branches)
    for (Eigen::Index i = 0; i + 1 < b.points.rows(); ++i) {
      double t = 0.0;
      const double d = segment_distance(p, b.points.row(i), b.points.row(i + 1), &t);
      if (d < best) {
        best = d;
        if (r) *r = (1.0 - t) * b.radius[i] + t * b.radius[i + 1];
      }
    }
  return best;
}

inline double distance_to_extracted(const CenterlineSection& cl, const Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index e = 0; e < cl.edges.rows(); ++e)
    best = std::min(best, segment_distance(p, cl.points.row(cl.edges(e, 0)),
                                           cl.points.row(cl.edges(e, 1)), nullptr));
  return best;
}

// Farther than one local radius from every true end and junction?
inline bool away_from_ends(const datasets::TrueCenterline& truth, const Vector3d& p, double r) {
  for (Eigen::Index i = 0; i < truth.end_points.rows(); ++i)
    if ((p - Vector3d(truth.end_points.row(i))).norm() < 1.0 * r + 1e-9) return false;
  for (Eigen::Index i = 0; i < truth.junctions.rows(); ++i)
    if ((p - Vector3d(truth.junctions.row(i))).norm() < 1.0 * r + 1e-9) return false;
  return true;
}

// Junction radius: a junction's region is as wide as the largest branch radius nearby.
inline double exclusion_radius(const datasets::TrueCenterline& truth, const Vector3d& p, double r) {
  double e = r;
  for (const datasets::TrueBranch& b : truth.branches)
    for (Eigen::Index i = 0; i < b.points.rows(); ++i)
      if ((Vector3d(b.points.row(i)) - p).norm() < 2.0 * b.radius[i]) e = std::max(e, b.radius[i]);
  return e;
}

}  // namespace detail

inline CenterlineAccuracy measure_accuracy(const CenterlineSection& cl,
                                           const datasets::TrueCenterline& truth) {
  CenterlineAccuracy a;
  double sum_d = 0.0, sum_r = 0.0;
  for (Eigen::Index i = 0; i < cl.points.rows(); ++i) {
    const Vector3d p = cl.points.row(i);
    double r = 0.0;
    const double d = detail::distance_to_truth(truth, p, &r);
    if (!detail::away_from_ends(truth, p, detail::exclusion_radius(truth, p, r))) continue;
    ++a.measured_points;
    sum_d += d / r;
    a.max_distance_over_radius = std::max(a.max_distance_over_radius, d / r);
    const double er = std::abs(cl.radius[i] - r) / r;
    sum_r += er;
    a.radius_max_abs_error = std::max(a.radius_max_abs_error, er);
  }
  if (a.measured_points > 0) {
    a.mean_distance_over_radius = sum_d / a.measured_points;
    a.radius_mean_abs_error = sum_r / a.measured_points;
  }
  for (const datasets::TrueBranch& b : truth.branches)
    for (Eigen::Index i = 0; i < b.points.rows(); ++i) {
      const Vector3d p = b.points.row(i);
      if (!detail::away_from_ends(truth, p, detail::exclusion_radius(truth, p, b.radius[i]))) continue;
      a.max_coverage_over_radius =
          std::max(a.max_coverage_over_radius, detail::distance_to_extracted(cl, p) / b.radius[i]);
    }
  return a;
}

// Basic well-formedness of a CenterlineSection (indices, ordering, sharing).
inline bool well_formed(const CenterlineSection& cl, std::string* why) {
  const Eigen::Index n = cl.points.rows();
  auto fail = [&](const std::string& s) { if (why) *why = s; return false; };
  if (cl.radius.size() != n) return fail("radius size");
  if (cl.branch_offsets.size() < 2 || cl.branch_offsets[0] != 0 ||
      cl.branch_offsets[cl.branch_offsets.size() - 1] != cl.branch_points.size())
    return fail("offsets");
  for (Eigen::Index i = 0; i < cl.branch_points.size(); ++i)
    if (cl.branch_points[i] < 0 || cl.branch_points[i] >= n) return fail("branch point index");
  if (cl.end_kind.size() != cl.end_points.size() || cl.end_normals.rows() != cl.end_points.size())
    return fail("end arrays");
  for (Eigen::Index i = 0; i < cl.radius.size(); ++i)
    if (!(cl.radius[i] > 0.0) || !std::isfinite(cl.radius[i])) return fail("radius not positive");
  if (!cl.points.allFinite()) return fail("non-finite point");
  return true;
}

}  // namespace vessel::test
