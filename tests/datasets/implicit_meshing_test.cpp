// Tests of the Y-bifurcation's meshing tools on shapes with known answers: marching tetrahedra
// gives closed manifolds of the right topology, the remesher keeps them so while making the
// triangles good, and the volume quadrature is accurate.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "datasets/isotropic_remesh.h"
#include "datasets/marching_tetrahedra.h"
#include "mesh_properties.h"

namespace vessel::datasets::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Torus about z: tube radius 2, ring radius 5 (genus 1: Euler characteristic 0).
double torus(const Vector3d& p) {
  const double q = std::hypot(p.x(), p.y()) - 5.0;
  return std::hypot(q, p.z()) - 2.0;
}

double sphere(const Vector3d& p) { return p.norm() - 3.0; }

TEST(MarchingTetrahedra, TorusIsAClosedGenusOneManifold) {
  const MeshBuilder m = marching_tetrahedra(torus, Vector3d(-8, -8, -3), Vector3d(8, 8, 3), 0.5);
  const test::MeshProperties p = test::analyze(m.to_surface_mesh());
  EXPECT_EQ(p.boundary_edges, 0);
  EXPECT_EQ(p.nonmanifold_edges, 0);
  EXPECT_EQ(p.misoriented_edges, 0);
  EXPECT_EQ(p.nonmanifold_vertices, 0);
  EXPECT_EQ(p.components, 1);
  EXPECT_EQ(p.euler, 0);
  // The raw mesh is only near the surface (grid values are kept a fifth of a cell from zero,
  // and the interpolant is linear); the remesher projects it on. Within half a cell:
  const double exact = 2.0 * kPi * kPi * 5.0 * 4.0;
  EXPECT_NEAR(p.signed_volume / exact, 1.0, 0.04);
  for (const Vector3d& v : m.vertices) ASSERT_LT(std::abs(torus(v)), 0.25);
}

TEST(MarchingTetrahedra, RefusesASurfaceCutByTheGrid) {
  EXPECT_THROW(marching_tetrahedra(sphere, Vector3d(-2, -4, -4), Vector3d(4, 4, 4), 0.5), std::logic_error);
}

TEST(IsotropicRemesh, MakesGoodTrianglesOnTheSurfaceAndKeepsTheTopology) {
  MeshBuilder m = marching_tetrahedra(torus, Vector3d(-8, -8, -3), Vector3d(8, 8, 3), 0.6);
  const test::MeshProperties before = test::analyze(m.to_surface_mesh());
  std::vector<int32_t> circle(m.vertices.size(), -1);
  isotropic_remesh(m, circle, {}, torus, 0.4, 5);
  const SurfaceMesh s = m.to_surface_mesh();
  const test::MeshProperties p = test::analyze(s);
  EXPECT_EQ(p.boundary_edges, 0);
  EXPECT_EQ(p.nonmanifold_edges, 0);
  EXPECT_EQ(p.misoriented_edges, 0);
  EXPECT_EQ(p.nonmanifold_vertices, 0);
  EXPECT_EQ(p.euler, 0);
  EXPECT_EQ(p.components, 1);
  EXPECT_LT(before.min_angle_deg, 15.0);  // marching tetrahedra leaves thin triangles...
  EXPECT_GT(p.min_angle_deg, 20.0);       // ...which the remesher removes
  EXPECT_NEAR(p.mean_edge, 0.4, 0.06);
  for (Eigen::Index i = 0; i < s.vertices.rows(); ++i) {
    ASSERT_LT(std::abs(torus(s.vertices.row(i).transpose())), 1e-8) << "vertex " << i << " off the surface";
  }
  EXPECT_EQ(test::count_self_intersections(s, 1.0), 0);
}

TEST(ClipByPlane, LeavesARoundLoopInThePlane) {
  // A capsule along z cut across at z = 3: the kept part has one boundary loop on the circle.
  auto capsule = [](const Vector3d& p) {
    const double z = std::clamp(p.z(), -6.0, 6.0);
    return (p - Vector3d(0, 0, z)).norm() - 2.0;
  };
  MeshBuilder m = marching_tetrahedra(capsule, Vector3d(-3, -3, -9), Vector3d(3, 3, 9), 0.4);
  std::vector<int32_t> circle(m.vertices.size(), -1);
  isotropic_remesh(m, circle, {}, capsule, 0.35, 3);
  const BoundaryCircle cut{Vector3d(0, 0, 3), Vector3d(0, 0, 1), 2.0};
  clip_by_plane(m, circle, cut, 0, 0.05);
  isotropic_remesh(m, circle, {cut}, capsule, 0.35, 3);
  const SurfaceMesh s = m.to_surface_mesh();
  const test::MeshProperties p = test::analyze(s);
  EXPECT_EQ(p.boundary_loops, 1);
  EXPECT_EQ(p.euler, 1);  // a disc
  EXPECT_EQ(p.nonmanifold_vertices, 0);
  EXPECT_EQ(p.misoriented_edges, 0);
  EXPECT_GT(p.min_angle_deg, 15.0);
  int on_circle = 0;
  for (size_t v = 0; v < m.vertices.size(); ++v) {
    EXPECT_LT(m.vertices[v].z(), 3.0 + 1e-12);
    if (circle[v] == 0) {
      ++on_circle;
      EXPECT_NEAR(m.vertices[v].z(), 3.0, 1e-12);
      EXPECT_NEAR(std::hypot(m.vertices[v].x(), m.vertices[v].y()), 2.0, 1e-12);
    }
  }
  EXPECT_GT(on_circle, 20);
}

TEST(VolumeInside, MatchesAnalyticVolumes) {
  const double sphere_volume = 4.0 / 3.0 * kPi * 27.0;
  EXPECT_NEAR(volume_inside(sphere, Vector3d(-4, -4, -4), Vector3d(4, 4, 4), 0.1) / sphere_volume, 1.0, 5e-4);
  // A cylinder of radius 2 cut flat at z = +-3 (max with the planes, as for the Y's caps).
  auto cylinder = [](const Vector3d& p) {
    return std::max(std::hypot(p.x(), p.y()) - 2.0, std::abs(p.z()) - 3.0);
  };
  EXPECT_NEAR(volume_inside(cylinder, Vector3d(-3, -3, -4), Vector3d(3, 3, 4), 0.1) / (kPi * 4.0 * 6.0), 1.0, 5e-4);
  EXPECT_NEAR(volume_inside(torus, Vector3d(-8, -8, -3), Vector3d(8, 8, 3), 0.1) / (2.0 * kPi * kPi * 20.0), 1.0, 5e-4);
}

}  // namespace
}  // namespace vessel::datasets::detail
