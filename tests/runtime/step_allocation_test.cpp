// step() must never allocate (issue 4; STYLE.md section 3). This executable replaces the global
// operator new with a counting one and steps every model of the scenes many times.
#include <gtest/gtest.h>

#include <atomic>
#include <functional>
#include <cstdlib>
#include <new>

#include "runtime/scenes.h"
#include "runtime/step.h"

#include "tests/counting_allocator.h"

namespace vessel::runtime {
namespace {

long allocations_during(const std::function<void()>& work) {
  const long before = g_allocations.load();
  work();
  return g_allocations.load() - before;
}

TEST(StepAllocation, CounterSeesAllocations) {
  // The counter itself works (otherwise the zero below proves nothing).
  // (Both allocations escape through a volatile pointer: the compiler may otherwise elide a
  // new/delete pair, and GCC 12 at -O3 did elide one once this file grew.)
  static std::vector<int>* volatile sink = nullptr;
  const long n = allocations_during([] {
    sink = new std::vector<int>(100);
    std::vector<int>* v = sink;
    delete v;
  });
  EXPECT_GE(n, 2);
}

class StepAllocationPerModel : public ::testing::TestWithParam<std::tuple<ModelKind, Integrator>> {};

TEST_P(StepAllocationPerModel, NoHeapAllocationWhileStepping) {
  const auto [kind, integrator] = GetParam();
  ModelOptions options = scenes::scene_model_options();
  options.integrator = integrator;
  options.substeps = integrator == Integrator::semi_implicit_euler ? 8 : 1;
  const Model model = build_model(scenes::small_tube_package(), options);
  if (!model.has(kind)) GTEST_SKIP() << model_kind_name(kind) << " is not built yet";
  State state = make_state(model);
  Inputs inputs;
  inputs.model = kind;
  scenes::apply_load(model, 200.0, 10, Eigen::Vector3d(0, 0, -1), inputs);
  inputs.add_held(inputs.forces[0].vertex + 1);
  inputs.add_force(-5, Eigen::Vector3d(1, 0, 0));  // ignored input: counted, not allocated
  const long n = allocations_during([&] {
    for (int i = 0; i < 500; ++i) {
      if (i == 250) inputs.clear_forces();  // load removed half way
      if (i == 400) inputs.add_force(model.nvert / 2, Eigen::Vector3d(0, 0, -10));  // then a local poke
      step(model, state, inputs, 1e-3);
    }
    step(model, state, inputs, -1.0);  // rejected step
  });
  EXPECT_EQ(n, 0) << model_kind_name(kind) << " with " << integrator_name(integrator);
  EXPECT_EQ(state.stats.steps, 500);
  EXPECT_EQ(state.stats.rejected_steps, 1);
  EXPECT_GT(state.stats.ignored_inputs, 0);
}

TEST(StepAllocation, NoHeapAllocationWithTheLinearizationLaggedOrNot) {
  // The lagged linearisation (ModelOptions::relinearize_fraction) on and off, every model, the
  // local patches on: lagged steps, relinearisations, patch steps and full steps, none allocates.
  for (double fraction : {0.0, 0.01, 1.0}) {
    ModelOptions options = scenes::scene_model_options();
    options.relinearize_fraction = fraction;
    options.tet_volume_stiffness_mN_per_mm = 5.0;
    options.surface_local_patch.enabled = fraction == 1.0;
    const Model model = build_model(scenes::small_tube_package(), options);
    for (ModelKind kind : {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm}) {
      if (!model.has(kind)) continue;
      State state = make_state(model);
      Inputs inputs;
      inputs.model = kind;
      scenes::apply_load(model, 200.0, 10, Eigen::Vector3d(0, 0, -1), inputs);
      const long n = allocations_during([&] {
        for (int i = 0; i < 400; ++i) {
          if (i == 150) inputs.clear_forces();
          if (i == 250) inputs.add_force(model.nvert / 2, Eigen::Vector3d(0, 0, -10));
          if (i == 300) inputs.add_held(model.nvert / 3);
          step(model, state, inputs, 1e-3);
        }
      });
      EXPECT_EQ(n, 0) << model_kind_name(kind) << " fraction " << fraction;
      if (fraction > 0.0 && kind != ModelKind::mm) {
        EXPECT_GT(state.stats.lagged_steps, 0) << model_kind_name(kind) << " fraction " << fraction;
      }
      if (fraction == 0.0) {
        EXPECT_EQ(state.stats.lagged_steps, 0);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    AllModels, StepAllocationPerModel,
    ::testing::Combine(::testing::Values(ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm),
                       ::testing::Values(Integrator::implicit_euler, Integrator::semi_implicit_euler)),
    [](const ::testing::TestParamInfo<std::tuple<ModelKind, Integrator>>& info) {
      std::string name = std::string(model_kind_name(std::get<0>(info.param))) + "_" +
                         integrator_name(std::get<1>(info.param));
      for (char& c : name)
        if (c == '-') c = '_';
      return name;
    });

TEST(StepAllocation, StateCopyRewindsWithoutSharing) {
  // A State is a value: copying it (to rewind) and stepping the copy leaves the original alone.
  const Model model = build_model(scenes::small_tube_package(), scenes::scene_model_options());
  State a = make_state(model);
  Inputs inputs;
  scenes::apply_load(model, 50.0, 1, Eigen::Vector3d(0, 0, -1), inputs);
  for (int i = 0; i < 20; ++i) step(model, a, inputs, 1e-3);
  State b = a;
  for (int i = 0; i < 20; ++i) step(model, b, inputs, 1e-3);
  State c = a;
  for (int i = 0; i < 20; ++i) step(model, c, inputs, 1e-3);
  EXPECT_EQ((b.surface - c.surface).norm(), 0.0);  // deterministic from the same state
  EXPECT_GT((b.surface - a.surface).norm(), 0.0);
}

}  // namespace
}  // namespace vessel::runtime
