// The whole pipeline on real and synthetic vessels, and the tool's refusals.
#include "prep/run_prep.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "common/error.h"
#include "common/mesh_write.h"
#include "common/package.h"
#include "datasets/synthetic_vessels.h"

namespace fs = std::filesystem;
using namespace vessel;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("vessel_run_prep_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void expect_complete_package(const Package& p) {
  ASSERT_TRUE(p.surface && p.centerline && p.medial_atoms && p.spokes && p.tet_mesh && p.material && p.visual_surface);
  // One spoke per simulation-surface node, and the tet mesh's boundary is that surface.
  EXPECT_EQ(p.spokes->atom.size(), p.surface->vertices.rows());
  EXPECT_EQ(p.tet_mesh->surface_node.size(), p.surface->vertices.rows());
  for (Eigen::Index v = 0; v < p.surface->vertices.rows(); ++v)
    EXPECT_EQ(p.tet_mesh->nodes.row(p.tet_mesh->surface_node(v)), p.surface->vertices.row(v));
  EXPECT_EQ(p.metadata["units"]["length"], "mm");
  EXPECT_TRUE(p.metadata["source"].contains("sha256"));
  EXPECT_TRUE(p.metadata["parameters"].contains("voxel_size_mm"));
}

TEST(RunPrep, RealAortaOpenAndClosedWithoutFlags) {
  for (const char* name : {"aorta-surface.stl", "aorta-surface-open-ends.stl"}) {
    const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/" + name;
    if (!fs::exists(path)) GTEST_SKIP() << "no " << path;
    const prep::PrepResult r = prep::run_prep(path, {});
    SCOPED_TRACE(name);
    expect_complete_package(r.package);
    EXPECT_EQ(r.report["counts"]["end_points"], 3);
    EXPECT_EQ(r.report["counts"]["junctions"], 1);
    EXPECT_EQ(r.report["counts"]["branches"], 3);
    EXPECT_EQ(r.report["quality"]["inverted_tets"], 0);
    EXPECT_NEAR(r.report["quality"]["tet_volume_over_surface_volume"].get<double>(), 1.0, 0.03);
    for (const char* key : {"total_seconds", "peak_rss_mb", "stages", "counts", "quality", "parameters"})
      EXPECT_TRUE(r.report.contains(key)) << key;
    // The package survives the round trip through the file.
    const fs::path dir = temp_dir("aorta");
    write_package((dir / "a.vpkg").string(), r.package);
    expect_complete_package(read_package((dir / "a.vpkg").string()));
    fs::remove_all(dir);
  }
}

TEST(RunPrep, PaperVesselKeepingItsSurface) {
  const fs::path dir = temp_dir("paper");
  const auto vessel = datasets::paper_artificial_vessel();
  write_stl_binary((dir / "paper.stl").string(), vessel.surface);
  prep::PrepOptions options;
  options.keep_surface = true;
  options.tet_size_mm = 1.2;
  const prep::PrepResult r = prep::run_prep((dir / "paper.stl").string(), options);
  expect_complete_package(r.package);
  EXPECT_EQ(r.package.surface->vertices.rows(), 1142);
  EXPECT_EQ(r.package.surface->triangles.rows(), 2280);
  EXPECT_EQ(r.report["counts"]["end_points"], 2);
  EXPECT_EQ(r.report["counts"]["branches"], 1);
  fs::remove_all(dir);
}

TEST(RunPrep, OpenSyntheticTubeIsCappedAndEndsAtTheCaps) {
  const fs::path dir = temp_dir("open");
  const auto vessel = datasets::make_synthetic_vessel("curved-tube", /*capped=*/false);
  write_stl_binary((dir / "open.stl").string(), vessel.surface);
  const prep::PrepResult r = prep::run_prep((dir / "open.stl").string(), {});
  expect_complete_package(r.package);
  EXPECT_EQ(r.report["counts"]["caps"], 2);
  const auto& c = *r.package.centerline;
  ASSERT_EQ(c.end_points.size(), 2);
  // Each centerline end is at a true end (a cap centre), within a voxel.
  const double voxel = r.report["parameters"]["voxel_size_mm"].get<double>();
  for (Eigen::Index e = 0; e < 2; ++e) {
    double best = 1e9;
    for (Eigen::Index t = 0; t < vessel.truth.end_points.rows(); ++t)
      best = std::min(best, (c.points.row(c.end_points(e)) - vessel.truth.end_points.row(t)).norm());
    EXPECT_LT(best, voxel) << "end " << e;
  }
  fs::remove_all(dir);
}

// The tool refuses bad input with one line naming the file, and writes nothing.
TEST(VesselPrepTool, RefusesBadInputAndLeavesNoOutput) {
  const std::string tool = std::string(VESSEL_BINARY_DIR) + "/tools/vessel-prep";
  if (!fs::exists(tool)) GTEST_SKIP() << "vessel-prep not built";
  const fs::path dir = temp_dir("tool");
  std::ofstream(dir / "empty.stl").close();
  std::ofstream(dir / "notes.obj") << "these are my notes, not a mesh\n";
  struct Case {
    std::string file, expected;
  };
  const std::vector<Case> cases = {
      {"empty.stl", "empty"},
      {"notes.obj", "no triangles"},
      {"missing.stl", "missing.stl"},
  };
  for (const auto& c : cases) {
    const fs::path out = dir / (c.file + ".vpkg");
    const std::string cmd = tool + " " + (dir / c.file).string() + " -o " + out.string() + " -q 2> " +
                            (dir / "err.txt").string();
    const int rc = std::system(cmd.c_str());
    EXPECT_NE(rc, 0) << c.file;
    EXPECT_TRUE(WIFEXITED(rc)) << c.file << ": killed by a signal";
    std::ifstream err(dir / "err.txt");
    const std::string text((std::istreambuf_iterator<char>(err)), {});
    EXPECT_NE(text.find(c.expected), std::string::npos) << c.file << ": " << text;
    EXPECT_NE(text.find(c.file), std::string::npos) << text;
    EXPECT_FALSE(fs::exists(out)) << c.file;
  }
  fs::remove_all(dir);
}

}  // namespace
