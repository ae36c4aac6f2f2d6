// Tests of runtime/scenes.h: the structured tet meshes, the packages, the calibration of the
// scene material against the targets of issue 4, and the registry.
#include "runtime/scenes.h"

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <map>
#include <set>

#include "runtime/kernels/tet_volume.h"
#include "runtime/step.h"

namespace vessel::runtime::scenes {
namespace {

// Volume enclosed by a closed outward surface (divergence theorem).
double enclosed_volume(const SurfaceSection& s) {
  double v = 0;
  for (Eigen::Index t = 0; t < s.triangles.rows(); ++t)
    v += kernels::tet_volume(Eigen::Vector3d::Zero(), s.vertices.row(s.triangles(t, 0)).transpose(),
                             s.vertices.row(s.triangles(t, 1)).transpose(), s.vertices.row(s.triangles(t, 2)).transpose());
  return v;
}

class RingTubeTets : public ::testing::TestWithParam<int> {};

TEST_P(RingTubeTets, ConformingPositiveAndFillsTheSurface) {
  const int layers = GetParam();
  const int rings = 9, points = 10;
  const Package package = small_tube_package(rings, points);
  const TetMeshSection mesh = ring_tube_tets(SurfaceMesh{package.surface->vertices, package.surface->triangles}, rings, points, layers);
  const int nvert = rings * points + 2;
  EXPECT_EQ(mesh.nodes.rows(), nvert + (layers - 1) * rings * points + (rings - 2));
  EXPECT_EQ(mesh.tets.rows(), (rings - 1) * (6 * (layers - 1) + 4) * points);
  std::map<std::array<int32_t, 3>, int> faces;
  double volume = 0;
  for (Eigen::Index t = 0; t < mesh.tets.rows(); ++t) {
    const double v = kernels::tet_volume(mesh.nodes.row(mesh.tets(t, 0)).transpose(), mesh.nodes.row(mesh.tets(t, 1)).transpose(),
                                         mesh.nodes.row(mesh.tets(t, 2)).transpose(), mesh.nodes.row(mesh.tets(t, 3)).transpose());
    EXPECT_GT(v, 0.0) << "tet " << t;
    volume += v;
    for (int skip = 0; skip < 4; ++skip) {
      std::array<int32_t, 3> f;
      int k = 0;
      for (int c = 0; c < 4; ++c)
        if (c != skip) f[size_t(k++)] = mesh.tets(t, c);
      std::sort(f.begin(), f.end());
      ++faces[f];
    }
  }
  // Conforming: no face shared by three tets; every side triangle of the surface is a boundary face.
  for (const auto& [f, n] : faces) EXPECT_LE(n, 2);
  for (Eigen::Index t = 0; t < package.surface->triangles.rows(); ++t) {
    std::array<int32_t, 3> f = {package.surface->triangles(t, 0), package.surface->triangles(t, 1), package.surface->triangles(t, 2)};
    std::sort(f.begin(), f.end());
    if (f[2] >= rings * points) continue;  // cap fans: the caps also hold inner-ring nodes
    ASSERT_TRUE(faces.count(f)) << "surface triangle " << t << " is not a tet face";
    EXPECT_EQ(faces[f], 1);
  }
  // The tets fill exactly the volume the surface encloses.
  EXPECT_NEAR(volume, enclosed_volume(*package.surface), 1e-9 * volume);
  for (int32_t v = 0; v < nvert; ++v) EXPECT_EQ(mesh.surface_node[v], v);
}

INSTANTIATE_TEST_SUITE_P(Layers, RingTubeTets, ::testing::Values(1, 2, 3));

TEST(ScenePackages, ArtificialVesselHasThePapersSizes) {
  const Package p = artificial_vessel_package();
  EXPECT_EQ(p.surface->vertices.rows(), 1142);
  EXPECT_EQ(p.surface->triangles.rows(), 2280);
  EXPECT_EQ(p.tet_mesh->nodes.rows(), 3458);   // paper: 3,564
  EXPECT_EQ(p.tet_mesh->tets.rows(), 17760);   // paper: 17,887
  EXPECT_EQ(p.medial_atoms->position.rows(), 36);
  EXPECT_EQ(p.spokes->vertex.size(), 1142);
  const Model model = build_model(p, scene_model_options());
  EXPECT_TRUE(model.has(ModelKind::surface_ms));
  EXPECT_TRUE(model.has(ModelKind::volume_ms));
  EXPECT_TRUE(model.has(ModelKind::mm));
  EXPECT_EQ(model.vertex_pinned.sum(), 2 * 31);  // both end rings and cap centres
}

TEST(Loads, Table1LoadsPushInwardOnTheMiddleOfTheTube) {
  const Model model = build_model(small_tube_package(12, 12), scene_model_options());
  for (const Table1Load& load : table1_loads()) {
    Inputs inputs;
    apply_load(model, load, inputs);
    ASSERT_EQ(inputs.nforce, load.points);
    EXPECT_NEAR(inputs.total_force_mN().norm(), load.force_mN, 1e-9);
    for (int k = 0; k < inputs.nforce; ++k) EXPECT_FALSE(model.vertex_pinned[inputs.forces[size_t(k)].vertex]);
    // Inward: towards the axis of the straight tube (the x axis).
    const int32_t v = inputs.forces[0].vertex;
    const Eigen::Vector3d radial(0, model.surface_rest(v, 1), model.surface_rest(v, 2));
    EXPECT_LT(inputs.forces[0].force_mN.dot(radial), 0.0);
    // Near the middle of the 40 mm tube.
    EXPECT_NEAR(model.surface_rest(v, 0), 20.0, 4.0);
  }
}

// Static response of the artificial vessel: implicit Euler at a large step converges to the
// equilibrium. The targets of issue 4: LF(10) dents the wall by about a tenth of the 4 mm radius
// (checked as 0.2 .. 0.6 mm at the loaded point) and GF(400) bends the vessel by about one 8 mm
// diameter (5 .. 12 mm at the loaded cross-section).
LoadResponse static_response(const Model& model, ModelKind kind, const Table1Load& load) {
  State state = make_state(model);
  Inputs inputs;
  inputs.model = kind;
  apply_load(model, load, inputs);
  for (int i = 0; i < 60; ++i) step(model, state, inputs, 0.05);
  return load_response(model, state.surface, load_vertices(model, load.points));
}

TEST(Calibration, ArtificialVesselMeetsTheDeformationTargets) {
  ModelOptions options = scene_model_options();
  options.cg_max_iterations = 200;
  const Model model = build_model(artificial_vessel_package(), options);
  const Table1Load lf10 = table1_loads().front(), gf400 = table1_loads().back();
  for (const ModelKind kind : {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm}) {
    SCOPED_TRACE(model_kind_name(kind));
    const LoadResponse local = static_response(model, kind, lf10);
    const LoadResponse global = static_response(model, kind, gf400);
    std::printf("%s: LF(10) point %.3f mm, GF(400) section %.3f mm\n", model_kind_name(kind), local.point_displacement,
                global.ring_displacement);
    EXPECT_GT(local.point_displacement, 0.2);
    EXPECT_LT(local.point_displacement, 0.6);
    EXPECT_GT(global.ring_displacement, 5.0);
    EXPECT_LT(global.ring_displacement, 12.0);
  }
}

TEST(Registry, EveryRegisteredSceneRuns) {
  std::set<std::string> names;
  for (const Scene& scene : registered_scenes()) {
    EXPECT_TRUE(names.insert(scene.name).second) << "duplicate " << scene.name;
    EXPECT_EQ(find_scene(scene.name), &scene);
    EXPECT_GT(scene.nsteps, 0);
  }
  EXPECT_EQ(find_scene("no-such-scene"), nullptr);
  EXPECT_EQ(registered_scenes().size(), 2u + 5u * 3u);
  // Run a few steps of each small scene and of one artificial scene per model.
  for (const std::string name : {"small-tube-poke", "small-tube-bend", "artificial-LF(10)-surface-ms",
                                 "artificial-GF(400)-volume-ms", "artificial-GF(400)-mm"}) {
    const Scene* scene = find_scene(name);
    ASSERT_NE(scene, nullptr) << name;
    SceneInstance instance = scene->make();
    for (int i = 0; i < 20; ++i) scene->step(instance, i);
    EXPECT_EQ(instance.state.stats.steps, 20) << name;
    EXPECT_TRUE(instance.state.surface.allFinite()) << name;
    EXPECT_GT((instance.state.surface - instance.model.surface_rest).norm(), 0.0) << name;
  }
}

}  // namespace
}  // namespace vessel::runtime::scenes
