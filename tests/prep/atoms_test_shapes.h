// Analytic centerlines, tube meshes around them and an independent inside test, for the medial
// atom and spoke tests. Units: mm. Built here so the tests do not depend on prep's own geometry.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <vector>

#include <Eigen/Geometry>

#include "common/package.h"
#include "common/types.h"

namespace vessel::test {

using Vec3 = Eigen::Vector3d;

// A unit-speed curve x(s), s in [0, length].
struct Curve {
  std::function<Vec3(double)> at;
  double length = 0;
};

inline Curve straight_curve(double length, const Vec3& origin = Vec3::Zero(), const Vec3& dir = Vec3::UnitZ()) {
  const Vec3 d = dir.normalized();
  return {[=](double s) { return Vec3(origin + s * d); }, length};
}

// Circular arc of radius rc in the xy plane, from angle 0 to `angle`.
inline Curve arc_curve(double rc, double angle) {
  return {[=](double s) { return Vec3(rc * std::cos(s / rc), rc * std::sin(s / rc), 0.0); }, rc * angle};
}

// Helix of radius a and rise c per radian about z; `turns` full turns.
inline Curve helix_curve(double a, double c, double turns) {
  const double k = std::sqrt(a * a + c * c);
  return {[=](double s) { return Vec3(a * std::cos(s / k), a * std::sin(s / k), c * s / k); },
          2.0 * M_PI * turns * k};
}

// Samples of a curve at (about) `step` mm spacing, both ends included.
inline std::vector<Vec3> sample(const Curve& curve, double step) {
  const int n = std::max(1, int(std::ceil(curve.length / step)));
  std::vector<Vec3> out;
  for (int i = 0; i <= n; ++i) out.push_back(curve.at(curve.length * double(i) / double(n)));
  return out;
}

// A centerline graph from branches given as point lists; points equal (bitwise) to an earlier
// branch's point are shared, and a point shared by 3+ branch ends is a junction.
inline CenterlineSection make_centerline(const std::vector<std::vector<Vec3>>& branches,
                                         const std::function<double(const Vec3&)>& radius) {
  std::vector<Vec3> points;
  std::vector<int32_t> offsets{0}, branch_points;
  std::vector<int> end_uses;
  auto index_of = [&](const Vec3& p) {
    for (size_t i = 0; i < points.size(); ++i)
      if (points[i] == p) return int32_t(i);
    points.push_back(p);
    return int32_t(points.size() - 1);
  };
  for (const auto& br : branches) {
    for (const Vec3& p : br) branch_points.push_back(index_of(p));
    offsets.push_back(int32_t(branch_points.size()));
  }
  CenterlineSection c;
  c.points.resize(Eigen::Index(points.size()), 3);
  c.radius.resize(Eigen::Index(points.size()));
  for (size_t i = 0; i < points.size(); ++i) {
    c.points.row(Eigen::Index(i)) = points[i].transpose();
    c.radius[Eigen::Index(i)] = radius(points[i]);
  }
  c.branch_offsets = Eigen::Map<VectorXi>(offsets.data(), Eigen::Index(offsets.size()));
  c.branch_points = Eigen::Map<VectorXi>(branch_points.data(), Eigen::Index(branch_points.size()));
  std::vector<int> uses(points.size(), 0);
  std::vector<std::array<int32_t, 2>> edges;
  for (size_t b = 0; b + 1 < offsets.size(); ++b) {
    ++uses[size_t(branch_points[size_t(offsets[b])])];
    ++uses[size_t(branch_points[size_t(offsets[b + 1] - 1)])];
    for (int32_t i = offsets[b] + 1; i < offsets[b + 1]; ++i)
      edges.push_back({branch_points[size_t(i - 1)], branch_points[size_t(i)]});
  }
  std::vector<int32_t> junctions, ends;
  for (size_t i = 0; i < points.size(); ++i) {
    if (uses[i] >= 3) junctions.push_back(int32_t(i));
    if (uses[i] == 1) ends.push_back(int32_t(i));
  }
  c.edges.resize(Eigen::Index(edges.size()), 2);
  for (size_t e = 0; e < edges.size(); ++e) c.edges.row(Eigen::Index(e)) << edges[e][0], edges[e][1];
  c.junctions = Eigen::Map<VectorXi>(junctions.data(), Eigen::Index(junctions.size()));
  c.end_points = Eigen::Map<VectorXi>(ends.data(), Eigen::Index(ends.size()));
  c.end_kind = VectorXi::Constant(Eigen::Index(ends.size()), 2);
  c.end_normals = MatrixX3d::Zero(Eigen::Index(ends.size()), 3);
  return c;
}

// Closed tube of constant radius around a curve: `rings` rings of `ring_points` points (ring
// frames by the double reflection method, Wang et al. 2008, independent of prep's transport),
// flat caps fanned from a centre vertex at each end of the curve. Outward counter-clockwise.
inline SurfaceMesh tube_mesh(const Curve& curve, double radius, int rings, int ring_points) {
  const size_t nring = static_cast<size_t>(rings);
  std::vector<Vec3> x(nring), t(nring), n(nring);
  const double h = 1e-6 * curve.length;
  auto tangent = [&](double s) {
    const double s0 = std::max(0.0, s - h), s1 = std::min(curve.length, s + h);
    return Vec3((curve.at(s1) - curve.at(s0)).normalized());
  };
  for (int i = 0; i < rings; ++i) {
    const double s = curve.length * double(i) / double(rings - 1);
    x[size_t(i)] = curve.at(s);
    t[size_t(i)] = tangent(s);
  }
  n[0] = t[0].unitOrthogonal();
  for (int i = 0; i + 1 < rings; ++i) {  // double reflection
    const Vec3 v1 = x[size_t(i + 1)] - x[size_t(i)];
    const double c1 = v1.squaredNorm();
    const Vec3 rl = n[size_t(i)] - (2.0 / c1) * v1.dot(n[size_t(i)]) * v1;
    const Vec3 tl = t[size_t(i)] - (2.0 / c1) * v1.dot(t[size_t(i)]) * v1;
    const Vec3 v2 = t[size_t(i + 1)] - tl;
    const double c2 = v2.squaredNorm();
    n[size_t(i + 1)] = c2 > 0 ? Vec3(rl - (2.0 / c2) * v2.dot(rl) * v2) : rl;
  }
  SurfaceMesh m;
  const int nv = rings * ring_points + 2;
  m.vertices.resize(nv, 3);
  for (int i = 0; i < rings; ++i) {
    const Vec3 b = t[size_t(i)].cross(n[size_t(i)]);
    for (int j = 0; j < ring_points; ++j) {
      const double phi = 2.0 * M_PI * double(j) / double(ring_points);
      m.vertices.row(i * ring_points + j) =
          (x[size_t(i)] + radius * (std::cos(phi) * n[size_t(i)] + std::sin(phi) * b)).transpose();
    }
  }
  const int c0 = rings * ring_points, c1 = c0 + 1;
  m.vertices.row(c0) = x.front().transpose();
  m.vertices.row(c1) = x.back().transpose();
  std::vector<std::array<int32_t, 3>> tris;
  auto v = [&](int i, int j) { return int32_t(i * ring_points + (j % ring_points)); };
  for (int i = 0; i + 1 < rings; ++i)
    for (int j = 0; j < ring_points; ++j) {
      tris.push_back({v(i, j), v(i, j + 1), v(i + 1, j)});
      tris.push_back({v(i, j + 1), v(i + 1, j + 1), v(i + 1, j)});
    }
  for (int j = 0; j < ring_points; ++j) {
    tris.push_back({c0, v(0, j + 1), v(0, j)});
    tris.push_back({c1, v(rings - 1, j), v(rings - 1, j + 1)});
  }
  m.triangles.resize(Eigen::Index(tris.size()), 3);
  for (size_t f = 0; f < tris.size(); ++f) m.triangles.row(Eigen::Index(f)) << tris[f][0], tris[f][1], tris[f][2];
  return m;
}

// Enclosed volume by the divergence theorem: positive for an outward closed mesh, mm^3.
inline double signed_volume(const SurfaceMesh& m) {
  double vol = 0;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f) {
    const Vec3 a = m.vertices.row(m.triangles(f, 0)), b = m.vertices.row(m.triangles(f, 1)),
               c = m.vertices.row(m.triangles(f, 2));
    vol += a.dot(b.cross(c)) / 6.0;
  }
  return vol;
}

// Generalized winding number of a closed mesh (Jacobson et al. 2013): 1 inside, 0 outside,
// 1/2 on a face. Independent of CGAL. The corners are copied once into a flat array
// (9 doubles per triangle): the checks call it for thousands of points, and per-call Eigen row
// gathers dominated the suite's time under the sanitizers.
class WindingNumber {
 public:
  explicit WindingNumber(const SurfaceMesh& m) : corners_(size_t(9 * m.triangles.rows())) {
    for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        for (int d = 0; d < 3; ++d) corners_[size_t(9 * f + 3 * k + d)] = m.vertices(m.triangles(f, k), d);
  }

  double operator()(const Vec3& p) const {
    const double px = p.x(), py = p.y(), pz = p.z();
    double sum = 0;
    for (size_t i = 0; i < corners_.size(); i += 9) {
      const double* q = corners_.data() + i;
      const double ax = q[0] - px, ay = q[1] - py, az = q[2] - pz;
      const double bx = q[3] - px, by = q[4] - py, bz = q[5] - pz;
      const double cx = q[6] - px, cy = q[7] - py, cz = q[8] - pz;
      const double la = std::sqrt(ax * ax + ay * ay + az * az), lb = std::sqrt(bx * bx + by * by + bz * bz),
                   lc = std::sqrt(cx * cx + cy * cy + cz * cz);
      const double det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx);
      const double ab = ax * bx + ay * by + az * bz, bc = bx * cx + by * cy + bz * cz, ca = cx * ax + cy * ay + cz * az;
      sum += 2.0 * std::atan2(det, la * lb * lc + ab * lc + bc * la + ca * lb);
    }
    return sum / (4.0 * M_PI);
  }

 private:
  std::vector<double> corners_;  // corner coordinates of each triangle, mm (ntri x 3 corners x 3)
};

inline double winding_number(const SurfaceMesh& m, const Vec3& p) { return WindingNumber(m)(p); }

}  // namespace vessel::test
