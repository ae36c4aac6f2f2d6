// Tests of common/mesh_write: each format is re-parsed here, by a small independent reader,
// and must give back the mesh (exactly for the text formats, to float precision for binary STL).
#include "common/mesh_write.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <unistd.h>

#include <Eigen/Geometry>

#include "common/error.h"
#include "datasets/synthetic_vessels.h"

namespace vessel {
namespace {

namespace fs = std::filesystem;

// A small mesh with awkward coordinates (negative, tiny, non-representable in float).
SurfaceMesh tetrahedron() {
  SurfaceMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0.1, -2.5e-7, 3.0,  //
      1.0 / 3.0, 0.0, 0.0,          //
      0.0, 1e5 + 0.125, 0.0,        //
      -7.0, 0.0, 1.0 + 1e-15;
  m.triangles.resize(4, 3);
  m.triangles << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return m;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path temp_dir() {
  const fs::path dir = fs::temp_directory_path() / ("mesh_write_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir;
}

// Triangle soup (corner positions, #F x 9) of a mesh, for comparing STL against indexed meshes.
std::vector<std::array<double, 9>> soup(const SurfaceMesh& m) {
  std::vector<std::array<double, 9>> s;
  for (Eigen::Index t = 0; t < m.triangles.rows(); ++t) {
    std::array<double, 9> c{};
    for (int k = 0; k < 3; ++k) for (int a = 0; a < 3; ++a) c[size_t(3 * k + a)] = m.vertices(m.triangles(t, k), a);
    s.push_back(c);
  }
  return s;
}

std::vector<std::array<double, 9>> parse_stl_binary(const std::string& bytes, Eigen::MatrixXd* normals) {
  EXPECT_GE(bytes.size(), 84u);
  EXPECT_NE(bytes.substr(0, 5), "solid");
  uint32_t count = 0;
  std::memcpy(&count, bytes.data() + 80, 4);
  EXPECT_EQ(bytes.size(), 84u + 50u * count);
  std::vector<std::array<double, 9>> s(count);
  if (normals) normals->resize(count, 3);
  for (uint32_t t = 0; t < count; ++t) {
    float f[12];
    std::memcpy(f, bytes.data() + 84 + 50 * size_t(t), 48);
    for (int a = 0; a < 3; ++a) if (normals) (*normals)(t, a) = f[a];
    for (int i = 0; i < 9; ++i) s[t][size_t(i)] = f[3 + i];
  }
  return s;
}

std::vector<std::array<double, 9>> parse_stl_ascii(const std::string& text) {
  std::istringstream in(text);
  std::string word;
  in >> word;
  EXPECT_EQ(word, "solid");
  std::vector<std::array<double, 9>> s;
  std::array<double, 9> current{};
  int corner = 0;
  while (in >> word) {
    if (word == "vertex") {
      in >> current[size_t(3 * corner)] >> current[size_t(3 * corner + 1)] >> current[size_t(3 * corner + 2)];
      if (++corner == 3) {
        s.push_back(current);
        corner = 0;
      }
    }
  }
  EXPECT_EQ(word, "vessel");  // "endsolid vessel"
  return s;
}

SurfaceMesh parse_indexed(const std::string& text, const std::string& format) {
  std::istringstream in(text);
  SurfaceMesh m;
  std::vector<std::array<double, 3>> v;
  std::vector<std::array<int32_t, 3>> f;
  std::string line;
  if (format == "obj") {
    while (std::getline(in, line)) {
      std::istringstream l(line);
      std::string tag;
      l >> tag;
      if (tag == "v") {
        std::array<double, 3> p{};
        l >> p[0] >> p[1] >> p[2];
        v.push_back(p);
      } else if (tag == "f") {
        std::array<int32_t, 3> t{};
        l >> t[0] >> t[1] >> t[2];
        for (auto& i : t) i -= 1;
        f.push_back(t);
      }
    }
  } else {
    long nv = 0, nf = 0;
    if (format == "off") {
      std::getline(in, line);
      EXPECT_EQ(line, "OFF");
      while (std::getline(in, line) && (line.empty() || line[0] == '#')) {}
      std::istringstream counts(line);
      counts >> nv >> nf;
    } else {  // ply
      std::getline(in, line);
      EXPECT_EQ(line, "ply");
      while (std::getline(in, line) && line != "end_header") {
        std::istringstream l(line);
        std::string a, b;
        long n = 0;
        l >> a >> b >> n;
        if (a == "element" && b == "vertex") nv = n;
        if (a == "element" && b == "face") nf = n;
      }
    }
    for (long i = 0; i < nv; ++i) {
      std::array<double, 3> p{};
      in >> p[0] >> p[1] >> p[2];
      v.push_back(p);
    }
    for (long i = 0; i < nf; ++i) {
      int n = 0;
      std::array<int32_t, 3> t{};
      in >> n >> t[0] >> t[1] >> t[2];
      EXPECT_EQ(n, 3);
      f.push_back(t);
    }
  }
  m.vertices.resize(Eigen::Index(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) for (int a = 0; a < 3; ++a) m.vertices(Eigen::Index(i), a) = v[i][size_t(a)];
  m.triangles.resize(Eigen::Index(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) for (int a = 0; a < 3; ++a) m.triangles(Eigen::Index(i), a) = f[i][size_t(a)];
  return m;
}

void expect_same_mesh(const SurfaceMesh& got, const SurfaceMesh& want) {
  ASSERT_EQ(got.vertices.rows(), want.vertices.rows());
  ASSERT_EQ(got.triangles.rows(), want.triangles.rows());
  EXPECT_TRUE((got.vertices.array() == want.vertices.array()).all()) << "coordinates not exact";
  EXPECT_TRUE((got.triangles.array() == want.triangles.array()).all());
}

TEST(MeshWrite, TextFormatsRoundTripExactly) {
  for (const SurfaceMesh& m : {tetrahedron(), datasets::paper_artificial_vessel().surface}) {
    expect_same_mesh(parse_indexed(format_obj(m), "obj"), m);
    expect_same_mesh(parse_indexed(format_off(m), "off"), m);
    expect_same_mesh(parse_indexed(format_ply_ascii(m), "ply"), m);
    const auto ascii = parse_stl_ascii(format_stl_ascii(m));
    EXPECT_EQ(ascii, soup(m));
  }
}

TEST(MeshWrite, BinaryStlHoldsFloatsAndOutwardNormals) {
  const SurfaceMesh m = datasets::paper_artificial_vessel().surface;
  Eigen::MatrixXd normals;
  const auto got = parse_stl_binary(format_stl_binary(m), &normals);
  const auto want = soup(m);
  ASSERT_EQ(got.size(), want.size());
  for (size_t t = 0; t < got.size(); ++t) {
    for (int i = 0; i < 9; ++i) EXPECT_EQ(got[t][size_t(i)], double(float(want[t][size_t(i)])));
    // The stored normal is the unit normal of the CCW corners.
    const Vector3d a(got[t][0], got[t][1], got[t][2]), b(got[t][3], got[t][4], got[t][5]), c(got[t][6], got[t][7], got[t][8]);
    const Vector3d n = (b - a).cross(c - a).normalized();
    EXPECT_NEAR(n.dot(normals.row(Eigen::Index(t)).transpose()), 1.0, 1e-5);
  }
}

TEST(MeshWrite, WriteMeshChoosesTheFormatByExtensionAndWritesAtomically) {
  const fs::path dir = temp_dir();
  const SurfaceMesh m = tetrahedron();
  write_mesh((dir / "a.stl").string(), m);
  write_mesh((dir / "a.OBJ").string(), m);
  write_mesh((dir / "a.ply").string(), m);
  write_mesh((dir / "a.off").string(), m);
  EXPECT_EQ(read_file(dir / "a.stl"), format_stl_binary(m));
  EXPECT_EQ(read_file(dir / "a.OBJ"), format_obj(m));
  EXPECT_EQ(read_file(dir / "a.ply"), format_ply_ascii(m));
  EXPECT_EQ(read_file(dir / "a.off"), format_off(m));
  write_stl_ascii((dir / "b.stl").string(), m);
  EXPECT_EQ(read_file(dir / "b.stl"), format_stl_ascii(m));

  // Unknown extension: a clear error naming the file, and nothing written.
  try {
    write_mesh((dir / "a.xyz").string(), m);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("a.xyz"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find(".stl"), std::string::npos);
  }
  EXPECT_FALSE(fs::exists(dir / "a.xyz"));

  // A bad index is refused before anything is written, and a previous file survives.
  SurfaceMesh bad = m;
  bad.triangles(2, 1) = 99;
  EXPECT_THROW(write_mesh((dir / "a.off").string(), bad), InputError);
  EXPECT_EQ(read_file(dir / "a.off"), format_off(m));
  // An unwritable folder is an InputError, not a crash.
  EXPECT_THROW(write_obj((dir / "missing" / "x.obj").string(), m), InputError);
  // No temporary files left behind.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    ++files;
    EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
  }
  EXPECT_EQ(files, 5);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vessel
