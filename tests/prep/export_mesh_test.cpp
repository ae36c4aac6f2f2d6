// Tests of prep/export_mesh: round trips through assimp's writers and readers, atomicity.
#include "prep/export_mesh.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "prep/analyze_mesh.h"
#include "prep/import_mesh.h"
#include "tests/prep/mesh_fixtures.h"
#include "tests/prep/repair_test_util.h"

namespace vessel::prep {
namespace {

using namespace vessel::prep::testing;
namespace fs = std::filesystem;

class ExportFormat : public ::testing::TestWithParam<std::string> {};

TEST_P(ExportFormat, RoundTripsATube) {
  TempDir dir;
  const SurfaceMesh m = tube(12, 4, 1.5, 6.0, true);
  const std::string path = dir.file("tube." + GetParam());
  export_mesh(path, m);
  const SurfaceMesh back = import_mesh(path);
  ASSERT_EQ(back.vertices.rows(), m.vertices.rows());
  ASSERT_EQ(back.triangles.rows(), m.triangles.rows());
  const MeshReport a = analyze_mesh(m), b = analyze_mesh(back);
  EXPECT_TRUE(b.is_closed);
  EXPECT_TRUE(b.is_manifold);
  EXPECT_NEAR(b.signed_volume, a.signed_volume, 1e-5 * a.signed_volume);  // float32 positions
  EXPECT_NEAR(b.area, a.area, 1e-5 * a.area);
  // nothing but the exported files is left in the folder (no staging folder)
  for (const fs::directory_entry& e : fs::directory_iterator(dir.path()))
    EXPECT_EQ(e.path().stem().string(), "tube") << e.path();
}

// The formats import_mesh reads back (it refuses the others, e.g. .dae: import_mesh.h).
INSTANTIATE_TEST_SUITE_P(Formats, ExportFormat, ::testing::Values("stl", "ply", "obj", "gltf", "glb"));

TEST(ExportMesh, ListsExtensions) {
  const std::vector<std::string> e = export_mesh_extensions();
  for (const char* x : {"stl", "ply", "obj", "gltf", "glb"})
    EXPECT_NE(std::find(e.begin(), e.end(), x), e.end()) << x;
}

TEST(ExportMesh, RefusesAnUnknownExtensionAndKeepsTheOldFile) {
  TempDir dir;
  const std::string path = dir.file("mesh.nope");
  write_text(path, "previous");
  expect_input_error([&] { export_mesh(path, box()); }, {"mesh.nope", "cannot export to '.nope': assimp exports", "stl"});
  std::ifstream in(path);
  std::string text;
  in >> text;
  EXPECT_EQ(text, "previous");
}

TEST(ExportMesh, FailureLeavesThePreviousFileIntact) {
  TempDir dir;
  const std::string path = dir.file("mesh.stl");
  export_mesh(path, box());
  const auto size = fs::file_size(path);
  expect_input_error([&] { export_mesh(path, SurfaceMesh{}); }, {"mesh.stl", "nothing to export"});
  EXPECT_EQ(fs::file_size(path), size);
  // An unwritable folder: the export fails cleanly.
  expect_input_error([&] { export_mesh(dir.file("no/such/folder/mesh.stl"), box()); }, {"mesh.stl", "temporary folder"});
  size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1u);
}

}  // namespace
}  // namespace vessel::prep
