// The implicit step of the deformable centerline (runtime/centerline_implicit.cpp,
// MMOptions::centerline_integrator = implicit_euler): the block profile LDLᵀ against a dense
// solve, and the implicit centerline against the substepped explicit one (the session-2
// integrator, accurate to its small substep) on the artificial vessel of Table 1: the same
// equilibrium, a close transient at the haptic dt, and no allocation.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>
#include <utility>
#include <vector>

#include "runtime/deformable_centerline.h"
#include "runtime/kernels/profile_ldlt.h"
#include "runtime/mm_model.h"
#include "runtime/scenes.h"
#include "runtime/step.h"
#include "tests/counting_allocator.h"

namespace vessel::runtime {
namespace {

TEST(MMImplicit, BlockProfileLdltMatchesADenseSolve) {
  // A random SPD matrix of 12 3x3 block rows with a variable profile (first block column of
  // each row), solved by the profile LDLᵀ and by Eigen's dense LLᵀ.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 12;
  const std::vector<int32_t> first = {0, 0, 1, 0, 2, 4, 3, 6, 5, 5, 9, 7};
  std::vector<int32_t> start(n + 1, 0);
  for (int r = 0; r < n; ++r) start[r + 1] = start[r] + r - first[r] + 1;
  // B has the profile's pattern; A = B Bᵀ + I has a wider one in general, so build A directly:
  // random blocks inside the profile, then a dominant diagonal.
  Eigen::MatrixXd dense = Eigen::MatrixXd::Zero(3 * n, 3 * n);
  for (int r = 0; r < n; ++r)
    for (int c = first[r]; c < r; ++c)
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) dense(3 * r + i, 3 * c + j) = dense(3 * c + j, 3 * r + i) = u(rng);
  for (int r = 0; r < 3 * n; ++r) dense(r, r) = 3.0 * n + u(rng);
  for (int r = 0; r < n; ++r)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < i; ++j) dense(3 * r + i, 3 * r + j) = dense(3 * r + j, 3 * r + i) = 0.5 * u(rng);
  std::vector<double> blocks(size_t(9 * start[n]), 0.0);
  for (int r = 0; r < n; ++r)
    for (int c = first[r]; c <= r; ++c)
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) blocks[size_t(9 * (start[r] + c - first[r]) + 3 * i + j)] = dense(3 * r + i, 3 * c + j);
  Eigen::VectorXd b(3 * n);
  for (int k = 0; k < 3 * n; ++k) b[k] = u(rng);
  const Eigen::VectorXd expected = dense.llt().solve(b);
  EXPECT_EQ(kernels::block_profile_ldlt_factor(n, first.data(), start.data(), blocks.data()), 0);
  Eigen::VectorXd x = b;
  kernels::block_profile_ldlt_solve(n, first.data(), start.data(), blocks.data(), x.data());
  EXPECT_LT((x - expected).norm(), 1e-12 * expected.norm());
}

TEST(MMImplicit, NonPositivePivotIsReplacedNotPropagated) {
  // An indefinite first block row (the second is fine and coupled to it): the factor counts the
  // bad pivot and stays finite.
  const std::vector<int32_t> first = {0, 0}, start = {0, 1, 3};
  std::vector<double> blocks = {-1, 0, 0, 0, 2, 0, 0, 0, 3,         // (0, 0)
                                0.1, 0, 0, 0, 0.1, 0, 0, 0, 0.1,    // (1, 0)
                                4, 0, 0, 0, 4, 0, 0, 0, 4};         // (1, 1)
  const int32_t n = int32_t(start.size()) - 1;
  EXPECT_EQ(kernels::block_profile_ldlt_factor(n, first.data(), start.data(), blocks.data()), 1);
  std::vector<double> x = {1, 1, 1, 1, 1, 1};
  kernels::block_profile_ldlt_solve(n, first.data(), start.data(), blocks.data(), x.data());
  for (double value : x) EXPECT_TRUE(std::isfinite(value));
}

struct PushRun {
  std::vector<MatrixX3d> surfaces;  // surface after every step
  double largest = 0;               // largest surface displacement from rest, mm
  int64_t resets = 0;
  int64_t pivot_fixes = 0;
  int64_t refactorizations = 0;
  MatrixX3d rest;
};

// GF(400) of Table 1 ramped up over 50 ms, held, then released (like vessel-run's scene), through
// runtime::step with the given centerline integrator.
PushRun run_push(CenterlineIntegrator integrator, double dt, double hold_s, double release_s, const MMOptions& mm) {
  const Package pkg = scenes::artificial_vessel_package();
  ModelOptions options = scenes::scene_model_options();
  options.build_volume_ms = false;
  options.mm = mm;
  options.mm.centerline_integrator = integrator;
  const Model model = build_model(pkg, options);
  State state = make_state(model);
  Inputs push;
  push.model = ModelKind::mm;
  scenes::apply_load(model, scenes::table1_loads().back(), push);  // GF(400)
  Inputs step_inputs = push;
  PushRun run;
  const int nhold = int(std::lround(hold_s / dt)), nrelease = int(std::lround(release_s / dt));
  for (int k = 0; k < nhold + nrelease; ++k) {
    const double t = (k + 1) * dt;
    const double ramp = k < nhold ? std::min(1.0, t / 0.05) : 0.0;
    for (int f = 0; f < push.nforce; ++f) step_inputs.forces[size_t(f)].force_mN = ramp * push.forces[size_t(f)].force_mN;
    step(model, state, step_inputs, dt);
    run.surfaces.push_back(state.surface);
    run.largest = std::max(run.largest, (state.surface - model.surface_rest).rowwise().norm().maxCoeff());
  }
  run.resets = state.mm.guard_resets;
  run.refactorizations = state.mm.refactorizations;
  run.rest = model.surface_rest;
  run.pivot_fixes = state.mm.pivot_fixes;
  return run;
}

double max_difference(const MatrixX3d& a, const MatrixX3d& b) { return (a - b).rowwise().norm().maxCoeff(); }

// Largest and root-mean-square (over the steps) surface difference between two runs from step
// `from` to step `to` (exclusive), mm.
std::pair<double, double> run_difference(const PushRun& a, const PushRun& b, size_t from, size_t to) {
  double worst = 0, sum2 = 0;
  for (size_t k = from; k < to; ++k) {
    const double d = max_difference(a.surfaces[k], b.surfaces[k]);
    worst = std::max(worst, d);
    sum2 += d * d;
  }
  return {worst, std::sqrt(sum2 / double(std::max<size_t>(1, to - from)))};
}

TEST(MMImplicit, AgreesWithTheSubsteppedCenterlineOnTheArtificialVessel) {
  // dt = 1 ms (the bench's haptic step). The substepped explicit run (h ≈ 6e-5 s) is the accurate
  // reference. GF(400) ramped over 50 ms, held 2.5 s (the material's 5 /s damping lets the
  // vessel ring for about a second), released 1.5 s.
  const double dt = 1e-3, hold = 2.5, release = 1.5;
  const PushRun reference = run_push(CenterlineIntegrator::substepped_explicit, dt, hold, release, {});
  const size_t nhold = size_t(std::lround(hold / dt)), nall = reference.surfaces.size();
  struct Variant {
    const char* name;
    bool bdf2;
    double refresh_strain;
    double dal_refresh_strain;
  };
  for (const Variant& variant : {Variant{"BDF2, lagged Jacobian (default)", true, 0.1, 0.3},
                                 Variant{"BDF2, lagged Jacobian, the DAL's at 0.1 (before session 9)", true, 0.1, 0.1},
                                 Variant{"BDF2, Jacobian every step", true, 0.0, 0.0},
                                 Variant{"backward Euler, lagged Jacobian", false, 0.1, 0.3}}) {
    MMOptions mm;
    mm.centerline_bdf2 = variant.bdf2;
    mm.jacobian_refresh_strain = variant.refresh_strain;
    mm.dal_jacobian_refresh_strain = variant.dal_refresh_strain;
    const PushRun implicit = run_push(CenterlineIntegrator::implicit_euler, dt, hold, release, mm);
    ASSERT_EQ(implicit.surfaces.size(), nall);
    EXPECT_EQ(implicit.resets, 0);
    EXPECT_EQ(implicit.pivot_fixes, 0);
    const auto rise = run_difference(implicit, reference, 0, 100);      // ramp and first overshoot
    const auto ring = run_difference(implicit, reference, 100, nhold);  // ringing down under the load
    const double held = max_difference(implicit.surfaces[nhold - 1], reference.surfaces[nhold - 1]);
    const double rest = (implicit.surfaces.back() - implicit.rest).rowwise().norm().maxCoeff();
    const double L = reference.largest;
    std::printf("%s: largest %.3f mm (reference %.3f); first 0.1 s worst %.3f rms %.3f mm; rest of the hold worst "
                "%.3f rms %.3f mm; end of hold %.5f mm (%.3f%%); after release %.5f mm; %lld factorizations in %zu "
                "steps\n",
                variant.name, implicit.largest, L, rise.first, rise.second, ring.first, ring.second, held,
                100 * held / L, rest, static_cast<long long>(implicit.refactorizations), nall);
    // Backward Euler's numerical damping takes ~4% off the first overshoot; BDF2's much less.
    EXPECT_NEAR(implicit.largest, L, (variant.bdf2 ? 0.03 : 0.05) * L);
    EXPECT_LT(rise.second, 0.08 * L);  // rms over the rise
    EXPECT_LT(held, 0.003 * L);        // the same held equilibrium
    EXPECT_LT(rest, 0.01 * L);         // back to rest
  }
}

TEST(MMImplicit, LargeStepsReachTheSameEquilibrium) {
  // dt = 1/30 s, 33 times the haptic step: still the same held equilibrium.
  const PushRun coarse = run_push(CenterlineIntegrator::implicit_euler, 1.0 / 30, 2.5, 0.0, {});
  const PushRun fine = run_push(CenterlineIntegrator::implicit_euler, 1e-3, 2.5, 0.0, {});
  const double d = max_difference(coarse.surfaces.back(), fine.surfaces.back());
  std::printf("dt 1/30 s vs 1 ms after 2.5 s of GF(400): %.5f mm of %.3f mm\n", d, fine.largest);
  EXPECT_LT(d, 0.003 * fine.largest);
  EXPECT_EQ(coarse.resets, 0);
}

TEST(MMImplicit, StepDoesNotAllocate) {
  const Package pkg = scenes::artificial_vessel_package();
  ModelOptions options = scenes::scene_model_options();
  options.build_volume_ms = false;
  const Model model = build_model(pkg, options);
  State state = make_state(model);
  Inputs push, poke, none;
  push.model = poke.model = none.model = ModelKind::mm;
  scenes::apply_load(model, scenes::table1_loads().back(), push);   // GF(400): builds a DAL
  scenes::apply_load(model, scenes::table1_loads().front(), poke);  // LF(10): drops it
  step(model, state, push, 1e-3);
  const long before = g_allocations.load();
  for (int k = 0; k < 50; ++k) step(model, state, k % 10 < 5 ? push : (k % 10 < 8 ? poke : none), 1e-3);
  EXPECT_EQ(g_allocations.load() - before, 0);
}

}  // namespace
}  // namespace vessel::runtime

