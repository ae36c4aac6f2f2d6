#include "common/mesh_write.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <cstdio>
#include <cstring>

#include <Eigen/Geometry>

#include "common/atomic_file.h"
#include "common/error.h"

namespace vessel {
namespace {

// printf-style append; %.17g round-trips every double.
void append(std::string& out, const char* format, double a, double b, double c) {
  char buffer[128];
  const int n = std::snprintf(buffer, sizeof(buffer), format, a, b, c);
  out.append(buffer, size_t(n));
}

void append_index_triple(std::string& out, const char* prefix, int64_t a, int64_t b, int64_t c) {
  out += prefix;
  out += std::to_string(a);
  out += ' ';
  out += std::to_string(b);
  out += ' ';
  out += std::to_string(c);
  out += '\n';
}

Vector3d facet_normal(const SurfaceMesh& mesh, Eigen::Index t) {
  const Vector3d a = mesh.vertices.row(mesh.triangles(t, 0)).transpose();
  const Vector3d b = mesh.vertices.row(mesh.triangles(t, 1)).transpose();
  const Vector3d c = mesh.vertices.row(mesh.triangles(t, 2)).transpose();
  const Vector3d n = (b - a).cross(c - a);
  const double length = n.norm();
  return length > 0.0 ? Vector3d(n / length) : Vector3d::Zero();
}

void put_u32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out += char((v >> (8 * i)) & 0xFFu);
}

void put_f32(std::string& out, double value) {
  const float f = float(value);
  uint32_t bits = 0;
  std::memcpy(&bits, &f, 4);
  put_u32(out, bits);
}

// Triangles must name existing vertices: a writer must not crash or write garbage.
void check_indices(const SurfaceMesh& mesh) {
  const Eigen::Index n = mesh.vertices.rows();
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const int32_t v = mesh.triangles(t, k);
      if (v < 0 || v >= n) {
        throw InputError("", "triangle " + std::to_string(t),
                         "names vertex " + std::to_string(v) + " but the mesh has " + std::to_string(n));
      }
    }
  }
}

}  // namespace

std::string format_stl_binary(const SurfaceMesh& mesh) {
  check_indices(mesh);
  std::string out;
  out.reserve(84 + 50 * size_t(mesh.triangles.rows()));
  // The header must not start with "solid", or readers may take the file for ASCII STL.
  std::string header = "binary STL from vessel-sim, units mm";
  header.resize(80, ' ');
  out += header;
  put_u32(out, uint32_t(mesh.triangles.rows()));
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const Vector3d n = facet_normal(mesh, t);
    for (int a = 0; a < 3; ++a) put_f32(out, n[a]);
    for (int k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) put_f32(out, mesh.vertices(mesh.triangles(t, k), a));
    }
    out += '\0';
    out += '\0';  // attribute byte count
  }
  return out;
}

std::string format_stl_ascii(const SurfaceMesh& mesh, const std::string& solid_name) {
  check_indices(mesh);
  std::string out = "solid " + solid_name + "\n";
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    const Vector3d n = facet_normal(mesh, t);
    append(out, "  facet normal %.17g %.17g %.17g\n    outer loop\n", n.x(), n.y(), n.z());
    for (int k = 0; k < 3; ++k) {
      const auto v = mesh.vertices.row(mesh.triangles(t, k));
      append(out, "      vertex %.17g %.17g %.17g\n", v(0), v(1), v(2));
    }
    out += "    endloop\n  endfacet\n";
  }
  out += "endsolid " + solid_name + "\n";
  return out;
}

std::string format_obj(const SurfaceMesh& mesh) {
  check_indices(mesh);
  std::string out = "# vessel-sim surface, units mm\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    append(out, "v %.17g %.17g %.17g\n", mesh.vertices(v, 0), mesh.vertices(v, 1), mesh.vertices(v, 2));
  }
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {  // OBJ counts from 1
    append_index_triple(out, "f ", int64_t(mesh.triangles(t, 0)) + 1, int64_t(mesh.triangles(t, 1)) + 1,
                        int64_t(mesh.triangles(t, 2)) + 1);
  }
  return out;
}

std::string format_ply_ascii(const SurfaceMesh& mesh) {
  check_indices(mesh);
  std::string out = "ply\nformat ascii 1.0\ncomment vessel-sim surface, units mm\n";
  out += "element vertex " + std::to_string(mesh.vertices.rows()) + "\n";
  out += "property double x\nproperty double y\nproperty double z\n";
  out += "element face " + std::to_string(mesh.triangles.rows()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    append(out, "%.17g %.17g %.17g\n", mesh.vertices(v, 0), mesh.vertices(v, 1), mesh.vertices(v, 2));
  }
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    append_index_triple(out, "3 ", mesh.triangles(t, 0), mesh.triangles(t, 1), mesh.triangles(t, 2));
  }
  return out;
}

std::string format_off(const SurfaceMesh& mesh) {
  check_indices(mesh);
  std::string out = "OFF\n# vessel-sim surface, units mm\n";
  out += std::to_string(mesh.vertices.rows()) + " " + std::to_string(mesh.triangles.rows()) + " 0\n";
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v) {
    append(out, "%.17g %.17g %.17g\n", mesh.vertices(v, 0), mesh.vertices(v, 1), mesh.vertices(v, 2));
  }
  for (Eigen::Index t = 0; t < mesh.triangles.rows(); ++t) {
    append_index_triple(out, "3 ", mesh.triangles(t, 0), mesh.triangles(t, 1), mesh.triangles(t, 2));
  }
  return out;
}

namespace {

// Formats with `format`, naming `path` in an index error.
template <typename Format>
void write_with(const std::string& path, const SurfaceMesh& mesh, Format format) {
  std::string bytes;
  try {
    bytes = format(mesh);
  } catch (const InputError& e) {
    throw InputError(path, e.where(), e.problem());
  }
  write_file_atomically(path, bytes);
}

}  // namespace

void write_stl_binary(const std::string& path, const SurfaceMesh& mesh) {
  write_with(path, mesh, [](const SurfaceMesh& m) { return format_stl_binary(m); });
}
void write_stl_ascii(const std::string& path, const SurfaceMesh& mesh) {
  write_with(path, mesh, [](const SurfaceMesh& m) { return format_stl_ascii(m); });
}
void write_obj(const std::string& path, const SurfaceMesh& mesh) {
  write_with(path, mesh, [](const SurfaceMesh& m) { return format_obj(m); });
}
void write_ply_ascii(const std::string& path, const SurfaceMesh& mesh) {
  write_with(path, mesh, [](const SurfaceMesh& m) { return format_ply_ascii(m); });
}
void write_off(const std::string& path, const SurfaceMesh& mesh) {
  write_with(path, mesh, [](const SurfaceMesh& m) { return format_off(m); });
}

void write_mesh(const std::string& path, const SurfaceMesh& mesh) {
  const auto dot = path.find_last_of('.');
  const auto slash = path.find_last_of('/');
  std::string ext;
  if (dot != std::string::npos && (slash == std::string::npos || dot > slash)) ext = path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  if (ext == "stl") return write_stl_binary(path, mesh);
  if (ext == "obj") return write_obj(path, mesh);
  if (ext == "ply") return write_ply_ascii(path, mesh);
  if (ext == "off") return write_off(path, mesh);
  throw InputError(path, "", "unknown mesh format '" + (ext.empty() ? std::string("(no extension)") : "." + ext) +
                                 "' (use .stl, .obj, .ply or .off)");
}

}  // namespace vessel
