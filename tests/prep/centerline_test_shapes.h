// Small analytic shapes for the voxelize and extract_centerline tests, built in code (the
// synthetic vessels of datasets/ cover the accuracy table; these cover the corner cases).
// Units: mm.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>

#include "common/types.h"

namespace vessel::test {

// A tube swept along centre(s), s in [0, length] (arc length), radius(s), with rings in the
// normal planes of a parallel-transported frame, closed by flat fan caps when `capped`.
inline SurfaceMesh swept_tube(const std::function<Vector3d(double)>& centre, double length,
                              const std::function<double(double)>& radius, int rings,
                              int ring_points, bool capped) {
  std::vector<Vector3d> verts;
  std::vector<Eigen::Vector3i> tris;
  auto tangent = [&](double s) {
    const double e = 1e-4 * length;
    const double a = std::max(0.0, s - e), b = std::min(length, s + e);
    return Vector3d((centre(b) - centre(a)).normalized());
  };
  Vector3d t = tangent(0.0);
  Vector3d n = t.unitOrthogonal();
  for (int k = 0; k < rings; ++k) {
    const double s = length * k / (rings - 1);
    const Vector3d tk = tangent(s);
    n = (n - n.dot(tk) * tk).normalized();  // parallel transport (small steps)
    const Vector3d b = tk.cross(n);
    const double r = radius(s);
    for (int j = 0; j < ring_points; ++j) {
      const double phi = 2.0 * M_PI * (j + 0.5 * (k % 2)) / ring_points;
      verts.push_back(centre(s) + r * (std::cos(phi) * n + std::sin(phi) * b));
    }
  }
  for (int k = 0; k + 1 < rings; ++k)
    for (int j = 0; j < ring_points; ++j) {
      const int a = k * ring_points + j, b = k * ring_points + (j + 1) % ring_points;
      const int c = (k + 1) * ring_points + j, d = (k + 1) * ring_points + (j + 1) % ring_points;
      if (k % 2 == 0) {
        tris.emplace_back(a, b, c);
        tris.emplace_back(b, d, c);
      } else {
        tris.emplace_back(a, d, c);
        tris.emplace_back(a, b, d);
      }
    }
  if (capped) {
    const int c0 = static_cast<int>(verts.size());
    verts.push_back(centre(0.0));
    const int c1 = static_cast<int>(verts.size());
    verts.push_back(centre(length));
    const int last = (rings - 1) * ring_points;
    for (int j = 0; j < ring_points; ++j) {
      tris.emplace_back(c0, (j + 1) % ring_points, j);
      tris.emplace_back(c1, last + j, last + (j + 1) % ring_points);
    }
  }
  SurfaceMesh m;
  m.vertices.resize(static_cast<Eigen::Index>(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = verts[i];
  m.triangles.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (size_t i = 0; i < tris.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = tris[i];
  // Orientation: make the signed volume positive (outward normals).
  double vol6 = 0.0;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    vol6 += Vector3d(m.vertices.row(m.triangles(f, 0)))
                .dot(Vector3d(m.vertices.row(m.triangles(f, 1)))
                         .cross(Vector3d(m.vertices.row(m.triangles(f, 2)))));
  if (capped && vol6 < 0.0) m.triangles.col(1).swap(m.triangles.col(2));
  return m;
}

// A straight capped tube along +z from the origin.
inline SurfaceMesh straight_tube(double radius, double length, bool capped = true) {
  const int ring_points = 48;
  const double edge = 2.0 * M_PI * radius / ring_points;
  const int rings = std::max(2, static_cast<int>(std::lround(length / (0.866 * edge))) + 1);
  return swept_tube([](double s) { return Vector3d(0, 0, s); }, length,
                    [radius](double) { return radius; }, rings, ring_points, capped);
}

// A UV sphere of radius R centred at the origin.
inline SurfaceMesh uv_sphere(double R, int n = 32) {
  SurfaceMesh m;
  const int rows = n, cols = 2 * n;
  std::vector<Vector3d> v;
  v.emplace_back(0, 0, R);
  for (int i = 1; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const double th = M_PI * i / rows, ph = 2 * M_PI * j / cols;
      v.emplace_back(R * std::sin(th) * std::cos(ph), R * std::sin(th) * std::sin(ph), R * std::cos(th));
    }
  v.emplace_back(0, 0, -R);
  std::vector<Eigen::Vector3i> f;
  auto id = [&](int i, int j) { return 1 + (i - 1) * cols + (j % cols); };
  for (int j = 0; j < cols; ++j) f.emplace_back(0, id(1, j), id(1, j + 1));
  for (int i = 1; i + 1 < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      f.emplace_back(id(i, j), id(i + 1, j), id(i + 1, j + 1));
      f.emplace_back(id(i, j), id(i + 1, j + 1), id(i, j + 1));
    }
  const int south = static_cast<int>(v.size()) - 1;
  for (int j = 0; j < cols; ++j) f.emplace_back(south, id(rows - 1, j + 1), id(rows - 1, j));
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i];
  m.triangles.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = f[i];
  return m;
}

// An axis-aligned box [0, a] x [0, b] x [0, c], each face split into a grid of squares of
// about `edge` mm, outward oriented.
inline SurfaceMesh box(double a, double b, double c, double edge) {
  std::map<std::tuple<long, long, long>, int> index;
  std::vector<Vector3d> v;
  std::vector<Eigen::Vector3i> f;
  const double size[3] = {a, b, c};
  int cells[3];
  for (int k = 0; k < 3; ++k) cells[k] = std::max(1, static_cast<int>(std::lround(size[k] / edge)));
  auto vertex = [&](int i, int j, int k) {
    const auto key = std::make_tuple(long(i), long(j), long(k));
    auto it = index.find(key);
    if (it != index.end()) return it->second;
    const int id = static_cast<int>(v.size());
    v.emplace_back(a * i / cells[0], b * j / cells[1], c * k / cells[2]);
    index[key] = id;
    return id;
  };
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, w = (axis + 2) % 3;
      for (int i = 0; i < cells[u]; ++i)
        for (int j = 0; j < cells[w]; ++j) {
          int q[4];
          const int corner[4][2] = {{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}};
          for (int m = 0; m < 4; ++m) {
            int g[3];
            g[axis] = side * cells[axis];
            g[u] = corner[m][0];
            g[w] = corner[m][1];
            q[m] = vertex(g[0], g[1], g[2]);
          }
          // (u, w, axis) is right-handed: counter-clockwise in (u, w) faces +axis.
          if (side == 1) {
            f.emplace_back(q[0], q[1], q[2]);
            f.emplace_back(q[0], q[2], q[3]);
          } else {
            f.emplace_back(q[0], q[2], q[1]);
            f.emplace_back(q[0], q[3], q[2]);
          }
        }
    }
  SurfaceMesh m;
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i];
  m.triangles.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = f[i];
  return m;
}

// A binary STL, corners welded by exact position (enough for the VMTK files).
inline SurfaceMesh read_binary_stl(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  SurfaceMesh m;
  if (!in) return m;
  char header[80];
  uint32_t count = 0;
  in.read(header, 80);
  in.read(reinterpret_cast<char*>(&count), 4);
  std::map<std::array<float, 3>, int> index;
  std::vector<Vector3d> v;
  std::vector<Eigen::Vector3i> f;
  for (uint32_t t = 0; t < count && in; ++t) {
    float data[12];
    uint16_t attr;
    in.read(reinterpret_cast<char*>(data), 48);
    in.read(reinterpret_cast<char*>(&attr), 2);
    int ids[3];
    for (int k = 0; k < 3; ++k) {
      const std::array<float, 3> p = {data[3 + 3 * k], data[4 + 3 * k], data[5 + 3 * k]};
      auto it = index.find(p);
      if (it == index.end()) {
        it = index.emplace(p, static_cast<int>(v.size())).first;
        v.emplace_back(p[0], p[1], p[2]);
      }
      ids[k] = it->second;
    }
    f.emplace_back(ids[0], ids[1], ids[2]);
  }
  m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i];
  m.triangles.resize(static_cast<Eigen::Index>(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.triangles.row(static_cast<Eigen::Index>(i)) = f[i];
  return m;
}

}  // namespace vessel::test
