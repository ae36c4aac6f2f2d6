// The implicit-Euler solve is inexact on purpose (runtime/integrator.h: conjugate gradients
// stop at a relative or an absolute residual, capped in iterations). This checks that the
// default settings, and the warm-started variant, give the same response as a tightly
// converged solve: the loaded point's displacement over the whole run within 1% of its
// largest value, and the settled displacement within 0.5%.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "runtime/scenes.h"
#include "runtime/step.h"

namespace vessel::runtime {
namespace {

struct Settings {
  const char* name;
  double cg_tolerance;
  double cg_force_tolerance_mN;
  int cg_max_iterations;
  bool warm_start;
  bool relinearize_every_step = false;  // ModelOptions::relinearize_fraction = 0 (the tight reference)
};

// Displacement of the loaded point after each of `steps` steps of 1 ms, mm.
std::vector<double> response(const Package& package, const Settings& settings, ModelKind kind, double force_mN,
                             int points, int steps, int64_t* unconverged) {
  ModelOptions options = scenes::scene_model_options();
  options.cg_tolerance = settings.cg_tolerance;
  options.cg_force_tolerance_mN = settings.cg_force_tolerance_mN;
  options.cg_max_iterations = settings.cg_max_iterations;
  options.cg_warm_start = settings.warm_start;
  if (settings.relinearize_every_step) options.relinearize_fraction = 0.0;
  const Model model = build_model(package, options);
  State state = make_state(model);
  Inputs inputs;
  inputs.model = kind;
  scenes::apply_load(model, force_mN, points, scenes::inward_normal(model, scenes::load_vertices(model, 1)[0]), inputs);
  const int32_t loaded = inputs.forces[0].vertex;
  std::vector<double> out;
  for (int i = 0; i < steps; ++i) {
    step(model, state, inputs, 1e-3);
    out.push_back((state.surface.row(loaded) - model.surface_rest.row(loaded)).norm());
  }
  if (unconverged) *unconverged = state.stats.cg_unconverged;
  return out;
}

TEST(SolverAccuracy, DefaultAndWarmStartedSolvesMatchATightSolve) {
  const Package package = scenes::small_tube_package(12, 12);
  const ModelOptions defaults = scenes::scene_model_options();
  const Settings tight{"tight", 1e-10, 0.0, 2000, false, true};
  const Settings runs[] = {{"default", defaults.cg_tolerance, defaults.cg_force_tolerance_mN, defaults.cg_max_iterations,
                            defaults.cg_warm_start},
                           {"warm start", defaults.cg_tolerance, defaults.cg_force_tolerance_mN,
                            defaults.cg_max_iterations, true}};
  // (Measured: a residual tolerance of 1e-2 mN instead of 1e-3 is off by 3.2% under 10 mN on
  // the surface model, so the defaults stay where they are.)
  struct Load {
    double force_mN;
    int points;
  };
  for (const ModelKind kind : {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm}) {
    for (const Load load : {Load{10.0, 1}, Load{400.0, 10}}) {
      // The MM-Model's global mode runs no CG (its centerline is integrated explicitly).
      if (kind == ModelKind::mm && load.force_mN > scenes::scene_material().switch_force_mN) continue;
      const int steps = 600;
      int64_t tight_unconverged = 0;
      const std::vector<double> reference = response(package, tight, kind, load.force_mN, load.points, steps, &tight_unconverged);
      EXPECT_EQ(tight_unconverged, 0);
      double largest = 0;
      for (const double d : reference) largest = std::max(largest, d);
      ASSERT_GT(largest, 0.01);
      for (const Settings& s : runs) {
        const std::vector<double> r = response(package, s, kind, load.force_mN, load.points, steps, nullptr);
        double worst = 0;
        for (int i = 0; i < steps; ++i) worst = std::max(worst, std::abs(r[size_t(i)] - reference[size_t(i)]));
        SCOPED_TRACE(std::string(model_kind_name(kind)) + " " + s.name + " force " + std::to_string(load.force_mN));
        EXPECT_LT(worst, 0.01 * largest);
        EXPECT_LT(std::abs(r.back() - reference.back()), 0.005 * largest);
        std::printf("%s %s %g mN: largest %.4f mm, worst difference %.2e mm (%.3f%%), final %.2e mm\n",
                    model_kind_name(kind), s.name, load.force_mN, largest, worst, 100 * worst / largest,
                    std::abs(r.back() - reference.back()));
      }
    }
  }
}

}  // namespace
}  // namespace vessel::runtime
