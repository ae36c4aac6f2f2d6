// The trainer's probe of runtime/scenes.h (vessel-bench haptic): its force profile and path, and
// the MM-Model under it on the paper's artificial vessel: stable, no allocation while stepping,
// switching to global mode only while pushed past the threshold, close to the same model with
// its local part stepped in full (no local patch), and back at rest after release.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <vector>

#include "runtime/scenes.h"
#include "runtime/step.h"
#include "tests/counting_allocator.h"

namespace vessel::runtime {
namespace {

TEST(ProbeScene, PhasesAreBackToBackAndTheForceIsContinuous) {
  const auto& phases = scenes::probe_phases();
  ASSERT_EQ(phases.size(), 6u);
  EXPECT_EQ(phases.front().begin_s, 0.0);
  for (size_t k = 1; k < phases.size(); ++k) EXPECT_EQ(phases[k].begin_s, phases[k - 1].end_s);
  EXPECT_EQ(phases.back().end_s, scenes::probe_duration_s());
  EXPECT_EQ(scenes::probe_force_mN(0.0), 0.0);
  EXPECT_NEAR(scenes::probe_force_mN(0.1), 10.0, 1e-12);
  EXPECT_NEAR(scenes::probe_force_mN(0.8), 10.0, 1e-12);
  EXPECT_NEAR(scenes::probe_force_mN(1.3), 150.0, 1e-12);
  EXPECT_EQ(scenes::probe_force_mN(1.5), 0.0);
  EXPECT_EQ(scenes::probe_force_mN(-1.0), 0.0);
  double low = 1e9, high = 0, jump = 0;
  for (double t = 0.0; t < scenes::probe_duration_s(); t += 1e-4) {
    if (t > 0.1 && t < 0.6) low = std::min(low, scenes::probe_force_mN(t)), high = std::max(high, scenes::probe_force_mN(t));
    jump = std::max(jump, std::abs(scenes::probe_force_mN(t + 1e-4) - scenes::probe_force_mN(t)));
  }
  EXPECT_NEAR(low, 9.0, 0.01);   // the tremor: ±10 %
  EXPECT_NEAR(high, 11.0, 0.01);
  EXPECT_LT(jump, 0.25);  // mN per 0.1 ms: no step anywhere (the steepest is the push ramp, 0.21)
}

class ProbeOnArtificialVessel : public ::testing::Test {
 protected:
  static ModelOptions options(bool local_patch) {
    ModelOptions o = scenes::scene_model_options();
    o.build_volume_ms = false;
    if (!local_patch) o.mm.local_patch = disabled_local_patch();
    return o;
  }
  static const Package& package() {
    static const Package p = scenes::artificial_vessel_package();
    return p;
  }
};

TEST_F(ProbeOnArtificialVessel, PathIsAChainOfUnpinnedEdgeNeighbours) {
  const Model model = build_model(package(), options(true));
  const std::vector<int32_t> path = scenes::probe_path(model);
  ASSERT_EQ(path.size(), 8u);
  EXPECT_EQ(path[0], scenes::load_vertices(model, 1)[0]);
  EXPECT_EQ(std::set<int32_t>(path.begin(), path.end()).size(), path.size());
  std::set<std::pair<int32_t, int32_t>> edges;
  for (Eigen::Index t = 0; t < model.triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = model.triangles(t, c), b = model.triangles(t, (c + 1) % 3);
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  for (size_t k = 0; k < path.size(); ++k) {
    EXPECT_EQ(model.vertex_pinned[path[k]], 0);
    if (k > 0) {
      EXPECT_TRUE(edges.count({std::min(path[k - 1], path[k]), std::max(path[k - 1], path[k])})) << k;
    }
  }
  // It slides: the end is several edges away from the start.
  EXPECT_GT((model.surface_rest.row(path.back()) - model.surface_rest.row(path.front())).norm(), 5.0);
}

TEST_F(ProbeOnArtificialVessel, ForceIsSplitAlongThePathWithoutLosingAny) {
  const Model model = build_model(package(), options(true));
  const std::vector<int32_t> path = scenes::probe_path(model);
  Inputs inputs;
  for (const double t : {0.05, 0.3, 0.6, 0.77, 0.85, 1.1, 1.3, 1.45, 1.7}) {
    scenes::apply_probe(model, path, t, inputs);
    Eigen::Vector3d total = Eigen::Vector3d::Zero();
    for (int32_t k = 0; k < inputs.nforce; ++k) total += inputs.forces[size_t(k)].force_mN;
    EXPECT_NEAR(total.norm(), scenes::probe_force_mN(t), 1e-9) << t;
    EXPECT_LE(inputs.nforce, 2) << t;
    if (t > 0.6 && t < 1.1) {
      EXPECT_EQ(inputs.nforce, 2) << t;  // between two path vertices
    }
    // Inward: against the outward normal of the contact.
    if (inputs.nforce > 0) {
      EXPECT_GT(total.dot(scenes::inward_normal(model, inputs.forces[0].vertex)), 0.0) << t;
    }
  }
}

TEST_F(ProbeOnArtificialVessel, MMModelFollowsTheProbeStablyAndCloseToTheFullLocalStep) {
  const Model model = build_model(package(), options(true));
  const Model reference = build_model(package(), options(false));
  const std::vector<int32_t> path = scenes::probe_path(model);
  State state = make_state(model), full = make_state(reference);
  Inputs inputs;
  inputs.model = ModelKind::mm;
  const double dt = 1e-3;
  const int nsteps = int(std::lround(scenes::probe_duration_s() / dt));
  std::vector<double> error(scenes::probe_phases().size(), 0.0);
  std::vector<int> global(scenes::probe_phases().size(), 0);
  double largest = 0;
  long allocations = 0;
  for (int i = 0; i < nsteps; ++i) {
    const double t = i * dt;
    scenes::apply_probe(model, path, t, inputs);
    const long before = g_allocations.load();
    step(model, state, inputs, dt);
    allocations += g_allocations.load() - before;
    step(reference, full, inputs, dt);
    ASSERT_TRUE(state.surface.allFinite()) << "step " << i;
    size_t phase = 0;
    while (t >= scenes::probe_phases()[phase].end_s) ++phase;
    error[phase] = std::max(error[phase], (state.surface - full.surface).rowwise().norm().maxCoeff());
    largest = std::max(largest, (full.surface - reference.surface_rest).rowwise().norm().maxCoeff());
    global[phase] += state.mm.global_mode;
  }
  EXPECT_EQ(allocations, 0);
  EXPECT_EQ(state.stats.node_resets, 0);
  EXPECT_EQ(state.mm.guard_resets, 0);
  EXPECT_GT(largest, 1.0);  // the push bends the vessel by millimetres
  // Global mode exactly while the probe pushes past the 50 mN switch.
  EXPECT_EQ(global[0] + global[1] + global[2] + global[5], 0);
  EXPECT_GT(global[3], 0);
  for (size_t k = 0; k < error.size(); ++k)
    EXPECT_LT(error[k], 0.03 * largest) << scenes::probe_phases()[k].name << ": " << error[k] << " mm of " << largest;
  // Released for 0.5 s: most of the way back to rest, like the full local step (the return to
  // within 1 % is Stability.RemovingTheLoadReturnsToRest's, over 4 s).
  const double left = (state.surface - model.surface_rest).rowwise().norm().maxCoeff();
  const double left_full = (full.surface - reference.surface_rest).rowwise().norm().maxCoeff();
  EXPECT_LT(left, 0.02 * largest) << left << " mm left, full local step " << left_full;
  EXPECT_LT(left, left_full + 0.005 * largest) << left << " mm left, full local step " << left_full;
}

}  // namespace
}  // namespace vessel::runtime
