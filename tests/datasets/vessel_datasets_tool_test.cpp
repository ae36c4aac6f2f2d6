// Tests of the vessel-datasets tool: it runs, writes what it says, and fails with one clear line.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>

namespace {

namespace fs = std::filesystem;

struct ToolRun {
  int exit_code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class Tool : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vessel_datasets_tool_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  ToolRun run(const std::string& args) {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string command = std::string(VESSEL_DATASETS_TOOL) + " " + args + " >" + out.string() + " 2>" + err.string();
    const int status = std::system(command.c_str());
    ToolRun r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = slurp(out);
    r.err = slurp(err);
    return r;
  }

  static int lines(const std::string& s) { return int(std::count(s.begin(), s.end(), '\n')); }

  fs::path dir_;
};

TEST_F(Tool, ListsEveryShape) {
  const ToolRun r = run("list");
  EXPECT_EQ(r.exit_code, 0) << r.err;
  for (const char* name : {"straight-tube", "curved-tube", "helix", "stenosis", "aneurysm", "y-bifurcation", "paper-artificial"}) {
    EXPECT_NE(r.out.find(name), std::string::npos) << name;
  }
  EXPECT_EQ(lines(r.out), 7);
}

TEST_F(Tool, WritesOneShapeInTheFormatOfTheExtension) {
  const fs::path stl = dir_ / "paper.stl", obj = dir_ / "tube.obj", csv = dir_ / "tube.csv";
  ToolRun r = run("write paper-artificial -o " + stl.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string bytes = slurp(stl);
  ASSERT_EQ(bytes.size(), 84u + 50u * 2280u);
  uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 80, 4);
  EXPECT_EQ(count, 2280u);

  r = run("write straight-tube --open --ring-points 16 -o " + obj.string() + " --centerline-csv " + csv.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string text = slurp(obj);
  EXPECT_EQ(text.find("v "), text.find('\n') + 1);  // comment line, then vertices
  const std::string truth = slurp(csv);
  EXPECT_EQ(truth.substr(0, truth.find('\n')), "branch,x,y,z,radius");
  EXPECT_GT(lines(truth), 200);
}

TEST_F(Tool, WriteAllWritesEveryShapeCappedAndOpenWithItsTruth) {
  const fs::path out = dir_ / "all";
  const ToolRun r = run("write-all " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  int stl = 0, csv = 0;
  for (const auto& e : fs::directory_iterator(out)) {
    stl += e.path().extension() == ".stl";
    csv += e.path().extension() == ".csv";
  }
  EXPECT_EQ(stl, 14);
  EXPECT_EQ(csv, 7);
  EXPECT_TRUE(fs::exists(out / "y-bifurcation-open.stl"));
  EXPECT_TRUE(fs::exists(out / "y-bifurcation-centerline.csv"));
  // The Y's truth has three branches, numbered 0..2.
  const std::string y = slurp(out / "y-bifurcation-centerline.csv");
  EXPECT_NE(y.find("\n2,"), std::string::npos);
  EXPECT_EQ(y.find("\n3,"), std::string::npos);
}

TEST_F(Tool, ErrorsAreOneLineAndNonZero) {
  ToolRun r = run("write no-such-shape -o " + (dir_ / "x.stl").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("no-such-shape"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ / "x.stl"));

  r = run("write straight-tube -o " + (dir_ / "x.xyz").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("x.xyz"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ / "x.xyz"));

  r = run("write straight-tube -o " + (dir_ / "missing" / "x.stl").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("missing/x.stl"), std::string::npos);

  r = run("write straight-tube");  // no -o
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err), 1) << r.err;

  r = run("frobnicate");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err), 1) << r.err;

  r = run("");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_EQ(lines(r.err), 1) << r.err;
}

}  // namespace
