// Tests of prep/extract_centerline.cpp (with trace_skeleton.cpp and refine_centerline.cpp).
#include "prep/extract_centerline.h"

#include <cmath>
#include <cstdio>
#include <functional>

#include <gtest/gtest.h>

#include "common/error.h"
#include "prep/voxelize.h"
#include "tests/prep/centerline_accuracy.h"
#include "tests/prep/centerline_test_shapes.h"

namespace vessel::prep {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// A straight tube's truth: the z axis; the radius is the 48-gon's inscribed radius.
datasets::TrueCenterline straight_truth(double r, double L) {
  datasets::TrueCenterline t;
  datasets::TrueBranch b;
  const int n = 201;
  b.points.resize(n, 3);
  b.radius.resize(n);
  for (int i = 0; i < n; ++i) {
    b.points.row(i) = Vector3d(0, 0, L * i / (n - 1));
    b.radius[i] = r * std::cos(M_PI / 48);
  }
  t.branches.push_back(b);
  t.end_points.resize(2, 3);
  t.end_points << 0, 0, 0, 0, 0, L;
  return t;
}

CenterlineCaps two_caps(const Vector3d& c0, const Vector3d& n0, const Vector3d& c1, const Vector3d& n1) {
  CenterlineCaps caps;
  caps.centre.resize(2, 3);
  caps.normal.resize(2, 3);
  caps.kind.resize(2);
  caps.centre << c0.transpose(), c1.transpose();
  caps.normal << n0.transpose(), n1.transpose();
  caps.kind << 0, 1;
  return caps;
}

void print(const char* name, const test::CenterlineAccuracy& a, const CenterlineReport& rep) {
  std::printf("%-28s mean d/r %.4f  max d/r %.4f  cover %.4f  radius MAE %.4f (max %.4f)  n=%d  "
              "voxels %lld  times %.3f + %.3f s\n",
              name, a.mean_distance_over_radius, a.max_distance_over_radius,
              a.max_coverage_over_radius, a.radius_mean_abs_error, a.radius_max_abs_error,
              a.measured_points, static_cast<long long>(rep.interior_voxels), rep.skeleton_seconds,
              rep.refine_seconds);
}

void expect_accurate(const test::CenterlineAccuracy& a) {
  EXPECT_GT(a.measured_points, 10);
  EXPECT_LE(a.mean_distance_over_radius, 0.05);
  EXPECT_LE(a.max_distance_over_radius, 0.15);
  EXPECT_LE(a.max_coverage_over_radius, 0.15);
  EXPECT_LE(a.radius_mean_abs_error, 0.05);
}

TEST(ExtractCenterline, StraightCappedTube) {
  const double r = 2.0, L = 30.0;
  const SurfaceMesh tube = test::straight_tube(r, L);
  const DistanceField field = voxelize(tube);
  const CenterlineCaps caps = two_caps(Vector3d(0, 0, 0), Vector3d(0, 0, -1), Vector3d(0, 0, L),
                                       Vector3d(0, 0, 1));
  CenterlineReport rep;
  const CenterlineSection cl = extract_centerline(field, caps, {}, &rep);
  std::string why;
  ASSERT_TRUE(test::well_formed(cl, &why)) << why;
  EXPECT_EQ(cl.end_points.size(), 2);
  EXPECT_EQ(cl.junctions.size(), 0);
  EXPECT_EQ(cl.branch_count(), 1);
  // Ends exactly at the cap centres, in cap order, with their kinds and normals.
  EXPECT_LT((Vector3d(cl.points.row(cl.end_points[0])) - Vector3d(0, 0, 0)).norm(), 1e-12);
  EXPECT_LT((Vector3d(cl.points.row(cl.end_points[1])) - Vector3d(0, 0, L)).norm(), 1e-12);
  EXPECT_EQ(cl.end_kind[0], 0);
  EXPECT_EQ(cl.end_kind[1], 1);
  EXPECT_NEAR(cl.end_normals(1, 2), 1.0, 1e-12);
  // Branch 0 runs from the inlet.
  EXPECT_EQ(cl.branch_points[0], cl.end_points[0]);
  const test::CenterlineAccuracy a = test::measure_accuracy(cl, straight_truth(r, L));
  print("straight-tube (caps)", a, rep);
  expect_accurate(a);
  // Uniform spacing.
  for (Eigen::Index e = 0; e < cl.edges.rows(); ++e)
    EXPECT_NEAR((cl.points.row(cl.edges(e, 0)) - cl.points.row(cl.edges(e, 1))).norm(), rep.spacing_mm,
                0.2 * rep.spacing_mm);
}

TEST(ExtractCenterline, StraightTubeWithoutCapsFindsTwoFreeEnds) {
  const double r = 2.0, L = 30.0;
  const SurfaceMesh tube = test::straight_tube(r, L);
  const DistanceField field = voxelize(tube);
  CenterlineReport rep;
  const CenterlineSection cl = extract_centerline(field, {}, {}, &rep);
  std::string why;
  ASSERT_TRUE(test::well_formed(cl, &why)) << why;
  ASSERT_EQ(cl.end_points.size(), 2);
  EXPECT_EQ(cl.junctions.size(), 0);
  EXPECT_EQ(cl.branch_count(), 1);
  EXPECT_EQ(cl.end_kind[0], 2);
  EXPECT_EQ(cl.end_kind[1], 2);
  EXPECT_EQ(cl.end_normals.norm(), 0.0);
  // The free ends land on the flat ends' centres.
  for (int k = 0; k < 2; ++k) {
    const Vector3d e = cl.points.row(cl.end_points[k]);
    const double to_end = std::min(e.norm(), (e - Vector3d(0, 0, L)).norm());
    EXPECT_LT(to_end, 0.15 * r) << e.transpose();
  }
  const test::CenterlineAccuracy a = test::measure_accuracy(cl, straight_truth(r, L));
  print("straight-tube (free ends)", a, rep);
  expect_accurate(a);
}

}  // namespace
}  // namespace vessel::prep
