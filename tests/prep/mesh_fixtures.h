// Small meshes built in code and writers of the file formats the importer reads, for the mesh
// stage's tests. Units: mm.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep::testing {

// A fresh empty folder under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string("vessel-prepmesh-") + (info ? info->test_suite_name() : "x") + "-" +
                       (info ? info->name() : "y");
    for (char& c : name)
      if (c == '/') c = '_';
    path_ = std::filesystem::temp_directory_path() / name;
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// Axis-aligned box [lo, hi], 8 vertices, 12 triangles, outward.
inline SurfaceMesh box(const Vector3d& lo = Vector3d::Zero(), const Vector3d& hi = Vector3d::Ones()) {
  SurfaceMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.vertices.row(i) << ((i & 1) ? hi.x() : lo.x()), ((i & 2) ? hi.y() : lo.y()), ((i & 4) ? hi.z() : lo.z());
  m.triangles.resize(12, 3);
  m.triangles << 0, 2, 1, 1, 2, 3,   // z = lo
      4, 5, 6, 5, 7, 6,              // z = hi
      0, 1, 4, 1, 5, 4,              // y = lo
      2, 6, 3, 3, 6, 7,              // y = hi
      0, 4, 2, 2, 4, 6,              // x = lo
      1, 3, 5, 3, 7, 5;              // x = hi
  return m;
}

// Open tube along z: `rings` rings of `around` points, radius r, length len; outward. Its two
// open ends are boundary loops. If capped, a centre vertex closes each end with a fan.
inline SurfaceMesh tube(int around = 16, int rings = 6, double r = 2.0, double len = 10.0, bool capped = false) {
  SurfaceMesh m;
  const int nv = around * rings + (capped ? 2 : 0);
  m.vertices.resize(nv, 3);
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < around; ++i) {
      const double a = 2 * M_PI * i / around;
      m.vertices.row(j * around + i) << r * std::cos(a), r * std::sin(a), len * j / (rings - 1);
    }
  std::vector<std::array<int32_t, 3>> t;
  for (int j = 0; j + 1 < rings; ++j)
    for (int i = 0; i < around; ++i) {
      const int a = j * around + i, b = j * around + (i + 1) % around;
      const int c = a + around, d = b + around;
      t.push_back({a, b, d});
      t.push_back({a, d, c});
    }
  if (capped) {
    const int bottom = around * rings, top = bottom + 1;
    m.vertices.row(bottom) << 0, 0, 0;
    m.vertices.row(top) << 0, 0, len;
    for (int i = 0; i < around; ++i) {
      t.push_back({bottom, (i + 1) % around, i});
      const int a = (rings - 1) * around + i, b = (rings - 1) * around + (i + 1) % around;
      t.push_back({top, a, b});
    }
  }
  m.triangles.resize(static_cast<Eigen::Index>(t.size()), 3);
  for (size_t f = 0; f < t.size(); ++f) m.triangles.row(static_cast<Eigen::Index>(f)) << t[f][0], t[f][1], t[f][2];
  return m;
}

// Appends b to a (indices shifted).
inline SurfaceMesh merge(const SurfaceMesh& a, const SurfaceMesh& b) {
  SurfaceMesh m;
  m.vertices.resize(a.vertices.rows() + b.vertices.rows(), 3);
  m.vertices << a.vertices, b.vertices;
  m.triangles.resize(a.triangles.rows() + b.triangles.rows(), 3);
  m.triangles << a.triangles, (b.triangles.array() + static_cast<int32_t>(a.vertices.rows())).matrix();
  return m;
}

inline SurfaceMesh translated(SurfaceMesh m, const Vector3d& d) {
  m.vertices.rowwise() += d.transpose();
  return m;
}

// ---- writers ------------------------------------------------------------------------------

inline void write_ascii_stl(const std::string& path, const SurfaceMesh& m) {
  std::ostringstream s;
  s.precision(9);
  s << "solid test\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    s << " facet normal 0 0 1\n  outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const auto p = m.vertices.row(m.triangles(f, k));
      s << "   vertex " << p(0) << " " << p(1) << " " << p(2) << "\n";
    }
    s << "  endloop\n endfacet\n";
  }
  s << "endsolid test\n";
  write_text(path, s.str());
}

inline void write_binary_stl(const std::string& path, const SurfaceMesh& m, const char* header = "binary test") {
  std::string bytes(80, '\0');
  std::memcpy(bytes.data(), header, std::min<size_t>(std::strlen(header), 80));
  const uint32_t n = static_cast<uint32_t>(m.triangles.rows());
  bytes.append(reinterpret_cast<const char*>(&n), 4);
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    float values[12] = {0, 0, 1};
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c) values[3 + 3 * k + c] = static_cast<float>(m.vertices(m.triangles(f, k), c));
    bytes.append(reinterpret_cast<const char*>(values), sizeof values);
    bytes.append(2, '\0');
  }
  write_text(path, bytes);
}

inline void write_obj(const std::string& path, const SurfaceMesh& m) {
  std::ostringstream s;
  s.precision(17);
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s << "v " << m.vertices(v, 0) << " " << m.vertices(v, 1) << " " << m.vertices(v, 2) << "\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    s << "f " << m.triangles(f, 0) + 1 << " " << m.triangles(f, 1) + 1 << " " << m.triangles(f, 2) + 1 << "\n";
  write_text(path, s.str());
}

inline void write_off(const std::string& path, const SurfaceMesh& m) {
  std::ostringstream s;
  s.precision(17);
  s << "OFF\n" << m.vertices.rows() << " " << m.triangles.rows() << " 0\n";
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    s << m.vertices(v, 0) << " " << m.vertices(v, 1) << " " << m.vertices(v, 2) << "\n";
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    s << "3 " << m.triangles(f, 0) << " " << m.triangles(f, 1) << " " << m.triangles(f, 2) << "\n";
  write_text(path, s.str());
}

inline void write_ply(const std::string& path, const SurfaceMesh& m, bool binary) {
  std::ostringstream s;
  s << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
    << "element vertex " << m.vertices.rows() << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "element face " << m.triangles.rows() << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::string bytes = s.str();
  if (binary) {
    for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
      for (int c = 0; c < 3; ++c) {
        const float x = static_cast<float>(m.vertices(v, c));
        bytes.append(reinterpret_cast<const char*>(&x), 4);
      }
    for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
      bytes.push_back(3);
      for (int k = 0; k < 3; ++k) {
        const int32_t i = m.triangles(f, k);
        bytes.append(reinterpret_cast<const char*>(&i), 4);
      }
    }
  } else {
    std::ostringstream t;
    t.precision(9);
    for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
      t << m.vertices(v, 0) << " " << m.vertices(v, 1) << " " << m.vertices(v, 2) << "\n";
    for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
      t << "3 " << m.triangles(f, 0) << " " << m.triangles(f, 1) << " " << m.triangles(f, 2) << "\n";
    bytes += t.str();
  }
  write_text(path, bytes);
}

inline std::string base64(const std::string& in) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t n = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8) | uint8_t(in[i + 2]);
    for (int k = 3; k >= 0; --k) out.push_back(table[(n >> (6 * k)) & 63]);
  }
  if (i + 1 == in.size()) {
    const uint32_t n = uint8_t(in[i]) << 16;
    out += {table[(n >> 18) & 63], table[(n >> 12) & 63], '=', '='};
  } else if (i + 2 == in.size()) {
    const uint32_t n = (uint8_t(in[i]) << 16) | (uint8_t(in[i + 1]) << 8);
    out += {table[(n >> 18) & 63], table[(n >> 12) & 63], table[(n >> 6) & 63], '='};
  }
  return out;
}

// glTF 2.0 with one embedded base64 buffer (positions then uint32 indices) and one node
// whose transform is a translation by `offset` (to check that node transforms are applied).
inline void write_gltf(const std::string& path, const SurfaceMesh& m, const Vector3d& offset = Vector3d::Zero()) {
  std::string buffer;
  Eigen::Vector3f lo = m.vertices.colwise().minCoeff().cast<float>().transpose();
  Eigen::Vector3f hi = m.vertices.colwise().maxCoeff().cast<float>().transpose();
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    for (int c = 0; c < 3; ++c) {
      const float x = static_cast<float>(m.vertices(v, c));
      buffer.append(reinterpret_cast<const char*>(&x), 4);
    }
  const size_t position_bytes = buffer.size();
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const uint32_t i = static_cast<uint32_t>(m.triangles(f, k));
      buffer.append(reinterpret_cast<const char*>(&i), 4);
    }
  const size_t index_bytes = buffer.size() - position_bytes;
  std::ostringstream s;
  s.precision(9);
  s << R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],)"
    << R"("nodes":[{"mesh":0,"translation":[)" << offset.x() << "," << offset.y() << "," << offset.z() << "]}],"
    << R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4}]}],)"
    << R"("buffers":[{"byteLength":)" << buffer.size()
    << R"(,"uri":"data:application/octet-stream;base64,)" << base64(buffer) << R"("}],)"
    << R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":)" << position_bytes << R"(,"target":34962},)"
    << R"({"buffer":0,"byteOffset":)" << position_bytes << R"(,"byteLength":)" << index_bytes << R"(,"target":34963}],)"
    << R"("accessors":[{"bufferView":0,"componentType":5126,"count":)" << m.vertices.rows()
    << R"(,"type":"VEC3","min":[)" << lo.x() << "," << lo.y() << "," << lo.z() << R"(],"max":[)" << hi.x() << ","
    << hi.y() << "," << hi.z() << "]},"
    << R"({"bufferView":1,"componentType":5125,"count":)" << m.triangles.rows() * 3 << R"(,"type":"SCALAR"}]})";
  write_text(path, s.str());
}

inline std::string shared_data(const std::string& relative) {
  return std::string(VESSEL_SHARED_DATA_DIR) + "/" + relative;
}

}  // namespace vessel::prep::testing

namespace vessel::prep::testing {

// A tube along z whose cross-section is the closed polygon `section` (points in the xy plane,
// counter-clockwise), `rings` copies from z = 0 to z = len; outward; both ends open.
inline SurfaceMesh prism_tube(const std::vector<Eigen::Vector2d>& section, int rings, double len) {
  const int n = static_cast<int>(section.size());
  SurfaceMesh m;
  m.vertices.resize(n * rings, 3);
  for (int j = 0; j < rings; ++j)
    for (int i = 0; i < n; ++i) m.vertices.row(j * n + i) << section[i].x(), section[i].y(), len * j / (rings - 1);
  m.triangles.resize(2 * n * (rings - 1), 3);
  int row = 0;
  for (int j = 0; j + 1 < rings; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * n + i, b = j * n + (i + 1) % n;
      m.triangles.row(row++) << a, b, b + n;
      m.triangles.row(row++) << a, b + n, a + n;
    }
  return m;
}

// A closed cone: apex, a ring of `around` points of radius r at distance h below the apex
// along -z (or +z if `up`), and the base's centre.
inline SurfaceMesh cone(const Vector3d& apex, double r, double h, bool up, int around = 12) {
  SurfaceMesh m;
  m.vertices.resize(around + 2, 3);
  const double s = up ? 1.0 : -1.0;
  m.vertices.row(0) = apex.transpose();
  for (int i = 0; i < around; ++i) {
    const double a = 2 * M_PI * i / around;
    m.vertices.row(1 + i) << apex.x() + r * std::cos(a), apex.y() + r * std::sin(a), apex.z() + s * h;
  }
  m.vertices.row(around + 1) << apex.x(), apex.y(), apex.z() + s * h;
  m.triangles.resize(2 * around, 3);
  for (int i = 0; i < around; ++i) {
    const int a = 1 + i, b = 1 + (i + 1) % around, c = around + 1;
    if (up) {  // apex at the bottom: side normals point outward and down-ish, base up
      m.triangles.row(2 * i) << 0, b, a;
      m.triangles.row(2 * i + 1) << c, a, b;
    } else {
      m.triangles.row(2 * i) << 0, a, b;
      m.triangles.row(2 * i + 1) << c, b, a;
    }
  }
  return m;
}

}  // namespace vessel::prep::testing
