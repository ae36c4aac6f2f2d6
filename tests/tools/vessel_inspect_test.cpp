// vessel-inspect on a real package: the summary, the centerline CSV (issue 3's format), the SVG
// projection and the VTK export; and a clear refusal of a file that is not a package.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "common/mesh_write.h"
#include "common/package.h"
#include "datasets/synthetic_vessels.h"
#include "prep/run_prep.h"
#include "tests/tools/tool_run.h"

namespace fs = std::filesystem;
using namespace vessel;

namespace {

test::ToolRun run(const std::string& args, const fs::path& dir) { return test::run_tool("vessel-inspect", args, dir, 60); }

class VesselInspect : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("vessel_inspect_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    // A Y-bifurcation: three branches and a junction exercise the CSV's branch order.
    write_stl_binary((dir_ / "y.stl").string(), datasets::y_bifurcation().surface);
    prep::PrepOptions options;
    options.tet_size_mm = 2.0;
    write_package((dir_ / "y.vpkg").string(), prep::run_prep((dir_ / "y.stl").string(), options).package);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path VesselInspect::dir_;

TEST_F(VesselInspect, JsonSummaryHasTheCounts) {
  const test::ToolRun r = run((dir_ / "y.vpkg").string() + " --json", dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  const Package p = read_package((dir_ / "y.vpkg").string());
  const auto& counts = j.at("counts");
  EXPECT_EQ(counts.at("branches"), 3);
  EXPECT_EQ(counts.at("junctions"), 1);
  EXPECT_EQ(counts.at("end_points"), 3);
  EXPECT_EQ(counts.at("tets"), p.tet_mesh->tets.rows());
  EXPECT_EQ(counts.at("spokes"), p.spokes->atom.size());
  EXPECT_EQ(counts.at("surface_vertices"), p.surface->vertices.rows());
  EXPECT_EQ(j.at("metadata").at("units").at("length"), "mm");
}

TEST_F(VesselInspect, CenterlineCsvIsOneRowPerPointInOrderAlongEachBranch) {
  const fs::path csv = dir_ / "c.csv";
  const test::ToolRun r = run((dir_ / "y.vpkg").string() + " --centerline-csv " + csv.string(), dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Package p = read_package((dir_ / "y.vpkg").string());
  const CenterlineSection& c = *p.centerline;
  std::istringstream in(test::read_all(csv));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "branch,x,y,z,radius");
  Eigen::Index row = 0;
  while (std::getline(in, line)) {
    ASSERT_LT(row, c.branch_points.size()) << "more rows than points along the branches";
    int branch = -1;
    double x, y, z, radius;
    ASSERT_EQ(std::sscanf(line.c_str(), "%d,%lf,%lf,%lf,%lf", &branch, &x, &y, &z, &radius), 5) << line;
    // Row `row` is the row-th point in branch order, with its position and radius.
    int expected_branch = 0;
    while (c.branch_offsets[expected_branch + 1] <= row) ++expected_branch;
    EXPECT_EQ(branch, expected_branch) << line;
    const int point = c.branch_points[row];
    EXPECT_EQ(Eigen::RowVector3d(x, y, z), c.points.row(point)) << line;
    EXPECT_EQ(radius, c.radius[point]) << line;
    ++row;
  }
  EXPECT_EQ(row, c.branch_points.size());
}

TEST_F(VesselInspect, SvgAndVtkExportAreWritten) {
  const fs::path svg = dir_ / "y.svg", vtk = dir_ / "vtk";
  const test::ToolRun r = run((dir_ / "y.vpkg").string() + " --svg " + svg.string() + " --export " + vtk.string(), dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = test::read_all(svg);
  EXPECT_EQ(text.rfind("<svg", 0) == 0 || text.find("<svg") != std::string::npos, true);
  EXPECT_NE(text.find("</svg>"), std::string::npos);
  // One polyline per branch at least, and the junction mark.
  size_t polylines = 0;
  for (size_t at = text.find("<polyline"); at != std::string::npos; at = text.find("<polyline", at + 1)) ++polylines;
  EXPECT_GE(polylines, 3u);
  for (const char* name : {"surface.vtp", "centerline.vtp", "tets.vtu"})
    EXPECT_TRUE(fs::exists(vtk / name)) << name;
}

TEST_F(VesselInspect, RefusesAFileThatIsNotAPackage) {
  std::ofstream(dir_ / "notes.vpkg") << "not a package at all, just some words in a file\n";
  const fs::path csv = dir_ / "never.csv";
  const test::ToolRun r = run((dir_ / "notes.vpkg").string() + " --centerline-csv " + csv.string(), dir_);
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("notes.vpkg"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(csv));
}

}  // namespace
