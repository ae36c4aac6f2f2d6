// Internal to runtime/collision: the rules every detection method shares, so that the adaptive
// hash, the uniform hash and brute force differ only in which candidates they propose.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/collision_world.h"
#include "runtime/collision/point_in_tet.h"
#include "runtime/collision/spatial_hash.h"

namespace vessel::collision::detail {

inline const double* node_position(const CollisionState& state, int32_t v) {
  return state.positions.data() + 3 * static_cast<size_t>(v);
}

// A tet takes part this frame when it is enabled and all four nodes have finite positions.
inline bool tet_usable(const CollisionScene& scene, const CollisionState& state, int32_t t) {
  if (!state.tet_enabled[static_cast<size_t>(t)]) return false;
  const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
  return state.vertex_valid[static_cast<size_t>(n[0])] & state.vertex_valid[static_cast<size_t>(n[1])] &
         state.vertex_valid[static_cast<size_t>(n[2])] & state.vertex_valid[static_cast<size_t>(n[3])];
}

// Vertex v must not be tested against tet t: t is one of v's own tets, or (self-collision) a
// topological neighbour within scene.self_neighbour_rings rings. Only called when v and t
// belong to the same object.
inline bool skip_same_object(const CollisionScene& scene, int32_t v, int32_t t) {
  const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
  if (n[0] == v || n[1] == v || n[2] == v || n[3] == v) return true;
  const int32_t* begin = scene.neighbours.data() + scene.neighbour_offsets[static_cast<size_t>(v)];
  const int32_t* end = scene.neighbours.data() + scene.neighbour_offsets[static_cast<size_t>(v) + 1];
  if (begin == end) return false;
  for (int k = 0; k < 4; ++k)
    if (std::binary_search(begin, end, n[k])) return true;
  return false;
}

// Where a detection loop puts its contacts: local copies of the output pointers and counters,
// so the hot loops keep them in registers (a store through state.stats could alias the arrays
// the loop reads), flushed into the state once at the end.
struct ContactSink {
  int32_t* vertex;
  int32_t* tet;
  int32_t capacity;
  int32_t count;
  int64_t narrow_phase_tests = 0;
  bool overflowed = false;

  explicit ContactSink(CollisionState& s)
      : vertex(s.contact_vertex.data()),
        tet(s.contact_tet.data()),
        capacity(static_cast<int32_t>(s.contact_vertex.size())),
        count(s.ncontact) {}
  void flush(CollisionState& s) const {
    s.ncontact = count;
    s.stats.narrow_phase_tests += narrow_phase_tests;
    s.stats.overflowed = s.stats.overflowed || overflowed;
  }
};

// The broad phase proposed (v, t), objects already known to be partners and the skip rule
// already applied: run the narrow phase (exact box test, then the exact orientation tests)
// and record a contact, or flag the overflow when the contact capacity is exhausted.
// tet_nodes: (ntet x 4) global nodes; x: (nvertex x 3) positions.
inline void test_candidate(const int32_t* tet_nodes, const double* x, int32_t v, int32_t t,
                           ContactSink& sink) {
  const int32_t* n = tet_nodes + 4 * static_cast<size_t>(t);
  const double* p = x + 3 * static_cast<size_t>(v);
  const double* a = x + 3 * static_cast<size_t>(n[0]);
  const double* b = x + 3 * static_cast<size_t>(n[1]);
  const double* c = x + 3 * static_cast<size_t>(n[2]);
  const double* d = x + 3 * static_cast<size_t>(n[3]);
  if (!point_in_box_of_tet(p, a, b, c, d)) return;
  ++sink.narrow_phase_tests;
  if (!point_in_closed_tet_exact(p, a, b, c, d)) return;
  if (sink.count >= sink.capacity) {
    sink.overflowed = true;
    return;
  }
  sink.vertex[sink.count] = v;
  sink.tet[sink.count] = t;
  ++sink.count;
}

// Cell coordinates enter the table wrapped to 32 bits, identically for tets and vertices.
inline int64_t wrap32(int64_t c) { return static_cast<int32_t>(static_cast<uint32_t>(c)); }

// --- region of interest --------------------------------------------------------------------
// A dense coarse grid over the nodes of the objects in pairs, with power-of-two cells (so a
// cell index is an exact floor) at least as large as every tet's box extent E (a bound carried
// across frames, see CollisionState::extent_bound). Then a tet's nodes all lie within one cell
// of any point of its box, per axis. Hence, exactly:
//  - a tet of B can contain a query vertex of a partner A only if each of its nodes lies in a
//    cell next to (or at) a cell holding a query vertex of A ("vertices_near", the vertex
//    occupancy dilated by one cell). Tets are enumerated from such nodes through the vertex-tet
//    adjacency, so tets far from every partner cost nothing;
//  - a query vertex of A can be inside a hashed tet of B only if its cell is next to the cell
//    of that tet's first node ("tets_near", the hashed tets' first-node cells dilated by one).

// Coarse cells are packed as x (11 bits) << 21 | y (11 bits) << 10 | z (10 bits).
constexpr int64_t kRoiMaxDim[3] = {2048, 2048, 1024};
inline uint32_t pack_coarse(int64_t x, int64_t y, int64_t z) {
  return static_cast<uint32_t>(x) << 21 | static_cast<uint32_t>(y) << 10 | static_cast<uint32_t>(z);
}
inline size_t roi_index(const CollisionState& s, uint32_t packed) {
  return static_cast<size_t>(((static_cast<int64_t>(packed >> 21) * s.roi_dims[1]) + ((packed >> 10) & 2047u)) *
                                 s.roi_dims[2] +
                             (packed & 1023u));
}
// A cell for writing: reset lazily when its stamp is stale.
inline CollisionState::RoiCell& roi_touch(CollisionState& s, size_t i) {
  CollisionState::RoiCell& c = s.roi_cells[i];
  if (c.stamp != s.frame_stamp) c = CollisionState::RoiCell{s.frame_stamp, 0, 0, 0, 0};
  return c;
}
inline uint32_t roi_vertices_near(const CollisionState& s, size_t i) {
  const CollisionState::RoiCell& c = s.roi_cells[i];
  return c.stamp == s.frame_stamp ? c.vertices_near : 0u;
}
inline uint32_t roi_tets_near(const CollisionState& s, size_t i) {
  const CollisionState::RoiCell& c = s.roi_cells[i];
  return c.stamp == s.frame_stamp ? c.tets_near : 0u;
}
// ORs each listed cell's `from` mask into the `to` mask of its 27 neighbours (itself included).
template <uint32_t CollisionState::RoiCell::*From, uint32_t CollisionState::RoiCell::*To>
void roi_dilate(CollisionState& s, const int32_t* cells, int32_t ncell) {
  const int64_t dy = s.roi_dims[2], dx = s.roi_dims[1] * s.roi_dims[2];
  for (int32_t i = 0; i < ncell; ++i) {
    const int64_t c = cells[i];
    const uint32_t mask = s.roi_cells[static_cast<size_t>(c)].*From;
    const int64_t x = c / dx, y = (c / dy) % s.roi_dims[1], z = c % dy;
    for (int64_t ix = x > 0 ? x - 1 : 0; ix <= x + 1 && ix < s.roi_dims[0]; ++ix)
      for (int64_t iy = y > 0 ? y - 1 : 0; iy <= y + 1 && iy < s.roi_dims[1]; ++iy)
        for (int64_t iz = z > 0 ? z - 1 : 0; iz <= z + 1 && iz < s.roi_dims[2]; ++iz)
          roi_touch(s, static_cast<size_t>(ix * dx + iy * dy + iz)).*To |= mask;
  }
}

// Bounding box of tet t: lo, hi (3 each).
inline void tet_box(const CollisionScene& scene, const CollisionState& state, int32_t t,
                    double* lo, double* hi) {
  const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
  const double* a = node_position(state, n[0]);
  const double* b = node_position(state, n[1]);
  const double* c = node_position(state, n[2]);
  const double* d = node_position(state, n[3]);
  for (int k = 0; k < 3; ++k) {
    const double ab_lo = a[k] < b[k] ? a[k] : b[k], ab_hi = a[k] < b[k] ? b[k] : a[k];
    const double cd_lo = c[k] < d[k] ? c[k] : d[k], cd_hi = c[k] < d[k] ? d[k] : c[k];
    lo[k] = ab_lo < cd_lo ? ab_lo : cd_lo;
    hi[k] = ab_hi < cd_hi ? cd_hi : ab_hi;
  }
}

// Floats no larger (float_down) / no smaller (float_up) than x: a conservative float box.
inline float float_down(double x) {
  float f = static_cast<float>(x);
  if (static_cast<double>(f) > x) f = std::nextafter(f, -INFINITY);
  return f;
}
inline float float_up(double x) {
  float f = static_cast<float>(x);
  if (static_cast<double>(f) < x) f = std::nextafter(f, INFINITY);
  return f;
}

// Most cells per axis a tet may occupy (the uniform grid with a huge tet): beyond this the tet
// is dropped and the frame flagged as overflowed. Far below 2^19, so cell keys never alias
// within one tet (cell_hash.h).
constexpr int64_t kMaxCellsPerAxis = int64_t(1) << 16;

// Shared tet-hashing stage: `rule(lo, hi)` gives a tet's TetGridBlock and `level_code(block)`
// its key's level code. Visits the tets near a partner (every tet without the region of
// interest), fills state.hashed / blocks and the table, and updates the stats.
template <class Rule, class LevelCode>
void hash_tets_with_rule(const CollisionScene& scene, CollisionState& state, Rule&& rule,
                         LevelCode&& level_code) {
  constexpr uint32_t kNoCell = CollisionState::kNoCell;
  const uint32_t* coarse = state.vertex_coarse.data();
  const uint8_t* enabled = state.tet_enabled.data();
  const int32_t* tet_nodes = scene.tet_nodes.data();
  const bool roi = state.roi_active;
  uint32_t* tet_stamp = state.tet_stamp.data();
  const uint32_t frame = state.frame_stamp;
  CollisionState::HashedTet* hashed = state.hashed.data();
  CollisionState::TetBlock* blocks = state.blocks.data();
  int32_t nhashed = 0;
  int64_t total = 0;
  std::array<int64_t, 11> histogram{};
  uint64_t levels[2] = {0, 0};
  bool overflowed = false;

  auto process = [&](int32_t t, uint32_t o) {
    if (!enabled[t]) return;
    const int32_t* n = tet_nodes + 4 * static_cast<size_t>(t);
    if (coarse[n[0]] == kNoCell || coarse[n[1]] == kNoCell || coarse[n[2]] == kNoCell ||
        coarse[n[3]] == kNoCell)
      return;  // a node is not finite
    double lo[3], hi[3];
    tet_box(scene, state, t, lo, hi);
    const TetGridBlock block = rule(lo, hi);
    if (block.cells == 0) return;
    if (block.count[0] > kMaxCellsPerAxis || block.count[1] > kMaxCellsPerAxis ||
        block.count[2] > kMaxCellsPerAxis) {
      overflowed = true;
      return;
    }
    CollisionState::HashedTet& h = hashed[nhashed];
    CollisionState::TetBlock& b = blocks[nhashed];
    ++nhashed;
    for (int k = 0; k < 3; ++k) {
      h.lo[k] = float_down(lo[k]);
      h.hi[k] = float_up(hi[k]);
      b.cell[k] = static_cast<int32_t>(wrap32(block.lowest[k]));
      b.count[k] = static_cast<int32_t>(block.count[k]);
    }
    h.tet = t;
    h.object = static_cast<int32_t>(o);
    b.level_code = level_code(block);
    levels[b.level_code >> 6] |= uint64_t(1) << (b.level_code & 63);
    total += block.cells;
    ++histogram[block.cells <= 8 ? static_cast<size_t>(block.cells) : (block.cells <= 64 ? 9u : 10u)];
    if (roi) {
      CollisionState::RoiCell& cell = roi_touch(state, roi_index(state, coarse[n[0]]));
      if (!cell.tets) state.roi_tet_list[static_cast<size_t>(state.nroi_tet_list++)] = static_cast<int32_t>(roi_index(state, coarse[n[0]]));
      cell.tets |= uint32_t(1) << o;
    }
  };

  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    if (!roi) {
      for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) process(t, static_cast<uint32_t>(o));
      continue;
    }
    const int32_t* offsets = scene.vertex_tet_offsets.data();
    const int32_t* incident = scene.vertex_tets.data();
    for (int32_t v = obj.vertex_offset; v < obj.vertex_offset + obj.nvertex; ++v) {
      const uint32_t c = coarse[v];
      if (c == kNoCell || !(roi_vertices_near(state, roi_index(state, c)) & obj.partners)) continue;
      for (int32_t k = offsets[v]; k < offsets[v + 1]; ++k) {
        const int32_t t = incident[k];
        if (tet_stamp[t] == frame) continue;
        tet_stamp[t] = frame;
        process(t, static_cast<uint32_t>(o));
      }
    }
  }
  if (roi) {
    roi_dilate<&CollisionState::RoiCell::tets, &CollisionState::RoiCell::tets_near>(
        state, state.roi_tet_list.data(), state.nroi_tet_list);
  }
  state.nhashed = nhashed;
  state.levels_in_use[0] = levels[0];
  state.levels_in_use[1] = levels[1];
  DetectStats& st = state.stats;
  for (size_t k = 0; k < histogram.size(); ++k) st.cells_per_tet[k] += histogram[k];
  st.overflowed = st.overflowed || overflowed;

  // Counting sort into the table: count every (cell, tet) entry's bucket, then place them.
  CellHashTable& table = state.table;
  table.begin_frame(table.bits_for(total, state.capacity.buckets_per_entry));
  const int bits = table.bits();
  auto for_each_cell = [&](const CollisionState::TetBlock& b, auto&& f) {
    for (int32_t dx = 0; dx < b.count[0]; ++dx) {
      const int64_t x = wrap32(int64_t(b.cell[0]) + dx);
      for (int32_t dy = 0; dy < b.count[1]; ++dy) {
        const int64_t y = wrap32(int64_t(b.cell[1]) + dy);
        for (int32_t dz = 0; dz < b.count[2]; ++dz) f(x, y, wrap32(int64_t(b.cell[2]) + dz));
      }
    }
  };
  for (int32_t i = 0; i < nhashed; ++i) {
    const CollisionState::TetBlock& b = blocks[i];
    for_each_cell(b, [&](int64_t x, int64_t y, int64_t z) {
      table.count(cell_bucket(b.level_code, x, y, z, bits));
    });
  }
  if (table.end_counting()) {
    for (int32_t i = 0; i < nhashed; ++i) {
      const CollisionState::TetBlock& b = blocks[i];
      for_each_cell(b, [&](int64_t x, int64_t y, int64_t z) {
        table.place(cell_bucket(b.level_code, x, y, z, bits), cell_key(b.level_code, x, y, z), i);
      });
    }
  } else {
    st.overflowed = true;
  }
  st.tets_hashed = nhashed;
  st.hash_entries = table.size();
  st.levels_used = __builtin_popcountll(levels[0]) + __builtin_popcountll(levels[1]);
}

}  // namespace vessel::collision::detail
