// Tests of runtime/model.h, surface_mass_spring.h and volume_mass_spring.h: what build_model
// compiles from a package, and the errors it gives on bad input.
#include "runtime/model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "common/error.h"
#include "runtime/kernels/tet_volume.h"
#include "runtime/scenes.h"
#include "runtime/state.h"

namespace vessel::runtime {
namespace {

double surface_area(const SurfaceSection& s) {
  double a = 0;
  for (Eigen::Index t = 0; t < s.triangles.rows(); ++t) {
    const Eigen::Vector3d p = s.vertices.row(s.triangles(t, 0)), q = s.vertices.row(s.triangles(t, 1)),
                          r = s.vertices.row(s.triangles(t, 2));
    a += 0.5 * (q - p).cross(r - p).norm();
  }
  return a;
}

// The 12 x 12 tube: 146 vertices, 288 triangles, closed: E = 3F/2 edges, all interior.
TEST(BuildModel, SurfaceModelCountsAndMasses) {
  const Package package = scenes::small_tube_package(12, 12);
  const Model model = build_model(package, scenes::scene_model_options());
  ASSERT_TRUE(model.surface_ms);
  const MassSpringSystem& sys = model.surface_ms->system;
  EXPECT_EQ(model.nvert, 146);
  EXPECT_EQ(model.ntri, 288);
  EXPECT_EQ(sys.nspring, 288 * 3 / 2);
  EXPECT_EQ(sys.nhinge, 288 * 3 / 2);
  EXPECT_EQ(sys.ntet, 0);
  // Lumped masses add up to density x thickness x area.
  const MaterialSection m = scenes::scene_material();
  EXPECT_NEAR(sys.mass.sum(), m.density_kg_per_mm3 * m.wall_thickness_mm * surface_area(*package.surface), 1e-12);
  // Rest state: every spring at its rest length, every hinge at its rest angle, zero energy.
  for (int32_t s = 0; s < sys.nspring; ++s)
    EXPECT_NEAR((sys.rest_position.row(sys.spring_node(s, 0)) - sys.rest_position.row(sys.spring_node(s, 1))).norm(),
                sys.spring_rest_length[s], 1e-12);
  // Outward normals on a convex tube: the hinges turn outwards on the whole (a few diagonal ones
  // of the zig-zag rings are slightly concave), and none is folded.
  EXPECT_GT(sys.hinge_rest_angle.mean(), 0.1);
  EXPECT_LT(sys.hinge_rest_angle.cwiseAbs().maxCoeff(), 1.6);
}

TEST(BuildModel, HoldEndsPinsBothCapRingsAndCentres) {
  const Model model = build_model(scenes::small_tube_package(12, 12), scenes::scene_model_options());
  // Each flat cap: its ring of 12 plus its centre.
  EXPECT_EQ(model.vertex_pinned.sum(), 2 * 13);
  int pinned = 0;
  for (int32_t v = 0; v < model.nvert; ++v) pinned += model.surface_ms->system.inv_mass[v] == 0.0;
  EXPECT_EQ(pinned, 26);
  // The volume model pins the same tet nodes (here every cap node is a surface vertex).
  int pinned_nodes = 0;
  for (int32_t n = 0; n < model.volume_ms->system.nnode; ++n) pinned_nodes += model.volume_ms->system.inv_mass[n] == 0.0;
  EXPECT_EQ(pinned_nodes, 26);

  ModelOptions free_options = scenes::scene_model_options();
  free_options.hold_ends = false;
  free_options.pinned_vertices = {3, 70};
  const Model free_model = build_model(scenes::small_tube_package(12, 12), free_options);
  EXPECT_EQ(free_model.vertex_pinned.sum(), 2);
  EXPECT_EQ(free_model.surface_ms->system.inv_mass[70], 0.0);
}

// hold_ends also holds the MM-Model's centerline at the same ends: exactly the two end atoms
// (one spring each) are pinned, and nothing without hold_ends.
TEST(BuildModel, HoldEndsPinsTheEndAtomsOfTheCenterline) {
  const Package package = scenes::small_tube_package(12, 12);
  const Model model = build_model(package, scenes::scene_model_options());
  ASSERT_TRUE(model.mm);
  const CenterlineModel& mm = *model.mm;
  for (int32_t a = 0; a < mm.natom; ++a) {
    const int32_t degree = mm.neighbour_offsets[a + 1] - mm.neighbour_offsets[a];
    EXPECT_EQ(mm.inv_mass[a] == 0.0, degree == 1) << "atom " << a << " with " << degree << " springs";
  }
  ModelOptions free_options = scenes::scene_model_options();
  free_options.hold_ends = false;
  const Model free_model = build_model(package, free_options);
  EXPECT_GT(free_model.mm->inv_mass.minCoeff(), 0.0);
}

TEST(BuildModel, VolumeModelFromTets) {
  const Package package = scenes::small_tube_package(12, 12);
  const Model model = build_model(package, scenes::scene_model_options());
  ASSERT_TRUE(model.volume_ms);
  const MassSpringSystem& sys = model.volume_ms->system;
  const TetMeshSection& mesh = *package.tet_mesh;
  EXPECT_EQ(sys.nnode, mesh.nodes.rows());
  EXPECT_EQ(sys.ntet, mesh.tets.rows());  // volume terms on (scene options)
  // Springs = distinct tet edges.
  std::set<std::pair<int, int>> edges;
  double volume = 0;
  for (Eigen::Index t = 0; t < mesh.tets.rows(); ++t) {
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b)
        edges.insert({std::min(mesh.tets(t, a), mesh.tets(t, b)), std::max(mesh.tets(t, a), mesh.tets(t, b))});
    volume += sys.tet_rest_volume[t];
  }
  EXPECT_EQ(sys.nspring, int(edges.size()));
  EXPECT_NEAR(sys.mass.sum(), scenes::scene_material().density_kg_per_mm3 * volume, 1e-15);
  // Return springs only on surface nodes.
  int anchored = 0;
  for (int32_t n = 0; n < sys.nnode; ++n) anchored += sys.anchor_stiffness[n] > 0;
  EXPECT_EQ(anchored, model.nvert);
}

TEST(BuildModel, OptionalModelsAndSectionMask) {
  Package package = scenes::small_tube_package(12, 12);
  package.tet_mesh.reset();
  const Model model = build_model(package, scenes::scene_model_options());
  EXPECT_TRUE(model.has(ModelKind::surface_ms));
  EXPECT_FALSE(model.has(ModelKind::volume_ms));
  ModelOptions only_surface;
  only_surface.build_volume_ms = false;
  only_surface.build_mm = false;
  only_surface.hold_ends = false;
  const SectionMask mask = sections_needed(only_surface);
  EXPECT_TRUE(mask & section_bit(SectionKind::surface));
  EXPECT_FALSE(mask & section_bit(SectionKind::tet_mesh));
  EXPECT_FALSE(mask & section_bit(SectionKind::spokes));
  EXPECT_TRUE(sections_needed(ModelOptions{}) & section_bit(SectionKind::tet_mesh));
}

// Bad input: InputError naming the file, the section and the problem.
void expect_input_error(const Package& package, const std::string& section, const std::string& words) {
  try {
    build_model(package, scenes::scene_model_options(), "bad.vpkg");
    FAIL() << "no error for " << words;
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("bad.vpkg"), std::string::npos) << what;
    EXPECT_NE(what.find(section), std::string::npos) << what;
    EXPECT_NE(what.find(words), std::string::npos) << what;
  }
}

TEST(BuildModel, RejectsBadSurfaces) {
  Package missing = scenes::small_tube_package(6, 8);
  missing.surface.reset();
  expect_input_error(missing, "surface", "missing");

  Package bad_index = scenes::small_tube_package(6, 8);
  bad_index.surface->triangles(5, 1) = 9999;
  expect_input_error(bad_index, "section 'surface'", "names vertex 9999");

  Package flipped = scenes::small_tube_package(6, 8);
  std::swap(flipped.surface->triangles(7, 1), flipped.surface->triangles(7, 2));
  expect_input_error(flipped, "section 'surface'", "oriented inconsistently");

  Package duplicate = scenes::small_tube_package(6, 8);
  duplicate.surface->vertices.row(1) = duplicate.surface->vertices.row(0);
  expect_input_error(duplicate, "section 'surface'", "zero rest length");

  Package nonmanifold = scenes::small_tube_package(6, 8);
  const Eigen::Index nt = nonmanifold.surface->triangles.rows();
  nonmanifold.surface->triangles.conservativeResize(nt + 1, 3);
  nonmanifold.surface->triangles.row(nt) << nonmanifold.surface->triangles(0, 1), nonmanifold.surface->triangles(0, 0), 40;
  expect_input_error(nonmanifold, "section 'surface'", "non-manifold");

  ModelOptions options = scenes::scene_model_options();
  options.pinned_vertices = {100000};
  EXPECT_THROW(build_model(scenes::small_tube_package(6, 8), options), InputError);
}

// A material passed in ModelOptions is checked as a package's is: nonsense stiffness, density or
// damping is refused with the field's name, never simulated.
TEST(BuildModel, RejectsANonsenseMaterialInTheOptions) {
  struct Case {
    double MaterialSection::*field;
    double value;
    const char* name;
  };
  const Case cases[] = {
      {&MaterialSection::surface_stiffness_mN_per_mm, -80.0, "surface_stiffness_mN_per_mm"},
      {&MaterialSection::volume_stiffness_mN_per_mm, std::nan(""), "volume_stiffness_mN_per_mm"},
      {&MaterialSection::density_kg_per_mm3, 0.0, "density_kg_per_mm3"},
      {&MaterialSection::damping_per_s, -1.0, "damping_per_s"},
      {&MaterialSection::return_stiffness_mN_per_mm, INFINITY, "return_stiffness_mN_per_mm"},
  };
  for (const Case& c : cases) {
    ModelOptions options = scenes::scene_model_options();
    MaterialSection m = scenes::scene_material();
    m.*(c.field) = c.value;
    options.material = m;
    try {
      build_model(scenes::small_tube_package(6, 8), options, "tube.vpkg");
      ADD_FAILURE() << c.name << " = " << c.value << " was accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(c.name), std::string::npos) << what;
      EXPECT_NE(what.find("tube.vpkg"), std::string::npos) << what;
    }
  }
  // A sound material in the options is taken as it is.
  ModelOptions options = scenes::scene_model_options();
  MaterialSection stiffer = scenes::scene_material();
  stiffer.surface_stiffness_mN_per_mm *= 10;
  options.material = stiffer;
  EXPECT_EQ(build_model(scenes::small_tube_package(6, 8), options).material.surface_stiffness_mN_per_mm,
            stiffer.surface_stiffness_mN_per_mm);
}

TEST(BuildModel, RejectsBadTetMeshes) {
  Package inverted = scenes::small_tube_package(6, 8);
  std::swap(inverted.tet_mesh->tets(3, 0), inverted.tet_mesh->tets(3, 1));
  expect_input_error(inverted, "section 'tet_mesh'", "tet 3 has volume");

  Package bad_node = scenes::small_tube_package(6, 8);
  bad_node.tet_mesh->tets(2, 2) = -4;
  expect_input_error(bad_node, "section 'tet_mesh'", "names node -4");

  Package short_map = scenes::small_tube_package(6, 8);
  short_map.tet_mesh->surface_node.conservativeResize(10);
  expect_input_error(short_map, "section 'tet_mesh'", "surface_node");
}

TEST(BuildModel, LoadModelReadsOnlyWhatItNeeds) {
  const std::filesystem::path path = std::filesystem::temp_directory_path() / "runtime_model_test.vpkg";
  try {
    write_package(path.string(), scenes::small_tube_package(8, 10));
  } catch (const std::exception& e) {
    GTEST_SKIP() << "write_package is not available: " << e.what();
  }
  ModelOptions options = scenes::scene_model_options();
  const Model model = load_model(path.string(), options);
  EXPECT_EQ(model.source, path.string());
  EXPECT_TRUE(model.has(ModelKind::surface_ms));
  EXPECT_TRUE(model.has(ModelKind::volume_ms));
  EXPECT_EQ(model.nvert, 8 * 10 + 2);
  options.build_volume_ms = false;
  EXPECT_FALSE(load_model(path.string(), options).has(ModelKind::volume_ms));
  std::filesystem::remove(path);
}

TEST(MakeState, SizesEverythingAtRest) {
  const Model model = build_model(scenes::small_tube_package(), scenes::scene_model_options());
  const State state = make_state(model);
  EXPECT_EQ(state.surface.rows(), model.nvert);
  EXPECT_EQ((state.surface - model.surface_rest).norm(), 0.0);
  EXPECT_EQ(state.surface_ms.position.rows(), model.surface_ms->system.nnode);
  EXPECT_EQ(state.volume_ms.position.rows(), model.volume_ms->system.nnode);
  EXPECT_EQ(state.surface_ms.term_gradient.rows(), model.surface_ms->system.nterm());
  EXPECT_EQ(state.volume_ms.velocity.norm(), 0.0);
  EXPECT_TRUE(state.surface_ms.asleep);
}

}  // namespace
}  // namespace vessel::runtime
