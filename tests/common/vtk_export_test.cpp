#include "common/vtk_export.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "common/error.h"

namespace fs = std::filesystem;
using namespace vessel;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

int count(const std::string& s, const std::string& what) {
  int n = 0;
  for (size_t at = s.find(what); at != std::string::npos; at = s.find(what, at + 1)) ++n;
  return n;
}

TEST(VtkExport, WritesPolyDataWithLinesTrianglesAndArrays) {
  const fs::path dir = fs::temp_directory_path() / ("vtk_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  VtkPolyData d;
  d.points.resize(4, 3);
  d.points << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  d.triangles.resize(1, 3);
  d.triangles << 0, 1, 2;
  d.lines = {{0, 3}, {1, 2, 3}};
  d.point_data.push_back({"radius", 1, {1, 2, 3, 4}});
  d.cell_data.push_back({"branch", 1, {0, 1, 2}});
  write_vtp((dir / "a.vtp").string(), d);
  const std::string s = slurp(dir / "a.vtp");
  EXPECT_NE(s.find("NumberOfPoints=\"4\""), std::string::npos);
  EXPECT_NE(s.find("NumberOfLines=\"2\""), std::string::npos);
  EXPECT_NE(s.find("NumberOfPolys=\"1\""), std::string::npos);
  EXPECT_NE(s.find("Name=\"radius\""), std::string::npos);
  EXPECT_EQ(count(s, "<VTKFile"), 1);
  EXPECT_EQ(count(s, "</VTKFile>"), 1);

  // Wrong array length: an error naming the array, and no file.
  d.point_data[0].values.pop_back();
  EXPECT_THROW(write_vtp((dir / "b.vtp").string(), d), InputError);
  EXPECT_FALSE(fs::exists(dir / "b.vtp"));

  MatrixX4i tets(1, 4);
  tets << 0, 1, 2, 3;
  write_vtu((dir / "t.vtu").string(), d.points, tets);
  const std::string u = slurp(dir / "t.vtu");
  EXPECT_NE(u.find("NumberOfCells=\"1\""), std::string::npos);
  EXPECT_NE(u.find("10 "), std::string::npos);
  tets(0, 3) = 4;
  EXPECT_THROW(write_vtu((dir / "u.vtu").string(), d.points, tets), InputError);
  fs::remove_all(dir);
}

}  // namespace
