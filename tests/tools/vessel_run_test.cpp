// vessel-run on a package on disk: every model runs the default scene, stays finite, and its
// error against the finer reference is reported and smaller than the motion itself.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "common/package.h"
#include "runtime/scenes.h"
#include "tests/tools/tool_run.h"

namespace fs = std::filesystem;
using namespace vessel;

namespace {

int run_tool(const std::string& args, const fs::path& dir) { return test::run_tool("vessel-run", args, dir).exit_code; }

TEST(VesselRun, EveryModelRunsTheDefaultSceneAndReportsSpeedAndError) {
  const fs::path dir = fs::temp_directory_path() / ("vessel_run_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  write_package((dir / "tube.vpkg").string(), runtime::scenes::small_tube_package());
  ASSERT_EQ(run_tool((dir / "tube.vpkg").string() + " --json " + (dir / "run.json").string(), dir), 0)
      << test::read_all(dir / "err.txt");
  const auto j = nlohmann::json::parse(test::read_all(dir / "run.json"));
  ASSERT_EQ(j.at("models").size(), 3u);
  for (const auto& m : j.at("models")) {
    SCOPED_TRACE(m.at("model").get<std::string>());
    EXPECT_TRUE(m.at("finite").get<bool>());
    EXPECT_EQ(m.at("steps"), 450);
    EXPECT_EQ(m.at("guard_resets"), 0);
    const double moved = m.at("max_displacement_mm"), error = m.at("error_mm");
    EXPECT_GT(moved, 0.05);  // GF(200) bends the tube visibly
    EXPECT_GE(error, 0.0);
    EXPECT_LT(error, 0.5 * moved);  // the 1 ms step follows the reference's motion
    // After each phase's transient the two runs agree better than during it.
    EXPECT_LE(m.at("phase_end_error_mm").get<double>(), error);
    EXPECT_GT(m.at("median_us").get<double>(), 0.0);
  }
  const std::string table = test::read_all(dir / "out.txt");
  for (const char* name : {"surface-ms", "volume-ms", "mm"}) EXPECT_NE(table.find(name), std::string::npos) << table;
  fs::remove_all(dir);
}

TEST(VesselRun, CgCapBoundsTheIterationsOfTheRunNotOfTheReference) {
  const fs::path dir = fs::temp_directory_path() / ("vessel_run_test_cap_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  write_package((dir / "tube.vpkg").string(), runtime::scenes::small_tube_package());
  const std::string tube = (dir / "tube.vpkg").string();
  ASSERT_EQ(run_tool(tube + " --models surface-ms --json " + (dir / "default.json").string(), dir), 0)
      << test::read_all(dir / "err.txt");
  ASSERT_EQ(run_tool(tube + " --models surface-ms --cg-max-iterations 2 --json " + (dir / "capped.json").string(), dir), 0)
      << test::read_all(dir / "err.txt");
  const auto standard = nlohmann::json::parse(test::read_all(dir / "default.json"));
  const auto capped = nlohmann::json::parse(test::read_all(dir / "capped.json"));
  EXPECT_EQ(standard.at("cg_max_iterations"), 40);
  EXPECT_EQ(capped.at("cg_max_iterations"), 2);
  const auto& a = standard.at("models").at(0);
  const auto& b = capped.at("models").at(0);
  EXPECT_GT(a.at("cg_iterations_per_step").get<double>(), 2.0);  // the scene needs more than 2
  EXPECT_LE(b.at("cg_iterations_per_step").get<double>(), 2.0);
  EXPECT_TRUE(b.at("finite").get<bool>());
  // The same reference for both, so the capped run's error is measured against it too.
  EXPECT_NE(a.at("error_mm").get<double>(), b.at("error_mm").get<double>());
  EXPECT_NE(run_tool(tube + " --cg-max-iterations 0", dir), 0);  // out of range: refused
  fs::remove_all(dir);
}

TEST(VesselRun, RefusesAMissingPackageNamingIt) {
  const fs::path dir = fs::temp_directory_path() / ("vessel_run_test_bad_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  EXPECT_EQ(run_tool((dir / "nowhere.vpkg").string() + " --json " + (dir / "never.json").string(), dir), 1);
  EXPECT_NE(test::read_all(dir / "err.txt").find("nowhere.vpkg"), std::string::npos) << test::read_all(dir / "err.txt");
  EXPECT_FALSE(fs::exists(dir / "never.json"));
  EXPECT_EQ(run_tool((dir / "nowhere.vpkg").string() + " --models surface-ms,elastic", dir), 1);
  EXPECT_NE(test::read_all(dir / "err.txt").find("elastic"), std::string::npos);
  fs::remove_all(dir);
}

}  // namespace
