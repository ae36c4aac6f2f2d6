// Small closed surfaces and a binary STL reader for the stage-5 tests (tetrahedralize, tet-mesh
// readers, visual binding). Built in code so that the tests depend on nothing else.
// Units: mm.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "common/types.h"

namespace vessel::test {

// A straight tube along +z from z = 0 to z = length, `ring_points` around and `rings` rings,
// with flat fan caps (one centre vertex each). Closed, outward counter-clockwise.
// Vertices: rings * ring_points ring vertices, then the bottom and the top cap centre.
inline SurfaceMesh capped_tube(double radius, double length, int ring_points, int rings) {
  SurfaceMesh s;
  const int nring = rings * ring_points;
  s.vertices.resize(nring + 2, 3);
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < ring_points; ++j) {
      const double a = 2.0 * M_PI * j / ring_points;
      s.vertices.row(i * ring_points + j) =
          Vector3d(radius * std::cos(a), radius * std::sin(a), length * i / (rings - 1));
    }
  const int bottom = nring, top = nring + 1;
  s.vertices.row(bottom) = Vector3d(0, 0, 0);
  s.vertices.row(top) = Vector3d(0, 0, length);
  std::vector<Eigen::Vector3i> tris;
  auto v = [&](int i, int j) { return i * ring_points + (j % ring_points); };
  for (int i = 0; i + 1 < rings; ++i)
    for (int j = 0; j < ring_points; ++j) {
      tris.emplace_back(v(i, j), v(i, j + 1), v(i + 1, j + 1));
      tris.emplace_back(v(i, j), v(i + 1, j + 1), v(i + 1, j));
    }
  for (int j = 0; j < ring_points; ++j) {
    tris.emplace_back(bottom, v(0, j + 1), v(0, j));
    tris.emplace_back(top, v(rings - 1, j), v(rings - 1, j + 1));
  }
  s.triangles.resize(Eigen::Index(tris.size()), 3);
  for (size_t f = 0; f < tris.size(); ++f) s.triangles.row(Eigen::Index(f)) = tris[f].transpose();
  return s;
}

// Enclosed volume of capped_tube's polygon prism, mm^3.
inline double capped_tube_volume(double radius, double length, int ring_points) {
  return 0.5 * ring_points * radius * radius * std::sin(2.0 * M_PI / ring_points) * length;
}

// An icosphere: the icosahedron subdivided `levels` times, vertices pushed onto the sphere.
inline SurfaceMesh icosphere(double radius, int levels, const Vector3d& centre = Vector3d::Zero()) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                             {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                             {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[size_t(a)] + v[size_t(b)]).normalized());
      return mid[key] = int(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> g;
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]),
                c = midpoint(tri[2], tri[0]);
      g.emplace_back(tri[0], a, c);
      g.emplace_back(tri[1], b, a);
      g.emplace_back(tri[2], c, b);
      g.emplace_back(a, b, c);
    }
    f = g;
  }
  SurfaceMesh s;
  s.vertices.resize(Eigen::Index(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) s.vertices.row(Eigen::Index(i)) = centre + radius * v[i];
  s.triangles.resize(Eigen::Index(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) s.triangles.row(Eigen::Index(i)) = f[i].transpose();
  return s;
}

// A binary STL file, corners welded by exact position (STL stores each corner separately).
// Returns an empty mesh if the file cannot be read. Enough for the shared test data; the
// product's importer is prep/import_mesh (assimp).
inline SurfaceMesh read_binary_stl_welded(const std::string& path) {
  SurfaceMesh s;
  std::ifstream in(path, std::ios::binary);
  if (!in) return s;
  char header[80];
  uint32_t count = 0;
  if (!in.read(header, 80) || !in.read(reinterpret_cast<char*>(&count), 4)) return s;
  std::map<std::array<float, 3>, int> index;
  std::vector<Vector3d> vertices;
  std::vector<Eigen::Vector3i> tris;
  for (uint32_t f = 0; f < count; ++f) {
    char record[50];
    if (!in.read(record, 50)) return SurfaceMesh{};
    Eigen::Vector3i tri;
    for (int k = 0; k < 3; ++k) {
      std::array<float, 3> p;
      std::memcpy(p.data(), record + 12 + 12 * k, 12);
      auto [it, inserted] = index.emplace(p, int(vertices.size()));
      if (inserted) vertices.emplace_back(p[0], p[1], p[2]);
      tri[k] = it->second;
    }
    tris.push_back(tri);
  }
  s.vertices.resize(Eigen::Index(vertices.size()), 3);
  for (size_t i = 0; i < vertices.size(); ++i) s.vertices.row(Eigen::Index(i)) = vertices[i];
  s.triangles.resize(Eigen::Index(tris.size()), 3);
  for (size_t i = 0; i < tris.size(); ++i) s.triangles.row(Eigen::Index(i)) = tris[i].transpose();
  return s;
}

// Distance from p to triangle (a, b, c), mm (Ericson, Real-Time Collision Detection, 5.1.5).
inline double point_triangle_distance(const Vector3d& p, const Vector3d& a, const Vector3d& b,
                                      const Vector3d& c) {
  const Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + ab * (d1 / (d1 - d3)))).norm();
  const Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + ac * (d2 / (d2 - d6)))).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))))).norm();
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

// Distance from p to a triangle surface, brute force (small test meshes only), mm.
inline double point_surface_distance(const Vector3d& p, const SurfaceMesh& s) {
  double best = INFINITY;
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f)
    best = std::min(best, point_triangle_distance(p, s.vertices.row(s.triangles(f, 0)),
                                                  s.vertices.row(s.triangles(f, 1)),
                                                  s.vertices.row(s.triangles(f, 2))));
  return best;
}

}  // namespace vessel::test
