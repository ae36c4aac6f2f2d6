// The bad-input corpus (issue 6): every file in tests/bad_inputs/ is listed in manifest.json with
// the reader that must refuse it and a substring of the exact message. The test runs the reader
// and checks that it throws vessel::InputError whose message names the file and contains the
// substring. Readers:
//   package        vessel::read_package
//   import_mesh    vessel::prep::import_mesh
//   repair_strict  import_mesh, then repair_mesh with every repair off (the refusing policy)
//   repair_and_cap import_mesh, repair_mesh (default policy), then cap_holes
//   read_tet_mesh  vessel::prep::read_tet_mesh
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "common/package.h"
#include "prep/cap_holes.h"
#include "prep/import_mesh.h"
#include "prep/read_tet_mesh.h"
#include "prep/repair_mesh.h"

namespace {

namespace fs = std::filesystem;
const fs::path kBadInputs = fs::path(VESSEL_SOURCE_DIR) / "tests" / "bad_inputs";

nlohmann::json manifest() {
  std::ifstream in(kBadInputs / "manifest.json");
  EXPECT_TRUE(in) << "missing " << (kBadInputs / "manifest.json");
  return nlohmann::json::parse(in);
}

void run_reader(const std::string& reader, const std::string& path) {
  using namespace vessel;
  if (reader == "package") {
    read_package(path);
  } else if (reader == "import_mesh") {
    prep::import_mesh(path);
  } else if (reader == "repair_strict") {
    prep::RepairPolicy refuse_all;
    refuse_all.remove_degenerate = false;
    refuse_all.remove_duplicate_faces = false;
    refuse_all.remove_fins = false;
    refuse_all.split_non_manifold_vertices = false;
    refuse_all.keep_largest_component = false;
    refuse_all.fix_orientation = false;
    refuse_all.check_self_intersections = false;
    prep::repair_mesh(prep::import_mesh(path), refuse_all, path);
  } else if (reader == "repair_and_cap") {
    prep::RepairPolicy policy;
    policy.check_self_intersections = false;
    prep::cap_holes(prep::repair_mesh(prep::import_mesh(path), policy, path).mesh, path);
  } else if (reader == "read_tet_mesh") {
    prep::read_tet_mesh(path);
  } else {
    FAIL() << "unknown reader '" << reader << "' in manifest.json";
  }
}

TEST(BadInputs, EveryFileGivesItsExactError) {
  const nlohmann::json entries = manifest();
  ASSERT_GE(entries.size(), 20u);
  for (const auto& entry : entries) {
    const std::string file = entry.at("file"), reader = entry.at("reader"),
                      expected = entry.at("expected_error_substring");
    const std::string path = (kBadInputs / file).string();
    SCOPED_TRACE(file + " via " + reader);
    ASSERT_TRUE(fs::exists(path));
    try {
      run_reader(reader, path);
      ADD_FAILURE() << file << ": " << reader << " accepted it; expected an error containing '" << expected << "'";
    } catch (const vessel::InputError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(expected), std::string::npos) << "message: " << message;
      EXPECT_EQ(message.rfind(path, 0), 0u) << "message does not start with the file name: " << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << "message is not one line: " << message;
    } catch (const std::exception& e) {
      ADD_FAILURE() << file << ": " << reader << " threw a non-InputError: " << e.what();
    }
  }
}

TEST(BadInputs, ManifestListsEveryFileOfTheFolder) {
  std::set<std::string> listed;
  for (const auto& entry : manifest()) listed.insert(entry.at("file").get<std::string>());
  for (const auto& f : fs::directory_iterator(kBadInputs)) {
    const std::string name = f.path().filename().string();
    if (name == "manifest.json") continue;
    EXPECT_TRUE(listed.count(name)) << name << " is in tests/bad_inputs/ but not in manifest.json";
  }
}

}  // namespace
