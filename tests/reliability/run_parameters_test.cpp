// Run parameters that make no sense (issue 6's bad-input corpus, runtime half), against the
// runtime's entry points build_model() and step(), for every model: zero, negative and
// non-finite time steps; absurd, zero, negative and NaN stiffness; forces of NaN, infinity and
// 1e30 mN; forces and holds naming vertices that do not exist; input counts past the
// capacity. Each must be refused (build_model throws vessel::InputError, step() rejects and
// counts it) or guarded (the state stays finite); nothing may crash or produce a NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "common/error.h"
#include "runtime/scenes.h"
#include "runtime/step.h"
#include "tests/reliability/state_hash.h"

namespace {

using namespace vessel;
using runtime::Inputs;
using runtime::Model;
using runtime::ModelKind;
using runtime::State;
using vessel::reliability::state_hash;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
const ModelKind kModels[] = {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm};

const Package& tube() {
  static const Package p = runtime::scenes::small_tube_package(8, 8);
  return p;
}

Model tube_model(const runtime::ModelOptions& options = runtime::scenes::scene_model_options()) {
  return runtime::build_model(tube(), options, "tube");
}

// Steps `steps` times under a 400 mN load (global for the MM-Model) and returns the state.
State run_loaded(const Model& model, ModelKind kind, double dt, int steps) {
  State state = runtime::make_state(model);
  Inputs inputs;
  inputs.model = kind;
  runtime::scenes::apply_load(model, 400.0, 10, Eigen::Vector3d(0, 0, -1), inputs);
  for (int i = 0; i < steps; ++i) runtime::step(model, state, inputs, dt);
  return state;
}

TEST(RunParameters, NonPositiveOrNonFiniteTimeStepsAreRejectedAndLeaveTheStateUnchanged) {
  const Model model = tube_model();
  for (const ModelKind kind : kModels) {
    State state = run_loaded(model, kind, 1e-3, 20);  // a moving state, not the rest state
    Inputs inputs;
    inputs.model = kind;
    runtime::scenes::apply_load(model, 400.0, 10, Eigen::Vector3d(0, 0, -1), inputs);
    const uint64_t before = state_hash(state);
    const int64_t rejected = state.stats.rejected_steps;
    int tried = 0;
    for (const double dt : {0.0, -0.0, -1e-3, -1.0, kNaN, -kNaN, kInf, -kInf}) {
      runtime::step(model, state, inputs, dt);
      ++tried;
      EXPECT_EQ(state_hash(state), before) << runtime::model_kind_name(kind) << " dt " << dt;
    }
    EXPECT_EQ(state.stats.rejected_steps - rejected, tried) << runtime::model_kind_name(kind);
  }
}

TEST(RunParameters, AbsurdlyLargeTimeStepsStayFinite) {
  const Model model = tube_model();
  for (const ModelKind kind : kModels)
    for (const double dt : {0.1, 1.0, 1e3, 1e300}) {
      const State state = run_loaded(model, kind, dt, 20);
      EXPECT_TRUE(state.surface.allFinite()) << runtime::model_kind_name(kind) << " dt " << dt;
    }
}

TEST(RunParameters, NonFiniteForcesAndMissingVerticesAreIgnoredAndCounted) {
  const Model model = tube_model();
  for (const ModelKind kind : kModels) {
    State state = runtime::make_state(model);
    Inputs inputs;
    inputs.model = kind;
    inputs.add_force(3, Eigen::Vector3d(kNaN, 0, 0));
    inputs.add_force(4, Eigen::Vector3d(0, kInf, 0));
    inputs.add_force(5, Eigen::Vector3d(0, 0, -kInf));
    inputs.add_force(-1, Eigen::Vector3d(0, 0, 10));
    inputs.add_force(model.nvert, Eigen::Vector3d(0, 0, 10));
    inputs.add_force(std::numeric_limits<int32_t>::max(), Eigen::Vector3d(0, 0, 10));
    inputs.add_held(-7);
    inputs.add_held(model.nvert + 1);
    for (int i = 0; i < 50; ++i) runtime::step(model, state, inputs, 1e-3);
    EXPECT_TRUE(state.surface.allFinite()) << runtime::model_kind_name(kind);
    EXPECT_GE(state.stats.ignored_inputs, 8) << runtime::model_kind_name(kind);
    // Nothing valid pushed: the vessel is still at rest.
    EXPECT_LT((state.surface - model.surface_rest).cwiseAbs().maxCoeff(), 1e-9) << runtime::model_kind_name(kind);
  }
}

TEST(RunParameters, AHugeFiniteForceIsGuardedNotANaN) {
  const Model model = tube_model();
  for (const ModelKind kind : kModels)
    for (const double f : {1e6, 1e12, 1e30, 1e300}) {
      State state = runtime::make_state(model);
      Inputs inputs;
      inputs.model = kind;
      runtime::scenes::apply_load(model, f, 10, Eigen::Vector3d(0, 0, -1), inputs);
      for (int i = 0; i < 30; ++i) runtime::step(model, state, inputs, 1e-3);
      EXPECT_TRUE(state.surface.allFinite()) << runtime::model_kind_name(kind) << " force " << f;
    }
}

TEST(RunParameters, InputCountsPastTheCapacityAreClamped) {
  const Model model = tube_model();
  for (const ModelKind kind : kModels) {
    State state = runtime::make_state(model);
    Inputs inputs;
    inputs.model = kind;
    runtime::scenes::apply_load(model, 100.0, 10, Eigen::Vector3d(0, 0, -1), inputs);
    Inputs corrupted = inputs;
    corrupted.nforce = 1 << 30;  // a caller that wrote the count directly
    corrupted.nheld = -5;
    for (int i = 0; i < 20; ++i) runtime::step(model, state, corrupted, 1e-3);
    EXPECT_TRUE(state.surface.allFinite()) << runtime::model_kind_name(kind);
    corrupted.nforce = -3;
    corrupted.nheld = 1 << 30;
    for (int i = 0; i < 20; ++i) runtime::step(model, state, corrupted, 1e-3);
    EXPECT_TRUE(state.surface.allFinite()) << runtime::model_kind_name(kind);
  }
}

// A material the caller passes in memory (ModelOptions::material) bypasses the package reader's
// validation: build_model must refuse it, or every model must stay finite with it.
void expect_refused_or_guarded(const std::string& what, const std::function<void(MaterialSection&)>& edit) {
  runtime::ModelOptions options = runtime::scenes::scene_model_options();
  MaterialSection material = runtime::scenes::scene_material();
  edit(material);
  options.material = material;
  Model model;
  try {
    model = tube_model(options);
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tube"), std::string::npos) << what << ": " << e.what();
    std::printf("%-32s refused: %s\n", what.c_str(), e.what());
    return;
  }
  for (const ModelKind kind : kModels) {
    if (!model.has(kind)) continue;
    const State state = run_loaded(model, kind, 1e-3, 50);
    EXPECT_TRUE(state.surface.allFinite()) << what << ", " << runtime::model_kind_name(kind);
    std::printf("%-32s accepted, %-10s guarded: %lld node resets, max displacement %.3g mm\n", what.c_str(),
                runtime::model_kind_name(kind), (long long)state.stats.node_resets,
                (state.surface - model.surface_rest).rowwise().norm().maxCoeff());
  }
}

TEST(RunParameters, AbsurdStiffnessIsRefusedOrGuarded) {
  expect_refused_or_guarded("surface stiffness 1e12", [](MaterialSection& m) { m.surface_stiffness_mN_per_mm = 1e12; });
  expect_refused_or_guarded("surface stiffness 1e-12", [](MaterialSection& m) { m.surface_stiffness_mN_per_mm = 1e-12; });
  expect_refused_or_guarded("centerline stiffness 1e12", [](MaterialSection& m) { m.centerline_stiffness_mN_per_mm = 1e12; });
  expect_refused_or_guarded("angular stiffness 1e15", [](MaterialSection& m) { m.angular_stiffness_mN_mm_per_rad = 1e15; });
  expect_refused_or_guarded("volume stiffness 1e12", [](MaterialSection& m) { m.volume_stiffness_mN_per_mm = 1e12; });
  expect_refused_or_guarded("stiffness ratio 1e12", [](MaterialSection& m) {
    m.surface_stiffness_mN_per_mm = 1e-6;
    m.bending_stiffness_mN_per_mm = 1e6;
  });
}

TEST(RunParameters, NegativeZeroOrNaNMaterialIsRefusedOrGuarded) {
  expect_refused_or_guarded("negative surface stiffness", [](MaterialSection& m) { m.surface_stiffness_mN_per_mm = -50; });
  expect_refused_or_guarded("NaN surface stiffness", [](MaterialSection& m) { m.surface_stiffness_mN_per_mm = kNaN; });
  expect_refused_or_guarded("negative centerline stiffness", [](MaterialSection& m) { m.centerline_stiffness_mN_per_mm = -200; });
  expect_refused_or_guarded("zero density", [](MaterialSection& m) { m.density_kg_per_mm3 = 0; });
  expect_refused_or_guarded("negative density", [](MaterialSection& m) { m.density_kg_per_mm3 = -1e-6; });
  expect_refused_or_guarded("NaN damping", [](MaterialSection& m) { m.damping_per_s = kNaN; });
  expect_refused_or_guarded("infinite switch force", [](MaterialSection& m) { m.switch_force_mN = kInf; });
  expect_refused_or_guarded("zero wall thickness", [](MaterialSection& m) { m.wall_thickness_mm = 0; });
}

TEST(RunParameters, NonsenseModelOptionsAreRefusedOrGuarded) {
  auto check = [](const std::string& what, const std::function<void(runtime::ModelOptions&)>& edit) {
    runtime::ModelOptions options = runtime::scenes::scene_model_options();
    edit(options);
    Model model;
    try {
      model = tube_model(options);
    } catch (const InputError&) {
      return;
    }
    for (const ModelKind kind : kModels) {
      if (!model.has(kind)) continue;
      const State state = run_loaded(model, kind, 1e-3, 30);
      EXPECT_TRUE(state.surface.allFinite()) << what << ", " << runtime::model_kind_name(kind);
    }
  };
  check("zero substeps", [](runtime::ModelOptions& o) { o.substeps = 0; });
  check("negative substeps", [](runtime::ModelOptions& o) { o.substeps = -4; });
  check("no CG iterations", [](runtime::ModelOptions& o) { o.cg_max_iterations = 0; });
  check("NaN CG tolerance", [](runtime::ModelOptions& o) { o.cg_tolerance = kNaN; });
  check("negative anchor stiffness", [](runtime::ModelOptions& o) { o.anchor_stiffness_mN_per_mm = -1; });
  check("NaN damping", [](runtime::ModelOptions& o) { o.stiffness_damping_s = kNaN; });
  check("pinned vertex out of range", [](runtime::ModelOptions& o) { o.pinned_vertices = {-1, 1 << 30}; });
}

}  // namespace
