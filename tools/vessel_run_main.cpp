// vessel-run PKG: loads a package and runs its default scene with every model, then prints each
// model's speed against its error (the main job of tools/demo.sh).
//
// The default scene ("press-release", both ends held as in the paper): a global force GF(200)
// (200 mN over 10 surface points, paper section 4) ramped up over 50 ms and held 0.15 s, then
// released for 0.1 s;
// then a local poke LF(10) (10 mN on one point) for 0.1 s, then released for 0.1 s. One step per 1 ms (a 1 kHz
// haptic loop) unless --dt says otherwise.
//
// Speed: wall time of each runtime::step(), median and 90th percentile.
// Error: the same model and scene run with --reference-substeps integrator substeps per step and
// a tight conjugate-gradient tolerance is the reference; the error is the largest distance of any
// surface vertex from the reference over the whole run, in mm and relative to the largest
// displacement, and the same at the end of each phase (after its transient). It is the price of
// the time step and of the solver's tolerance, which is what a trainer trades for speed.
//
// Units: mm, s, kg; forces mN.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/package.h"
#include "runtime/model.h"
#include "runtime/scenes.h"
#include "runtime/state.h"
#include "runtime/step.h"

using namespace vessel;
using namespace vessel::runtime;

namespace {

// The force schedule of the press-release scene at time t (s): total force and point count.
struct Phase {
  const char* name;
  double seconds;
  double force_mN;
  int points;
  double ramp_s;
};
const std::vector<Phase>& press_release() {
  static const std::vector<Phase> phases = {
      {"GF(200) press", 0.15, 200.0, 10, 0.05},
      {"release", 0.1, 0.0, 10, 0.0},
      {"LF(10) poke", 0.1, 10.0, 1, 0.02},
      {"release", 0.1, 0.0, 1, 0.0},
  };
  return phases;
}

struct RunResult {
  std::vector<double> step_us;       // wall time of each step, µs (nstep)
  std::vector<size_t> phase_end;     // index of the last step of each phase (nphase)
  std::vector<MatrixX3d> surfaces;   // the surface after each step, mm (nstep of nvert x 3)
  double max_displacement = 0.0;     // largest displacement of any surface vertex from rest, mm
  StepStats stats;
  bool finite = true;
};

// Runs the scene with `model`, timing each step and keeping every surface (copied outside the
// timed region) for the comparison with the reference.
RunResult run_scene(const Model& model, ModelKind kind, double dt) {
  State state = make_state(model);
  Inputs inputs;
  inputs.model = kind;
  const Eigen::Vector3d direction = scenes::inward_normal(model, scenes::load_vertices(model, 1)[0]);
  RunResult r;
  for (const Phase& phase : press_release()) {
    const int nstep = std::max(1, static_cast<int>(std::lround(phase.seconds / dt)));
    for (int i = 0; i < nstep; ++i) {
      const double t = (i + 1) * dt;
      const double ramp = phase.ramp_s > 0 ? std::min(1.0, t / phase.ramp_s) : 1.0;
      if (phase.force_mN > 0)
        scenes::apply_load(model, phase.force_mN * ramp, phase.points, direction, inputs);
      else
        inputs.clear_forces();
      const auto start = std::chrono::steady_clock::now();
      step(model, state, inputs, dt);
      const auto stop = std::chrono::steady_clock::now();
      r.step_us.push_back(std::chrono::duration<double, std::micro>(stop - start).count());
      if (!state.surface.allFinite()) r.finite = false;
      r.max_displacement = std::max(r.max_displacement, (state.surface - model.surface_rest).rowwise().norm().maxCoeff());
      r.surfaces.push_back(state.surface);
    }
    r.phase_end.push_back(r.surfaces.size() - 1);
  }
  r.stats = state.stats;
  return r;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size() - 1) + 0.5));
  return v[k];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"vessel-run: run a package's default scene (GF(200) press and release, LF(10) poke) with every model "
               "and report speed against error. Units mm, s, kg, mN."};
  std::string package_path, json_path, models_text = "surface-ms,volume-ms,mm";
  double dt = 1e-3;
  int reference_substeps = 4;
  int cg_max_iterations = 0;  // 0: the scene's default (ModelOptions::cg_max_iterations)
  bool block_jacobi = false;
  app.add_option("PKG", package_path, "package file (.vpkg) written by vessel-prep")->required();
  app.add_option("--dt", dt, "time step of one update, s")->check(CLI::Range(1e-6, 0.1));
  app.add_option("--models", models_text, "comma-separated: surface-ms, volume-ms, mm");
  app.add_option("--reference-substeps", reference_substeps, "substeps per step of the reference run")
      ->check(CLI::Range(2, 1000));
  app.add_option("--cg-max-iterations", cg_max_iterations,
                 "cap on the implicit step's CG iterations for the run (not the reference): bounds the time per "
                 "step, at the error the table shows (default: the scene's, 40)")
      ->check(CLI::Range(1, 1000));
  app.add_flag("--block-jacobi", block_jacobi,
               "CG preconditioner of the run (not the reference): block Jacobi only, without the coarse correction");
  double relinearize = -1;
  app.add_option("--relinearize", relinearize,
                 "implicit Euler, the run (not the reference, which relinearises every step): keep the linearisation "
                 "while every node is within this fraction of the mean rest spring length (ModelOptions::relinearize_fraction; 0 = every step)")->check(CLI::Range(0.0, 1e3));
  app.add_option("--json", json_path, "write the figures as JSON");
  CLI11_PARSE(app, argc, argv);

  try {
    std::vector<ModelKind> kinds;
    for (size_t at = 0; at <= models_text.size();) {
      const size_t comma = std::min(models_text.find(',', at), models_text.size());
      const std::string name = models_text.substr(at, comma - at);
      bool known = false;
      for (int k = 0; k < kModelKindCount; ++k)
        if (name == model_kind_name(static_cast<ModelKind>(k))) {
          kinds.push_back(static_cast<ModelKind>(k));
          known = true;
        }
      if (!known) throw InputError("--models", "", "unknown model '" + name + "' (surface-ms, volume-ms, mm)");
      at = comma + 1;
    }

    const Package package = read_package(package_path);
    ModelOptions options = scenes::scene_model_options();
    if (cg_max_iterations > 0) options.cg_max_iterations = cg_max_iterations;
    if (block_jacobi) options.cg_coarse_correction = false;
    if (relinearize >= 0) options.relinearize_fraction = relinearize;
    const Model model = build_model(package, options, package_path);
    ModelOptions reference_options = options;
    reference_options.cg_coarse_correction = true;
    reference_options.substeps = reference_substeps;
    reference_options.cg_tolerance = 1e-6;
    reference_options.cg_force_tolerance_mN = 1e-6;
    reference_options.cg_max_iterations = 500;
    reference_options.relinearize_fraction = 0.0;  // the exact linearisation every step (runtime/integrator.h)
    const Model reference = build_model(package, reference_options, package_path);

    std::printf("## %s: %d surface points, %lld tets; dt %.3g s, %s, at most %d CG iterations, reference %d substeps\n\n",
                package_path.c_str(), model.nvert,
                package.tet_mesh ? static_cast<long long>(package.tet_mesh->tets.rows()) : 0LL, dt,
                integrator_name(options.integrator), options.cg_max_iterations, reference_substeps);
    std::printf("Scene press-release: GF(200) over 10 points (ramp 50 ms) 0.15 s, release 0.1 s, LF(10) (ramp 20 ms) 0.1 s, "
                "release 0.1 s; both ends held.\n\n");
    std::printf("| model | median µs/step | p90 µs | steps | largest displacement mm | error vs reference mm (%% of it) | "
                "at phase ends mm (%%) | CG it/step | guard resets |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    nlohmann::json out = {{"package", package_path}, {"dt_s", dt}, {"reference_substeps", reference_substeps},
                          {"cg_max_iterations", options.cg_max_iterations},
                          {"cg_preconditioner", options.cg_coarse_correction ? "two-level" : "block-jacobi"},
                          {"units", {{"length", "mm"}, {"time", "s"}, {"force", "mN"}}}, {"models", nlohmann::json::array()}};
    bool all_finite = true;
    for (const ModelKind kind : kinds) {
      if (!model.has(kind)) {
        std::printf("| %s | not built from this package | | | | | | | |\n", model_kind_name(kind));
        continue;
      }
      const RunResult ref = run_scene(reference, kind, dt);
      const RunResult run = run_scene(model, kind, dt);
      double error = 0.0, settled_error = 0.0;
      for (size_t s = 0; s < run.surfaces.size() && s < ref.surfaces.size(); ++s)
        error = std::max(error, (run.surfaces[s] - ref.surfaces[s]).rowwise().norm().maxCoeff());
      for (size_t s : run.phase_end)
        if (s < ref.surfaces.size())
          settled_error = std::max(settled_error, (run.surfaces[s] - ref.surfaces[s]).rowwise().norm().maxCoeff());
      const double relative = ref.max_displacement > 0 ? error / ref.max_displacement : 0.0;
      const double cg = run.stats.steps > 0 ? double(run.stats.cg_iterations) / double(run.stats.steps) : 0.0;
      const bool finite = run.finite && ref.finite && std::isfinite(error);
      all_finite = all_finite && finite;
      const double settled_relative = ref.max_displacement > 0 ? settled_error / ref.max_displacement : 0.0;
      std::printf("| %s | %.1f | %.1f | %zu | %.3f | %.3f (%.1f) | %.3f (%.1f) | %.1f | %lld |\n", model_kind_name(kind),
                  quantile(run.step_us, 0.5), quantile(run.step_us, 0.9), run.step_us.size(), run.max_displacement,
                  error, 100.0 * relative, settled_error, 100.0 * settled_relative, cg,
                  static_cast<long long>(run.stats.node_resets));
      out["models"].push_back({{"model", model_kind_name(kind)},
                               {"median_us", quantile(run.step_us, 0.5)},
                               {"p90_us", quantile(run.step_us, 0.9)},
                               {"steps", run.step_us.size()},
                               {"max_displacement_mm", run.max_displacement},
                               {"error_mm", error},
                               {"error_relative", relative},
                               {"phase_end_error_mm", settled_error},
                               {"phase_end_error_relative", settled_relative},
                               {"cg_iterations_per_step", cg},
                               {"guard_resets", run.stats.node_resets},
                               {"finite", finite}});
    }
    if (!json_path.empty()) write_file_atomically(json_path, out.dump(2) + "\n");
    if (!all_finite) {
      std::fprintf(stderr, "vessel-run: %s: a model produced a non-finite surface\n", package_path.c_str());
      return 2;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vessel-run: %s\n", e.what());
    return 1;
  }
}
