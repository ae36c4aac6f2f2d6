#include "runtime/collision/contact_response.h"

#include "common/closest_point_on_triangle.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "runtime/collision/detect_common.h"
#include "runtime/collision/spatial_hash.h"

namespace vessel::collision {

void closest_point_on_triangle(const double* p, const double* a, const double* b, const double* c,
                               double* q, double* w) {
  using V = Eigen::Map<const Eigen::Vector3d>;
  const Eigen::Vector3d weights = closest_point_weights_on_triangle(V(p), V(a), V(b), V(c));
  for (int k = 0; k < 3; ++k) {
    w[k] = weights[k];
    q[k] = weights[0] * a[k] + weights[1] * b[k] + weights[2] * c[k];
  }
}

ContactResponseState make_contact_response_state(const CollisionScene& scene,
                                                 const CollisionState& detection) {
  ContactResponseState r;
  const size_t nobject = scene.objects.size();
  r.cell_mm.assign(nobject, 0.0);
  r.gridded.assign(nobject, 0);
  r.triangle_offset.assign(nobject, 0);
  int64_t faces = 0;
  for (size_t o = 0; o < nobject; ++o) {
    r.triangle_offset[o] = static_cast<int32_t>(faces);
    faces += static_cast<int64_t>(scene.objects[o].triangles.size() / 3);
  }
  r.triangle_stamp.assign(static_cast<size_t>(faces), 0u);
  // A triangle covers at most 8 cells (the cell is at least its box).
  const int64_t entries = 8 * faces + 64;
  int bits = 1;
  while (bits < 26 && (int64_t(1) << bits) < entries) ++bits;
  r.table = CellHashTable(bits, static_cast<int32_t>(entries));
  r.vertex_done.assign(static_cast<size_t>(scene.nvertex), 0u);
  r.touched.assign(static_cast<size_t>(scene.nvertex), 0);
  const size_t pairs = detection.contact_vertex.size();
  r.pair_vertex.assign(pairs, -1);
  r.pair_object.assign(pairs, -1);
  r.pair_depth.assign(pairs, 0.0);
  r.pair_point.assign(3 * pairs, 0.0);
  return r;
}

namespace {

// Grid cell of object o's triangle grid and the triangle's box.
struct TriangleGrid {
  const CollisionScene* scene;
  const CollisionState* detection;
  ContactResponseState* r;

  const double* node(size_t o, int32_t local) const {
    return detection->positions.data() + 3 * static_cast<size_t>(scene->objects[o].vertex_offset + local);
  }
  void triangle_box(size_t o, size_t f, double* lo, double* hi) const {
    const int32_t* tri = scene->objects[o].triangles.data() + 3 * f;
    const double *a = node(o, tri[0]), *b = node(o, tri[1]), *c = node(o, tri[2]);
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min({a[k], b[k], c[k]});
      hi[k] = std::max({a[k], b[k], c[k]});
    }
  }
  template <class F>
  void for_each_cell(size_t o, size_t f, F&& fn) const {
    double lo[3], hi[3];
    triangle_box(o, f, lo, hi);
    const double inv = 1.0 / r->cell_mm[o];
    int64_t c0[3], c1[3];
    for (int k = 0; k < 3; ++k) {
      c0[k] = floor_to_cell(lo[k] * inv);
      c1[k] = floor_to_cell(hi[k] * inv);
    }
    CellHashTable::Box box;
    for (int k = 0; k < 3; ++k) {
      box.lo[k] = detail::float_down(lo[k]);
      box.hi[k] = detail::float_up(hi[k]);
    }
    for (int64_t x = c0[0]; x <= c1[0]; ++x)
      for (int64_t y = c0[1]; y <= c1[1]; ++y)
        for (int64_t z = c0[2]; z <= c1[2]; ++z)
          fn(detail::wrap32(x), detail::wrap32(y), detail::wrap32(z), box);
  }
};

// Squared distance from p to a float box (0 inside): a lower bound on the distance to anything
// in the box.
double box_distance2(const double* p, const CellHashTable::Box& b) {
  double d2 = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double below = static_cast<double>(b.lo[k]) - p[k], above = p[k] - static_cast<double>(b.hi[k]);
    const double d = below > 0 ? below : (above > 0 ? above : 0.0);
    d2 += d * d;
  }
  return d2;
}

}  // namespace

void compute_contact_forces(const CollisionScene& scene, const CollisionState& detection,
                            ContactResponseState& r, const double* const* velocities,
                            const ContactResponseParams& params, double* const* forces) {
  r.stats = ResponseStats{};
  r.npair = 0;
  for (int32_t i = 0; i < r.ntouched; ++i) r.vertex_done[static_cast<size_t>(r.touched[static_cast<size_t>(i)])] = 0;
  r.ntouched = 0;
  if (detection.ncontact == 0) return;
  const size_t nobject = scene.objects.size();
  TriangleGrid grid{&scene, &detection, &r};

  // 1. Grids of the penetrated objects' boundary triangles.
  std::fill(r.gridded.begin(), r.gridded.end(), 0);
  for (int32_t i = 0; i < detection.ncontact; ++i)
    r.gridded[static_cast<size_t>(scene.tet_object[static_cast<size_t>(detection.contact_tet[static_cast<size_t>(i)])])] = 1;
  int64_t entries = 0;
  for (size_t o = 0; o < nobject; ++o) {
    if (!r.gridded[o]) continue;
    const size_t nface = scene.objects[o].triangles.size() / 3;
    double largest = 0.0;
    for (size_t f = 0; f < nface; ++f) {
      double lo[3], hi[3];
      grid.triangle_box(o, f, lo, hi);
      for (int k = 0; k < 3; ++k) largest = std::max(largest, hi[k] - lo[k]);
    }
    if (!(largest > 0.0) || !std::isfinite(largest)) largest = 1.0;
    r.cell_mm[o] = power_of_two(std::clamp(ceil_log2(largest * (1.0 + 1e-9)), kMinLevel, kMaxLevel));
    entries += static_cast<int64_t>(8 * nface);
  }
  CellHashTable& table = r.table;
  table.begin_frame(table.bits_for(entries, 1));
  const int bits = table.bits();
  for (size_t o = 0; o < nobject; ++o) {
    if (!r.gridded[o]) continue;
    const uint32_t code = grid_code(0, static_cast<uint32_t>(o));
    for (size_t f = 0; f < scene.objects[o].triangles.size() / 3; ++f)
      grid.for_each_cell(o, f, [&](int64_t x, int64_t y, int64_t z, const CellHashTable::Box&) {
        table.count(cell_bucket(code, x, y, z, bits));
      });
  }
  if (!table.end_counting()) {
    r.stats.unresolved = detection.ncontact;  // cannot happen: capacity is 8 per triangle
    return;
  }
  for (size_t o = 0; o < nobject; ++o) {
    if (!r.gridded[o]) continue;
    const uint32_t code = grid_code(0, static_cast<uint32_t>(o));
    for (size_t f = 0; f < scene.objects[o].triangles.size() / 3; ++f)
      grid.for_each_cell(o, f, [&](int64_t x, int64_t y, int64_t z, const CellHashTable::Box& box) {
        table.place(cell_bucket(code, x, y, z, bits), cell_key(code, x, y, z), static_cast<int32_t>(f), box);
      });
  }

  // 2. Each penetrating (vertex, object) pair once.
  for (int32_t i = 0; i < detection.ncontact; ++i) {
    const int32_t v = detection.contact_vertex[static_cast<size_t>(i)];
    const size_t b = static_cast<size_t>(scene.tet_object[static_cast<size_t>(detection.contact_tet[static_cast<size_t>(i)])]);
    const size_t a = static_cast<size_t>(scene.vertex_object[static_cast<size_t>(v)]);
    uint32_t& done = r.vertex_done[static_cast<size_t>(v)];
    if (done >> b & 1u) continue;
    if (!done) r.touched[static_cast<size_t>(r.ntouched++)] = v;
    done |= uint32_t(1) << b;

    // Closest point on b's boundary: rings of cells around p.
    const double* p = detection.positions.data() + 3 * static_cast<size_t>(v);
    if (++r.search == 0) {
      std::fill(r.triangle_stamp.begin(), r.triangle_stamp.end(), 0u);
      r.search = 1;
    }
    const double cell = r.cell_mm[b], inv = 1.0 / cell;
    const uint32_t code = grid_code(0, static_cast<uint32_t>(b));
    const int64_t c[3] = {floor_to_cell(p[0] * inv), floor_to_cell(p[1] * inv), floor_to_cell(p[2] * inv)};
    const int32_t* tris = scene.objects[b].triangles.data();
    uint32_t* stamp = r.triangle_stamp.data() + r.triangle_offset[b];
    double best2 = std::numeric_limits<double>::infinity(), best_q[3] = {0, 0, 0}, best_w[3] = {0, 0, 0};
    int32_t best_f = -1;
    bool certified = false;
    for (int ring = 0; ring <= params.max_search_rings; ++ring) {
      for (int dx = -ring; dx <= ring; ++dx)
        for (int dy = -ring; dy <= ring; ++dy)
          for (int dz = -ring; dz <= ring; ++dz) {
            if (std::max({std::abs(dx), std::abs(dy), std::abs(dz)}) != ring) continue;  // shell only
            const int64_t x = detail::wrap32(c[0] + dx), y = detail::wrap32(c[1] + dy), z = detail::wrap32(c[2] + dz);
            const uint64_t key = cell_key(code, x, y, z);
            const uint32_t bucket = cell_bucket(code, x, y, z, bits);
            for (uint32_t e = table.begin(bucket), end = table.end(bucket); e < end; ++e) {
              if (table.key(e) != key) continue;
              const int32_t f = table.item(e);
              if (stamp[f] == r.search) continue;
              stamp[f] = r.search;
              if (box_distance2(p, table.box(e)) >= best2) continue;
              double q[3], w[3];
              closest_point_on_triangle(p, grid.node(b, tris[3 * f]), grid.node(b, tris[3 * f + 1]),
                                        grid.node(b, tris[3 * f + 2]), q, w);
              const double d2 = (q[0] - p[0]) * (q[0] - p[0]) + (q[1] - p[1]) * (q[1] - p[1]) +
                                (q[2] - p[2]) * (q[2] - p[2]);
              if (d2 < best2) {
                best2 = d2;
                best_f = f;
                for (int k = 0; k < 3; ++k) {
                  best_q[k] = q[k];
                  best_w[k] = w[k];
                }
              }
            }
          }
      // Triangles not seen yet lie in cells at least `ring + 1` rings out: at least ring cells away.
      if (best_f >= 0 && std::sqrt(best2) <= ring * cell) {
        certified = true;
        break;
      }
    }
    if (best_f < 0) {
      ++r.stats.unresolved;
      continue;
    }
    r.stats.uncertified += !certified;
    ++r.stats.penetrating;
    const double depth = std::sqrt(best2);
    r.stats.max_depth_mm = std::max(r.stats.max_depth_mm, depth);
    const size_t slot = static_cast<size_t>(r.npair++);
    r.pair_vertex[slot] = v;
    r.pair_object[slot] = static_cast<int32_t>(b);
    r.pair_depth[slot] = depth;
    for (int k = 0; k < 3; ++k) r.pair_point[3 * slot + static_cast<size_t>(k)] = best_q[k];
    if (!(depth > 0.0)) continue;  // exactly on the surface: no direction, no force

    // 3. Penalty, damping and friction; reaction on the triangle's nodes.
    double n[3];
    for (int k = 0; k < 3; ++k) n[k] = (best_q[k] - p[k]) / depth;
    const int32_t va = scene.objects[a].vertex_offset;
    const int32_t tri[3] = {tris[3 * best_f], tris[3 * best_f + 1], tris[3 * best_f + 2]};
    double v_rel[3] = {0, 0, 0};
    if (velocities && velocities[a] && velocities[b]) {
      const double* vp = velocities[a] + 3 * static_cast<size_t>(v - va);
      for (int k = 0; k < 3; ++k) {
        double vq = 0.0;
        for (int j = 0; j < 3; ++j) vq += best_w[j] * velocities[b][3 * static_cast<size_t>(tri[j]) + static_cast<size_t>(k)];
        v_rel[k] = vp[k] - vq;
      }
    }
    const double vn = v_rel[0] * n[0] + v_rel[1] * n[1] + v_rel[2] * n[2];
    const double normal = std::max(0.0, params.stiffness * depth - params.damping * vn);
    double f[3];
    double vt[3], vt2 = 0.0;
    for (int k = 0; k < 3; ++k) {
      vt[k] = v_rel[k] - vn * n[k];
      vt2 += vt[k] * vt[k];
    }
    const double scale = params.friction * normal / std::sqrt(vt2 + params.friction_velocity * params.friction_velocity);
    for (int k = 0; k < 3; ++k) f[k] = normal * n[k] - scale * vt[k];
    r.stats.total_normal_force_mN += normal;
    if (!std::isfinite(f[0] + f[1] + f[2])) continue;  // guard: never spread a NaN
    if (forces[a]) {
      double* fa = forces[a] + 3 * static_cast<size_t>(v - va);
      for (int k = 0; k < 3; ++k) fa[k] += f[k];
    }
    if (forces[b]) {
      for (int j = 0; j < 3; ++j) {
        double* fb = forces[b] + 3 * static_cast<size_t>(tri[j]);
        for (int k = 0; k < 3; ++k) fb[k] -= best_w[j] * f[k];
      }
    }
  }
}

}  // namespace vessel::collision
