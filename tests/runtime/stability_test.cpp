// The hard cases of issue 4 for every model through runtime::step(): time steps from 1e-4 s to
// 1/30 s, forces from 10 to 1e4 mN, a stiffness ratio of 1e4, 1e5 steps under a steady load,
// and the return to rest when the load is removed. None may produce a NaN or trip the guard;
// the energy stays bounded; the surface does not fold (no hinge turns by more than 90 degrees
// from its rest angle) and, for the volume model, no tet inverts, unless a test says otherwise.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "runtime/deformable_centerline.h"
#include "runtime/integrator.h"
#include "runtime/kernels/bending.h"
#include "runtime/kernels/tet_volume.h"
#include "runtime/scenes.h"
#include "runtime/step.h"

namespace vessel::runtime {
namespace {

constexpr double kPi = 3.14159265358979323846;
const ModelKind kAllModels[] = {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm};

// Hinges of the surface (the surface model's topology) folded by more than 90 degrees.
int folded_hinges(const Model& model, const MatrixX3d& surface) {
  const MassSpringSystem& sys = model.surface_ms->system;
  int folded = 0;
  for (int32_t h = 0; h < sys.nhinge; ++h) {
    const auto q = sys.term_node.row(sys.ntet + h);
    const double theta = kernels::dihedral_angle(surface.row(q[0]).transpose(), surface.row(q[1]).transpose(),
                                                 surface.row(q[2]).transpose(), surface.row(q[3]).transpose());
    if (std::abs(kernels::wrapped_angle_difference(theta, sys.hinge_rest_angle[h])) > 0.5 * kPi) ++folded;
  }
  return folded;
}

int inverted_tets(const Model& model, const State& state) {
  const MassSpringSystem& sys = model.volume_ms->system;
  int inverted = 0;
  const MatrixX3d& x = state.volume_ms.position;
  for (int32_t t = 0; t < sys.ntet; ++t) {
    const auto q = sys.term_node.row(t);
    if (kernels::tet_volume(x.row(q[0]).transpose(), x.row(q[1]).transpose(), x.row(q[2]).transpose(),
                            x.row(q[3]).transpose()) <= 0.0)
      ++inverted;
  }
  return inverted;
}

double max_displacement(const Model& model, const MatrixX3d& surface) {
  return (surface - model.surface_rest).rowwise().norm().maxCoeff();
}

// The mechanical energy of the model that ran, mN·mm. The MM-Model's is its centerline's (a
// global load's, with the DAL springs) plus its local surface part's (a local load's).
double model_energy(const Model& model, const State& state, ModelKind kind) {
  if (kind == ModelKind::surface_ms) return mass_spring_energy(model.surface_ms->system, state.surface_ms).total();
  if (kind == ModelKind::volume_ms) return mass_spring_energy(model.volume_ms->system, state.volume_ms).total();
  return centerline_energy(*model.mm, state.mm).total() +
         mass_spring_energy(model.surface_ms->system, state.mm_local).total();
}

struct RunResult {
  double max_displacement = 0;
  double final_displacement = 0;  // of the first loaded vertex
  bool finite = true;
  int64_t resets = 0;
  int folded = 0;
  int inverted = 0;
  bool energy_bounded = true;   // E <= 2 F u_max throughout (see run_loaded)
  std::string first_energy_excess;  // where it first failed, for the failure message
  double energy_first_half = 0;  // largest energy over the first half of the run
  double energy_second_half = 0; // ... and over the second half
  bool energy_not_growing() const { return energy_second_half <= 1.5 * energy_first_half + 1e-9; }
};

// Runs `steps` steps of dt under a total force spread over `points` vertices along −z.
RunResult run_loaded(const Model& model, ModelKind kind, double force_mN, int points, double dt, int steps) {
  State state = make_state(model);
  Inputs inputs;
  inputs.model = kind;
  scenes::apply_load(model, force_mN, points, Eigen::Vector3d(0, 0, -1), inputs);
  const int32_t loaded = inputs.forces[0].vertex;
  RunResult r;
  for (int i = 0; i < steps; ++i) {
    step(model, state, inputs, dt);
    const double d = max_displacement(model, state.surface);
    r.max_displacement = std::max(r.max_displacement, d);
    if (!state.surface.allFinite()) r.finite = false;
    // Energy bound: stored plus kinetic energy never exceeds twice the work the load has done at
    // the largest displacement seen (a conservative system under a suddenly applied load stores
    // at most that; damping only lowers it).
    const double energy = model_energy(model, state, kind);
    const double work_bound = 2.0 * force_mN * r.max_displacement + 1e-9;
    if (!(energy <= work_bound)) {
      if (r.energy_bounded) r.first_energy_excess = "step " + std::to_string(i) + ": " + std::to_string(energy) +
                                                     " mN·mm > " + std::to_string(work_bound);
      r.energy_bounded = false;
    }
    double& half = 2 * i < steps ? r.energy_first_half : r.energy_second_half;
    half = std::max(half, energy);
    if (i % 50 == 0 || i + 1 == steps) r.folded = std::max(r.folded, folded_hinges(model, state.surface));
  }
  r.final_displacement = (state.surface.row(loaded) - model.surface_rest.row(loaded)).norm();
  r.resets = state.stats.node_resets + (kind == ModelKind::mm ? state.mm.guard_resets : 0);
  if (kind == ModelKind::volume_ms) r.inverted = inverted_tets(model, state);
  return r;
}

// 8 rings of 8 points (66 surface points): small enough for long runs at 1e-4 s.
const Model& small_tube_model() {
  static const Model model = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
  return model;
}

TEST(Stability, TimeStepsFrom1e4To1over30) {
  const Model& model = small_tube_model();
  for (const ModelKind kind : kAllModels) {
    ASSERT_TRUE(model.has(kind)) << model_kind_name(kind);
    std::vector<double> finals;
    for (const double dt : {1e-4, 1e-3, 1e-2, 1.0 / 30.0}) {
      // 1.5 s of simulated time (the load's response settles within it).
      const int steps = int(std::lround(1.5 / dt));
      const RunResult r = run_loaded(model, kind, 200.0, 10, dt, steps);
      SCOPED_TRACE(std::string(model_kind_name(kind)) + " dt " + std::to_string(dt));
      EXPECT_TRUE(r.finite);
      EXPECT_EQ(r.resets, 0);
      EXPECT_TRUE(r.energy_bounded) << r.first_energy_excess;
      EXPECT_EQ(r.folded, 0);
      EXPECT_EQ(r.inverted, 0);
      EXPECT_GT(r.final_displacement, 0.1);
      finals.push_back(r.final_displacement);
    }
    // Backward Euler converges to the same static equilibrium whatever the step.
    for (const double f : finals) EXPECT_NEAR(f, finals[1], 0.02 * finals[1]) << model_kind_name(kind);
  }
}

// The MM-Model at display rates on the Table 1 vessel (36 atoms, whose DAL truss spans 8 springs
// each side of the load): a global load applied at once, stepped at 1 ms, 10 ms and 1/30 s.
// One linearised step over 10 ms or more used to fling the new DAL's virtual atoms (a vertical
// spring stretched from 4 to 20.7 mm at 1/30 s, 100x the load's work in DAL energy), which the
// small tube's 8 atoms do not show.
TEST(Stability, MMModelAtDisplayRatesOnTheArtificialVessel) {
  ModelOptions options = scenes::scene_model_options();
  options.build_volume_ms = false;
  const Model model = build_model(scenes::artificial_vessel_package(), options, "paper-artificial");
  std::vector<double> finals;
  for (const double dt : {1e-3, 1e-2, 1.0 / 30.0}) {
    const RunResult r = run_loaded(model, ModelKind::mm, 400.0, 10, dt, int(std::lround(0.6 / dt)));
    SCOPED_TRACE("dt " + std::to_string(dt));
    EXPECT_TRUE(r.finite);
    EXPECT_EQ(r.resets, 0);
    EXPECT_TRUE(r.energy_bounded) << r.first_energy_excess;
    EXPECT_GT(r.final_displacement, 1.0);
    finals.push_back(r.final_displacement);
  }
  for (const double f : finals) EXPECT_NEAR(f, finals[0], 0.05 * finals[0]);
}

TEST(Stability, ForcesFrom10To1e4) {
  const Model& model = small_tube_model();
  for (const ModelKind kind : kAllModels) {
    double previous = 0;
    for (const double force : {10.0, 100.0, 400.0, 1000.0, 10000.0}) {
      const RunResult r = run_loaded(model, kind, force, 10, 1e-3, 600);
      SCOPED_TRACE(std::string(model_kind_name(kind)) + " force " + std::to_string(force));
      EXPECT_TRUE(r.finite);
      EXPECT_EQ(r.resets, 0);
      EXPECT_TRUE(r.energy_not_growing());
      EXPECT_GT(r.final_displacement, previous);  // larger force, larger displacement
      previous = r.final_displacement;
      // Up to the paper's largest force the wall neither folds nor stores more energy than the
      // load can give it. Beyond (2.5 and 25 times, on 10 points of a 66-point tube whose
      // rings are 5.7 mm apart) the loaded patch may crumple: the test allows folds there.
      if (force <= 400.0) {
        EXPECT_TRUE(r.energy_bounded) << r.first_energy_excess;
        EXPECT_EQ(r.folded, 0);
        EXPECT_EQ(r.inverted, 0);
      }
    }
  }
}

TEST(Stability, SinglePointForceOf1e4) {
  const Model& model = small_tube_model();
  for (const ModelKind kind : kAllModels) {
    const RunResult r = run_loaded(model, kind, 1e4, 1, 1e-3, 400);
    SCOPED_TRACE(model_kind_name(kind));
    EXPECT_TRUE(r.finite);
    EXPECT_EQ(r.resets, 0);
    EXPECT_TRUE(r.energy_not_growing());
  }
}

TEST(Stability, StiffnessRatioOf1e4) {
  // Every other edge spring (and tet edge) 1e4 times stiffer than the rest. The condition number
  // of the implicit system grows with the ratio, so conjugate gradients need more iterations
  // than the default cap to converge; with the default cap the step stays finite and bounded
  // but is inexact (checked below).
  for (const int cg_cap : {400, scenes::scene_model_options().cg_max_iterations}) {
    ModelOptions options = scenes::scene_model_options();
    options.cg_max_iterations = cg_cap;
    Model model = build_model(scenes::small_tube_package(12, 12), options);
    for (MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system})
      for (int32_t s = 0; s < sys->nspring; s += 2) {
        sys->spring_stiffness[s] *= 1e4;
        sys->spring_damping[s] *= 1e4;
      }
    for (const ModelKind kind : {ModelKind::surface_ms, ModelKind::volume_ms}) {
      for (const double dt : {1e-4, 1e-3, 1.0 / 30.0}) {
        const RunResult r = run_loaded(model, kind, 400.0, 10, dt, int(std::lround(0.3 / dt)));
        SCOPED_TRACE(std::string(model_kind_name(kind)) + " dt " + std::to_string(dt) + " cg cap " +
                     std::to_string(cg_cap));
        EXPECT_TRUE(r.finite);
        EXPECT_EQ(r.resets, 0);
        EXPECT_TRUE(r.energy_not_growing());
        EXPECT_EQ(r.folded, 0);
        EXPECT_EQ(r.inverted, 0);
        // Converged solves keep the strict bound; at 1/30 s the 1e4-stiff springs make the system
        // too ill-conditioned for 400 Jacobi-preconditioned iterations, so only boundedness holds.
        if (cg_cap >= 400 && dt <= 1e-3) {
          EXPECT_TRUE(r.energy_bounded) << r.first_energy_excess;
        }
      }
    }
  }
}

TEST(Stability, HundredThousandStepsUnderASteadyLoad) {
  // A small tube (6 rings of 8) keeps this quick; 1e5 steps of 1 ms = 100 s simulated.
  const Model model = build_model(scenes::small_tube_package(6, 8), scenes::scene_model_options());
  for (const ModelKind kind : kAllModels) {
    State state = make_state(model);
    Inputs inputs;
    inputs.model = kind;
    scenes::apply_load(model, 300.0, 10, Eigen::Vector3d(0, 0, -1), inputs);
    MatrixX3d at_10k;
    for (int i = 0; i < 100000; ++i) {
      step(model, state, inputs, 1e-3);
      if (i == 9999) at_10k = state.surface;
    }
    SCOPED_TRACE(model_kind_name(kind));
    EXPECT_TRUE(state.surface.allFinite());
    EXPECT_EQ(state.stats.node_resets, 0);
    EXPECT_EQ(folded_hinges(model, state.surface), 0);
    // Steady: nothing drifts between 10 s and 100 s under the same load.
    EXPECT_LT((state.surface - at_10k).rowwise().norm().maxCoeff(), 1e-6 + 1e-4 * max_displacement(model, at_10k));
  }
}

TEST(Stability, RemovingTheLoadReturnsToRest) {
  const Model& model = small_tube_model();
  for (const ModelKind kind : kAllModels) {
    for (const double force : {10.0, 400.0}) {  // local and global for the MM-Model
      State state = make_state(model);
      Inputs inputs;
      inputs.model = kind;
      scenes::apply_load(model, force, force > 50 ? 10 : 1, Eigen::Vector3d(0, 0, -1), inputs);
      double largest = 0;
      for (int i = 0; i < 1500; ++i) {
        step(model, state, inputs, 1e-3);
        largest = std::max(largest, max_displacement(model, state.surface));
      }
      inputs.clear_forces();
      for (int i = 0; i < 4000; ++i) step(model, state, inputs, 1e-3);
      SCOPED_TRACE(std::string(model_kind_name(kind)) + " force " + std::to_string(force));
      EXPECT_GT(largest, 0.05);
      EXPECT_LT(max_displacement(model, state.surface), 0.01 * largest);
    }
  }
}

TEST(Stability, RejectsBadTimeStepsAndInputs) {
  const Model& model = small_tube_model();
  State state = make_state(model);
  Inputs inputs;
  inputs.add_force(0, Eigen::Vector3d(std::nan(""), 0, 0));
  inputs.add_force(model.nvert, Eigen::Vector3d(1, 0, 0));
  inputs.add_held(-1);
  for (const double dt : {0.0, -1e-3, std::nan(""), std::numeric_limits<double>::infinity()}) step(model, state, inputs, dt);
  EXPECT_EQ(state.stats.rejected_steps, 4);
  EXPECT_EQ(state.stats.steps, 0);
  step(model, state, inputs, 1e-3);
  EXPECT_EQ(state.stats.steps, 1);
  EXPECT_EQ(state.stats.ignored_inputs, 3);
  EXPECT_EQ((state.surface - model.surface_rest).norm(), 0.0);  // nothing valid pushed it
}

}  // namespace
}  // namespace vessel::runtime
