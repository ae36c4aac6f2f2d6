// A prep run killed at a random point (issue 6): vessel-prep on a small generated vessel (the
// datasets' straight tube, 16 points a ring) is started over a previous package at the target
// path and killed with SIGKILL at pseudo-random times (fixed seed) over its whole run, and as
// many times again the moment its temporary output file appears beside the target (inside
// the write, the window a timed kill rarely hits). After every kill the target must be
// either the previous package, byte for byte, or a complete new package that reads and
// validates: never truncated or missing. Temporary files a kill leaves beside the target
// (write_file_atomically's "<target>.tmp.XXXXXX", which a SIGKILL cannot remove) are counted
// and reported; they never replace the target.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include "common/error.h"
#include "common/mesh_write.h"
#include "common/package.h"
#include "datasets/synthetic_vessels.h"
#include "tests/reliability/subprocess.h"

namespace {

namespace fs = std::filesystem;
using vessel::reliability::ProcessResult;
using vessel::reliability::read_text_file;
using vessel::reliability::run_process;

TEST(SigkillDuringPrep, NeverLeavesATruncatedPackageAndThePreviousOneSurvives) {
  const std::string tool = VESSEL_PREP_TOOL;
  if (tool.empty() || !fs::exists(tool)) GTEST_SKIP() << "vessel-prep not built";
  const fs::path dir = fs::temp_directory_path() / ("vessel_sigkill_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  vessel::datasets::TubeOptions tube_options;
  tube_options.ring_points = 16;
  const std::string input = (dir / "tube.stl").string();
  vessel::write_mesh(input, vessel::datasets::straight_tube(tube_options).surface);
  const std::string target = (dir / "tube.vpkg").string();
  const std::string err = (dir / "stderr.txt").string();
  // The previous package: the same tube with coarser tets, so the new run's package differs.
  const std::vector<std::string> previous_run = {tool, input, "-o", target, "--quiet", "--tet-size", "2.5"};
  const std::vector<std::string> new_run = {tool, input, "-o", target, "--quiet", "--tet-size", "1.5"};

  const ProcessResult first = run_process(previous_run, 600, -1, err);
  ASSERT_TRUE(first.exited && first.exit_code == 0) << first.stderr_text;
  const std::string previous = read_text_file(target);
  ASSERT_GT(previous.size(), 100u);
  // How long a full run takes (it replaces the previous package; put that back afterwards).
  const ProcessResult full = run_process(new_run, 600, -1, err);
  ASSERT_TRUE(full.exited && full.exit_code == 0) << full.stderr_text;
  const std::string complete_new = read_text_file(target);
  ASSERT_NE(complete_new, previous);
  const double run_seconds = full.seconds;

  std::mt19937 random(20261214);
  constexpr int kKills = 12;
  int kept_previous = 0, replaced = 0, finished_before_kill = 0, killed_while_writing = 0;
  auto writing = [&] {
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().rfind("tube.vpkg.tmp.", 0) == 0) return true;
    return false;
  };
  for (int k = 0; k < kKills; ++k) {
    SCOPED_TRACE("kill " + std::to_string(k));
    // Start from the previous package at the target (copied back, not re-prepped).
    {
      std::ofstream out(target, std::ios::binary | std::ios::trunc);
      out.write(previous.data(), std::streamsize(previous.size()));
    }
    ASSERT_EQ(read_text_file(target), previous);
    // Even kills: at a random time over the run; odd kills: once the temporary file exists.
    const bool at_write = k % 2 == 1;
    const double fraction = at_write ? -1.0 : std::uniform_real_distribution<double>(0.0, 1.0)(random);
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().find(".tmp.") != std::string::npos) fs::remove(e.path());
    const ProcessResult r = at_write ? run_process(new_run, 600, -1, err, writing)
                                     : run_process(new_run, 600, fraction * run_seconds, err);
    if (!r.killed_by_us) ++finished_before_kill;
    if (at_write && r.killed_by_us) ++killed_while_writing;
    ASSERT_TRUE(fs::exists(target)) << "the target vanished after a kill at " << fraction << " of the run";
    const std::string now = read_text_file(target);
    if (now == previous) {
      ++kept_previous;
      continue;
    }
    ++replaced;
    // A new package is there: it must be whole (the reader checks every section's size and
    // checksum). Its size need not equal complete_new's: the metadata records the run's own
    // creation time and stage timings, whose text length varies (seen: 8 bytes longer).
    try {
      const vessel::Package p = vessel::read_package(target);
      vessel::validate_package(p, target);
    } catch (const vessel::InputError& e) {
      ADD_FAILURE() << "kill at " << fraction << " of the run left a broken package: " << e.what();
    }
  }
  int leftovers = 0;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) ++leftovers;
  std::printf("%d kills over a %.2f s prep run (%d of them while the package was being written): previous package "
              "kept %d times, complete new package %d times (%d runs finished first); %d temporary files left "
              "by the last kill\n",
              kKills, run_seconds, killed_while_writing, kept_previous, replaced, finished_before_kill, leftovers);
  EXPECT_EQ(kept_previous + replaced, kKills);
  EXPECT_GT(kept_previous, 0);
  EXPECT_GT(killed_while_writing, 0) << "no kill hit the write: the test did not test it";
  fs::remove_all(dir);
}

}  // namespace
