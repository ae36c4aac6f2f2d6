#include "datasets/marching_tetrahedra.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <unordered_map>
#include <vector>

namespace vessel::datasets::detail {
namespace {

// The 6 Kuhn tetrahedra of the unit cube: for each permutation (p0, p1, p2) of the axes, the
// path 000 -> +e_p0 -> +e_p1 -> +e_p2 = 111. Corners are bit masks (x = 1, y = 2, z = 4).
constexpr std::array<std::array<int, 4>, 6> kKuhnTets = {{
    {0, 1, 3, 7},  // x, y, z
    {0, 1, 5, 7},  // x, z, y
    {0, 2, 3, 7},  // y, x, z
    {0, 2, 6, 7},  // y, z, x
    {0, 4, 5, 7},  // z, x, y
    {0, 4, 6, 7},  // z, y, x
}};

}  // namespace

MeshBuilder marching_tetrahedra(const ImplicitFunction& f, const Vector3d& lower,
                                const Vector3d& upper, double spacing) {
  if (!(spacing > 0.0)) throw std::invalid_argument("marching_tetrahedra: spacing must be > 0");
  std::array<int64_t, 3> count{};
  for (int a = 0; a < 3; ++a) count[size_t(a)] = int64_t(std::ceil((upper[a] - lower[a]) / spacing)) + 1;
  const int64_t nx = count[0], ny = count[1], nz = count[2];
  if (nx < 2 || ny < 2 || nz < 2) throw std::invalid_argument("marching_tetrahedra: empty box");
  auto linear = [&](int64_t i, int64_t j, int64_t k) { return i + nx * (j + ny * k); };
  auto position = [&](int64_t i, int64_t j, int64_t k) {
    return Vector3d(lower.x() + spacing * double(i), lower.y() + spacing * double(j),
                    lower.z() + spacing * double(k));
  };

  // Grid values (nx * ny * nz), x fastest.
  std::vector<double> value(static_cast<size_t>(nx * ny * nz));
  for (int64_t k = 0; k < nz; ++k) {
    for (int64_t j = 0; j < ny; ++j) {
      for (int64_t i = 0; i < nx; ++i) {
        const double v = f(position(i, j, k));
        const bool on_boundary = i == 0 || j == 0 || k == 0 || i == nx - 1 || j == ny - 1 || k == nz - 1;
        if (on_boundary && !(v > 0.0)) {
          throw std::logic_error("marching_tetrahedra: the surface reaches the grid boundary");
        }
        // Keep every grid value at least a fifth of a cell from zero, sign unchanged: the
        // topology (fixed by the signs) is the same, but no crossing lands right next to a
        // grid point, which would leave slivers for the remesher to clean up.
        value[size_t(linear(i, j, k))] = v < 0.0 ? std::min(v, -0.2 * spacing) : std::max(v, 0.2 * spacing);
      }
    }
  }

  MeshBuilder mesh;
  // One surface vertex per crossed grid edge. Kuhn edges join a lattice point to one of its 7
  // positive neighbours (offset in {0,1}^3), so (lower point, offset mask) names the edge.
  std::unordered_map<int64_t, int32_t> edge_vertex;
  edge_vertex.reserve(size_t(1) << 16);
  auto crossing = [&](int64_t pa, int ma, int64_t pb, int mb, const Vector3d& xa,
                      const Vector3d& xb, double fa, double fb) -> int32_t {
    const bool a_low = (ma & mb) == ma;  // a's corner mask is a subset of b's: a is the lower end
    const int64_t low = a_low ? pa : pb;
    const int offset = ma ^ mb;
    const int64_t key = low * 8 + offset;
    const auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    // Clamp away from the grid points so that no two surface vertices coincide; the topology
    // is fixed by the signs alone and the remesher removes the short edges left.
    const double t = std::clamp(fa / (fa - fb), 1e-3, 1.0 - 1e-3);
    const int32_t index = mesh.add_vertex(xa + t * (xb - xa));
    edge_vertex.emplace(key, index);
    return index;
  };

  for (int64_t k = 0; k + 1 < nz; ++k) {
    for (int64_t j = 0; j + 1 < ny; ++j) {
      for (int64_t i = 0; i + 1 < nx; ++i) {
        std::array<int64_t, 8> corner{};
        std::array<double, 8> fc{};
        int inside_count = 0;
        for (int m = 0; m < 8; ++m) {
          corner[size_t(m)] = linear(i + (m & 1), j + ((m >> 1) & 1), k + ((m >> 2) & 1));
          fc[size_t(m)] = value[size_t(corner[size_t(m)])];
          inside_count += fc[size_t(m)] < 0.0;
        }
        if (inside_count == 0 || inside_count == 8) continue;
        std::array<Vector3d, 8> xc;
        for (int m = 0; m < 8; ++m) xc[size_t(m)] = position(i + (m & 1), j + ((m >> 1) & 1), k + ((m >> 2) & 1));

        for (const auto& tet : kKuhnTets) {
          std::array<int, 4> in{}, out{};
          int nin = 0, nout = 0;
          for (int c : tet) {
            if (fc[size_t(c)] < 0.0) in[size_t(nin++)] = c; else out[size_t(nout++)] = c;
          }
          if (nin == 0 || nout == 0) continue;
          auto cross_vertex = [&](int a, int b) {
            return crossing(corner[size_t(a)], a, corner[size_t(b)], b, xc[size_t(a)], xc[size_t(b)],
                            fc[size_t(a)], fc[size_t(b)]);
          };
          // Outward direction in this tet: from the inside corners towards the outside ones.
          Vector3d in_mean = Vector3d::Zero(), out_mean = Vector3d::Zero();
          for (int q = 0; q < nin; ++q) in_mean += xc[size_t(in[size_t(q)])] / nin;
          for (int q = 0; q < nout; ++q) out_mean += xc[size_t(out[size_t(q)])] / nout;
          const Vector3d outward = out_mean - in_mean;
          auto emit = [&](int32_t a, int32_t b, int32_t c) { add_oriented_triangle(mesh, a, b, c, outward); };
          if (nin == 1 || nout == 1) {
            // One corner alone on its side: one triangle on its three edges.
            const int lone = nin == 1 ? in[0] : out[0];
            const std::array<int, 4>& others = nin == 1 ? out : in;
            emit(cross_vertex(lone, others[0]), cross_vertex(lone, others[1]), cross_vertex(lone, others[2]));
          } else {
            // Two and two: a quad through the edges a-c, a-d, b-d, b-c (in cyclic order), split
            // along its shorter diagonal.
            const int a = in[0], b = in[1], c = out[0], d = out[1];
            const int32_t ac = cross_vertex(a, c), ad = cross_vertex(a, d), bd = cross_vertex(b, d),
                          bc = cross_vertex(b, c);
            const auto& V = mesh.vertices;
            if ((V[size_t(ac)] - V[size_t(bd)]).squaredNorm() <= (V[size_t(ad)] - V[size_t(bc)]).squaredNorm()) {
              emit(ac, ad, bd);
              emit(ac, bd, bc);
            } else {
              emit(ad, bd, bc);
              emit(ad, bc, ac);
            }
          }
        }
      }
    }
  }
  return mesh;
}

namespace {

double volume_cell(const ImplicitFunction& f, const Vector3d& lower, double size, int depth) {
  const Vector3d centre = lower + Vector3d::Constant(0.5 * size);
  const double v = f(centre);
  const double half_diagonal = 0.5 * std::sqrt(3.0) * size;
  if (v >= half_diagonal) return 0.0;
  if (v <= -half_diagonal) return size * size * size;
  // Finest cells: the inside fraction of a cube cut by a plane at signed distance v from its
  // centre, to first order (exact for a plane parallel to a face). Unlike counting the centre,
  // this has no bias when the surface lines up with the cells (a cap plane on a grid plane).
  if (depth == 0) return std::clamp(0.5 - v / size, 0.0, 1.0) * size * size * size;
  double sum = 0.0;
  const double half = 0.5 * size;
  for (int m = 0; m < 8; ++m) {
    sum += volume_cell(f, lower + half * Vector3d(m & 1, (m >> 1) & 1, (m >> 2) & 1), half, depth - 1);
  }
  return sum;
}

}  // namespace

double volume_inside(const ImplicitFunction& f, const Vector3d& lower, const Vector3d& upper,
                     double finest) {
  // Top cells about 32 finest cells wide, covering the box (cells stick out past `upper`; the
  // caller's box must contain the whole of {f < 0}).
  const int depth = 5;
  const double top = finest * 32.0;
  double sum = 0.0;
  const Vector3d extent = upper - lower;
  const int ni = int(std::ceil(extent.x() / top)), nj = int(std::ceil(extent.y() / top)),
            nk = int(std::ceil(extent.z() / top));
  for (int k = 0; k < nk; ++k) {
    for (int j = 0; j < nj; ++j) {
      for (int i = 0; i < ni; ++i) {
        sum += volume_cell(f, lower + top * Vector3d(i, j, k), top, depth);
      }
    }
  }
  return sum;
}

}  // namespace vessel::datasets::detail
