// The tools on every file of the bad-input corpus (issue 6: "No input may make a tool exit with
// a signal, run past a bounded time, or leave a partial output file"): vessel-prep (with -o and
// --report) and vessel-inspect (with --json, --export, --centerline-csv and --svg) as child
// processes on each file of tests/bad_inputs/. Each must exit with a nonzero code (no signal)
// within the bound, print its one-line error naming the file, and leave nothing in its output
// folder: no package, no report, no temporary file. Where the manifest's reader is the tool's
// own (vessel-prep reads meshes and tet meshes, vessel-inspect reads packages), the message
// must also contain the manifest's expected text.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/reliability/subprocess.h"

namespace {

namespace fs = std::filesystem;
using vessel::reliability::ProcessResult;
using vessel::reliability::run_process;

const fs::path kBadInputs = fs::path(VESSEL_SOURCE_DIR) / "tests" / "bad_inputs";
// Generous for the sanitizer build; a Release run takes well under a second per file.
constexpr double kTimeBoundSeconds = 120.0;

nlohmann::json manifest() {
  std::ifstream in(kBadInputs / "manifest.json");
  return nlohmann::json::parse(in);
}

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("vessel_tools_bad_input_" + std::to_string(::getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename() != "stderr.txt") names.push_back(e.path().lexically_relative(dir).string());
  return names;
}

void expect_clean_refusal(const ProcessResult& r, const std::string& tool, const std::string& file,
                          const fs::path& out_dir, const std::string& expected) {
  SCOPED_TRACE(tool + " on " + file);
  EXPECT_FALSE(r.killed_by_us) << "ran past " << kTimeBoundSeconds << " s";
  EXPECT_FALSE(r.signaled) << "ended by signal " << r.signal << "; stderr:\n" << r.stderr_text;
  ASSERT_TRUE(r.exited);
  EXPECT_NE(r.exit_code, 0) << "accepted a bad input; stderr:\n" << r.stderr_text;
  EXPECT_NE(r.exit_code, 127) << "could not start " << tool;
  EXPECT_NE(r.stderr_text.find(file), std::string::npos) << "the error does not name the file: " << r.stderr_text;
  if (!expected.empty()) {
    EXPECT_NE(r.stderr_text.find(expected), std::string::npos) << "expected '" << expected << "' in: " << r.stderr_text;
  }
  EXPECT_TRUE(files_in(out_dir).empty()) << "left output behind: " << files_in(out_dir).front();
}

TEST(ToolsOnBadInput, VesselPrepRefusesEveryBadFileCleanly) {
  const std::string tool = VESSEL_PREP_TOOL;
  if (std::string(tool).empty() || !fs::exists(tool)) GTEST_SKIP() << "vessel-prep not built";
  int tried = 0;
  for (const auto& entry : manifest()) {
    const std::string file = entry.at("file"), reader = entry.at("reader");
    const std::string path = (kBadInputs / file).string();
    const fs::path out = fresh_dir("prep_" + file);
    const ProcessResult r = run_process(
        {tool, path, "-o", (out / "out.vpkg").string(), "--report", (out / "report.json").string()},
        kTimeBoundSeconds, -1, (out / "stderr.txt").string());
    // vessel-prep reads meshes with import_mesh and tet meshes with read_tet_mesh; packages it
    // tries as meshes, and the repair cases it repairs before refusing the (cube) shape.
    const bool own_reader = reader == "import_mesh" || reader == "read_tet_mesh";
    expect_clean_refusal(r, "vessel-prep", path, out, own_reader ? entry.at("expected_error_substring").get<std::string>() : "");
    ++tried;
  }
  EXPECT_GE(tried, 20);
  fs::remove_all(fs::temp_directory_path() / ("vessel_tools_bad_input_" + std::to_string(::getpid())));
}

TEST(ToolsOnBadInput, VesselInspectRefusesEveryBadFileCleanly) {
  const std::string tool = VESSEL_INSPECT_TOOL;
  ASSERT_TRUE(fs::exists(tool)) << tool;
  int tried = 0;
  for (const auto& entry : manifest()) {
    const std::string file = entry.at("file"), reader = entry.at("reader");
    const std::string path = (kBadInputs / file).string();
    const fs::path out = fresh_dir("inspect_" + file);
    const ProcessResult r =
        run_process({tool, path, "--json", "--export", (out / "vtk").string(), "--centerline-csv",
                     (out / "centerline.csv").string(), "--svg", (out / "view.svg").string()},
                    kTimeBoundSeconds, -1, (out / "stderr.txt").string());
    expect_clean_refusal(r, "vessel-inspect", path, out,
                         reader == "package" ? entry.at("expected_error_substring").get<std::string>() : "");
    ++tried;
  }
  EXPECT_GE(tried, 20);
  fs::remove_all(fs::temp_directory_path() / ("vessel_tools_bad_input_" + std::to_string(::getpid())));
}

}  // namespace
