// Tests of prep/extract_centerline.cpp (with trace_skeleton.cpp and refine_centerline.cpp).
#include "prep/extract_centerline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/error.h"
#include "datasets/synthetic_vessels.h"
#include "prep/cap_holes.h"
#include "prep/voxelize.h"
#include "tests/prep/centerline_accuracy.h"
#include "tests/prep/centerline_test_shapes.h"
#include "tests/prep/input_error_message.h"

namespace vessel::prep {
namespace {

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

// ---------------------------------------------------------------------------------------------
// The synthetic vessels of datasets/ (issue 3's accuracy table).

struct ShapeCase {
  const char* name;
  int ends, junctions, branches;
};

const ShapeCase kShapes[] = {
    {"straight-tube", 2, 0, 1}, {"curved-tube", 2, 0, 1}, {"helix", 2, 0, 1},
    {"stenosis", 2, 0, 1},      {"aneurysm", 2, 0, 1},    {"y-bifurcation", 3, 1, 3},
    {"paper-artificial", 2, 0, 1},
};

// The caps of a synthetic vessel, as cap_holes would record them: the truth's end points and
// normals; the first end (the trunk) is the inlet.
CenterlineCaps caps_of(const datasets::SyntheticVessel& v) {
  CenterlineCaps caps;
  caps.centre = v.truth.end_points;
  caps.normal = v.truth.end_normals;
  caps.kind = VectorXi::Ones(v.truth.end_points.rows());
  caps.kind[0] = 0;
  return caps;
}

class SyntheticVesselCenterline : public ::testing::TestWithParam<ShapeCase> {};

TEST_P(SyntheticVesselCenterline, CappedWithCapCentres) {
  const ShapeCase& c = GetParam();
  const datasets::SyntheticVessel v = datasets::make_synthetic_vessel(c.name, true);
  const DistanceField field = voxelize(v.surface);
  CenterlineReport rep;
  const CenterlineSection cl = extract_centerline(field, caps_of(v), {}, &rep);
  std::string why;
  ASSERT_TRUE(test::well_formed(cl, &why)) << why;
  EXPECT_EQ(cl.end_points.size(), c.ends);
  EXPECT_EQ(cl.junctions.size(), c.junctions);
  EXPECT_EQ(cl.branch_count(), c.branches);
  // Capped ends end exactly at the cap centres, in cap order.
  ASSERT_EQ(cl.end_points.size(), v.truth.end_points.rows());
  for (Eigen::Index e = 0; e < cl.end_points.size(); ++e) {
    EXPECT_LT((cl.points.row(cl.end_points[e]) - v.truth.end_points.row(e)).norm(), 1e-9);
    EXPECT_EQ(cl.end_kind[e], e == 0 ? 0 : 1);
    EXPECT_NEAR((cl.end_normals.row(e) - v.truth.end_normals.row(e)).norm(), 0.0, 1e-9);
  }
  // A junction is within a radius of the true one.
  for (Eigen::Index j = 0; j < cl.junctions.size() && j < v.truth.junctions.rows(); ++j)
    EXPECT_LT((cl.points.row(cl.junctions[j]) - v.truth.junctions.row(j)).norm(), cl.radius[cl.junctions[j]]);
  const test::CenterlineAccuracy a = test::measure_accuracy(cl, v.truth);
  print(c.name, a, rep);
  expect_accurate(a);
}

TEST_P(SyntheticVesselCenterline, FreeEndsWithoutCaps) {
  const ShapeCase& c = GetParam();
  const datasets::SyntheticVessel v = datasets::make_synthetic_vessel(c.name, true);
  const DistanceField field = voxelize(v.surface);
  CenterlineReport rep;
  const CenterlineSection cl = extract_centerline(field, {}, {}, &rep);
  std::string why;
  ASSERT_TRUE(test::well_formed(cl, &why)) << why;
  EXPECT_EQ(cl.end_points.size(), c.ends);
  EXPECT_EQ(cl.junctions.size(), c.junctions);
  EXPECT_EQ(cl.branch_count(), c.branches);
  EXPECT_EQ(rep.free_ends, c.ends);
  // Each free end lands near a cap centre (the flat end's centre), each centre gets one.
  for (Eigen::Index t = 0; t < v.truth.end_points.rows(); ++t) {
    double best = 1e300;
    for (Eigen::Index e = 0; e < cl.end_points.size(); ++e)
      best = std::min(best, (cl.points.row(cl.end_points[e]) - v.truth.end_points.row(t)).norm());
    EXPECT_LT(best, 0.25 * v.truth.branches[0].radius[0]) << "end " << t;
  }
  const test::CenterlineAccuracy a = test::measure_accuracy(cl, v.truth);
  print((std::string(c.name) + " (free)").c_str(), a, rep);
  expect_accurate(a);
}

TEST_P(SyntheticVesselCenterline, OpenVariantIsRefusedUntilCapped) {
  const ShapeCase& c = GetParam();
  if (std::string(c.name) == "paper-artificial") GTEST_SKIP() << "always capped";
  const datasets::SyntheticVessel open = datasets::make_synthetic_vessel(c.name, false);
  VoxelizeOptions o;
  o.source_name = std::string(c.name) + "-open";
  const std::string msg = error_of([&] { voxelize(open.surface, o); });
  EXPECT_NE(msg.find("open"), std::string::npos) << msg;
  // Capped by cap_holes, its caps lead the centerline to the same ends.
  const CapResult capped = cap_holes(open.surface, o.source_name);
  ASSERT_EQ(capped.caps.size(), static_cast<size_t>(c.ends));
  CenterlineCaps caps;
  caps.centre.resize(c.ends, 3);
  caps.normal.resize(c.ends, 3);
  caps.kind.resize(c.ends);
  for (int k = 0; k < c.ends; ++k) {
    caps.centre.row(k) = capped.caps[static_cast<size_t>(k)].centre;
    caps.normal.row(k) = capped.caps[static_cast<size_t>(k)].normal;
    caps.kind[k] = capped.caps[static_cast<size_t>(k)].kind == CapKind::inlet ? 0 : 1;
  }
  const DistanceField field = voxelize(capped.mesh, o);
  CenterlineReport rep;
  const CenterlineSection cl = extract_centerline(field, caps, {}, &rep);
  EXPECT_EQ(cl.end_points.size(), c.ends);
  EXPECT_EQ(cl.junctions.size(), c.junctions);
  EXPECT_EQ(cl.branch_count(), c.branches);
  const test::CenterlineAccuracy a = test::measure_accuracy(cl, open.truth);
  print((std::string(c.name) + " (open, capped)").c_str(), a, rep);
  expect_accurate(a);
}

INSTANTIATE_TEST_SUITE_P(Shapes, SyntheticVesselCenterline, ::testing::ValuesIn(kShapes),
                         [](const ::testing::TestParamInfo<ShapeCase>& info) {
                           std::string n = info.param.name;
                           for (char& ch : n)
                             if (ch == '-') ch = '_';
                           return n;
                         });

// ---------------------------------------------------------------------------------------------
// Bad input.

TEST(ExtractCenterline, RefusesASphere) {
  const SurfaceMesh sphere = test::uv_sphere(5.0);
  VoxelizeOptions vo;
  vo.source_name = "sphere.stl";
  const DistanceField field = voxelize(sphere, vo);
  CenterlineOptions o;
  o.source_name = "sphere.stl";
  const std::string msg = error_of([&] { extract_centerline(field, {}, o); });
  EXPECT_NE(msg.find("sphere.stl"), std::string::npos) << msg;
  EXPECT_NE(msg.find("no tube-like structure"), std::string::npos) << msg;
}

TEST(ExtractCenterline, RefusesAFlatPlate) {
  const SurfaceMesh plate = test::box(30.0, 30.0, 3.0, 1.0);
  const DistanceField field = voxelize(plate);
  CenterlineOptions o;
  o.source_name = "plate.stl";
  const std::string msg = error_of([&] { extract_centerline(field, {}, o); });
  EXPECT_NE(msg.find("no tube-like structure"), std::string::npos) << msg;
  EXPECT_NE(msg.find("flat"), std::string::npos) << msg;
}

TEST(ExtractCenterline, AcceptsASquareBarButNotAThinBox) {
  // A square bar is tube-like (a square cross-section); a box 8 times wider than thick is not.
  {
    const DistanceField field = voxelize(test::box(4.0, 4.0, 40.0, 0.5));
    const CenterlineSection cl = extract_centerline(field);
    EXPECT_EQ(cl.branch_count(), 1);
    EXPECT_EQ(cl.end_points.size(), 2);
  }
  const DistanceField field = voxelize(test::box(32.0, 4.0, 40.0, 1.0));
  EXPECT_NE(error_of([&] { extract_centerline(field); }).find("no tube-like structure"), std::string::npos);
}

TEST(ExtractCenterline, RefusesACapThatIsNotOnTheVessel) {
  const SurfaceMesh tube = test::straight_tube(2.0, 30.0);
  const DistanceField field = voxelize(tube);
  CenterlineCaps caps = two_caps(Vector3d(0, 0, 0), Vector3d(0, 0, -1), Vector3d(20, 0, 30), Vector3d(0, 0, 1));
  std::string msg = error_of([&] { extract_centerline(field, caps); });
  EXPECT_NE(msg.find("cap 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not on the vessel"), std::string::npos) << msg;
  caps = two_caps(Vector3d(0, 0, 0), Vector3d(0, 0, -1), Vector3d(0, 0, 30), Vector3d(0, 0, 1));
  caps.kind[1] = 7;
  msg = error_of([&] { extract_centerline(field, caps); });
  EXPECT_NE(msg.find("kind 7"), std::string::npos) << msg;
  caps.kind.resize(1);
  EXPECT_NE(error_of([&] { extract_centerline(field, caps); }).find("one row per cap"), std::string::npos);
}

// A tube of radius 3 mm with a 0.25 mm neck in the middle: the automatic voxel size follows
// the 5% quantile of the radii, which the short neck does not reach, so the neck is thinner
// than two voxels and the interior falls apart. Refused, naming a voxel size, with or without
// caps; at that voxel size it works.
TEST(ExtractCenterline, RefusesAVesselThinnerThanTwoVoxels) {
  const double L = 30.0;
  auto radius = [](double z) {
    const double d = std::abs(z - 15.0);
    if (d < 0.4) return 0.25;
    if (d > 1.0) return 3.0;
    return 0.25 + 2.75 * 0.5 * (1.0 - std::cos(M_PI * (d - 0.4) / 0.6));
  };
  // Off the voxel grid (no voxel centre in the neck: the interior falls apart) and on it (the
  // axis runs through voxel centres: a neck one voxel wide).
  double suggested = 0.0;
  for (const Vector3d& offset : {Vector3d(0.23, 0.17, 0.0), Vector3d(0.0, 0.0, 0.0)}) {
    const SurfaceMesh necked = test::swept_tube([&](double z) { return Vector3d(offset + Vector3d(0, 0, z)); },
                                                L, radius, 241, 48, true);
    VoxelizeReport vrep;
    const DistanceField field = voxelize(necked, {}, &vrep);
    ASSERT_GT(vrep.voxel_size_mm, 0.25);  // the neck is below one voxel
    CenterlineOptions o;
    o.source_name = "necked.stl";
    std::string msg = error_of([&] { extract_centerline(field, {}, o); });
    EXPECT_NE(msg.find("necked.stl"), std::string::npos) << msg;
    EXPECT_NE(msg.find("thinner than two voxels"), std::string::npos) << msg;
    ASSERT_NE(msg.find("--voxel-size"), std::string::npos) << msg;
    suggested = std::stod(msg.substr(msg.find("--voxel-size") + 13));
    EXPECT_LE(suggested, 0.125);
    const CenterlineCaps caps = two_caps(offset, Vector3d(0, 0, -1), offset + Vector3d(0, 0, L),
                                         Vector3d(0, 0, 1));
    msg = error_of([&] { extract_centerline(field, caps, o); });
    EXPECT_NE(msg.find("thinner than two voxels"), std::string::npos) << msg;
  }
  const SurfaceMesh necked =
      test::swept_tube([](double z) { return Vector3d(0, 0, z); }, L, radius, 241, 48, true);
  const CenterlineCaps caps = two_caps(Vector3d(0, 0, 0), Vector3d(0, 0, -1), Vector3d(0, 0, L),
                                       Vector3d(0, 0, 1));
  CenterlineOptions o;
  // At the suggested voxel size the neck holds voxels and the centerline runs through it.
  VoxelizeOptions vo;
  vo.voxel_size_mm = suggested;
  const DistanceField fine = voxelize(necked, vo);
  const CenterlineSection cl = extract_centerline(fine, caps, o);
  EXPECT_EQ(cl.branch_count(), 1);
  double thinnest = 1e9;
  for (Eigen::Index i = 0; i < cl.radius.size(); ++i) thinnest = std::min(thinnest, cl.radius[i]);
  EXPECT_LT(thinnest, 0.35);
}

// ---------------------------------------------------------------------------------------------
// The real aorta (VMTK sample): closed, 6,468 vertices, 12,932 triangles.

TEST(ExtractCenterline, ClosedAortaHasThreeEndsOneJunctionThreeBranches) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  const SurfaceMesh aorta = test::read_binary_stl(path);
  if (aorta.vertices.rows() == 0) GTEST_SKIP() << path << " not found";
  ASSERT_EQ(aorta.vertices.rows(), 6468);
  ASSERT_EQ(aorta.triangles.rows(), 12932);
  VoxelizeReport vrep;
  const DistanceField field = voxelize(aorta, {}, &vrep);
  CenterlineReport rep;
  const CenterlineSection cl = extract_centerline(field, {}, {}, &rep);
  std::string why;
  ASSERT_TRUE(test::well_formed(cl, &why)) << why;
  EXPECT_EQ(cl.end_points.size(), 3);
  EXPECT_EQ(cl.junctions.size(), 1);
  EXPECT_EQ(cl.branch_count(), 3);
  // Radii: the trunk (the widest branch, the root's) ~6-7 mm, the iliacs ~4 mm.
  std::vector<double> median_radius;
  for (int32_t b = 0; b < cl.branch_count(); ++b) {
    std::vector<double> r;
    for (int32_t k = cl.branch_offsets[b]; k < cl.branch_offsets[b + 1]; ++k) r.push_back(cl.radius[cl.branch_points[k]]);
    std::sort(r.begin(), r.end());
    median_radius.push_back(r[r.size() / 2]);
  }
  ASSERT_EQ(median_radius.size(), 3u);
  EXPECT_GT(median_radius[0], 5.5);
  EXPECT_LT(median_radius[0], 8.0);
  for (int b = 1; b < 3; ++b) {
    EXPECT_GT(median_radius[b], 2.5);
    EXPECT_LT(median_radius[b], 5.0);
  }
  // No wandering along the flat ridges of the trunk's flattened sections: the total turning of
  // each branch, between 2 mm chords, stays that of a gently curved vessel. Measured with free ends:
  // 142 / 116 / 125 deg with the ridge anchor of refine_centerline, 125 / 207 / 138 without.
  for (int32_t b = 0; b < cl.branch_count(); ++b) {
    std::vector<Vector3d> chord_points;
    double since = 0;
    for (int32_t k = cl.branch_offsets[b]; k < cl.branch_offsets[b + 1]; ++k) {
      const Vector3d q = cl.points.row(cl.branch_points[k]);
      if (!chord_points.empty()) since += (q - chord_points.back()).norm();
      if (chord_points.empty() || since >= 2.0) chord_points.push_back(q), since = 0;
    }
    double turning = 0;
    for (size_t i = 1; i + 1 < chord_points.size(); ++i) {
      const Vector3d a = (chord_points[i] - chord_points[i - 1]).normalized(), c = (chord_points[i + 1] - chord_points[i]).normalized();
      turning += std::acos(std::clamp(a.dot(c), -1.0, 1.0)) * 180.0 / M_PI;
    }
    std::printf("aorta branch %d: total turning %.0f deg over %zu chords\n", b, turning, chord_points.size());
    EXPECT_LT(turning, 160.0) << "branch " << b;
  }
  std::printf("aorta: voxel %.3f mm, %lld voxels, voxelize %.2f s + %.2f s, skeleton %.2f s, refine %.2f s, "
              "median radii %.2f %.2f %.2f mm, length %.1f mm\n",
              vrep.voxel_size_mm, static_cast<long long>(vrep.active_voxels), vrep.estimate_seconds,
              vrep.voxelize_seconds, rep.skeleton_seconds, rep.refine_seconds, median_radius[0],
              median_radius[1], median_radius[2], rep.total_length_mm);
}

}  // namespace
}  // namespace vessel::prep
