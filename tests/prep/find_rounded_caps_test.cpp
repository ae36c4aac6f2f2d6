// find_rounded_caps: ends capped flat whose rims were rounded off (as in the VMTK aorta) are
// found at the free ends of a first centerline; domed (hemispherical) ends are not caps.
#include "prep/find_rounded_caps.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <vector>

#include "prep/extract_centerline.h"
#include "prep/import_mesh.h"
#include "prep/repair_mesh.h"
#include "prep/run_prep.h"
#include "prep/voxelize.h"

using namespace vessel;
using namespace vessel::prep;

namespace {

// A surface of revolution about z: `profile` runs from the bottom pole (r = 0) to the top pole
// (r = 0) as (r, z) pairs; `sectors` points per ring; outward.
SurfaceMesh revolve(const std::vector<std::pair<double, double>>& profile, int sectors) {
  const int nring = int(profile.size()) - 2;  // the two poles are single vertices
  SurfaceMesh m;
  m.vertices.resize(2 + nring * sectors, 3);
  m.vertices.row(0) << 0, 0, profile.front().second;
  for (int i = 0; i < nring; ++i)
    for (int j = 0; j < sectors; ++j) {
      const double a = 2 * M_PI * (j + 0.5 * (i % 2)) / sectors;  // staggered rings
      const auto [r, z] = profile[size_t(i + 1)];
      m.vertices.row(1 + i * sectors + j) << r * std::cos(a), r * std::sin(a), z;
    }
  const int top = 1 + nring * sectors;
  m.vertices.row(top) << 0, 0, profile.back().second;
  std::vector<Eigen::Vector3i> t;
  auto at = [&](int i, int j) { return 1 + i * sectors + ((j % sectors) + sectors) % sectors; };
  for (int j = 0; j < sectors; ++j) t.emplace_back(0, at(0, j + 1), at(0, j));
  for (int i = 0; i + 1 < nring; ++i)
    for (int j = 0; j < sectors; ++j) {
      // Staggered rings: ring i+1 is turned half a sector forward when i is even.
      const int s = i % 2 == 0 ? 0 : 1;
      t.emplace_back(at(i, j), at(i, j + 1), at(i + 1, j - s + 1));
      t.emplace_back(at(i, j), at(i + 1, j - s + 1), at(i + 1, j - s));
    }
  for (int j = 0; j < sectors; ++j) t.emplace_back(top, at(nring - 1, j), at(nring - 1, j + 1));
  m.triangles.resize(Eigen::Index(t.size()), 3);
  for (size_t k = 0; k < t.size(); ++k) m.triangles.row(Eigen::Index(k)) = t[k].transpose();
  return m;
}

// A tube of radius R and length L along z whose flat end caps meet the wall in a fillet of radius
// rho (rho = R gives hemispherical ends).
SurfaceMesh filleted_tube(double R, double L, double rho) {
  std::vector<std::pair<double, double>> p;
  auto end_profile = [&](bool bottom) {
    std::vector<std::pair<double, double>> q;
    const double z0 = bottom ? -rho : L + rho;  // the cap plane
    for (int k = 0; k <= 6; ++k) q.push_back({(R - rho) * k / 6.0, z0});  // flat disk from the pole
    for (int k = 1; k <= 8; ++k) {                                         // quarter-circle fillet
      const double a = 0.5 * M_PI * k / 8.0;
      q.push_back({R - rho + rho * std::sin(a), bottom ? -rho * std::cos(a) : L + rho * std::cos(a)});
    }
    return q;
  };
  std::vector<std::pair<double, double>> bottom = end_profile(true), top = end_profile(false);
  p = bottom;
  if (rho >= R) p.erase(p.begin() + 1, p.begin() + 7);  // no flat part: a hemisphere
  for (int k = 1; k < 40; ++k) p.push_back({R, L * k / 40.0});
  std::vector<std::pair<double, double>> up(top.rbegin(), top.rend());
  if (rho >= R) up.erase(up.end() - 7, up.end() - 1);
  p.insert(p.end(), up.begin(), up.end());
  return revolve(p, 48);
}

CenterlineSection free_centerline(const SurfaceMesh& surface) {
  return extract_centerline(voxelize(surface), {}, {});
}

TEST(FindRoundedCaps, FlatEndsWithRoundedRimsAreCaps) {
  const double R = 4, L = 40, rho = 1.5;
  const SurfaceMesh tube = filleted_tube(R, L, rho);
  const CenterlineSection c = free_centerline(tube);
  ASSERT_EQ(c.end_points.size(), 2);
  const std::vector<RoundedCap> caps = find_rounded_caps(tube, c);
  ASSERT_EQ(caps.size(), 2u);
  for (const RoundedCap& r : caps) {
    const bool top = r.cap.centre.z() > 0.5 * L;
    SCOPED_TRACE(top ? "top" : "bottom");
    // The rim lies on the fillet, so the cap plane is between the wall's end and the flat disk.
    EXPECT_LT(std::hypot(r.cap.centre.x(), r.cap.centre.y()), 0.05 * R);
    const double depth = top ? r.cap.centre.z() - L : -r.cap.centre.z();
    EXPECT_GE(depth, 0.0);
    EXPECT_LE(depth, rho);
    EXPECT_GT(std::abs(r.cap.normal.z()), std::cos(3.0 * M_PI / 180.0));
    EXPECT_GT(r.cap.normal.z() * (top ? 1 : -1), 0.0);  // outward
    EXPECT_GE(r.cap.radius, R - rho);
    EXPECT_LE(r.cap.radius, R);
    EXPECT_TRUE(r.cap.loop.empty());
  }
}

TEST(FindRoundedCaps, HemisphericalEndsAreNotCaps) {
  const SurfaceMesh capsule = filleted_tube(4, 40, 4);
  const CenterlineSection c = free_centerline(capsule);
  ASSERT_EQ(c.end_points.size(), 2);
  EXPECT_TRUE(find_rounded_caps(capsule, c).empty());
}

TEST(FindRoundedCaps, CappedEndsAreLeftAlone) {
  // Ends that already have caps (end_kind 0/1) are not examined.
  const SurfaceMesh tube = filleted_tube(4, 40, 1.5);
  CenterlineSection c = free_centerline(tube);
  c.end_kind.setZero();
  EXPECT_TRUE(find_rounded_caps(tube, c).empty());
}

// The closed VMTK aorta: its three ends were capped flat and smoothed. Prep records them as caps
// (the trunk, the widest, as the inlet), so the centerline ends at them and the runtime holds them.
TEST(FindRoundedCaps, ClosedAortaHasThreeRoundedCaps) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
  const PrepResult r = run_prep(path, {});
  EXPECT_EQ(r.report["counts"]["rounded_caps"], 3);
  const CenterlineSection& c = *r.package.centerline;
  ASSERT_EQ(c.end_points.size(), 3);
  EXPECT_EQ(c.junctions.size(), 1);
  EXPECT_EQ(c.end_kind[0], 0);
  EXPECT_EQ(c.end_kind[1], 1);
  EXPECT_EQ(c.end_kind[2], 1);
  // The inlet is the trunk: the widest end.
  EXPECT_GT(c.radius[c.end_points[0]], c.radius[c.end_points[1]]);
  EXPECT_GT(c.radius[c.end_points[0]], c.radius[c.end_points[2]]);
}

}  // namespace
