#include "runtime/collision/collision_world.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <ctime>
#include <limits>
#include <map>
#include <string>

#include "common/error.h"
#include "runtime/collision/brute_force.h"
#include "runtime/collision/detect_common.h"
#include "runtime/collision/spatial_hash.h"
#include "runtime/collision/uniform_hash.h"

namespace vessel::collision {

const char* method_name(Method m) {
  switch (m) {
    case Method::adaptive_hash: return "adaptive-hash";
    case Method::uniform_hash: return "uniform-hash";
    case Method::brute_force: return "brute-force";
  }
  return "unknown";
}

MatrixX3i extract_boundary_triangles(const MatrixX4i& tets) {
  // Outward faces of a positively oriented tet (a, b, c, d): (b, c, d), (a, d, c), (a, b, d),
  // (a, c, b). A face is on the boundary when no other tet uses it.
  static constexpr int kFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  std::map<std::array<int32_t, 3>, std::pair<int, std::array<int32_t, 3>>> faces;
  for (Eigen::Index t = 0; t < tets.rows(); ++t) {
    for (const auto& f : kFace) {
      std::array<int32_t, 3> face = {tets(t, f[0]), tets(t, f[1]), tets(t, f[2])};
      std::array<int32_t, 3> key = face;
      std::sort(key.begin(), key.end());
      auto [it, inserted] = faces.try_emplace(key, 0, face);
      ++it->second.first;
    }
  }
  std::vector<std::array<int32_t, 3>> boundary;
  for (const auto& [key, use] : faces)
    if (use.first == 1) boundary.push_back(use.second);
  MatrixX3i out(static_cast<Eigen::Index>(boundary.size()), 3);
  for (size_t i = 0; i < boundary.size(); ++i)
    for (int k = 0; k < 3; ++k) out(static_cast<Eigen::Index>(i), k) = boundary[i][static_cast<size_t>(k)];
  return out;
}

CollisionScene make_collision_scene(const std::vector<CollisionObjectDesc>& objects,
                                    const std::vector<CollisionPair>& pairs,
                                    const SceneOptions& options, const std::string& where) {
  if (objects.size() > static_cast<size_t>(CollisionScene::kMaxObjects))
    throw InputError(where, "objects", std::to_string(objects.size()) + " objects, at most " +
                                           std::to_string(CollisionScene::kMaxObjects) + " supported");
  if (options.self_neighbour_rings < 0 || options.self_neighbour_rings > 8)
    throw InputError(where, "options", "self_neighbour_rings must be in 0..8, got " +
                                           std::to_string(options.self_neighbour_rings));
  CollisionScene scene;
  scene.self_neighbour_rings = options.self_neighbour_rings;
  scene.objects.resize(objects.size());
  for (size_t p = 0; p < pairs.size(); ++p) {
    const CollisionPair& pr = pairs[p];
    const int32_t n = static_cast<int32_t>(objects.size());
    if (pr.a < 0 || pr.a >= n || pr.b < 0 || pr.b >= n)
      throw InputError(where, "pair " + std::to_string(p),
                       "names object " + std::to_string(pr.a < 0 || pr.a >= n ? pr.a : pr.b) +
                           " but the scene has " + std::to_string(n));
    scene.objects[static_cast<size_t>(pr.a)].partners |= uint32_t(1) << pr.b;
    scene.objects[static_cast<size_t>(pr.b)].partners |= uint32_t(1) << pr.a;
    if (pr.a == pr.b) scene.objects[static_cast<size_t>(pr.a)].self = true;
    scene.pairs.push_back(pr);
  }

  int64_t nvertex = 0, ntet = 0;
  for (size_t o = 0; o < objects.size(); ++o) {
    const CollisionObjectDesc& d = objects[o];
    const std::string what = "object '" + d.name + "'";
    if (d.nvertex < 0) throw InputError(where, what, "negative vertex count");
    for (Eigen::Index t = 0; t < d.tets.rows(); ++t)
      for (int k = 0; k < 4; ++k)
        if (d.tets(t, k) < 0 || d.tets(t, k) >= d.nvertex)
          throw InputError(where, what, "tet " + std::to_string(t) + " names node " +
                                            std::to_string(d.tets(t, k)) + " but the object has " +
                                            std::to_string(d.nvertex));
    MatrixX3i tris = d.boundary_triangles.rows() > 0 ? d.boundary_triangles
                                                      : extract_boundary_triangles(d.tets);
    for (Eigen::Index f = 0; f < tris.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (tris(f, k) < 0 || tris(f, k) >= d.nvertex)
          throw InputError(where, what, "boundary triangle " + std::to_string(f) + " names node " +
                                            std::to_string(tris(f, k)) + " but the object has " +
                                            std::to_string(d.nvertex));
    CollisionScene::Object& obj = scene.objects[o];
    obj.name = d.name;
    obj.vertex_offset = static_cast<int32_t>(nvertex);
    obj.nvertex = d.nvertex;
    obj.tet_offset = static_cast<int32_t>(ntet);
    obj.ntet = static_cast<int32_t>(d.tets.rows());
    obj.kinematic = d.kinematic;
    obj.triangles.assign(tris.data(), tris.data() + tris.size());
    std::vector<int32_t> bv(obj.triangles);
    std::sort(bv.begin(), bv.end());
    bv.erase(std::unique(bv.begin(), bv.end()), bv.end());
    obj.boundary_vertices = std::move(bv);
    nvertex += d.nvertex;
    ntet += d.tets.rows();
    if (nvertex > std::numeric_limits<int32_t>::max() / 4 || ntet > std::numeric_limits<int32_t>::max() / 8)
      throw InputError(where, what, "too many vertices or tets for 32-bit indices");
  }
  scene.nvertex = static_cast<int32_t>(nvertex);
  scene.ntet = static_cast<int32_t>(ntet);
  scene.vertex_object.resize(static_cast<size_t>(nvertex));
  scene.tet_object.resize(static_cast<size_t>(ntet));
  scene.tet_nodes.resize(static_cast<size_t>(4 * ntet));
  for (size_t o = 0; o < objects.size(); ++o) {
    CollisionScene::Object& obj = scene.objects[o];
    const CollisionObjectDesc& d = objects[o];
    std::fill_n(scene.vertex_object.begin() + obj.vertex_offset, obj.nvertex, static_cast<int32_t>(o));
    std::fill_n(scene.tet_object.begin() + obj.tet_offset, obj.ntet, static_cast<int32_t>(o));
    for (int32_t t = 0; t < obj.ntet; ++t)
      for (int k = 0; k < 4; ++k)
        scene.tet_nodes[static_cast<size_t>(4 * (obj.tet_offset + t) + k)] = d.tets(t, k) + obj.vertex_offset;
    obj.query_begin = static_cast<int32_t>(scene.query_vertices.size());
    if (d.query == QueryVertices::all) {
      for (int32_t v = 0; v < obj.nvertex; ++v) scene.query_vertices.push_back(obj.vertex_offset + v);
    } else {
      for (int32_t v : obj.boundary_vertices) scene.query_vertices.push_back(obj.vertex_offset + v);
    }
    obj.query_end = static_cast<int32_t>(scene.query_vertices.size());
  }

  // Tets listed under their first node (for visiting only the tets near a partner).
  scene.owned_tet_offsets.assign(static_cast<size_t>(nvertex) + 1, 0);
  for (size_t t = 0; t < static_cast<size_t>(ntet); ++t) ++scene.owned_tet_offsets[static_cast<size_t>(scene.tet_nodes[4 * t]) + 1];
  for (size_t v = 0; v < static_cast<size_t>(nvertex); ++v)
    scene.owned_tet_offsets[v + 1] += scene.owned_tet_offsets[v];
  scene.owned_tets.resize(static_cast<size_t>(ntet));
  {
    std::vector<int32_t> fill(scene.owned_tet_offsets.begin(), scene.owned_tet_offsets.end() - 1);
    for (size_t t = 0; t < static_cast<size_t>(ntet); ++t)
      scene.owned_tets[static_cast<size_t>(fill[static_cast<size_t>(scene.tet_nodes[4 * t])]++)] = static_cast<int32_t>(t);
  }
  scene.owned_tet_nodes.resize(scene.tet_nodes.size());
  for (size_t k = 0; k < scene.owned_tets.size(); ++k)
    for (size_t i = 0; i < 4; ++i)
      scene.owned_tet_nodes[4 * k + i] = scene.tet_nodes[4 * static_cast<size_t>(scene.owned_tets[k]) + i];

  // Self-collision neighbourhoods: breadth-first over the tet edge graph (two nodes are joined
  // when they share a tet), to self_neighbour_rings rings.
  scene.neighbour_offsets.assign(static_cast<size_t>(nvertex) + 1, 0);
  std::vector<std::vector<int32_t>> rows(static_cast<size_t>(nvertex));
  for (size_t o = 0; o < objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.self || scene.self_neighbour_rings == 0) continue;
    std::vector<std::vector<int32_t>> adjacent(static_cast<size_t>(obj.nvertex));
    const MatrixX4i& tets = objects[o].tets;
    for (Eigen::Index t = 0; t < tets.rows(); ++t)
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
          if (i != j) adjacent[static_cast<size_t>(tets(t, i))].push_back(tets(t, j));
    for (auto& a : adjacent) {
      std::sort(a.begin(), a.end());
      a.erase(std::unique(a.begin(), a.end()), a.end());
    }
    std::vector<int32_t> seen(static_cast<size_t>(obj.nvertex), -1);
    std::vector<int32_t> frontier, next;
    for (int32_t v = 0; v < obj.nvertex; ++v) {
      std::vector<int32_t>& row = rows[static_cast<size_t>(obj.vertex_offset + v)];
      seen[static_cast<size_t>(v)] = v;
      frontier.assign(1, v);
      for (int ring = 0; ring < scene.self_neighbour_rings && !frontier.empty(); ++ring) {
        next.clear();
        for (int32_t u : frontier)
          for (int32_t w : adjacent[static_cast<size_t>(u)])
            if (seen[static_cast<size_t>(w)] != v) {
              seen[static_cast<size_t>(w)] = v;
              next.push_back(w);
              row.push_back(w + obj.vertex_offset);
            }
        frontier.swap(next);
      }
      std::sort(row.begin(), row.end());
    }
  }
  for (size_t v = 0; v < rows.size(); ++v)
    scene.neighbour_offsets[v + 1] = scene.neighbour_offsets[v] + static_cast<int32_t>(rows[v].size());
  scene.neighbours.reserve(static_cast<size_t>(scene.neighbour_offsets.back()));
  for (const auto& row : rows) scene.neighbours.insert(scene.neighbours.end(), row.begin(), row.end());
  return scene;
}

namespace {

// Frame input: copies the positions into the state, marks finite ones, gives every valid
// participating node coarse cell 0 (refined by build_region_of_interest) and others kNoCell.
// Returns the bounds of the valid participating nodes (false when there is none). Also measures,
// per object, the largest displacement of a node since the previous frame relative to the
// object's first node (displacement[o], mm, max norm), or flags that it cannot (a node changed
// validity, or there is no previous frame): needs_exact[o].
bool load_positions(const CollisionScene& scene, CollisionState& state, const double* const* positions,
                    double* lo, double* hi, double* displacement, bool* needs_exact) {
  bool any = false;
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::numeric_limits<double>::infinity();
    hi[k] = -std::numeric_limits<double>::infinity();
  }
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    const double* src = positions[o];
    double* dst = state.positions.data() + 3 * static_cast<size_t>(obj.vertex_offset);
    uint8_t* valid = state.vertex_valid.data() + obj.vertex_offset;
    uint32_t* coarse = state.vertex_coarse.data() + obj.vertex_offset;
    const bool participates = obj.partners != 0;
    bool changed = !state.has_previous;
    double ref[3] = {0, 0, 0}, worst = 0.0;
    if (obj.nvertex > 0 && state.has_previous && valid[0]) {
      for (int k = 0; k < 3; ++k) ref[k] = src[k] - dst[k];
    } else {
      changed = true;
    }
    for (int32_t v = 0; v < obj.nvertex; ++v) {
      const double x = src[3 * v], y = src[3 * v + 1], z = src[3 * v + 2];
      const bool ok = std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
      if (ok != static_cast<bool>(valid[v])) changed = true;
      if (ok) {
        const double dx = std::fabs((x - dst[3 * v]) - ref[0]);
        const double dy = std::fabs((y - dst[3 * v + 1]) - ref[1]);
        const double dz = std::fabs((z - dst[3 * v + 2]) - ref[2]);
        const double d = dx > dy ? (dx > dz ? dx : dz) : (dy > dz ? dy : dz);
        worst = d > worst ? d : worst;  // NaN (a previously invalid node) is caught by `changed`
      }
      dst[3 * v] = x;
      dst[3 * v + 1] = y;
      dst[3 * v + 2] = z;
      valid[v] = ok;
      coarse[v] = ok && participates ? 0u : CollisionState::kNoCell;
      if (ok && participates) {
        any = true;
        lo[0] = x < lo[0] ? x : lo[0];
        lo[1] = y < lo[1] ? y : lo[1];
        lo[2] = z < lo[2] ? z : lo[2];
        hi[0] = x > hi[0] ? x : hi[0];
        hi[1] = y > hi[1] ? y : hi[1];
        hi[2] = z > hi[2] ? z : hi[2];
      }
    }
    displacement[o] = worst;
    needs_exact[o] = changed;
  }
  state.has_previous = true;
  return any;
}

// Largest box extent (any axis) over the tets of object o with finite nodes, mm.
double exact_extent(const CollisionScene& scene, const CollisionState& state, size_t o) {
  const CollisionScene::Object& obj = scene.objects[o];
  double worst = 0.0;
  for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
    const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
    if (!(state.vertex_valid[static_cast<size_t>(n[0])] & state.vertex_valid[static_cast<size_t>(n[1])] &
          state.vertex_valid[static_cast<size_t>(n[2])] & state.vertex_valid[static_cast<size_t>(n[3])]))
      continue;
    double lo[3], hi[3];
    detail::tet_box(scene, state, t, lo, hi);
    for (int k = 0; k < 3; ++k) worst = std::max(worst, hi[k] - lo[k]);
  }
  return worst;
}

// Updates each participating object's extent bound: previous bound + twice the relative
// displacement (the two ends of a box side move by at most that much relative to each other),
// with a margin for rounding. It is recomputed exactly on the first frame, after a validity
// change, and whenever the grown bound would need a larger region-of-interest cell than the
// last exact value (a larger cell makes the region of interest coarser for every later frame,
// which costs more than one pass over the tets).
void update_extent_bounds(const CollisionScene& scene, CollisionState& state, const double* displacement,
                          const bool* needs_exact, double magnitude) {
  const double rounding = 16.0 * std::numeric_limits<double>::epsilon() * magnitude;
  auto cell_for = [&](double extent) {
    return std::max(state.roi_min_cell_mm, power_of_two(std::clamp(ceil_log2(std::max(extent, 1e-300)), kMinLevel, kMaxLevel)));
  };
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    if (!scene.objects[o].partners) continue;
    double bound = (state.extent_bound[o] + 2.0 * displacement[o] + rounding) * (1.0 + 1e-12);
    if (needs_exact[o] || !(cell_for(bound) <= cell_for(state.extent_exact[o]))) {
      const double exact = exact_extent(scene, state, o);
      state.extent_exact[o] = exact;
      bound = (exact + rounding) * (1.0 + 1e-12);
      ++state.exact_extent_passes;
    }
    state.extent_bound[o] = bound;
  }
}

// Lays the region-of-interest grid over [lo, hi], gives every participating node its coarse
// cell, marks the query vertices' cells and dilates them.
void build_region_of_interest(const CollisionScene& scene, CollisionState& state, const double* lo,
                              const double* hi) {
  if (++state.frame_stamp == 0) {  // wrapped after 2^32 frames: clear the stamps once
    for (auto& c : state.roi_cells) c.stamp = 0;
    state.frame_stamp = 1;
  }
  state.nroi_vertex_list = 0;
  // The cell must be at least every tet's box extent (see detect_common.h).
  double largest = 0.0;
  for (size_t o = 0; o < scene.objects.size(); ++o)
    if (scene.objects[o].partners) largest = std::max(largest, state.extent_bound[o]);
  int exponent = 0;
  std::frexp(std::max(state.roi_min_cell_mm, largest), &exponent);  // 2^exponent > that
  if (std::ldexp(1.0, exponent - 1) >= std::max(state.roi_min_cell_mm, largest)) --exponent;
  for (;; ++exponent) {
    state.roi_inv_cell = std::ldexp(1.0, -exponent);
    int64_t cells = 1;
    bool fits = true;
    for (int k = 0; k < 3; ++k) {
      state.roi_base[k] = floor_to_cell(lo[k] * state.roi_inv_cell);
      state.roi_dims[k] = floor_to_cell(hi[k] * state.roi_inv_cell) - state.roi_base[k] + 1;
      fits = fits && state.roi_dims[k] <= detail::kRoiMaxDim[k];
      cells *= state.roi_dims[k];
    }
    if (fits && cells <= state.capacity.max_roi_cells) break;
  }
  state.roi_cell_mm = std::ldexp(1.0, exponent);
  state.roi_exponent = exponent;
  state.stats.roi_cell_mm = state.roi_cell_mm;
  const double inv = state.roi_inv_cell;
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const double* x = state.positions.data() + 3 * static_cast<size_t>(obj.vertex_offset);
    uint32_t* coarse = state.vertex_coarse.data() + obj.vertex_offset;
    for (int32_t v = 0; v < obj.nvertex; ++v) {
      if (coarse[v] == CollisionState::kNoCell) continue;
      coarse[v] = detail::pack_coarse(floor_to_cell(x[3 * v] * inv) - state.roi_base[0],
                                      floor_to_cell(x[3 * v + 1] * inv) - state.roi_base[1],
                                      floor_to_cell(x[3 * v + 2] * inv) - state.roi_base[2]);
    }
    const uint32_t bit = uint32_t(1) << o;
    for (int32_t q = obj.query_begin; q < obj.query_end; ++q) {
      const uint32_t c = state.vertex_coarse[static_cast<size_t>(scene.query_vertices[static_cast<size_t>(q)])];
      if (c == CollisionState::kNoCell) continue;
      const size_t i = detail::roi_index(state, c);
      CollisionState::RoiCell& cell = detail::roi_touch(state.roi_cells, i, state.frame_stamp);
      if (!cell.vertices) state.roi_vertex_list[static_cast<size_t>(state.nroi_vertex_list++)] = static_cast<int32_t>(i);
      cell.vertices |= bit;
    }
  }
  detail::roi_dilate(state);
  state.roi_active = true;
}

double mean_edge_length_impl(const CollisionScene& scene, const double* const* positions) {
  double sum = 0.0;
  int64_t count = 0;
  static constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const double* x = positions[o];
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
      const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
      for (const auto& e : kEdge) {
        const double* a = x + 3 * (n[e[0]] - obj.vertex_offset);
        const double* b = x + 3 * (n[e[1]] - obj.vertex_offset);
        const double d = std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                   (a[2] - b[2]) * (a[2] - b[2]));
        if (std::isfinite(d)) {
          sum += d;
          ++count;
        }
      }
    }
  }
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

}  // namespace

double mean_edge_length(const CollisionScene& scene, const double* const* positions) {
  return mean_edge_length_impl(scene, positions);
}

CollisionState make_collision_state(const CollisionScene& scene,
                                    const std::vector<const double*>& rest_positions,
                                    const CollisionCapacity& capacity) {
  const std::string where = "collision state";
  if (rest_positions.size() != scene.objects.size())
    throw InputError(where, "rest positions", std::to_string(rest_positions.size()) +
                                                  " arrays for " + std::to_string(scene.objects.size()) +
                                                  " objects");
  for (size_t o = 0; o < rest_positions.size(); ++o)
    if (!rest_positions[o] && scene.objects[o].nvertex > 0)
      throw InputError(where, "rest positions", "no array for object '" + scene.objects[o].name + "'");
  if (capacity.buckets_per_entry < 1 || capacity.max_roi_cells < 1 || capacity.max_contacts < 0 ||
      capacity.max_hash_entries < 0 || !(capacity.roi_cell_edges > 0.0))
    throw InputError(where, "capacity", "every capacity must be positive");

  CollisionState state;
  state.capacity = capacity;
  const size_t nv = static_cast<size_t>(scene.nvertex), nt = static_cast<size_t>(scene.ntet);
  state.positions.assign(3 * nv, 0.0);
  state.vertex_valid.assign(nv, 0);
  state.tet_enabled.assign(nt, 1);
  state.hashed.resize(nt);
  state.blocks.resize(nt);
  state.vertex_coarse.assign(nv, CollisionState::kNoCell);
  state.brute_boxes.assign(6 * nt, 0.0);

  const double edge = mean_edge_length_impl(scene, rest_positions.data());
  int64_t participating_tets = 0;
  for (const auto& obj : scene.objects)
    if (obj.partners) participating_tets += obj.ntet;
  if (participating_tets > 0 && !(edge > 0.0 && std::isfinite(edge)))
    throw InputError(where, "rest positions", "the tets have no finite, non-zero edge length");
  state.uniform_cell_mm = edge > 0.0 ? edge : 1.0;
  int e = 0;
  std::frexp(capacity.roi_cell_edges * state.uniform_cell_mm, &e);
  state.roi_min_cell_mm = std::ldexp(1.0, e);  // a power of two >= roi_cell_edges x edge

  // Entry capacity: the adaptive rule's bound (8 per tet), or 4x the uniform grid's count on
  // the rest positions, whichever is larger.
  int64_t entries = capacity.max_hash_entries;
  if (entries == 0) {
    int64_t uniform_rest = 0;
    const double inv = 1.0 / state.uniform_cell_mm;
    for (size_t o = 0; o < scene.objects.size(); ++o) {
      const CollisionScene::Object& obj = scene.objects[o];
      if (!obj.partners) continue;
      const double* x = rest_positions[o];
      for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
        double lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
          lo[k] = std::numeric_limits<double>::infinity();
          hi[k] = -lo[k];
        }
        for (int i = 0; i < 4; ++i) {
          const double* p = x + 3 * (scene.tet_nodes[4 * static_cast<size_t>(t) + i] - obj.vertex_offset);
          for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], p[k]);
            hi[k] = std::max(hi[k], p[k]);
          }
        }
        const TetGridBlock b = uniform_tet_block(lo, hi, inv);
        uniform_rest += std::min<int64_t>(b.cells, 1 << 20);
      }
    }
    entries = std::max<int64_t>(8 * participating_tets, 4 * uniform_rest) + 1024;
  }
  entries = std::min<int64_t>(entries, std::numeric_limits<int32_t>::max() / 2);
  int bits = 1;
  while (bits < 28 && (int64_t(1) << bits) < entries * capacity.buckets_per_entry) ++bits;
  if (capacity.max_roi_cells > (1 << 22))
    throw InputError(where, "capacity", "max_roi_cells is at most 2^22");
  state.table = CellHashTable(bits, static_cast<int32_t>(entries));
  state.entry_bucket.assign(static_cast<size_t>(entries), 0u);
  state.entry_key.assign(static_cast<size_t>(entries), 0u);

  state.roi_cells.assign(static_cast<size_t>(capacity.max_roi_cells), CollisionState::RoiCell{});
  state.roi_vertex_list.assign(static_cast<size_t>(capacity.max_roi_cells), 0);

  int64_t contacts = capacity.max_contacts;
  if (contacts == 0) contacts = 4 * static_cast<int64_t>(scene.query_vertices.size()) + 1024;
  contacts = std::min<int64_t>(contacts, std::numeric_limits<int32_t>::max() / 2);
  state.contact_vertex.assign(static_cast<size_t>(contacts), -1);
  state.contact_tet.assign(static_cast<size_t>(contacts), -1);
  return state;
}

#ifdef VESSEL_COLLISION_PROFILE
// Developer aid: per-stage thread CPU time of the last detect() (build with this macro defined).
double g_collision_stage_ms[8];
static double profile_now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}
#define VESSEL_PROFILE_MARK(i) g_collision_stage_ms[i] = profile_now_ms()
#else
#define VESSEL_PROFILE_MARK(i) (void)0
#endif

void detect(const CollisionScene& scene, CollisionState& state, const double* const* positions,
            Method method) {
  VESSEL_PROFILE_MARK(0);
  state.stats = DetectStats{};
  state.ncontact = 0;
  state.nhashed = 0;
  state.roi_active = false;
  state.levels_in_use = {};
  double lo[3], hi[3];
  double displacement[CollisionScene::kMaxObjects];
  bool needs_exact[CollisionScene::kMaxObjects];
  const bool any = load_positions(scene, state, positions, lo, hi, displacement, needs_exact);
  VESSEL_PROFILE_MARK(1);
  if (any) {
    // Every method keeps the extent bounds current, so that the chain of per-frame
    // displacements is never broken by a frame of another method.
    double magnitude = 0.0;
    for (int k = 0; k < 3; ++k) magnitude = std::max({magnitude, std::fabs(lo[k]), std::fabs(hi[k])});
    update_extent_bounds(scene, state, displacement, needs_exact, magnitude);
    VESSEL_PROFILE_MARK(2);
    if (method == Method::brute_force) {
      detect_brute_force(scene, state);
    } else {
      if (state.capacity.region_of_interest) build_region_of_interest(scene, state, lo, hi);
      VESSEL_PROFILE_MARK(3);
      if (method == Method::adaptive_hash) {
        hash_tets_adaptive(scene, state);
        VESSEL_PROFILE_MARK(4);
        query_grid(scene, state, true);
      } else {
        hash_tets_uniform(scene, state);
        VESSEL_PROFILE_MARK(4);
        query_grid(scene, state, false);
      }
    }
    VESSEL_PROFILE_MARK(5);
  }
  state.stats.contacts = state.ncontact;
}

}  // namespace vessel::collision
