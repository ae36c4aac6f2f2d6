// vessel-bench haptic: the runtime under a trainer's probe instead of Table 1's held step loads
// (runtime/scenes.h probe_*: pressed in, tremor, slide, pushed past the switching threshold,
// released). Reports, per phase, the time per update against a real-time budget and the
// MM-Model's error against the same MM-Model with its local part stepped in full (no local
// patch, runtime/local_patch.h), which is what the patch approximates.
//
//   vessel-bench haptic [--json FILE] [--dt S] [--budget-us US] [--data DIR] [--aorta PACKAGE] [--no-aorta]
//                       [--warm-start] [--block-jacobi] [--patch-capacity F] [--patch-resync F] [--no-work-rule]
//                       [--cg-product NAME] [--assemble-from N] [--relinearize F]
//
// Runs, each alone over the whole probe (timing), then the two MM-Model runs side by side
// (error, untimed):
//   mm             the MM-Model as built by default (local patch on);
//   mm-full-local  the same with the local part's full-surface step (the reference);
//   surface-ms     the surface mass-spring, for comparison.
// Times are wall-clock per runtime::step() call, with thread CPU time beside the median.
#include <chrono>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "runtime/scenes.h"
#include "runtime/step.h"
#include "tools/bench_aorta.h"
#include "tools/bench_registry.h"
#include "tools/bench_util.h"

namespace vessel::bench {
namespace {

using runtime::Inputs;
using runtime::Model;
using runtime::ModelKind;
using runtime::State;
namespace scenes = runtime::scenes;

struct PhaseFigures {
  std::string phase;
  int steps = 0;
  double median_us = 0, p90_us = 0, p99_us = 0, max_us = 0, cpu_median_us = 0;
  int over_budget = 0;       // steps slower than the budget (wall)
  double cg_per_step = 0;
  int global_steps = 0;      // MM-Model steps in global mode (force above the switch)
  double error_mm = -1;      // largest vertex distance from the reference over the phase (mm runs), or -1
  double error_relative = -1;  // ... over the reference's largest displacement in the whole run
};

struct Run {
  std::string model;
  std::vector<PhaseFigures> phases;
  int64_t relinearizations = 0, lagged_steps = 0;  // ModelOptions::relinearize_fraction
};

struct VesselReport {
  std::string vessel;
  int surface_points = 0;
  double largest_displacement_mm = 0;  // of the reference run
  std::vector<Run> runs;
};

int phase_of(double t) {
  const auto& phases = scenes::probe_phases();
  for (size_t k = 0; k < phases.size(); ++k)
    if (t < phases[k].end_s) return int(k);
  return int(phases.size()) - 1;
}

// One timed run of `kind` over the probe.
Run time_run(const std::string& name, const Model& model, ModelKind kind, double dt, double budget_us) {
  const auto& phases = scenes::probe_phases();
  const std::vector<int32_t> path = scenes::probe_path(model);
  const int nsteps = int(std::lround(scenes::probe_duration_s() / dt));
  State state = runtime::make_state(model);
  Inputs inputs;
  inputs.model = kind;
  std::vector<std::vector<double>> wall(phases.size()), cpu(phases.size());
  std::vector<int64_t> cg(phases.size(), 0);
  std::vector<int> global(phases.size(), 0);
  for (int i = 0; i < nsteps; ++i) {
    const double t = i * dt;
    scenes::apply_probe(model, path, t, inputs);
    const int64_t cg0 = state.stats.cg_iterations;
    const double c0 = thread_cpu_us();
    const auto t0 = std::chrono::steady_clock::now();
    runtime::step(model, state, inputs, dt);
    const auto t1 = std::chrono::steady_clock::now();
    const size_t k = size_t(phase_of(t));
    cpu[k].push_back(thread_cpu_us() - c0);
    wall[k].push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    cg[k] += state.stats.cg_iterations - cg0;
    if (kind == ModelKind::mm && state.mm.global_mode) ++global[k];
  }
  Run run;
  run.model = name;
  run.relinearizations = state.stats.relinearizations;
  run.lagged_steps = state.stats.lagged_steps;
  for (size_t k = 0; k < phases.size(); ++k) {
    PhaseFigures f;
    f.phase = phases[k].name;
    f.steps = int(wall[k].size());
    f.median_us = percentile(wall[k], 0.5);
    f.p90_us = percentile(wall[k], 0.9);
    f.p99_us = percentile(wall[k], 0.99);
    f.max_us = percentile(wall[k], 1.0);
    f.cpu_median_us = percentile(cpu[k], 0.5);
    for (const double w : wall[k]) f.over_budget += w > budget_us;
    f.cg_per_step = f.steps ? double(cg[k]) / f.steps : 0.0;
    f.global_steps = global[k];
    run.phases.push_back(f);
  }
  return run;
}

// The MM-Model's error against the reference (full local step), per phase; returns the
// reference's largest displacement over the run.
double mm_error(const Model& model, const Model& reference, double dt, Run& mm) {
  const std::vector<int32_t> path = scenes::probe_path(model);
  const int nsteps = int(std::lround(scenes::probe_duration_s() / dt));
  State a = runtime::make_state(model), b = runtime::make_state(reference);
  Inputs inputs;
  inputs.model = ModelKind::mm;
  std::vector<double> worst(scenes::probe_phases().size(), 0.0);
  double largest = 0;
  for (int i = 0; i < nsteps; ++i) {
    const double t = i * dt;
    scenes::apply_probe(model, path, t, inputs);
    runtime::step(model, a, inputs, dt);
    runtime::step(reference, b, inputs, dt);
    const size_t k = size_t(phase_of(t));
    worst[k] = std::max(worst[k], (a.surface - b.surface).rowwise().norm().maxCoeff());
    largest = std::max(largest, (b.surface - reference.surface_rest).rowwise().norm().maxCoeff());
  }
  for (size_t k = 0; k < worst.size(); ++k) {
    mm.phases[k].error_mm = worst[k];
    mm.phases[k].error_relative = largest > 0 ? worst[k] / largest : 0.0;
  }
  return largest;
}

// Overrides of the defaults, for experiments (negative = the default).
struct Overrides {
  bool warm_start = false, block_jacobi = false, no_work_rule = false;
  double patch_capacity = -1, patch_resync = -1;
  std::string cg_product;
  int assemble_from = -1;
  double relinearize = -1;
};

VesselReport run_vessel(const std::string& vessel, const Package& package, double dt, double budget_us,
                        const Overrides& overrides) {
  runtime::ModelOptions options = scenes::scene_model_options();
  options.cg_warm_start = overrides.warm_start;
  options.cg_coarse_correction = !overrides.block_jacobi;
  if (!overrides.cg_product.empty()) options.cg_product = parse_cg_product(overrides.cg_product);
  if (overrides.assemble_from >= 0) options.cg_assemble_from_iteration = overrides.assemble_from;
  if (overrides.relinearize >= 0) options.relinearize_fraction = overrides.relinearize;
  if (overrides.patch_capacity >= 0) options.mm.local_patch.max_awake_fraction = overrides.patch_capacity;
  if (overrides.patch_resync >= 0) options.mm.local_patch.resync_load_fraction = overrides.patch_resync;
  if (overrides.no_work_rule) options.mm.local_patch.compare_work = false;
  options.build_volume_ms = false;  // not part of this report (2-10 ms per update)
  const Model model = runtime::build_model(package, options, vessel);
  runtime::ModelOptions full = options;
  full.mm.local_patch = runtime::disabled_local_patch();
  const Model reference = runtime::build_model(package, full, vessel);
  VesselReport report;
  report.vessel = vessel;
  report.surface_points = model.nvert;
  std::fprintf(stderr, "  %s: timing mm, mm-full-local, surface-ms...\n", vessel.c_str());
  report.runs.push_back(time_run("mm", model, ModelKind::mm, dt, budget_us));
  report.runs.push_back(time_run("mm-full-local", reference, ModelKind::mm, dt, budget_us));
  report.runs.push_back(time_run("surface-ms", model, ModelKind::surface_ms, dt, budget_us));
  std::fprintf(stderr, "  %s: error of mm against mm-full-local...\n", vessel.c_str());
  report.largest_displacement_mm = mm_error(model, reference, dt, report.runs[0]);
  return report;
}

void print_report(const VesselReport& r, double dt, double budget_us) {
  std::printf("\n### %s vessel: %d surface points; dt %.3g s, budget %.0f us per update\n\n", r.vessel.c_str(),
              r.surface_points, dt, budget_us);
  std::printf("Wall time per update in us (thread CPU median), updates over the budget, CG iterations per update; "
              "the MM-Model's error is the largest vertex distance from mm-full-local in the phase "
              "(mm, and %% of that run's largest displacement, %.3f mm).\n\n",
              r.largest_displacement_mm);
  std::printf("| phase | model | updates | median (cpu) | p90 | p99 | max | over budget | CG | global | error mm (%%) |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (size_t k = 0; k < scenes::probe_phases().size(); ++k)
    for (const Run& run : r.runs) {
      const PhaseFigures& f = run.phases[k];
      char error[64] = "-";
      if (f.error_mm >= 0) std::snprintf(error, sizeof error, "%.4f (%.2f%%)", f.error_mm, 100.0 * f.error_relative);
      std::printf("| %s | %s | %d | %.1f (%.1f) | %.1f | %.1f | %.1f | %d | %.1f | %d | %s |\n", f.phase.c_str(),
                  run.model.c_str(), f.steps, f.median_us, f.cpu_median_us, f.p90_us, f.p99_us, f.max_us,
                  f.over_budget, f.cg_per_step, f.global_steps, error);
    }
}

nlohmann::json report_json(const VesselReport& r) {
  nlohmann::json runs = nlohmann::json::array();
  for (const Run& run : r.runs) {
    nlohmann::json phases = nlohmann::json::array();
    for (const PhaseFigures& f : run.phases) {
      nlohmann::json p = {{"phase", f.phase},         {"updates", f.steps},         {"median_us", f.median_us},
                          {"p90_us", f.p90_us},       {"p99_us", f.p99_us},         {"max_us", f.max_us},
                          {"cpu_median_us", f.cpu_median_us}, {"over_budget", f.over_budget},
                          {"cg_per_update", f.cg_per_step},   {"global_updates", f.global_steps}};
      p["error_mm"] = f.error_mm >= 0 ? nlohmann::json(f.error_mm) : nlohmann::json(nullptr);
      p["error_relative"] = f.error_relative >= 0 ? nlohmann::json(f.error_relative) : nlohmann::json(nullptr);
      phases.push_back(p);
    }
    runs.push_back({{"model", run.model},
                    {"phases", phases},
                    {"relinearizations", run.relinearizations},
                    {"lagged_steps", run.lagged_steps}});
  }
  return {{"vessel", r.vessel},
          {"surface_points", r.surface_points},
          {"largest_displacement_mm", r.largest_displacement_mm},
          {"runs", runs}};
}

int run_haptic(int argc, char** argv) {
  CLI::App app{"vessel-bench haptic: the runtime under a trainer's probe (press, tremor, slide, push, release)"};
  std::string json_path, aorta_package, data_dir = VESSEL_BENCH_SHARED_DATA_DIR;
  double dt = 1e-3, budget_us = 1000.0;
  bool no_aorta = false;
  Overrides overrides;
  app.add_option("--json", json_path, "write the figures as JSON");
  app.add_option("--dt", dt, "time step of an update, s")->check(CLI::Range(1e-5, 0.1));
  app.add_option("--budget-us", budget_us, "real-time budget per update, us (default 1000: a 1 kHz haptic loop)")
      ->check(CLI::PositiveNumber);
  app.add_option("--data", data_dir, "folder holding vmtk/aorta-surface.stl");
  app.add_option("--aorta", aorta_package, "use this aorta package instead of prepping the STL");
  app.add_flag("--no-aorta", no_aorta, "only the artificial vessel");
  app.add_flag("--warm-start", overrides.warm_start, "implicit Euler: start CG from the previous step's solution");
  app.add_flag("--block-jacobi", overrides.block_jacobi,
               "implicit Euler: block-Jacobi CG preconditioner only, without the coarse correction");
  app.add_option("--cg-product", overrides.cg_product, "implicit Euler: CG product automatic, matrix-free or assembled");
  app.add_option("--assemble-from", overrides.assemble_from, "implicit Euler: fill the assembled matrix at this CG iteration");
  app.add_option("--relinearize", overrides.relinearize,
                 "implicit Euler: keep the linearisation while every node is within this fraction of the mean rest "
                 "spring length of its position then (ModelOptions::relinearize_fraction; 0 = every step)")->check(CLI::Range(0.0, 1e3));
  app.add_option("--patch-capacity", overrides.patch_capacity,
                 "MM local patch: largest awake fraction before the full step (default: MMOptions)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--patch-resync", overrides.patch_resync,
                 "MM local patch: load change that wakes every node, fraction (default: MMOptions)")
      ->check(CLI::Range(0.0, 1e3));
  app.add_flag("--no-work-rule", overrides.no_work_rule,
               "MM local patch: a patch step whenever it fits the capacity, even where the full step is cheaper");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    std::vector<VesselReport> reports;
    std::fprintf(stderr, "artificial vessel...\n");
    reports.push_back(run_vessel("artificial", scenes::artificial_vessel_package(), dt, budget_us, overrides));
    std::string aorta_note = "ok";
    if (!no_aorta) {
      const AortaSource aorta = load_aorta(aorta_package, data_dir, "aorta");
      if (aorta.package) reports.push_back(run_vessel("aorta", *aorta.package, dt, budget_us, overrides));
      if (!aorta.skipped.empty()) aorta_note = "skipped: " + aorta.skipped;
    } else {
      aorta_note = "skipped: --no-aorta";
    }
    const double load = load_average();
    std::printf("## The runtime under a trainer's probe\n\nOne core, Release; 1-minute load average %.2f. Phases "
                "(s): press 0-0.1 (to 10 mN), tremor 0.1-0.6 (+-10%% at 4 Hz), slide 0.6-1.1 (along the wall), "
                "push 1.1-1.4 (to 150 mN, above the 50 mN switch), release 1.4-1.5, rest 1.5-2.\n",
                load);
    for (const VesselReport& r : reports) print_report(r, dt, budget_us);
    if (aorta_note != "ok") std::printf("\n### aorta: %s\n", aorta_note.c_str());
    if (!json_path.empty()) {
      nlohmann::json out;
      out["vessels"] = nlohmann::json::array();
      for (const VesselReport& r : reports) out["vessels"].push_back(report_json(r));
      out["timing"] = {{"dt_s", dt}, {"budget_us", budget_us}, {"load_average_1min", load}, {"aorta", aorta_note}};
      write_file_atomically(json_path, out.dump(2) + "\n");
      std::fprintf(stderr, "wrote %s\n", json_path.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vessel-bench haptic: %s\n", e.what());
    return 1;
  }
}

}  // namespace

VESSEL_BENCH_COMMAND(haptic, "Haptic: the runtime under a trainer's probe, time per update against the budget", run_haptic)

}  // namespace vessel::bench
