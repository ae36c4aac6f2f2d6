// vessel-bench soak (issue 6, not in CI): the heaviest scene that exists for 10^6 steps: the
// MM-Model on the real aorta (prepped from ../shared/data/vmtk/aorta-surface.stl, or a package
// given with --aorta) under a moving global load, with collision against a second vessel
// (tests/reliability/soak_run.h, shared with the 10^4-step CI test). Falls back to the paper's
// artificial vessel when the aorta is not available. Reports NaNs, energy drift, resident set
// growth and time-per-step drift; exits 1 when a NaN, a guard reset or an RSS growth appeared.
#include <algorithm>
#include <cstdio>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/package.h"
#include "runtime/scenes.h"
#include "tests/reliability/soak_run.h"
#include "tools/bench_aorta.h"
#include "tools/bench_registry.h"
#include "tools/bench_util.h"

namespace vessel::bench {
namespace {

int run_soak(int argc, char** argv) {
  CLI::App app{"vessel-bench soak: long run of the MM-Model under a moving load with collision (issue 6)"};
  reliability::SoakOptions options;
  std::string vessel = "auto", aorta_package, json_path, data_dir = VESSEL_BENCH_SHARED_DATA_DIR;
  app.add_option("--steps", options.steps, "steps to run (default 10^6)")->check(CLI::Range(int64_t(1), int64_t(1) << 40));
  app.add_option("--dt", options.dt, "time step, s")->check(CLI::Range(1e-6, 0.1));
  app.add_option("--load", options.load_mN, "total moving global load, mN")->check(CLI::Range(0.0, 1e5));
  app.add_option("--vessel", vessel, "auto (aorta if available), aorta, artificial or small-tube");
  app.add_option("--aorta", aorta_package, "aorta package to use instead of prepping the STL");
  app.add_option("--data", data_dir, "folder holding vmtk/aorta-surface.stl");
  app.add_option("--json", json_path, "write the report and every sample as JSON");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    std::optional<Package> package;
    std::string name = vessel;
    if (vessel == "auto" || vessel == "aorta") {
      package = load_aorta(aorta_package, data_dir, "soak").package;
      if (package) {
        name = "aorta";
      } else if (vessel == "aorta") {
        std::fprintf(stderr, "soak: no aorta (pass --aorta PACKAGE, or --data with vmtk/aorta-surface.stl and a prep build)\n");
        return 2;
      } else {
        std::fprintf(stderr, "soak: aorta not available, using the paper's artificial vessel\n");
      }
    }
    if (!package) {
      if (name == "auto" || name == "artificial") {
        name = "artificial";
        package = runtime::scenes::artificial_vessel_package();
      } else if (name == "small-tube") {
        package = runtime::scenes::small_tube_package();
      } else {
        std::fprintf(stderr, "soak: unknown --vessel '%s'\n", vessel.c_str());
        return 2;
      }
    }
    reliability::SoakScene scene(*package, runtime::scenes::scene_model_options(), options);
    std::printf("soak: %s, %d surface points, MM-Model, %lld steps of %g s, load %g mN turning every %g s,"
                " probe radius %.2f mm pressing %.2f mm, load average %.2f\n",
                name.c_str(), scene.model().nvert, (long long)options.steps, options.dt, options.load_mN,
                options.load_period_s, options.probe_radius * scene.local_radius_mm(),
                options.probe_depth * scene.local_radius_mm(), load_average());
    const int64_t print_every = std::max<int64_t>(1, options.steps / 20);
    const reliability::SoakReport r = scene.run([&](const reliability::SoakSample& s) {
      if (s.step % print_every == 0)
        std::printf("  step %9lld  energy %10.4g mN mm  RSS %7.1f MB  CPU %8.1f us/step  wall %8.1f us/step  max disp %.3f mm\n",
                    (long long)s.step, s.energy_mN_mm, s.rss_mb, s.cpu_us_per_step, s.wall_us_per_step,
                    s.max_displacement_mm);
      std::fflush(stdout);
    });
    std::printf("\n| figure | value |\n|---|---|\n");
    std::printf("| steps | %lld |\n| NaN steps | %lld (first %lld) |\n| guard resets | %lld |\n| rejected steps | %lld |\n",
                (long long)r.steps, (long long)r.nan_steps, (long long)r.first_nan_step, (long long)r.node_resets,
                (long long)r.rejected_steps);
    std::printf("| steps with contact | %lld (max %d contacts, deepest %.3f mm, %lld forces over capacity) |\n",
                (long long)r.contact_steps, r.max_contacts, r.max_depth_mm, (long long)r.contact_forces_dropped);
    std::printf("| max displacement | %.3f mm |\n", r.max_displacement_mm);
    std::printf("| energy | mean %.5g, min %.5g, max %.5g mN mm |\n", r.energy_mean_mN_mm, r.energy_min_mN_mm, r.energy_max_mN_mm);
    std::printf("| energy drift | %.4f of the mean (last %lld periods vs first) |\n", r.energy_drift, (long long)r.drift_periods);
    std::printf("| RSS | %.1f MB after warm-up, %.1f MB at the end, max %.1f MB |\n", r.rss_first_mb, r.rss_last_mb, r.rss_max_mb);
    std::printf("| CPU time per step | %.1f us first period, %.1f us last (%+.1f%%) |\n", r.cpu_us_first, r.cpu_us_last,
                r.cpu_us_first > 0 ? 100.0 * (r.cpu_us_last / r.cpu_us_first - 1.0) : 0.0);
    std::printf("| wall time per step | %.1f us first period, %.1f us last, load average %.2f |\n", r.wall_us_first,
                r.wall_us_last, load_average());
    if (!json_path.empty()) {
      nlohmann::json samples = nlohmann::json::array();
      for (const auto& s : r.samples)
        samples.push_back({{"step", s.step}, {"energy_mN_mm", s.energy_mN_mm}, {"rss_mb", s.rss_mb},
                           {"cpu_us_per_step", s.cpu_us_per_step}, {"wall_us_per_step", s.wall_us_per_step},
                           {"max_displacement_mm", s.max_displacement_mm}});
      const nlohmann::json j = {
          {"vessel", name}, {"surface_points", scene.model().nvert}, {"steps", r.steps}, {"dt", options.dt},
          {"nan_steps", r.nan_steps}, {"first_nan_step", r.first_nan_step}, {"guard_resets", r.node_resets},
          {"rejected_steps", r.rejected_steps}, {"contact_steps", r.contact_steps}, {"max_contacts", r.max_contacts},
          {"max_depth_mm", r.max_depth_mm}, {"contact_forces_dropped", r.contact_forces_dropped},
          {"max_displacement_mm", r.max_displacement_mm}, {"energy_mean_mN_mm", r.energy_mean_mN_mm},
          {"energy_drift", r.energy_drift}, {"rss_first_mb", r.rss_first_mb}, {"rss_last_mb", r.rss_last_mb},
          {"cpu_us_first", r.cpu_us_first}, {"cpu_us_last", r.cpu_us_last}, {"load_average", load_average()},
          {"samples", samples}};
      write_file_atomically(json_path, j.dump(1) + "\n");
    }
    const bool ok = r.nan_steps == 0 && r.node_resets == 0 && r.rss_last_mb - r.rss_first_mb < 2.0;
    std::printf("\nsoak: %s\n", ok ? "OK" : "PROBLEM (NaN, guard resets or resident set growth)");
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vessel-bench soak: %s\n", e.what());
    return 1;
  }
}

}  // namespace

VESSEL_BENCH_COMMAND(soak, "Soak: 10^6 steps of the MM-Model under a moving load with collision (issue 6)", run_soak)

}  // namespace vessel::bench
