// Tests of prep/bind_visual_surface: the full-resolution input surface carried by the
// simulation surface (the boundary of the tet mesh).
#include "prep/bind_visual_surface.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include <Eigen/Geometry>

#include "common/error.h"
#include "prep/extract_boundary_surface.h"
#include "prep/tetrahedralize.h"
#include "tet_test_shapes.h"

namespace vessel::prep {
namespace {

struct Bound {
  SurfaceMesh visual;
  SimulationMesh sim;
  VisualSurfaceSection binding;
  BindVisualStats stats;
};

Bound bind_tube() {
  Bound b;
  b.visual = test::capped_tube(3.0, 16.0, 48, 33);
  TetrahedralizeOptions o;
  o.tet_size_mm = 1.5;
  b.sim = make_simulation_mesh(tetrahedralize(b.visual, o, "tube"), "tube");
  b.binding = bind_visual_surface(b.visual, b.sim.surface, "tube", &b.stats);
  return b;
}

TEST(BindVisualSurface, RestSimulationSurfaceGivesBackEveryVisualVertex) {
  const Bound b = bind_tube();
  ASSERT_EQ(b.binding.vertices.rows(), b.visual.vertices.rows());
  EXPECT_TRUE(b.binding.triangles == b.visual.triangles);
  const MatrixX3d placed =
      place_visual_vertices(b.binding, b.sim.surface.vertices, b.sim.surface.triangles);
  const double worst = (placed - b.visual.vertices).rowwise().norm().maxCoeff();
  EXPECT_LT(worst, 1e-9);  // mm
  // Barycentric coordinates sum to one.
  EXPECT_LT((b.binding.barycentric.rowwise().sum().array() - 1.0).abs().maxCoeff(), 1e-12);
}

TEST(BindVisualSurface, EachVertexIsBoundToItsClosestTriangle) {
  const Bound b = bind_tube();
  const SurfaceMesh sim{b.sim.surface.vertices, b.sim.surface.triangles};
  for (Eigen::Index i = 0; i < b.visual.vertices.rows(); i += 7) {
    const Vector3d p = b.visual.vertices.row(i);
    const int32_t f = b.binding.bound_triangle(i);
    const double chosen = test::point_triangle_distance(
        p, sim.vertices.row(sim.triangles(f, 0)), sim.vertices.row(sim.triangles(f, 1)),
        sim.vertices.row(sim.triangles(f, 2)));
    EXPECT_NEAR(chosen, test::point_surface_distance(p, sim), 1e-9) << i;
  }
  // The visual surface is close to the simulation surface: Mesh_3 boundary facets are within
  // about facet_distance (0.15 mm) of the input, and the protected rims keep the caps flat.
  EXPECT_LT(b.stats.max_abs_offset_mm, 0.3);
  EXPECT_GT(b.stats.max_abs_offset_mm, 0.0);
  EXPECT_LT(b.stats.mean_abs_offset_mm, b.stats.max_abs_offset_mm);
}

// The binding is expressed in the simulation triangles' own frames, so moving the simulation
// surface rigidly moves the visual surface with it, exactly.
TEST(BindVisualSurface, FollowsARigidMotionOfTheSimulationSurface) {
  const Bound b = bind_tube();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Vector3d t(12.5, -3.0, 40.0);
  const MatrixX3d moved_sim = (b.sim.surface.vertices * R.transpose()).rowwise() + t.transpose();
  const MatrixX3d expected = (b.visual.vertices * R.transpose()).rowwise() + t.transpose();
  const MatrixX3d placed = place_visual_vertices(b.binding, moved_sim, b.sim.surface.triangles);
  EXPECT_LT((placed - expected).rowwise().norm().maxCoeff(), 1e-9);
}

TEST(BindVisualSurface, RealAortaRoundTrip) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no shared data at " << path;
  SurfaceMesh aorta = test::read_binary_stl_welded(path);
  ASSERT_EQ(aorta.triangles.rows(), 12932);
  const SimulationMesh sim = make_simulation_mesh(tetrahedralize(aorta, {}, path), path);
  BindVisualStats stats;
  const VisualSurfaceSection binding = bind_visual_surface(aorta, sim.surface, path, &stats);
  const MatrixX3d placed = place_visual_vertices(binding, sim.surface.vertices, sim.surface.triangles);
  EXPECT_LT((placed - aorta.vertices).rowwise().norm().maxCoeff(), 1e-9);
  EXPECT_LT(stats.max_abs_offset_mm, 0.5);
  std::printf("aorta visual binding: %lld vertices on %lld simulation triangles, |offset| mean "
              "%.4f max %.4f mm, %lld projections outside their triangle\n",
              (long long)binding.vertices.rows(), (long long)sim.surface.triangles.rows(),
              stats.mean_abs_offset_mm, stats.max_abs_offset_mm, (long long)stats.outside_projections);
}

TEST(BindVisualSurface, RefusesBrokenSimulationSurfaces) {
  const SurfaceMesh visual = test::icosphere(1.0, 1);
  SurfaceSection sim{visual.vertices, visual.triangles};
  sim.triangles(3, 2) = sim.triangles(3, 1);  // two equal corners: zero area
  try {
    bind_visual_surface(visual, sim, "sim.vpkg");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "sim.vpkg: simulation triangle 3: is degenerate (zero area); cannot bind to it");
  }
  sim.triangles(3, 2) = 500;
  try {
    bind_visual_surface(visual, sim, "sim.vpkg");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "sim.vpkg: simulation triangle 3: names vertex 500 but the surface has 42");
  }
  try {
    bind_visual_surface(visual, SurfaceSection{}, "sim.vpkg");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "sim.vpkg: simulation surface: has no triangles");
  }
}

}  // namespace
}  // namespace vessel::prep
