// Tests of prep/read_tet_mesh (.vtu and .msh readers, validation policy, write_tet_mesh_msh)
// and of the error cases of prep/extract_boundary_surface.
#include "prep/read_tet_mesh.h"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "common/error.h"
#include "common/vtk_export.h"
#include "prep/extract_boundary_surface.h"
#include "prep/tet_quality.h"
#include "prep/tetrahedralize.h"
#include "tests/prep/input_error_message.h"
#include "tet_test_shapes.h"

namespace vessel::prep {
namespace {

namespace fs = std::filesystem;

// The unit cube split into 5 positive tets: corner i is (i & 1, (i >> 1) & 1, (i >> 2) & 1).
TetMesh cube_mesh() {
  TetMesh m;
  m.nodes.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.nodes.row(i) = Vector3d(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  m.tets.resize(5, 4);
  m.tets << 0, 1, 2, 4,  // corner 0
      3, 2, 1, 7,        // corner 3
      5, 1, 7, 4,        // corner 5
      6, 4, 7, 2,        // corner 6
      1, 2, 4, 7;        // centre
  for (int t = 0; t < 5; ++t) {
    const Vector3d a = m.nodes.row(m.tets(t, 0)), b = m.nodes.row(m.tets(t, 1)),
                   c = m.nodes.row(m.tets(t, 2)), d = m.nodes.row(m.tets(t, 3));
    if ((b - a).dot((c - a).cross(d - a)) < 0) std::swap(m.tets(t, 2), m.tets(t, 3));
  }
  return m;
}

class TempDir {
 public:
  TempDir() {
    char pattern[] = "/tmp/read_tet_mesh_test_XXXXXX";
    path_ = mkdtemp(pattern);
  }
  ~TempDir() { fs::remove_all(path_); }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

void write_text(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string base64(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    for (int k = 3; k >= 0; --k) out += kAlphabet[(v >> (6 * k)) & 63];
  }
  if (i + 1 == bytes.size()) {
    const uint32_t v = uint8_t(bytes[i]) << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == bytes.size()) {
    const uint32_t v = (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

template <typename T>
std::string bytes_of(const std::vector<T>& values) {
  return std::string(reinterpret_cast<const char*>(values.data()), values.size() * sizeof(T));
}

template <typename T>
std::string bytes_of_value(T v) {
  return std::string(reinterpret_cast<const char*>(&v), sizeof(T));
}

// How a hand-written .vtu encodes its DataArrays.
struct VtuStyle {
  std::string format = "ascii";  // ascii, binary, appended-raw, appended-base64
  bool header64 = false;
  bool zlib = false;
  bool big_endian = false;  // only with format != ascii
};

std::string swap_bytes(const std::string& data, size_t width) {
  std::string out = data;
  for (size_t i = 0; i + width <= out.size(); i += width)
    for (size_t k = 0; k < width / 2; ++k) std::swap(out[i + k], out[i + width - 1 - k]);
  return out;
}

// A VTK binary block: [header][data] or, compressed, [nblocks][bs][last][csize][zdata].
std::string vtk_block(const std::string& data, const VtuStyle& s) {
  auto header = [&](uint64_t v) {
    const std::string h =
        s.header64 ? bytes_of_value<uint64_t>(v) : bytes_of_value<uint32_t>(uint32_t(v));
    return s.big_endian ? swap_bytes(h, h.size()) : h;
  };
  if (!s.zlib) return header(data.size()) + data;
  uLongf csize = compressBound(uLong(data.size()));
  std::string z(csize, '\0');
  compress(reinterpret_cast<Bytef*>(z.data()), &csize, reinterpret_cast<const Bytef*>(data.data()),
           uLong(data.size()));
  z.resize(csize);
  return header(1) + header(data.size()) + header(data.size()) + header(z.size()) + z;
}

// Writes a .vtu of `nodes` and `cells` (each a VTK type and its point ids).
std::string make_vtu(const MatrixX3d& nodes, const std::vector<std::pair<int, std::vector<int64_t>>>& cells,
                     const VtuStyle& s) {
  std::vector<double> xyz(nodes.data(), nodes.data() + nodes.size());
  std::vector<int64_t> conn, offsets;
  std::vector<uint8_t> types;
  for (const auto& [type, ids] : cells) {
    conn.insert(conn.end(), ids.begin(), ids.end());
    offsets.push_back(int64_t(conn.size()));
    types.push_back(uint8_t(type));
  }
  std::string appended;
  auto array = [&](const std::string& name, const std::string& type, int components,
                   const std::string& raw_bytes, size_t width, const std::string& ascii) {
    std::string head = "<DataArray type=\"" + type + "\" Name=\"" + name + "\" NumberOfComponents=\"" +
                       std::to_string(components) + "\" format=\"";
    const std::string data = s.big_endian ? swap_bytes(raw_bytes, width) : raw_bytes;
    if (s.format == "ascii") return head + "ascii\">\n" + ascii + "\n</DataArray>\n";
    if (s.format == "binary") return head + "binary\">\n" + base64(vtk_block(data, s)) + "\n</DataArray>\n";
    const size_t offset = appended.size();
    appended += s.format == "appended-raw" ? vtk_block(data, s) : base64(vtk_block(data, s));
    return head + "appended\" offset=\"" + std::to_string(offset) + "\"/>\n";
  };
  auto join = [](const auto& v) {
    std::string out;
    char buf[64];
    for (const auto& x : v) {
      if constexpr (std::is_floating_point_v<std::decay_t<decltype(x)>>)
        std::snprintf(buf, sizeof buf, "%.17g ", x);
      else
        std::snprintf(buf, sizeof buf, "%lld ", (long long)x);
      out += buf;
    }
    return out;
  };
  std::string pieces =
      "<Piece NumberOfPoints=\"" + std::to_string(nodes.rows()) + "\" NumberOfCells=\"" +
      std::to_string(cells.size()) + "\">\n<PointData>\n</PointData>\n<Points>\n" +
      array("Points", "Float64", 3, bytes_of(xyz), 8, join(xyz)) + "</Points>\n<Cells>\n" +
      array("connectivity", "Int64", 1, bytes_of(conn), 8, join(conn)) +
      array("offsets", "Int64", 1, bytes_of(offsets), 8, join(offsets)) +
      array("types", "UInt8", 1, bytes_of(types), 1, join(types)) + "</Cells>\n</Piece>\n";
  std::string out = "<?xml version=\"1.0\"?>\n<!-- written by read_tet_mesh_test -->\n"
                    "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"" +
                    std::string(s.big_endian ? "BigEndian" : "LittleEndian") + "\" header_type=\"" +
                    (s.header64 ? "UInt64" : "UInt32") + "\"" +
                    (s.zlib ? " compressor=\"vtkZLibDataCompressor\"" : "") +
                    ">\n<UnstructuredGrid>\n" + pieces + "</UnstructuredGrid>\n";
  if (!appended.empty())
    out += std::string("<AppendedData encoding=\"") +
           (s.format == "appended-raw" ? "raw" : "base64") + "\">\n_" + appended + "\n</AppendedData>\n";
  return out + "</VTKFile>\n";
}

std::vector<std::pair<int, std::vector<int64_t>>> tet_cells(const TetMesh& m) {
  std::vector<std::pair<int, std::vector<int64_t>>> cells;
  for (Eigen::Index t = 0; t < m.tets.rows(); ++t)
    cells.push_back({10, {m.tets(t, 0), m.tets(t, 1), m.tets(t, 2), m.tets(t, 3)}});
  return cells;
}

// Gmsh 2.2 (ASCII or binary) of a tet mesh, node tags 10, 20, ..., plus one triangle element.
std::string make_msh22(const TetMesh& m, bool binary) {
  std::string out = std::string("$MeshFormat\n2.2 ") + (binary ? "1" : "0") + " 8\n";
  if (binary) out += bytes_of_value<int32_t>(1) + "\n";
  out += "$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"wall\"\n$EndPhysicalNames\n";
  out += "$Nodes\n" + std::to_string(m.nodes.rows()) + "\n";
  char buf[160];
  for (Eigen::Index n = 0; n < m.nodes.rows(); ++n) {
    const int32_t tag = int32_t(10 * (n + 1));
    if (binary) {
      out += bytes_of_value(tag) + bytes_of_value(m.nodes(n, 0)) + bytes_of_value(m.nodes(n, 1)) +
             bytes_of_value(m.nodes(n, 2));
    } else {
      std::snprintf(buf, sizeof buf, "%d %.17g %.17g %.17g\n", tag, m.nodes(n, 0), m.nodes(n, 1),
                    m.nodes(n, 2));
      out += buf;
    }
  }
  out += (binary ? "\n" : "") + std::string("$EndNodes\n");
  out += "$Elements\n" + std::to_string(m.tets.rows() + 1) + "\n";
  auto tag_of = [](int32_t node) { return 10 * (node + 1); };
  if (binary) {
    out += bytes_of_value<int32_t>(2) + bytes_of_value<int32_t>(1) + bytes_of_value<int32_t>(2);
    out += bytes_of_value<int32_t>(1) + bytes_of_value<int32_t>(0) + bytes_of_value<int32_t>(0);
    for (int k = 0; k < 3; ++k) out += bytes_of_value<int32_t>(tag_of(m.tets(0, k)));
    out += bytes_of_value<int32_t>(4) + bytes_of_value<int32_t>(int32_t(m.tets.rows())) +
           bytes_of_value<int32_t>(2);
    for (Eigen::Index t = 0; t < m.tets.rows(); ++t) {
      out += bytes_of_value<int32_t>(int32_t(t + 2)) + bytes_of_value<int32_t>(1) +
             bytes_of_value<int32_t>(1);
      for (int k = 0; k < 4; ++k) out += bytes_of_value<int32_t>(tag_of(m.tets(t, k)));
    }
    out += "\n";
  } else {
    std::snprintf(buf, sizeof buf, "1 2 2 0 0 %d %d %d\n", tag_of(m.tets(0, 0)), tag_of(m.tets(0, 1)),
                  tag_of(m.tets(0, 2)));
    out += buf;
    for (Eigen::Index t = 0; t < m.tets.rows(); ++t) {
      std::snprintf(buf, sizeof buf, "%lld 4 2 1 1 %d %d %d %d\n", (long long)(t + 2),
                    tag_of(m.tets(t, 0)), tag_of(m.tets(t, 1)), tag_of(m.tets(t, 2)),
                    tag_of(m.tets(t, 3)));
      out += buf;
    }
  }
  return out + "$EndElements\n";
}

// Gmsh 4.1 binary of a tet mesh: two node blocks (one parametric), a triangle block, a tet block.
std::string make_msh41_binary(const TetMesh& m) {
  auto sz = [](uint64_t v) { return bytes_of_value<uint64_t>(v); };
  auto i32 = [](int32_t v) { return bytes_of_value<int32_t>(v); };
  std::string out = "$MeshFormat\n4.1 1 8\n" + i32(1) + "\n$EndMeshFormat\n";
  out += "$Entities\n" + sz(0) + sz(0) + sz(0) + sz(1) + "\n$EndEntities\n";  // content skipped
  const Eigen::Index n = m.nodes.rows(), half = n / 2;
  out += "$Nodes\n" + sz(2) + sz(uint64_t(n)) + sz(1) + sz(uint64_t(n));
  out += i32(2) + i32(1) + i32(1) + sz(uint64_t(half));  // surface block, parametric (u, v)
  for (Eigen::Index i = 0; i < half; ++i) out += sz(uint64_t(i + 1));
  for (Eigen::Index i = 0; i < half; ++i)
    out += bytes_of_value(m.nodes(i, 0)) + bytes_of_value(m.nodes(i, 1)) +
           bytes_of_value(m.nodes(i, 2)) + bytes_of_value(0.5) + bytes_of_value(0.25);
  out += i32(3) + i32(1) + i32(0) + sz(uint64_t(n - half));
  for (Eigen::Index i = half; i < n; ++i) out += sz(uint64_t(i + 1));
  for (Eigen::Index i = half; i < n; ++i)
    out += bytes_of_value(m.nodes(i, 0)) + bytes_of_value(m.nodes(i, 1)) + bytes_of_value(m.nodes(i, 2));
  out += "\n$EndNodes\n";
  const uint64_t nt = uint64_t(m.tets.rows());
  out += "$Elements\n" + sz(2) + sz(nt + 1) + sz(1) + sz(nt + 1);
  out += i32(2) + i32(1) + i32(2) + sz(1) + sz(1);
  for (int k = 0; k < 3; ++k) out += sz(uint64_t(m.tets(0, k) + 1));
  out += i32(3) + i32(1) + i32(4) + sz(nt);
  for (uint64_t t = 0; t < nt; ++t) {
    out += sz(t + 2);
    for (int k = 0; k < 4; ++k) out += sz(uint64_t(m.tets(Eigen::Index(t), k) + 1));
  }
  return out + "\n$EndElements\n";
}

void expect_same_mesh(const TetMesh& a, const TetMesh& b) {
  ASSERT_EQ(a.nodes.rows(), b.nodes.rows());
  ASSERT_EQ(a.tets.rows(), b.tets.rows());
  EXPECT_TRUE(a.nodes == b.nodes);
  EXPECT_TRUE(a.tets == b.tets);
}

// A Mesh_3 tube mesh: realistic size and coordinates with full double precision.
const TetMesh& tube_mesh() {
  static const TetMesh mesh = [] {
    TetrahedralizeOptions o;
    o.tet_size_mm = 1.5;
    return tetrahedralize(test::capped_tube(3.0, 12.0, 32, 17), o);
  }();
  return mesh;
}

TEST(ReadTetMesh, VtuRoundTripInEveryEncoding) {
  TempDir dir;
  const TetMesh& mesh = tube_mesh();
  std::vector<VtuStyle> styles;
  for (const char* format : {"ascii", "binary", "appended-raw", "appended-base64"})
    for (bool header64 : {false, true})
      for (bool zlib : {false, true}) {
        if (std::string(format) == "ascii" && (header64 || zlib)) continue;
        styles.push_back(VtuStyle{format, header64, zlib, false});
      }
  styles.push_back(VtuStyle{"binary", false, false, true});
  styles.push_back(VtuStyle{"appended-raw", true, true, true});
  for (const VtuStyle& s : styles) {
    SCOPED_TRACE(s.format + (s.header64 ? " UInt64" : " UInt32") + (s.zlib ? " zlib" : "") +
                 (s.big_endian ? " big-endian" : ""));
    const std::string path = dir.file("mesh.vtu");
    write_text(path, make_vtu(mesh.nodes, tet_cells(mesh), s));
    ReadTetMeshReport report;
    const TetMesh back = read_tet_mesh(path, &report);
    expect_same_mesh(back, mesh);
    EXPECT_EQ(report.ignored_cells, 0);
    EXPECT_EQ(report.dropped_nodes, 0);
    EXPECT_FALSE(report.flipped_orientation);
    EXPECT_TRUE(report.warnings.empty());
  }
}

TEST(ReadTetMesh, MshRoundTripInEveryVersion) {
  TempDir dir;
  const TetMesh& mesh = tube_mesh();
  // 4.1 ASCII through our own writer.
  const std::string p41 = dir.file("a41.msh");
  write_tet_mesh_msh(p41, mesh);
  ReadTetMeshReport report;
  expect_same_mesh(read_tet_mesh(p41, &report), mesh);
  EXPECT_EQ(report.format, "msh 4.1 ascii");
  EXPECT_EQ(report.ignored_cells, 0);
  // 2.2 ASCII and binary, sparse node tags, a triangle element and $PhysicalNames.
  for (bool binary : {false, true}) {
    SCOPED_TRACE(binary ? "2.2 binary" : "2.2 ascii");
    const std::string p = dir.file("a22.msh");
    write_text(p, make_msh22(mesh, binary));
    expect_same_mesh(read_tet_mesh(p, &report), mesh);
    EXPECT_EQ(report.format, binary ? "msh 2.2 binary" : "msh 2.2 ascii");
    EXPECT_EQ(report.ignored_cells, 1);
    ASSERT_EQ(report.warnings.size(), 1u);
    EXPECT_EQ(report.warnings[0], p + ": skipped 1 elements that are not linear tets (1 of type 2)");
  }
  // 4.1 binary with a parametric node block.
  const std::string pb = dir.file("b41.msh");
  write_text(pb, make_msh41_binary(mesh));
  expect_same_mesh(read_tet_mesh(pb, &report), mesh);
  EXPECT_EQ(report.format, "msh 4.1 binary");
  EXPECT_EQ(report.ignored_cells, 1);
}

TEST(ReadTetMesh, ReadsWhatTheVtkExporterWrites) {
  if (fs::file_size(std::string(VESSEL_SOURCE_DIR) + "/common/vtk_export.cpp") == 0)
    GTEST_SKIP() << "common/vtk_export.cpp is not written yet";
  TempDir dir;
  const TetMesh& mesh = tube_mesh();
  const std::string path = dir.file("export.vtu");
  write_vtu(path, mesh.nodes, mesh.tets);
  const TetMesh back = read_tet_mesh(path);
  ASSERT_EQ(back.tets.rows(), mesh.tets.rows());
  EXPECT_TRUE(back.tets == mesh.tets);
  EXPECT_TRUE(back.nodes == mesh.nodes);  // 17 significant digits: exact
}

TEST(ReadTetMesh, SkipsOtherCellsAndDropsUnusedNodes) {
  TempDir dir;
  TetMesh cube = cube_mesh();
  MatrixX3d nodes(9, 3);
  nodes << cube.nodes, Vector3d(5, 5, 5).transpose();  // node 8: used by no tet
  auto cells = tet_cells(cube);
  cells.insert(cells.begin() + 2, {5, {0, 1, 2}});  // a triangle
  cells.push_back({1, {8}});                         // a vertex cell
  const std::string path = dir.file("cube.vtu");
  write_text(path, make_vtu(nodes, cells, VtuStyle{}));
  ReadTetMeshReport report;
  const TetMesh back = read_tet_mesh(path, &report);
  expect_same_mesh(back, cube);
  EXPECT_EQ(report.file_nodes, 9);
  EXPECT_EQ(report.ignored_cells, 2);
  EXPECT_EQ(report.dropped_nodes, 1);
  ASSERT_EQ(report.warnings.size(), 2u);
  EXPECT_EQ(report.warnings[0], path + ": skipped 2 cells that are not linear tets (1 of type 1, 1 of type 5)");
  EXPECT_EQ(report.warnings[1], path + ": removed 1 nodes that no tet uses");
}

TEST(ReadTetMesh, FlipsAConsistentlyNegativeMesh) {
  TempDir dir;
  TetMesh cube = cube_mesh();
  TetMesh negative = cube;
  negative.tets.col(0).swap(negative.tets.col(1));
  const std::string path = dir.file("negative.msh");
  write_tet_mesh_msh(path, negative);
  ReadTetMeshReport report;
  const TetMesh back = read_tet_mesh(path, &report);
  EXPECT_TRUE(report.flipped_orientation);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_EQ(report.warnings[0], path + ": every tet had negative orientation; all were flipped");
  const TetQuality q = tet_quality(back);
  EXPECT_EQ(q.inverted_tets, 0);
  EXPECT_NEAR(q.tet_volume_mm3, 1.0, 1e-12);
}

// Each refusal names the file and the element.
TEST(ReadTetMesh, RefusesBadFilesWithClearMessages) {
  TempDir dir;
  const TetMesh cube = cube_mesh();
  auto vtu = [&](const std::string& name, const MatrixX3d& nodes,
                 const std::vector<std::pair<int, std::vector<int64_t>>>& cells) {
    const std::string path = dir.file(name);
    write_text(path, make_vtu(nodes, cells, VtuStyle{}));
    return path;
  };
  auto msh = [&](const std::string& name, const TetMesh& m) {
    const std::string path = dir.file(name);
    write_tet_mesh_msh(path, m);
    return path;
  };

  {  // NaN coordinate
    MatrixX3d nodes = cube.nodes;
    nodes(3, 2) = std::nan("");
    const std::string p = vtu("nan.vtu", nodes, tet_cells(cube));
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }), p + ": point 3: has a NaN or infinite coordinate");
  }
  {  // index out of range
    auto cells = tet_cells(cube);
    cells[2].second[1] = 99;
    const std::string p = vtu("range.vtu", cube.nodes, cells);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }), p + ": cell 2: names point 99 but the file has 8 points");
  }
  {  // mixed orientation: one tet inverted
    TetMesh m = cube;
    m.tets.row(1) = Eigen::RowVector4i(m.tets(1, 1), m.tets(1, 0), m.tets(1, 2), m.tets(1, 3));
    const std::string p = msh("inverted.msh", m);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": element 2: is inverted: 1 of 5 tets have negative volume while element 1 "
                  "and the rest are positive");
  }
  {  // degenerate tet: four coplanar nodes
    MatrixX3d nodes(9, 3);
    nodes << cube.nodes, Vector3d(0.5, 0.5, 0).transpose();
    auto cells = tet_cells(cube);
    cells.push_back({10, {0, 1, 2, 8}});
    const std::string p = vtu("flat.vtu", nodes, cells);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": cell 5: is degenerate (zero volume: 6V/L^3 = 0); remove or fix it");
  }
  {  // a repeated node in one tet is degenerate too
    auto cells = tet_cells(cube);
    cells[4].second = {1, 2, 4, 4};
    const std::string p = vtu("repeat.vtu", cube.nodes, cells);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": cell 4: is degenerate (zero volume: 6V/L^3 = 0); remove or fix it");
  }
  {  // duplicate nodes: corner 7 appears twice, tet 3 uses the copy
    MatrixX3d nodes(9, 3);
    nodes << cube.nodes, cube.nodes.row(7);
    auto cells = tet_cells(cube);
    for (auto& id : cells[3].second)
      if (id == 7) id = 8;
    const std::string p = vtu("dup.vtu", nodes, cells);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": point 7 and point 8: are at the same position; merge duplicate nodes");
  }
  {  // two tets touching at one node: non-manifold boundary
    TetMesh m;
    m.nodes.resize(7, 3);
    m.nodes << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, -1, 0, 0, 0, -1, 0, 0, 0, -1;
    m.tets.resize(2, 4);
    m.tets << 0, 1, 2, 3, 0, 4, 5, 6;
    if (tet_quality(m).inverted_tets) m.tets.row(1) = Eigen::RowVector4i(0, 5, 4, 6);
    const std::string p = msh("touch.msh", m);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": boundary node 0: joins 6 boundary triangles that form more than one fan: "
                  "parts of the volume touch at this node (non-manifold boundary) (tets and "
                  "nodes counted from 0 in file order)");
  }
  {  // two tets sharing only an edge
    TetMesh m;
    m.nodes.resize(6, 3);
    m.nodes << 0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 1, 0, -1, 0, 0, 0, -1, 0;
    m.tets.resize(2, 4);
    m.tets << 0, 1, 2, 3, 0, 1, 4, 5;
    const TetQuality q = tet_quality(m);
    ASSERT_EQ(q.degenerate_tets, 0);
    for (int t = 0; t < 2; ++t) {
      TetMesh one;
      one.nodes = m.nodes;
      one.tets = m.tets.row(t);
      if (tet_quality(one).inverted_tets) std::swap(m.tets(t, 2), m.tets(t, 3));
    }
    const std::string p = msh("edge.msh", m);
    const std::string e = error_of([&] { read_tet_mesh(p); });
    EXPECT_NE(e.find(p + ": boundary edge ("), std::string::npos) << e;
    EXPECT_NE(e.find("is used by more than two boundary triangles: the boundary is not manifold"),
              std::string::npos) << e;
  }
  {  // two tets on the same side of their shared face: the mesh folds
    TetMesh m;
    m.nodes.resize(5, 3);
    m.nodes << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0.2, 0.2, 0.5;
    m.tets.resize(2, 4);
    m.tets << 0, 1, 2, 3, 0, 1, 2, 4;  // both positive, both above the face (0, 1, 2)
    const std::string p = msh("fold.msh", m);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": tets 0 and 1: overlap: they share face (0, 1, 2) and lie on the same side "
                  "of it (the mesh folds over itself) (tets and nodes counted from 0 in file order)");
  }
  {  // three tets on one face
    TetMesh m;
    m.nodes.resize(6, 3);
    m.nodes << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, -1, 0.3, 0.3, 2;
    m.tets.resize(3, 4);
    m.tets << 0, 1, 2, 3, 0, 2, 1, 4, 0, 1, 2, 5;
    const std::string p = msh("three.msh", m);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": face (0, 1, 2): is shared by 3 tets (0, 1, 2); a face can join at most two "
                  "(tets and nodes counted from 0 in file order)");
  }
  {  // a tet with three points
    auto cells = tet_cells(cube);
    cells[1].second.pop_back();
    const std::string p = vtu("short.vtu", cube.nodes, cells);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": cell 1: is a tetra (type 10) with 3 points instead of 4");
  }
  {  // no tets at all
    const std::string p = vtu("tris.vtu", cube.nodes, {{5, {0, 1, 2}}, {5, {1, 2, 3}}});
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": has no linear tets (VTK cell type 10); found 2 of type 5");
  }
  {  // a PolyData file named .vtu
    const std::string p = dir.file("poly.vtu");
    write_text(p, "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\"><PolyData/></VTKFile>\n");
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": VTKFile: is of type 'PolyData'; a tet mesh must be an UnstructuredGrid (.vtu)");
  }
  {  // truncated binary data
    const std::string full = make_vtu(cube.nodes, tet_cells(cube), VtuStyle{"appended-raw", false, false, false});
    const std::string p = dir.file("cut.vtu");
    write_text(p, full.substr(0, full.find("\n_") + 100));
    const std::string e = error_of([&] { read_tet_mesh(p); });
    EXPECT_NE(e.find(p + ": DataArray '"), std::string::npos) << e;
    EXPECT_NE(e.find("binary data is truncated"), std::string::npos) << e;
  }
  {  // truncated Gmsh file, in $Nodes
    const std::string p = msh("cut.msh", cube);
    const std::string text = read_text(p);
    write_text(p, text.substr(0, text.find("$EndNodes") - 30));
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }), p + ": section $Nodes: the file is truncated");
  }
  {  // Gmsh element naming a missing node tag
    const std::string p = msh("tag.msh", cube);
    std::string text = read_text(p);
    const size_t line = text.find("\n3 ", text.find("$Elements\n1 5 1 5\n3 1 4 5\n") + 26) + 1;
    text.replace(line, text.find('\n', line) - line, "3 9 1 2 3");  // element 3 names tag 9
    write_text(p, text);
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": element 3: names node tag 9, which is not in $Nodes");
  }
  {  // Gmsh 4.0, unsupported
    const std::string p = dir.file("old.msh");
    write_text(p, "$MeshFormat\n4 0 8\n$EndMeshFormat\n");
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }),
              p + ": $MeshFormat: Gmsh format version 4 is not supported (use 2.2 or 4.1)");
  }
  {  // empty file, missing file, unsupported extension
    const std::string p = dir.file("empty.msh");
    write_text(p, "");
    EXPECT_EQ(error_of([&] { read_tet_mesh(p); }), p + ": the file is empty");
    EXPECT_EQ(error_of([&] { read_tet_mesh(dir.file("missing.vtu")); }),
              dir.file("missing.vtu") + ": cannot open the file");
    EXPECT_EQ(error_of([&] { read_tet_mesh(dir.file("mesh.stl")); }),
              dir.file("mesh.stl") + ": unsupported tet-mesh format (expected .vtu or .msh)");
  }
}

TEST(ReadTetMesh, GarbageNeverCrashes) {
  // Every prefix of valid files and some byte flips: each either reads or throws InputError.
  TempDir dir;
  const TetMesh cube = cube_mesh();
  std::vector<std::pair<std::string, std::string>> files = {
      {"g.vtu", make_vtu(cube.nodes, tet_cells(cube), VtuStyle{"binary", false, true, false})},
      {"r.vtu", make_vtu(cube.nodes, tet_cells(cube), VtuStyle{"appended-raw", true, false, false})},
      {"a.msh", make_msh22(cube, false)},
      {"b.msh", make_msh22(cube, true)},
      {"c.msh", make_msh41_binary(cube)}};
  for (const auto& [name, full] : files) {
    const std::string p = dir.file(name);
    for (size_t cut = 0; cut < full.size(); cut += 13) {
      write_text(p, full.substr(0, cut));
      try {
        read_tet_mesh(p);
      } catch (const InputError&) {
      }
    }
    for (size_t at = 0; at < full.size(); at += 31) {
      std::string bad = full;
      bad[at] = char(bad[at] ^ 0x5a);
      write_text(p, bad);
      try {
        read_tet_mesh(p);
      } catch (const InputError&) {
      }
    }
  }
  SUCCEED();
}

TEST(ExtractBoundarySurface, CubeBoundaryIsTwelveOutwardTriangles) {
  const TetMesh cube = cube_mesh();
  const BoundarySurface b = extract_boundary_surface(cube, "cube");
  EXPECT_EQ(b.surface.triangles.rows(), 12);
  EXPECT_EQ(b.surface.vertices.rows(), 8);
  EXPECT_NEAR(enclosed_volume(b.surface), 1.0, 1e-12);  // outward: positive volume
  for (Eigen::Index f = 0; f < 12; ++f) {
    const Vector3d a = b.surface.vertices.row(b.surface.triangles(f, 0));
    const Vector3d c = b.surface.vertices.row(b.surface.triangles(f, 1));
    const Vector3d d = b.surface.vertices.row(b.surface.triangles(f, 2));
    const Vector3d n = (c - a).cross(d - a);
    const Vector3d centroid = (a + c + d) / 3.0;
    EXPECT_GT(n.dot(centroid - Vector3d(0.5, 0.5, 0.5)), 0.0) << f;  // points away from the centre
  }
  const SimulationMesh sim = make_simulation_mesh(cube, "cube");
  for (Eigen::Index v = 0; v < sim.surface.vertices.rows(); ++v)
    EXPECT_EQ(sim.surface.vertices.row(v), sim.tet_mesh.nodes.row(sim.tet_mesh.surface_node(v)));
  EXPECT_EQ(sim.tet_mesh.nodes.rows(), 8);
}

TEST(ExtractBoundarySurface, RefusesNegativeTets) {
  TetMesh cube = cube_mesh();
  std::swap(cube.tets(3, 0), cube.tets(3, 1));
  EXPECT_EQ(error_of([&] { extract_boundary_surface(cube, "m.vtu"); }),
            "m.vtu: tet 3: is negatively oriented (the tets must have positive volume)");
}

}  // namespace
}  // namespace vessel::prep
