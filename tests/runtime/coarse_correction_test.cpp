// The two-level CG preconditioner (runtime/coarse_correction.h): the aggregates partition the
// free nodes into connected groups, the coarse matrix is the Galerkin product Pᵀ A P of the
// step's own matrix, its solve inverts it, and the implicit step reaches the same answer in
// fewer iterations than with block Jacobi alone.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>
#include <vector>

#include "runtime/coarse_correction.h"
#include "runtime/integrator.h"
#include "runtime/scenes.h"
#include "runtime/step.h"

namespace vessel::runtime {
namespace {

const Package& artificial() {
  static const Package package = scenes::artificial_vessel_package();
  return package;
}

void expect_valid_aggregates(const MassSpringSystem& sys) {
  ASSERT_TRUE(has_coarse_space(sys));
  const int32_t n = sys.nnode;
  std::vector<int32_t> size(size_t(sys.naggregate), 0);
  for (int32_t i = 0; i < n; ++i) {
    const int32_t a = sys.node_aggregate[i];
    if (sys.inv_mass[i] == 0.0) {
      EXPECT_EQ(a, -1) << "pinned node " << i;
      continue;
    }
    ASSERT_GE(a, 0) << "free node " << i;
    ASSERT_LT(a, sys.naggregate);
    ++size[size_t(a)];
  }
  for (int32_t a = 0; a < sys.naggregate; ++a) EXPECT_GT(size[size_t(a)], 0) << "empty aggregate " << a;
  // Every aggregate is connected through its own springs (breadth-first from its first node).
  std::vector<std::vector<int32_t>> neighbours(static_cast<size_t>(n));
  for (int32_t s = 0; s < sys.nspring; ++s) {
    neighbours[size_t(sys.spring_node(s, 0))].push_back(sys.spring_node(s, 1));
    neighbours[size_t(sys.spring_node(s, 1))].push_back(sys.spring_node(s, 0));
  }
  std::vector<int32_t> reached(size_t(sys.naggregate), 0);
  std::vector<uint8_t> seen(size_t(n), 0);
  for (int32_t i = 0; i < n; ++i) {
    const int32_t a = sys.node_aggregate[i];
    if (a < 0 || reached[size_t(a)] > 0) continue;
    std::vector<int32_t> queue{i};
    seen[size_t(i)] = 1;
    for (size_t h = 0; h < queue.size(); ++h)
      for (int32_t v : neighbours[size_t(queue[h])])
        if (!seen[size_t(v)] && sys.node_aggregate[v] == a) {
          seen[size_t(v)] = 1;
          queue.push_back(v);
        }
    reached[size_t(a)] = int32_t(queue.size());
  }
  int32_t disconnected = 0;
  for (int32_t a = 0; a < sys.naggregate; ++a) disconnected += reached[size_t(a)] != size[size_t(a)];
  EXPECT_EQ(disconnected, 0);
  // Every pair of aggregates an element couples lies inside the coarse matrix's profile.
  auto in_profile = [&](int32_t a, int32_t b) {
    if (a < 0 || b < 0) return true;
    const int32_t hi = std::max(a, b), lo = std::min(a, b);
    return sys.coarse_profile_first[hi] <= lo;
  };
  for (int32_t s = 0; s < sys.nspring; ++s)
    EXPECT_TRUE(in_profile(sys.node_aggregate[sys.spring_node(s, 0)], sys.node_aggregate[sys.spring_node(s, 1)]));
  for (int32_t t = 0; t < sys.nterm(); ++t)
    for (int p = 0; p < 4; ++p)
      for (int q = 0; q < 4; ++q)
        EXPECT_TRUE(in_profile(sys.node_aggregate[sys.term_node(t, p)], sys.node_aggregate[sys.term_node(t, q)]));
  for (int32_t r = 0; r < sys.naggregate; ++r) {
    EXPECT_LE(sys.coarse_profile_first[r], r);
    EXPECT_EQ(sys.coarse_profile_start[r + 1] - sys.coarse_profile_start[r], r - sys.coarse_profile_first[r] + 1);
  }
}

TEST(CoarseCorrection, AggregatesPartitionTheFreeNodesIntoConnectedGroups) {
  const Model model = build_model(artificial(), scenes::scene_model_options());
  for (const MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system}) {
    SCOPED_TRACE(sys->ntet > 0 ? "volume" : "surface");
    expect_valid_aggregates(*sys);
    EXPECT_GE(sys->naggregate, kCoarseAggregates / 2);
    EXPECT_LE(sys->naggregate, 2 * kCoarseAggregates);
  }
}

TEST(CoarseCorrection, AMeshWithoutFreeNodesGetsNoAggregates) {
  ModelOptions options = scenes::scene_model_options();
  const Model model = build_model(artificial(), options);
  MassSpringSystem sys = model.surface_ms->system;
  sys.inv_mass.setZero();
  build_coarse_space(sys);
  EXPECT_EQ(sys.naggregate, 0);
  EXPECT_FALSE(has_coarse_space(sys));
}

// Pᵀ A P y against the matrix-free product of the full system on the prolonged vector, and the
// coarse solve against the right-hand side it inverts, with a loaded, deformed surface and some
// nodes held by Inputs (which leave P).
TEST(CoarseCorrection, CoarseMatrixIsTheGalerkinProductAndItsSolveInvertsIt) {
  const Model model = build_model(artificial(), scenes::scene_model_options());
  const MassSpringSystem& sys = model.surface_ms->system;
  State state = make_state(model);
  Inputs inputs;
  inputs.model = ModelKind::surface_ms;
  scenes::apply_load(model, 400.0, 10, scenes::inward_normal(model, scenes::load_vertices(model, 1)[0]), inputs);
  for (int i = 0; i < 30; ++i) step(model, state, inputs, 1e-3);
  MassSpringState& st = state.surface_ms;
  for (int32_t i = 0; i < sys.nnode; i += 37) st.held[size_t(i)] = 1;  // held by a tool this step
  const double h = 1e-3;
  linearize_mass_spring(sys, st, h);
  EXPECT_EQ(factor_coarse_system(sys, st, h), 0);

  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  MatrixX3d r(sys.nnode, 3);
  for (int32_t i = 0; i < sys.nnode; ++i)
    for (int c = 0; c < 3; ++c) r(i, c) = st.held[size_t(i)] ? 0.0 : uniform(rng);
  solve_coarse_system(sys, st, r);  // y = (Pᵀ A P)⁻¹ Pᵀ r
  const MatrixX3d y = st.coarse_vector;
  MatrixX3d p = MatrixX3d::Zero(sys.nnode, 3), ap(sys.nnode, 3);
  MatrixX3d restricted_r = MatrixX3d::Zero(sys.naggregate, 3);
  for (int32_t i = 0; i < sys.nnode; ++i) {
    const int32_t a = sys.node_aggregate[i];
    if (a < 0 || st.held[size_t(i)]) continue;
    p.row(i) = y.row(a);
    restricted_r.row(a) += r.row(i);
  }
  apply_implicit_system(sys, st, h, p, ap);
  MatrixX3d galerkin = MatrixX3d::Zero(sys.naggregate, 3);  // Pᵀ A P y
  for (int32_t i = 0; i < sys.nnode; ++i) {
    const int32_t a = sys.node_aggregate[i];
    if (a >= 0 && !st.held[size_t(i)]) galerkin.row(a) += ap.row(i);
  }
  const double scale = restricted_r.cwiseAbs().maxCoeff();
  ASSERT_GT(scale, 0.0);
  EXPECT_LT((galerkin - restricted_r).cwiseAbs().maxCoeff(), 1e-9 * scale);

  // add_coarse_correction adds P y on the free rows only and returns r·z.
  MatrixX3d z = MatrixX3d::Zero(sys.nnode, 3);
  const double rz = add_coarse_correction(sys, st, r, z);
  EXPECT_DOUBLE_EQ((z - p).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_NEAR(rz, (r.array() * p.array()).sum(), 1e-12 * std::abs(rz) + 1e-300);
}

// The factor is kept from step to step, and rebuilt when dt or the held nodes change or after a
// step that needed more than cg_coarse_refresh_iterations iterations; a reset drops it.
TEST(CoarseCorrection, FactorIsKeptAndRebuiltWhenDtHoldsOrIterationsSaySo) {
  ModelOptions options = scenes::scene_model_options();
  options.build_volume_ms = false;
  const Model model = build_model(artificial(), options);
  State state = make_state(model);
  const MassSpringState& st = state.surface_ms;
  Inputs inputs;
  inputs.model = ModelKind::surface_ms;
  scenes::apply_load(model, 10.0, 1, scenes::inward_normal(model, scenes::load_vertices(model, 1)[0]), inputs);
  step(model, state, inputs, 1e-3);
  EXPECT_EQ(st.coarse_h, 1e-3);
  for (int i = 0; i < 400; ++i) step(model, state, inputs, 1e-3);  // rings down: few iterations per step
  ASSERT_LE(st.coarse_last_iterations, options.cg_coarse_refresh_iterations);
  const VectorXd kept = st.coarse_factor;
  const int64_t key = st.coarse_held_key;
  step(model, state, inputs, 1e-3);
  EXPECT_TRUE(st.coarse_factor == kept) << "a quiet step rebuilt the factor";

  step(model, state, inputs, 5e-4);  // a new dt
  EXPECT_EQ(st.coarse_h, 5e-4);
  EXPECT_FALSE(st.coarse_factor == kept);

  const VectorXd before_hold = st.coarse_factor;
  inputs.add_held(scenes::load_vertices(model, 1)[0]);  // a grasper takes a node
  step(model, state, inputs, 5e-4);
  EXPECT_NE(st.coarse_held_key, key);
  EXPECT_FALSE(st.coarse_factor == before_hold);

  reset_state(model, state);
  EXPECT_EQ(st.coarse_h, 0.0);

  // With a refresh threshold of 0 every step that iterated rebuilds it.
  options.cg_coarse_refresh_iterations = 0;
  const Model eager = build_model(artificial(), options);
  State eager_state = make_state(eager);
  inputs.clear_held();
  step(eager, eager_state, inputs, 1e-3);
  ASSERT_GT(eager_state.surface_ms.coarse_last_iterations, 0);
  const VectorXd first = eager_state.surface_ms.coarse_factor;
  step(eager, eager_state, inputs, 1e-3);
  EXPECT_FALSE(eager_state.surface_ms.coarse_factor == first);
}

struct Response {
  std::vector<double> displacement;  // of the loaded point after each step, mm
  int64_t cg_iterations = 0;
  int64_t unconverged = 0;
};

Response run(const Package& package, ModelKind kind, bool coarse, double force_mN, int points, int steps,
        double tolerance = -1) {
  ModelOptions options = scenes::scene_model_options();
  options.cg_coarse_correction = coarse;
  if (tolerance > 0) {
    options.cg_tolerance = tolerance;
    options.cg_force_tolerance_mN = 0.0;
    options.cg_max_iterations = 3000;
  }
  const Model model = build_model(package, options);
  State state = make_state(model);
  Inputs inputs;
  inputs.model = kind;
  scenes::apply_load(model, force_mN, points, scenes::inward_normal(model, scenes::load_vertices(model, 1)[0]), inputs);
  const int32_t loaded = inputs.forces[0].vertex;
  Response out;
  for (int i = 0; i < steps; ++i) {
    step(model, state, inputs, 1e-3);
    out.displacement.push_back((state.surface.row(loaded) - model.surface_rest.row(loaded)).norm());
  }
  out.cg_iterations = state.stats.cg_iterations;
  out.unconverged = state.stats.cg_unconverged;
  return out;
}

double worst_difference(const Response& a, const Response& b) {
  double worst = 0;
  for (size_t i = 0; i < a.displacement.size(); ++i)
    worst = std::max(worst, std::abs(a.displacement[i] - b.displacement[i]));
  return worst;
}

// On the artificial vessel (a step load, so the tube rings between its held ends): tightly
// converged, both preconditioners give the same motion, the two-level one in fewer iterations;
// at the default tolerances and cap it needs no more iterations and stays closer to the tight
// answer, within 2% of the largest displacement (measured: block Jacobi 12.7%, 15.3%, 15.8% off;
// two-level 0.12%, 0.12%, 0.34%).
TEST(CoarseCorrection, SameMotionInFewerIterationsThanBlockJacobi) {
  struct Case {
    ModelKind kind;
    double force_mN;
    int points;
  };
  for (const Case c : {Case{ModelKind::surface_ms, 10.0, 1}, Case{ModelKind::surface_ms, 400.0, 10},
                       Case{ModelKind::volume_ms, 400.0, 10}}) {
    SCOPED_TRACE(std::string(model_kind_name(c.kind)) + " " + std::to_string(c.force_mN) + " mN");
    const int steps = c.kind == ModelKind::volume_ms ? 12 : 40;
    const Response tight_coarse = run(artificial(), c.kind, true, c.force_mN, c.points, steps, 1e-7);
    const Response tight_jacobi = run(artificial(), c.kind, false, c.force_mN, c.points, steps, 1e-7);
    EXPECT_EQ(tight_coarse.unconverged, 0);
    EXPECT_EQ(tight_jacobi.unconverged, 0);
    double largest = 0;
    for (double d : tight_jacobi.displacement) largest = std::max(largest, d);
    ASSERT_GT(largest, 0.1);
    EXPECT_LT(worst_difference(tight_coarse, tight_jacobi), 1e-5 * largest);
    EXPECT_LT(tight_coarse.cg_iterations, 0.7 * double(tight_jacobi.cg_iterations));

    const Response coarse = run(artificial(), c.kind, true, c.force_mN, c.points, steps);
    const Response jacobi = run(artificial(), c.kind, false, c.force_mN, c.points, steps);
    // (While the step load rings, both stop at the 40-iteration cap: the same iterations, but the
    // two-level solve is the closer one.)
    EXPECT_LE(coarse.cg_iterations, jacobi.cg_iterations);
    const double error_coarse = worst_difference(coarse, tight_jacobi);
    const double error_jacobi = worst_difference(jacobi, tight_jacobi);
    EXPECT_LE(error_coarse, error_jacobi);
    EXPECT_LT(error_coarse, 0.02 * largest);
    std::printf("%s %g mN: CG iterations tight %lld -> %lld, default %lld -> %lld; worst error %.3g%% -> %.3g%%\n",
                model_kind_name(c.kind), c.force_mN, static_cast<long long>(tight_jacobi.cg_iterations),
                static_cast<long long>(tight_coarse.cg_iterations), static_cast<long long>(jacobi.cg_iterations),
                static_cast<long long>(coarse.cg_iterations), 100 * error_jacobi / largest,
                100 * error_coarse / largest);
  }
}

}  // namespace
}  // namespace vessel::runtime
