// The CI version of `vessel-bench soak` (issue 6): 10^4 steps of the MM-Model under a moving
// global load, with collision against a second vessel pressing into its wall
// (tests/reliability/soak_run.h), on the scenes' small tube (146 surface points): the same code
// paths as the benchmark's vessel at a cost that fits the sanitizer build (the paper's artificial
// vessel takes ~1.3 ms a step in this scene in Release, as the MM-Model's local part runs
// whenever contacts cancel the load; see tests/README.md). No timing is asserted.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "runtime/scenes.h"
#include "tests/reliability/soak_run.h"

namespace {

using vessel::reliability::SoakOptions;
using vessel::reliability::SoakReport;
using vessel::reliability::SoakScene;

TEST(Soak, TenThousandStepsOfTheMMModelUnderAMovingLoadWithCollision) {
  SoakOptions options;
  options.steps = 10000;
  SoakScene scene(vessel::runtime::scenes::small_tube_package(), vessel::runtime::scenes::scene_model_options(),
                  options);
  const SoakReport r = scene.run();
  std::printf("soak %lld steps: NaN steps %lld, resets %lld, contact steps %lld (max %d contacts, depth %.3f mm,"
              " %lld forces dropped), max displacement %.3f mm, energy drift %.3g of mean %.4g mN mm (%.4g..%.4g),"
              " RSS %.1f -> %.1f MB, CPU %.1f -> %.1f us/step\n",
              (long long)r.steps, (long long)r.nan_steps, (long long)r.node_resets, (long long)r.contact_steps,
              r.max_contacts, r.max_depth_mm, (long long)r.contact_forces_dropped, r.max_displacement_mm,
              r.energy_drift, r.energy_mean_mN_mm, r.energy_min_mN_mm, r.energy_max_mN_mm, r.rss_first_mb, r.rss_last_mb, r.cpu_us_first, r.cpu_us_last);
  EXPECT_EQ(r.nan_steps, 0) << "first at step " << r.first_nan_step;
  EXPECT_EQ(r.node_resets, 0);
  EXPECT_EQ(r.rejected_steps, 0);
  EXPECT_EQ(r.ignored_inputs, 0);
  EXPECT_TRUE(scene.state().surface.allFinite());
  // The scene did what it says: the load moved the vessel, and the probe touched it.
  EXPECT_GT(r.max_displacement_mm, 0.1 * scene.local_radius_mm());
  EXPECT_GT(r.contact_steps, options.steps / 20);
  EXPECT_GT(r.max_depth_mm, 0.0);
  // A periodic load and probe: after the first period the energy stays bounded and, averaged
  // over whole periods, does not drift.
  ASSERT_GE(r.drift_periods, 4);
  EXPECT_LT(std::abs(r.energy_drift), 0.05);
  EXPECT_LT(r.energy_max_mN_mm, 3.0 * r.energy_mean_mN_mm);
  // step() never allocates: the resident set does not grow.
  EXPECT_LT(r.rss_last_mb - r.rss_first_mb, 2.0);
}

}  // namespace
