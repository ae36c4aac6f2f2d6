// Tests of prep/import_mesh and prep/weld_vertices: every format, welding, and the refusals.
#include "prep/import_mesh.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "common/error.h"
#include "prep/analyze_mesh.h"
#include "prep/export_mesh.h"
#include "prep/weld_vertices.h"
#include "tests/prep/mesh_fixtures.h"

namespace vessel::prep {
namespace {

using namespace vessel::prep::testing;

// Expects `f` to throw InputError whose message contains every piece of `parts`.
template <class F>
void expect_input_error(F&& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no InputError thrown";
  } catch (const InputError& e) {
    for (const std::string& part : parts)
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << "message: " << e.what() << "\nmissing: " << part;
  }
}

// The imported mesh equals `expected` up to vertex numbering: same triangle count, and each
// triangle's corner positions match in order (the importer keeps triangle order and
// orientation for these single-mesh files).
void expect_same_surface(const SurfaceMesh& got, const SurfaceMesh& expected, double tol = 1e-6) {
  ASSERT_EQ(got.vertices.rows(), expected.vertices.rows());
  ASSERT_EQ(got.triangles.rows(), expected.triangles.rows());
  for (Eigen::Index f = 0; f < got.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      EXPECT_LT((got.vertices.row(got.triangles(f, k)) - expected.vertices.row(expected.triangles(f, k))).norm(), tol)
          << "triangle " << f << " corner " << k;
}

TEST(WeldVertices, MergesExactlyEqualPositionsInFirstAppearanceOrder) {
  SurfaceMesh soup;
  soup.vertices.resize(6, 3);
  soup.vertices << 1, 0, 0,  0, 0, 0,  0, 1, 0,   0, 0, -0.0,  1, 0, 0,  0, 0, 1e-12;
  soup.triangles.resize(2, 3);
  soup.triangles << 0, 1, 2, 3, 4, 5;
  VectorXi new_index;
  const SurfaceMesh welded = weld_vertices(soup, &new_index);
  ASSERT_EQ(welded.vertices.rows(), 4);  // -0.0 == 0.0 welds; 1e-12 does not (exact, no tolerance)
  EXPECT_EQ(new_index, (VectorXi(6) << 0, 1, 2, 1, 0, 3).finished());
  EXPECT_EQ(welded.triangles.row(1), (Eigen::RowVector3i(1, 0, 3)).cast<int32_t>());
  EXPECT_EQ(welded.vertices.row(3), Eigen::RowVector3d(0, 0, 1e-12));
}

TEST(WeldVertices, CoincidentCornersMakeARepeatedIndex) {
  SurfaceMesh soup;
  soup.vertices.resize(3, 3);
  soup.vertices << 0, 0, 0, 0, 0, 0, 1, 0, 0;
  soup.triangles.resize(1, 3);
  soup.triangles << 0, 1, 2;
  const SurfaceMesh welded = weld_vertices(soup);
  EXPECT_EQ(welded.vertices.rows(), 2);
  EXPECT_EQ(welded.triangles(0, 0), welded.triangles(0, 1));
}

class ImportFormat : public ::testing::TestWithParam<std::string> {};

TEST_P(ImportFormat, ReadsTheBoxBackWelded) {
  TempDir dir;
  const SurfaceMesh cube = box(Vector3d(-1, 2, 3), Vector3d(1.5, 4, 7.25));
  const std::string kind = GetParam();
  std::string path;
  if (kind == "stl-ascii") write_ascii_stl(path = dir.file("box.stl"), cube);
  if (kind == "stl-binary") write_binary_stl(path = dir.file("box.stl"), cube);
  if (kind == "stl-binary-solid-header") write_binary_stl(path = dir.file("box.stl"), cube, "solid but binary");
  if (kind == "obj") write_obj(path = dir.file("box.obj"), cube);
  if (kind == "off") write_off(path = dir.file("box.off"), cube);
  if (kind == "ply-ascii") write_ply(path = dir.file("box.ply"), cube, false);
  if (kind == "ply-binary") write_ply(path = dir.file("box.ply"), cube, true);
  if (kind == "gltf") write_gltf(path = dir.file("box.gltf"), cube);
  ASSERT_FALSE(path.empty());
  ImportReport report;
  const SurfaceMesh mesh = import_mesh(path, &report);
  expect_same_surface(mesh, cube);
  EXPECT_EQ(report.triangles, 12);
  EXPECT_EQ(report.corners, 36);
  EXPECT_EQ(report.vertices, 8);
  EXPECT_FALSE(report.format.empty());
  const MeshReport analysis = analyze_mesh(mesh);
  EXPECT_TRUE(analysis.is_closed);
  EXPECT_TRUE(analysis.is_manifold);
  EXPECT_NEAR(analysis.signed_volume, 2.5 * 2 * 4.25, 1e-9);
}

INSTANTIATE_TEST_SUITE_P(AllFormats, ImportFormat,
                         ::testing::Values("stl-ascii", "stl-binary", "stl-binary-solid-header", "obj", "off",
                                           "ply-ascii", "ply-binary", "gltf"),
                         [](const auto& info) {
                           std::string name = info.param;
                           for (char& c : name)
                             if (c == '-') c = '_';
                           return name;
                         });

TEST(ImportMesh, AppliesNodeTransformsOfGltf) {
  TempDir dir;
  const SurfaceMesh cube = box();
  write_gltf(dir.file("moved.gltf"), cube, Vector3d(10, 20, 30));
  const SurfaceMesh mesh = import_mesh(dir.file("moved.gltf"));
  expect_same_surface(mesh, translated(cube, Vector3d(10, 20, 30)));
}

TEST(ImportMesh, MergesEveryObjectOfTheScene) {
  TempDir dir;
  // Two OBJ objects: assimp makes two meshes.
  const SurfaceMesh a = box(), b = box(Vector3d(3, 0, 0), Vector3d(4, 1, 1));
  std::ostringstream s;
  for (const SurfaceMesh* m : {&a, &b})
    for (Eigen::Index v = 0; v < 8; ++v) s << "v " << m->vertices(v, 0) << " " << m->vertices(v, 1) << " " << m->vertices(v, 2) << "\n";
  for (int o = 0; o < 2; ++o) {
    s << "o part" << o << "\n";
    for (Eigen::Index f = 0; f < 12; ++f)
      s << "f " << a.triangles(f, 0) + 1 + 8 * o << " " << a.triangles(f, 1) + 1 + 8 * o << " " << a.triangles(f, 2) + 1 + 8 * o << "\n";
  }
  write_text(dir.file("two.obj"), s.str());
  ImportReport report;
  const SurfaceMesh mesh = import_mesh(dir.file("two.obj"), &report);
  EXPECT_EQ(report.meshes, 2);
  EXPECT_EQ(mesh.vertices.rows(), 16);
  EXPECT_EQ(mesh.triangles.rows(), 24);
  EXPECT_EQ(analyze_mesh(mesh).components.size(), 2u);
}

TEST(ImportMesh, TriangulatesPolygonsAndDropsPointsAndLines) {
  TempDir dir;
  // A unit cube of 6 quads plus one line and one point.
  write_text(dir.file("quads.obj"),
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
             "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
             "l 1 7\np 3\n");
  ImportReport report;
  const SurfaceMesh mesh = import_mesh(dir.file("quads.obj"), &report);
  EXPECT_EQ(report.triangulated_polygons, 6);
  EXPECT_EQ(report.dropped_lines, 1);
  EXPECT_EQ(report.dropped_points, 1);
  EXPECT_EQ(mesh.triangles.rows(), 12);
  EXPECT_EQ(mesh.vertices.rows(), 8);
  const MeshReport analysis = analyze_mesh(mesh);
  EXPECT_TRUE(analysis.is_closed);
  EXPECT_NEAR(analysis.signed_volume, 1.0, 1e-12);
  ASSERT_EQ(report.warnings.size(), 3u);
  EXPECT_EQ(report.warnings[0], "triangulated 6 polygons of more than 3 corners");
}

TEST(ImportMesh, RefusesAMissingFile) {
  expect_input_error([] { import_mesh("/nonexistent/dir/aorta.stl"); }, {"/nonexistent/dir/aorta.stl", "file not found"});
}

TEST(ImportMesh, RefusesADirectory) {
  TempDir dir;
  expect_input_error([&] { import_mesh(dir.path().string()); }, {"not a regular file"});
}

TEST(ImportMesh, RefusesAnEmptyFile) {
  TempDir dir;
  write_text(dir.file("empty.stl"), "");
  expect_input_error([&] { import_mesh(dir.file("empty.stl")); }, {"empty.stl", "file is empty"});
}

TEST(ImportMesh, RefusesAnUnsupportedFormatNamingTheSupportedOnes) {
  TempDir dir;
  write_text(dir.file("notes.xyz123"), "hello, this is not a mesh\n");
  expect_input_error([&] { import_mesh(dir.file("notes.xyz123")); },
                     {"notes.xyz123", "unsupported format '.xyz123'", ".stl .obj .ply .off .gltf .glb"});
  // A real mesh in a format assimp reads but that has no checks here (and is not fuzzed) is
  // refused before assimp reads it: COLLADA written by export_mesh.
  export_mesh(dir.file("box.dae"), box());
  {
    std::ifstream in(dir.file("box.dae"));
    const std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_NE(xml.find("<COLLADA"), std::string::npos);
  }
  expect_input_error([&] { import_mesh(dir.file("box.dae")); }, {"box.dae", "unsupported format '.dae'"});
  write_binary_stl(dir.file("box"), box());
  expect_input_error([&] { import_mesh(dir.file("box")); }, {"box", "no file extension", "STL, OBJ, PLY"});
  // The extension's case does not matter.
  write_binary_stl(dir.file("BOX.STL"), box());
  EXPECT_EQ(import_mesh(dir.file("BOX.STL")).triangles.rows(), 12);
  EXPECT_TRUE(is_supported_mesh_extension(".GLB"));
  EXPECT_FALSE(is_supported_mesh_extension(".3ds"));
}

TEST(ImportMesh, RefusesGarbageNamedStl) {
  TempDir dir;
  std::string garbage(1000, '\0');
  for (size_t i = 0; i < garbage.size(); ++i) garbage[i] = static_cast<char>((i * 7919) % 251);
  write_text(dir.file("garbage.stl"), garbage);
  expect_input_error([&] { import_mesh(dir.file("garbage.stl")); }, {"garbage.stl", "triangles (binary STL)", "truncated or corrupt"});
}

TEST(ImportMesh, RefusesATextFileNamedObjAsHavingNoTriangles) {
  TempDir dir;
  write_text(dir.file("readme.obj"), "This is a README, not a mesh.\nIt has two lines.\n");
  expect_input_error([&] { import_mesh(dir.file("readme.obj")); }, {"readme.obj", "no triangles"});
}

TEST(ImportMesh, RefusesPointsOnly) {
  TempDir dir;
  write_text(dir.file("points.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1\np 2\nl 1 3\n");
  expect_input_error([&] { import_mesh(dir.file("points.obj")); }, {"no triangles", "only 2 points and 1 lines"});
}

TEST(ImportMesh, RefusesNaNCoordinates) {
  TempDir dir;
  SurfaceMesh cube = box();
  cube.vertices(5, 1) = std::numeric_limits<double>::quiet_NaN();
  write_binary_stl(dir.file("nan.stl"), cube);
  expect_input_error([&] { import_mesh(dir.file("nan.stl")); }, {"nan.stl", "triangle 2", "non-finite coordinate (1, nan, 1)", "5 such corners"});
}

TEST(ImportMesh, RefusesInfiniteCoordinatesInText) {
  TempDir dir;
  write_text(dir.file("inf.obj"), "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n");
  // assimp's OBJ parser reads "inf" as infinity.
  expect_input_error([&] { import_mesh(dir.file("inf.obj")); },
                     {"inf.obj: triangle 0: corner has a non-finite coordinate (0, inf, 0) (the only such corner)"});
}

TEST(ImportMesh, RefusesAHeaderClaimingABillionVertices) {
  TempDir dir;
  write_text(dir.file("huge.off"), "OFF\n1000000000 1000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  expect_input_error([&] { import_mesh(dir.file("huge.off")); },
                     {"huge.off", "header", "claims 1000000000 vertices", "truncated or corrupt"});
  write_text(dir.file("huge.ply"),
             "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000\nproperty float x\n"
             "property float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n");
  expect_input_error([&] { import_mesh(dir.file("huge.ply")); }, {"huge.ply", "claims 1000000000 vertex elements"});
  std::string stl(84, '\0');
  const uint32_t billion = 1000000000u;
  std::memcpy(stl.data() + 80, &billion, 4);
  write_text(dir.file("huge.stl"), stl);
  expect_input_error([&] { import_mesh(dir.file("huge.stl")); }, {"huge.stl", "claims 1000000000 triangles (binary STL)"});
  // glTF: assimp checks accessors against their buffers itself.
  SurfaceMesh triangle;
  triangle.vertices.resize(3, 3);
  triangle.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  triangle.triangles.resize(1, 3);
  triangle.triangles << 0, 1, 2;
  write_gltf(dir.file("huge.gltf"), triangle);
  std::ifstream in(dir.file("huge.gltf"));
  std::string json((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t at = json.find(R"("count":3,"type":"VEC3")");
  ASSERT_NE(at, std::string::npos);
  json.replace(at, 9, R"("count":1000000000)");
  write_text(dir.file("huge.gltf"), json);
  expect_input_error([&] { import_mesh(dir.file("huge.gltf")); }, {"huge.gltf", "cannot read it as a mesh (assimp: ", "out of range"});
}

// The content checks follow the reader assimp will use, not the name: a file named .gltf that
// no glTF reader recognises is refused (assimp would hand it to whichever reader sniffs it), and
// a file without a known extension gets the checks of the reader its content picks.
TEST(ImportMesh, ChecksFollowTheReaderNotTheName) {
  TempDir dir;
  const std::string ply_header =
      "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n";
  write_text(dir.file("disguised.gltf"), ply_header);
  expect_input_error([&] { import_mesh(dir.file("disguised.gltf")); },
                     {"disguised.gltf", "the content is not what the .gltf extension says", "glTF"});
  write_text(dir.file("disguised.stl"), ply_header);  // STL's reader takes any text as ASCII STL
  expect_input_error([&] { import_mesh(dir.file("disguised.stl")); }, {"disguised.stl"});
  // A glTF of lines is not a surface (assimp's line-loop path crashed on a corrupt buffer).
  write_gltf(dir.file("lines.gltf"), box());
  {
    std::ifstream in(dir.file("lines.gltf"));
    std::string json((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = json.find("\"mode\"");
    ASSERT_NE(at, std::string::npos);
    const size_t colon = json.find(':', at);
    json.replace(colon + 1, json.find_first_of(",}", colon) - colon - 1, "2");
    write_text(dir.file("lines.gltf"), json);
  }
  expect_input_error([&] { import_mesh(dir.file("lines.gltf")); },
                     {"lines.gltf", "a glTF primitive of mode 2: only triangles (4)"});
  // A real glTF with a right name still reads, and the report names the reader.
  write_gltf(dir.file("cube.gltf"), box());
  ImportReport report;
  EXPECT_EQ(import_mesh(dir.file("cube.gltf"), &report).triangles.rows(), 12);
  EXPECT_NE(report.format.find("glTF"), std::string::npos) << report.format;
}

TEST(ImportMesh, RefusesAPlyThatDoesNotStartWithPly) {
  TempDir dir;
  // assimp's reader took "Ply" and, without an end_header, hung (found by fuzzing).
  write_text(dir.file("capital.ply"), "Ply\nformat ascii 1.0\ncomment -3.69 1.53\n13.79 -3.69 -1.53\n");
  expect_input_error([&] { import_mesh(dir.file("capital.ply")); },
                     {"capital.ply", "header line 1", "starts with the line 'ply', this one with 'Ply'"});
  // A comment naming end_header does not end the header.
  write_text(dir.file("comment.ply"),
             "ply\nformat ascii 1.0\ncomment end_header\nelement vertex 3\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
             "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(import_mesh(dir.file("comment.ply")).triangles.rows(), 1);
}

// An ASCII PLY body is read one element per line, as assimp's reader takes it.
TEST(ImportMesh, RefusesAnAsciiPlyBodyOutOfLine) {
  TempDir dir;
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      {"0 0 0\n1 0 0 0 1 0\n3 0 1 2\n", {"element 'vertex' 1", "its line has 6 values, the header declares 3"}},
      {"0 0 0\n1 0\n0 1 0\n3 0 1 2\n", {"element 'vertex' 1", "its line has 2 values, fewer than the header declares"}},
      {"0 0 0\n1 0 0\n0 1 0\n9 0 1 2\n", {"element 'face' 0", "a list claims 9 entries, but its line has only 3 values"}},
      {"0 0 0\n1 0 0\n0 1 0\n3.0 0 1 2\n", {"element 'face' 0", "list count '3.0' is not a whole number"}},
      {"0 0 0\n  \n1 0 0\n0 1 0\n3 0 1 2\n", {"element 'vertex' 1", "its line has 0 values"}},
      {"0 0 0\r\n\r\n1 0 0\n0 1 0\n3 0 1 2\n", {"element 'vertex' 1", "its line has 0 values"}},
      {"0 0 0\n1 0 0\r0 1 0\n3 0 1 2\n", {"element 'vertex' 1", "control character (byte 13"}},
      {"0 0 0\n1 0 0\n", {"element 'vertex' 2", "the file ends before this element"}},
  };
  for (size_t k = 0; k < cases.size(); ++k) {
    const std::string name = "body" + std::to_string(k) + ".ply";
    write_text(dir.file(name), header + cases[k].first);
    std::vector<std::string> parts = cases[k].second;
    parts.push_back(name);
    SCOPED_TRACE(name);
    expect_input_error([&] { import_mesh(dir.file(name)); }, parts);
  }
  write_text(dir.file("good.ply"), header + "0 0 0\r\n1 0 0\r\n0 1 0\n3 0 1 2");
  EXPECT_EQ(import_mesh(dir.file("good.ply")).triangles.rows(), 1);
}

TEST(ImportMesh, RefusesATruncatedBinaryStl) {
  TempDir dir;
  write_binary_stl(dir.file("cut.stl"), box());
  std::filesystem::resize_file(dir.file("cut.stl"), 84 + 50 * 5 + 17);
  expect_input_error([&] { import_mesh(dir.file("cut.stl")); }, {"cut.stl", "claims 12 triangles"});
}

// OFF is checked strictly before assimp reads it (prep/validate_off_text.h): the layouts that
// assimp parses as meant are read, every other one is refused naming the line.
TEST(ImportMesh, ReadsTheCanonicalOffLayouts) {
  TempDir dir;
  const std::string tetra_vertices = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  const std::string tetra_faces = "3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  const std::vector<std::pair<std::string, std::string>> layouts = {
      {"plain.off", "OFF\n4 4 6\n" + tetra_vertices + tetra_faces},
      {"same_line.off", "OFF 4 4 6\n" + tetra_vertices + tetra_faces},
      {"comments.off", "# made by hand\nOFF # keyword\n\n# counts next\n4 4 6 # edges\n  \n# vertices\n" + tetra_vertices +
                           tetra_faces + "# trailing lines are never read\n"},
      {"crlf.off", "OFF\r\n4 4 6\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n0 0 1\r\n3 0 2 1\r\n3 0 1 3\r\n3 0 3 2\r\n3 1 2 3\r\n"},
      {"colours.off", "COFF\n4 4 6\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n0 0 1 9 9 9 255\n" +
                          tetra_faces},
      {"face_colours.off", "OFF\n4 4 6\n" + tetra_vertices + "3 0 2 1 0.5 0.5 0.5\n3 0 1 3\n3 0 3 2\n3 1 2 3\n"},
  };
  for (const auto& [name, text] : layouts) {
    write_text(dir.file(name), text);
    SurfaceMesh mesh;
    ASSERT_NO_THROW(mesh = import_mesh(dir.file(name))) << name;
    EXPECT_EQ(mesh.vertices.rows(), 4) << name;
    EXPECT_EQ(mesh.triangles.rows(), 4) << name;
  }
}

TEST(ImportMesh, RefusesOffFilesOutsideTheCanonicalLayout) {
  TempDir dir;
  const std::string vertices = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n";
  const std::vector<std::pair<std::string, std::vector<std::string>>> cases = {
      // The fuzzing finding: one number on the counts line made assimp take the first vertex's
      // coordinates for the face count, then SEGV.
      {"OFF\n# c\n3\n68.96 -3.69 -1.53\n68.96 -1.53 -3.69\n68.96 1.53 -3.69\n3 0 1 2\n",
       {"line 3", "counts line must be three whole numbers", "found '3'"}},
      {"OFF\n4 1\n" + vertices + "3 0 1 2\n", {"line 2", "found '4 1'"}},
      {"OFF\n4 1 0 0 0 0\n" + vertices + "3 0 1 2\n", {"line 2", "counts line"}},
      {"4 1 0\n" + vertices + "3 0 1 2\n", {"line 1", "expected the keyword OFF", "found '4'"}},
      {"4OFF\n4 1 0\n" + vertices + "3 0 1 2\n", {"line 1", "found '4OFF'"}},
      {"OFF\n0 1 0\n3 0 1 2\n", {"line 2", "claims no vertices"}},
      {"OFF\n4 0 0\n" + vertices, {"line 2", "claims no faces"}},
      {"OFF\n4 1 0\n0 0 0\n1 0\n0 1 0\n0 0 1\n3 0 1 2\n", {"line 4", "vertex 1 needs 3 numbers, found 2"}},
      {"OFF\n4 1 0\n0 0 0\n1 0 x\n0 1 0\n0 0 1\n3 0 1 2\n", {"line 4", "found 2 before 'x'"}},
      {"OFF\n4 1 0\n0 0 0\n# here\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n", {"line 4", "comment line inside the vertex list"}},
      {"COFF\n4 1 0\n" + vertices + "3 0 1 2\n", {"line 3", "vertex 0 needs 4 numbers, found 3"}},
      {"OFF\n4 1 0\n" + vertices + "\n  \n3 0 1 2\n", {"line 8", "blank line inside the face list (face 0)"}},
      {"OFF\n4 1 0\n" + vertices + "3 0 1 9\n", {"line 7", "face 0: vertex index 9 is out of range (4 vertices)"}},
      {"OFF\n4 1 0\n" + vertices + "3 0 1\n", {"line 7", "claims 3 corners but the line has 2 values"}},
      {"OFF\n4 1 0\n" + vertices + "2 0 1\n", {"line 7", "at least 3 corners"}},
      {"OFF\n4 1 0\n" + vertices + "10 0 1 2 3 0 1 2 3 0 1\n", {"line 7", "more than 9 corners are not supported"}},
      {"OFF\n4 1 0\n" + vertices + "3 0 1 -2\n", {"line 7", "vertex index '-2' is not a whole number"}},
      {"OFF\n4 2 0\n" + vertices + "3 0 1 2\n", {"truncated: the header claims 2 faces, the file has 1"}},
      {"OFF\n4 1 0\n0 0 0\n" + std::string("1 0 0") + std::string(5000, ' ') + "\n0 1 0\n0 0 1\n3 0 1 2\n",
       {"line 4", "longer than 4000 characters"}},
      {std::string("OFF\n4 1 0\n0 0 0\n1 0") + '\0' + " 0\n0 1 0\n0 0 1\n3 0 1 2\n", {"line 4", "NUL byte"}},
      {"# nothing\n\n", {"no OFF keyword"}},
      {"OFF\n", {"no counts line"}},
  };
  for (size_t k = 0; k < cases.size(); ++k) {
    const std::string name = "bad" + std::to_string(k) + ".off";
    write_text(dir.file(name), cases[k].first);
    std::vector<std::string> parts = cases[k].second;
    parts.push_back(name);
    SCOPED_TRACE(name);
    expect_input_error([&] { import_mesh(dir.file(name)); }, parts);
  }
}

// ---- the real aorta -----------------------------------------------------------------------

TEST(ImportMesh, RealAortaClosed) {
  const std::string path = shared_data("vmtk/aorta-surface.stl");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is missing";
  ImportReport report;
  const SurfaceMesh mesh = import_mesh(path, &report);
  EXPECT_EQ(mesh.vertices.rows(), 6468);
  EXPECT_EQ(mesh.triangles.rows(), 12932);
  EXPECT_EQ(report.corners, 3 * 12932);
  const MeshReport r = analyze_mesh(mesh);
  EXPECT_TRUE(r.is_closed);
  EXPECT_TRUE(r.is_manifold);
  EXPECT_TRUE(r.consistently_oriented);
  EXPECT_EQ(r.components.size(), 1u);
  // The file's triangles (and its facet normals) face inward: repair_mesh turns them.
  EXPECT_NEAR(r.signed_volume, -13184.3, 0.1);
  EXPECT_TRUE(r.degenerate_triangles.empty());
  EXPECT_TRUE(r.duplicate_triangles.empty());
}

TEST(ImportMesh, RealAortaOpenEnds) {
  const std::string path = shared_data("vmtk/aorta-surface-open-ends.stl");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << path << " is missing";
  const SurfaceMesh mesh = import_mesh(path);
  EXPECT_EQ(mesh.vertices.rows(), 6068);
  EXPECT_EQ(mesh.triangles.rows(), 11887);
  const MeshReport r = analyze_mesh(mesh);
  EXPECT_FALSE(r.is_closed);
  EXPECT_TRUE(r.is_manifold);
  EXPECT_EQ(r.boundary_loops.size(), 3u);
  EXPECT_EQ(r.boundary_edges, 251);
  size_t loop_vertices = 0;
  for (const auto& loop : r.boundary_loops) loop_vertices += loop.size();
  EXPECT_EQ(loop_vertices, 251u);
  EXPECT_EQ(r.components.size(), 1u);
  EXPECT_LT(r.signed_volume, 0.0);  // inward, like the closed file
}

}  // namespace
}  // namespace vessel::prep
