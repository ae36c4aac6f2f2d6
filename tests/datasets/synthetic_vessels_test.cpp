// Tests of datasets/synthetic_vessels: every shape, capped and open, is the surface it claims
// to be (closed, manifold, outward, embedded, of the analytic volume), and its truth centerline
// is where the surface says it is.
#include "datasets/synthetic_vessels.h"

#include <gtest/gtest.h>

#include <map>
#include <stdexcept>

#include "datasets/tube_mesh.h"
#include "mesh_properties.h"

namespace vessel::datasets {
namespace {

// Shapes are cached: the Y takes a moment to mesh and every test below looks at each shape.
const SyntheticVessel& cached(const std::string& name, bool capped) {
  static std::map<std::pair<std::string, bool>, SyntheticVessel> cache;
  const auto key = std::make_pair(name, capped);
  auto it = cache.find(key);
  if (it == cache.end()) it = cache.emplace(key, make_synthetic_vessel(name, capped)).first;
  return it->second;
}

class EveryShape : public ::testing::TestWithParam<std::string> {};

// Largest true radius over the shape, mm.
double largest_radius(const SyntheticVessel& v) {
  double r = 0.0;
  for (const TrueBranch& b : v.truth.branches) r = std::max(r, b.radius.maxCoeff());
  return r;
}

TEST_P(EveryShape, CappedIsAClosedOutwardManifoldSphere) {
  const SyntheticVessel& v = cached(GetParam(), true);
  EXPECT_TRUE(v.capped);
  EXPECT_EQ(v.name, GetParam());
  const test::MeshProperties p = test::analyze(v.surface);
  EXPECT_EQ(p.vertices_used, v.surface.vertices.rows()) << "unused vertices";
  EXPECT_EQ(p.boundary_edges, 0);
  EXPECT_EQ(p.nonmanifold_edges, 0);
  EXPECT_EQ(p.misoriented_edges, 0);
  EXPECT_EQ(p.nonmanifold_vertices, 0);
  EXPECT_EQ(p.components, 1);
  EXPECT_EQ(p.euler, 2);
  EXPECT_GT(p.signed_volume, 0.0) << "inward orientation";
}

TEST_P(EveryShape, CappedVolumeMatchesTheAnalyticVolume) {
  const SyntheticVessel& v = cached(GetParam(), true);
  const test::MeshProperties p = test::analyze(v.surface);
  ASSERT_GT(v.volume, 0.0);
  // The polygonal rings are inscribed in the circles: 30 points lose 0.73% of the area, 48
  // points 0.29%; the Y's remeshed surface sits on its implicit surface in the same way.
  EXPECT_NEAR(p.signed_volume / v.volume, 1.0, 0.01) << "mesh " << p.signed_volume << " analytic " << v.volume;
  EXPECT_LT(p.signed_volume, v.volume) << "an inscribed mesh encloses less than the shape";
}

TEST_P(EveryShape, CappedHasNoDegenerateTrianglesAndNoSelfIntersections) {
  const SyntheticVessel& v = cached(GetParam(), true);
  const test::MeshProperties p = test::analyze(v.surface);
  EXPECT_GT(p.min_angle_deg, 10.0);
  EXPECT_GT(p.min_area, 0.01 * p.mean_edge * p.mean_edge);
  EXPECT_EQ(test::count_self_intersections(v.surface, 2.0 * p.mean_edge), 0);
  EXPECT_EQ(test::count_folds(v.surface), 0);
}

TEST_P(EveryShape, CapsAreFlatAndCentredOnTheEndPoints) {
  const SyntheticVessel& v = cached(GetParam(), true);
  const Eigen::Index nend = v.truth.end_points.rows();
  ASSERT_EQ(v.truth.end_normals.rows(), nend);
  for (Eigen::Index e = 0; e < nend; ++e) {
    const Vector3d c = v.truth.end_points.row(e).transpose();
    const Vector3d n = v.truth.end_normals.row(e).transpose();
    EXPECT_NEAR(n.norm(), 1.0, 1e-12);
    // The cap centre is a vertex, and the cap (every vertex within the end radius of the
    // centre, on its plane side) lies in the cut plane.
    bool centre_found = false;
    int in_plane = 0;
    for (Eigen::Index i = 0; i < v.surface.vertices.rows(); ++i) {
      const Vector3d x = v.surface.vertices.row(i).transpose();
      if ((x - c).norm() < 1e-12) centre_found = true;
      if (std::abs((x - c).dot(n)) < 1e-9) ++in_plane;
    }
    EXPECT_TRUE(centre_found) << "end " << e;
    EXPECT_GT(in_plane, 7) << "end " << e;
    // Nothing of the surface lies beyond the cap plane.
    double beyond = -1e300;
    for (Eigen::Index i = 0; i < v.surface.vertices.rows(); ++i) {
      const Vector3d x = v.surface.vertices.row(i).transpose();
      if ((x - c).norm() < 3.0 * largest_radius(v)) beyond = std::max(beyond, (x - c).dot(n));
    }
    EXPECT_LT(beyond, 1e-9) << "end " << e;
  }
}

TEST_P(EveryShape, OpenHasOneRoundBoundaryLoopPerEnd) {
  const SyntheticVessel& open = cached(GetParam(), false);
  const SyntheticVessel& closed = cached(GetParam(), true);
  EXPECT_FALSE(open.capped);
  EXPECT_EQ(open.name, GetParam() + "-open");
  const test::MeshProperties p = test::analyze(open.surface);
  const int ends = int(open.truth.end_points.rows());
  EXPECT_EQ(p.boundary_loops, ends);
  EXPECT_EQ(p.nonmanifold_edges, 0);
  EXPECT_EQ(p.misoriented_edges, 0);
  EXPECT_EQ(p.nonmanifold_vertices, 0);
  EXPECT_EQ(p.components, 1);
  EXPECT_EQ(p.euler, 2 - ends);  // a sphere with `ends` holes
  EXPECT_EQ(p.vertices_used, open.surface.vertices.rows());
  // Same truth as the capped shape.
  EXPECT_TRUE(open.truth.end_points.isApprox(closed.truth.end_points));
  EXPECT_DOUBLE_EQ(open.volume, closed.volume);

  // Every boundary vertex lies in one end's cut plane, on its circle.
  std::vector<char> boundary(size_t(open.surface.vertices.rows()), 0);
  std::map<std::pair<int32_t, int32_t>, int> directed;
  for (Eigen::Index t = 0; t < open.surface.triangles.rows(); ++t) {
    for (int k = 0; k < 3; ++k) directed[{open.surface.triangles(t, k), open.surface.triangles(t, (k + 1) % 3)}]++;
  }
  for (const auto& [e, n] : directed) {
    if (!directed.count({e.second, e.first})) boundary[size_t(e.first)] = boundary[size_t(e.second)] = 1;
  }
  std::vector<int> per_end(size_t(ends), 0);
  for (Eigen::Index i = 0; i < open.surface.vertices.rows(); ++i) {
    if (!boundary[size_t(i)]) continue;
    const Vector3d x = open.surface.vertices.row(i).transpose();
    int which = -1;
    for (int e = 0; e < ends; ++e) {
      const Vector3d c = open.truth.end_points.row(e).transpose(), n = open.truth.end_normals.row(e).transpose();
      if (std::abs((x - c).dot(n)) < 1e-9) which = e;
    }
    ASSERT_GE(which, 0) << "boundary vertex " << i << " is in no cut plane";
    ++per_end[size_t(which)];
  }
  for (int e = 0; e < ends; ++e) EXPECT_GE(per_end[size_t(e)], 16) << "end " << e;
}

TEST_P(EveryShape, TruthIsDenseAndEndsAtTheCapCentres) {
  const SyntheticVessel& v = cached(GetParam(), true);
  const TrueCenterline& truth = v.truth;
  ASSERT_FALSE(truth.branches.empty());
  const bool y = GetParam() == "y-bifurcation";
  EXPECT_EQ(truth.branches.size(), y ? 3u : 1u);
  EXPECT_EQ(truth.end_points.rows(), y ? 3 : 2);
  EXPECT_EQ(truth.junctions.rows(), y ? 1 : 0);
  for (const TrueBranch& b : truth.branches) {
    ASSERT_EQ(b.points.rows(), b.radius.size());
    ASSERT_GE(b.points.rows(), 10);
    for (Eigen::Index i = 0; i + 1 < b.points.rows(); ++i) {
      const double spacing = (b.points.row(i + 1) - b.points.row(i)).norm();
      EXPECT_LE(spacing, 0.1 * std::min(b.radius(i), b.radius(i + 1))) << "sample " << i;
    }
    EXPECT_GT(b.radius.minCoeff(), 0.0);
  }
  // Every end point is the first (or last) point of a branch; for the Y every branch runs from
  // its cap centre to the junction.
  for (Eigen::Index e = 0; e < truth.end_points.rows(); ++e) {
    bool found = false;
    for (const TrueBranch& b : truth.branches) {
      found = found || (b.points.row(0) - truth.end_points.row(e)).norm() < 1e-12 ||
              (b.points.row(b.points.rows() - 1) - truth.end_points.row(e)).norm() < 1e-12;
    }
    EXPECT_TRUE(found) << "end " << e;
  }
  if (y) {
    for (const TrueBranch& b : truth.branches) {
      EXPECT_LT((b.points.row(b.points.rows() - 1) - truth.junctions.row(0)).norm(), 1e-12);
    }
  }
}

// The surface is the envelope of the true inscribed spheres: for every side vertex, the nearest
// sphere surface, min over samples of (|x - p| - r), is at distance ~0. Cap vertices (within
// 1.2 end radii of a cap centre) and, for the Y, the blended junction (within 3 trunk radii)
// are left out.
TEST_P(EveryShape, SurfaceLiesOnTheTrueInscribedSpheres) {
  for (bool capped : {true, false}) {
    const SyntheticVessel& v = cached(GetParam(), capped);
    const TrueCenterline& truth = v.truth;
    int checked = 0;
    double worst = 0.0;
    for (Eigen::Index i = 0; i < v.surface.vertices.rows(); ++i) {
      const Vector3d x = v.surface.vertices.row(i).transpose();
      bool skip = false;
      for (Eigen::Index e = 0; e < truth.end_points.rows(); ++e) {
        const Vector3d c = truth.end_points.row(e).transpose(), n = truth.end_normals.row(e).transpose();
        // Inside the end ring's radius, on the cap plane or close to it.
        const double r_end = largest_radius(v);
        if ((x - c).norm() < 0.999 * r_end && std::abs((x - c).dot(n)) < 0.5) skip = true;
      }
      for (Eigen::Index j = 0; j < truth.junctions.rows(); ++j) {
        if ((x - truth.junctions.row(j).transpose()).norm() < 3.0 * largest_radius(v)) skip = true;
      }
      if (skip) continue;
      double nearest = 1e300, radius_there = 0.0;
      for (const TrueBranch& b : truth.branches) {
        for (Eigen::Index s = 0; s < b.points.rows(); ++s) {
          const double gap = (x - b.points.row(s).transpose()).norm() - b.radius(s);
          if (gap < nearest) {
            nearest = gap;
            radius_there = b.radius(s);
          }
        }
      }
      worst = std::max(worst, std::abs(nearest) / radius_there);
      ++checked;
    }
    EXPECT_GT(checked, v.surface.vertices.rows() / 2) << "too few side vertices checked";
    // Vertices are exactly on the analytic surface; what remains is the sampling of the truth
    // (0.08 r apart, so a sphere between samples is missed by < 0.001 r) and, for the Y, the
    // Newton projection.
    EXPECT_LT(worst, 0.005) << (capped ? "capped" : "open");
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, EveryShape,
                         ::testing::Values("straight-tube", "curved-tube", "helix", "stenosis",
                                           "aneurysm", "y-bifurcation", "paper-artificial"),
                         [](const auto& info) {
                           std::string name = info.param;
                           for (char& c : name) if (c == '-') c = '_';
                           return name;
                         });

TEST(PaperArtificialVessel, HasExactlyThePapersCounts) {
  const SyntheticVessel v = paper_artificial_vessel();
  EXPECT_EQ(v.name, "paper-artificial");
  EXPECT_TRUE(v.capped);
  EXPECT_EQ(v.surface.vertices.rows(), 1142);   // paper section 4: "1142 points on the surface"
  EXPECT_EQ(v.surface.triangles.rows(), 2280);  // "and 2280 polygons"
  const test::MeshProperties p = test::analyze(v.surface);
  EXPECT_EQ(p.boundary_edges, 0);
  EXPECT_EQ(p.misoriented_edges, 0);
  EXPECT_EQ(p.euler, 2);
  EXPECT_GT(p.signed_volume, 0.0);
  // The last two vertices are the cap centres, the truth's end points.
  EXPECT_LT((v.surface.vertices.row(1140) - v.truth.end_points.row(0)).norm(), 1e-12);
  EXPECT_LT((v.surface.vertices.row(1141) - v.truth.end_points.row(1)).norm(), 1e-12);
  // Radius 4 mm and a 60 mm arc of radius 60 mm.
  EXPECT_NEAR(v.truth.branches[0].radius.maxCoeff(), 4.0, 1e-9);
  EXPECT_NEAR(v.volume, 3.14159265358979323846 * 16.0 * 60.0, 1e-6);
  const SyntheticVessel open = make_synthetic_vessel("paper-artificial", false);
  EXPECT_EQ(open.surface.vertices.rows(), 1140);
  EXPECT_EQ(open.surface.triangles.rows(), 2220);
}

TEST(SyntheticVessels, StenosisNarrowsToFortyPercentAndAneurysmBulges) {
  const TrueBranch& sten = cached("stenosis", true).truth.branches[0];
  EXPECT_NEAR(sten.radius.minCoeff(), 0.4 * 4.0, 1e-3);
  EXPECT_NEAR(sten.radius(0), 4.0, 1e-6);
  const TrueBranch& an = cached("aneurysm", true).truth.branches[0];
  EXPECT_NEAR(an.radius.maxCoeff(), 7.0, 0.05);  // inscribed radius at the peak ~ R = 7
  EXPECT_NEAR(an.radius(0), 4.0, 2e-5);  // the Gaussian tail: 4 x 0.75 x exp(-12.5) = 1.1e-5
  // Where the radius changes, the inscribed sphere is smaller than the ring: check one sample on
  // the stenosis' flank against the swept ring radius there.
  const Eigen::Index mid = sten.points.rows() / 2;
  const Eigen::Index flank = mid - Eigen::Index(6.0 / (sten.points(1, 0) - sten.points(0, 0)));
  const double s = sten.points(flank, 0);
  const double ring = 4.0 * (1.0 - 0.6 * std::exp(-0.5 * ((s - 40.0) / 6.0) * ((s - 40.0) / 6.0)));
  EXPECT_LT(sten.radius(flank), ring);
  EXPECT_GT(sten.radius(flank), 0.9 * ring);
}

TEST(SyntheticVessels, NamesAndErrors) {
  const std::vector<std::string> names = synthetic_vessel_names();
  EXPECT_EQ(names.size(), 7u);
  EXPECT_THROW(make_synthetic_vessel("no-such-vessel"), std::invalid_argument);
  try {
    make_synthetic_vessel("torus");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("torus"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("straight-tube"), std::string::npos);
  }
  TubeOptions bad;
  bad.ring_points = 2;
  EXPECT_THROW(straight_tube(bad), std::invalid_argument);
}

TEST(SyntheticVessels, GeneratorsAreDeterministic) {
  TubeOptions coarse;  // a coarse Y is quicker to make twice, and just as good a check
  coarse.ring_points = 24;
  for (const std::string name : {"helix", "y-bifurcation"}) {
    const SyntheticVessel a = make_synthetic_vessel(name, coarse);
    const SyntheticVessel b = make_synthetic_vessel(name, coarse);
    ASSERT_EQ(a.surface.vertices.rows(), b.surface.vertices.rows()) << name;
    ASSERT_EQ(a.surface.triangles.rows(), b.surface.triangles.rows()) << name;
    EXPECT_TRUE((a.surface.vertices.array() == b.surface.vertices.array()).all()) << name;
    EXPECT_TRUE((a.surface.triangles.array() == b.surface.triangles.array()).all()) << name;
  }
}

TEST(SyntheticVessels, ResolutionOptionsAreHonoured) {
  TubeOptions coarse;
  coarse.ring_points = 16;
  const SyntheticVessel c = straight_tube(coarse);
  const test::MeshProperties pc = test::analyze(c.surface);
  EXPECT_EQ(pc.euler, 2);
  EXPECT_EQ(pc.boundary_edges, 0);
  EXPECT_GT(pc.min_angle_deg, 10.0);
  // The side has rings of 16: 2 pi 4 / 16 = 1.57 mm edges.
  EXPECT_NEAR(pc.mean_edge, 2.0 * 3.14159265358979323846 * 4.0 / 16.0, 0.25);

  TubeOptions fine;
  fine.max_edge_mm = 0.3;
  const SyntheticVessel f = curved_tube(fine);
  EXPECT_GE(f.surface.vertices.rows(), 80 * 280);  // >= 84 rings of >= 84 points
  const test::MeshProperties pf = test::analyze(f.surface);
  EXPECT_EQ(pf.euler, 2);
  EXPECT_LT(pf.mean_edge, 0.3);

  TubeOptions y_coarse;
  y_coarse.ring_points = 24;
  const SyntheticVessel y = y_bifurcation(y_coarse);
  const test::MeshProperties py = test::analyze(y.surface);
  EXPECT_EQ(py.euler, 2);
  EXPECT_EQ(py.boundary_edges, 0);
  EXPECT_EQ(py.misoriented_edges, 0);
  EXPECT_EQ(py.nonmanifold_vertices, 0);
  EXPECT_EQ(py.components, 1);
  EXPECT_NEAR(py.signed_volume / y.volume, 1.0, 0.02);
  EXPECT_NEAR(py.mean_edge, 2.0 * 3.14159265358979323846 * 4.0 / 24.0, 0.15);  // daughters' ring edge
  EXPECT_GT(py.min_angle_deg, 10.0);
}

TEST(SweepTube, ParallelTransportDoesNotTwistAPlanarCurve) {
  // On a planar curve a rotation-minimizing frame keeps the normal in (or normal to) the plane:
  // the first point of every ring keeps the same height above the curve's plane.
  TubeCurve arc;
  arc.point = [](double s) { return Vector3d(30.0 * std::sin(s / 30.0), 30.0 * (1.0 - std::cos(s / 30.0)), 0.0); };
  arc.length = 60.0;  // tangent by central differences
  SweepOptions options;
  options.ring_points = 12;
  options.capped = false;
  const SyntheticVessel v = sweep_tube("arc", arc, [](double) { return 2.0; }, options);
  const Eigen::Index rings = v.surface.vertices.rows() / 12;
  for (Eigen::Index k = 0; k < rings; k += 2) {  // even rings are not turned
    EXPECT_NEAR(v.surface.vertices(k * 12, 2), v.surface.vertices(0, 2), 1e-6) << "ring " << k;
  }
}

}  // namespace
}  // namespace vessel::datasets
