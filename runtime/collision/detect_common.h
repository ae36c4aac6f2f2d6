// Internal to runtime/collision: the rules every detection method shares, so that the adaptive
// hash, the uniform hash and brute force differ only in which candidates they propose.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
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
inline void test_candidate_nodes(const int32_t* n, const double* x, int32_t v, int32_t t,
                                 ContactSink& sink);
inline void test_candidate(const int32_t* tet_nodes, const double* x, int32_t v, int32_t t,
                           ContactSink& sink) {
  test_candidate_nodes(tet_nodes + 4 * static_cast<size_t>(t), x, v, t, sink);
}
// The same, given tet t's four global nodes n.
inline void test_candidate_nodes(const int32_t* n, const double* x, int32_t v, int32_t t,
                                 ContactSink& sink) {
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
// across frames, see CollisionState::extent_bound). A tet's box then spans at most two cells per
// axis, and all its nodes lie within one cell of any point of the box. Hence, exactly:
//  - a tet of B can contain a query vertex p of a partner A only if each of its nodes lies in a
//    cell next to or at p's cell, i.e. one whose "near" (the query-vertex occupancy dilated by
//    one cell) names A. In particular its first node does: tets are enumerated from the first
//    nodes in near cells (each tet is listed once, under its first node), so tets far from
//    every partner are never touched;
//  - of those, a tet is hashed only if its block of cells (the min / max of its nodes' cells)
//    holds a query vertex of a partner, and it records its object and grid level in that block;
//  - a query vertex of A looks itself up only if its cell records a tet of a partner, and only
//    at the grid levels recorded there (Eitz and Lixu's "levels in use", kept per cell, so the
//    fine region of a mixed mesh does not pay for its coarse levels and vice versa).
// Floor is monotone, so a point inside a tet's box lies in the tet's block of cells.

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
inline CollisionState::RoiCell& roi_touch(std::vector<CollisionState::RoiCell>& cells, size_t i, uint32_t stamp) {
  CollisionState::RoiCell& c = cells[i];
  if (c.stamp != stamp) c = CollisionState::RoiCell{stamp, 0, 0, 0, 0};
  return c;
}
inline uint32_t roi_near(const CollisionState& s, uint32_t packed) {
  const CollisionState::RoiCell& c = s.roi_cells[roi_index(s, packed)];
  return c.stamp == s.frame_stamp ? c.near : 0u;
}
// The fine cell of a packed coordinate, or an empty one when its stamp is stale.
inline const CollisionState::RoiCell* roi_fine(const CollisionState& s, uint32_t packed) {
  const CollisionState::RoiCell& c = s.roi_cells[roi_index(s, packed)];
  return c.stamp == s.frame_stamp ? &c : nullptr;
}
// Bit of a grid level in RoiCell::levels: bit 0 is the coarsest level a tet can get (two above
// the fine cell, see adaptive_tet_block), each bit one level finer; levels more than 31 below
// share bit 31 (a vertex then visits all of them: still exact).
inline uint32_t level_bit(const CollisionState& s, int level) {
  const int b = s.roi_exponent + 2 - level;
  return b <= 0 ? 0u : (b >= 31 ? 31u : static_cast<uint32_t>(b));
}
// ORs each listed cell's `vertices` into the `near` of its 27 neighbours (itself included).
inline void roi_dilate(CollisionState& s) {
  const int64_t* d = s.roi_dims;
  const int64_t dy = d[2], dx = d[1] * d[2];
  for (int32_t i = 0; i < s.nroi_vertex_list; ++i) {
    const int64_t c = s.roi_vertex_list[static_cast<size_t>(i)];
    const uint32_t mask = s.roi_cells[static_cast<size_t>(c)].vertices;
    const int64_t x = c / dx, y = (c / dy) % d[1], z = c % dy;
    for (int64_t ix = x > 0 ? x - 1 : 0; ix <= x + 1 && ix < d[0]; ++ix)
      for (int64_t iy = y > 0 ? y - 1 : 0; iy <= y + 1 && iy < d[1]; ++iy)
        for (int64_t iz = z > 0 ? z - 1 : 0; iz <= z + 1 && iz < d[2]; ++iz)
          roi_touch(s.roi_cells, static_cast<size_t>(ix * dx + iy * dy + iz), s.frame_stamp).near |= mask;
  }
}

// Bounding box of tet t: lo, hi (3 each).
inline void tet_box(const CollisionScene& scene, const CollisionState& state, int32_t t,
                    double* lo, double* hi);
// Bounding box of the tet with global nodes n[0..3].
inline void tet_box_of_nodes(const CollisionState& state, const int32_t* n, double* lo, double* hi) {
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
inline void tet_box(const CollisionScene& scene, const CollisionState& state, int32_t t,
                    double* lo, double* hi) {
  tet_box_of_nodes(state, scene.tet_nodes.data() + 4 * static_cast<size_t>(t), lo, hi);
}

// Floats no larger (float_down) / no smaller (float_up) than x: a conservative float box.
// The neighbouring float is taken on the bit pattern (std::nextafter is a library call, and
// this runs 6 times per hashed tet).
inline float float_step(float f, bool up) {
  uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  if (f == 0.0f) {
    bits = up ? 1u : 0x80000001u;  // smallest subnormal of the wanted sign
  } else if ((f > 0.0f) == up) {
    ++bits;  // away from zero (to infinity at the end of the range, still conservative)
  } else {
    --bits;  // towards zero
  }
  std::memcpy(&f, &bits, sizeof f);
  return f;
}
inline float float_down(double x) {
  const float f = static_cast<float>(x);
  return static_cast<double>(f) > x ? float_step(f, false) : f;
}
inline float float_up(double x) {
  const float f = static_cast<float>(x);
  return static_cast<double>(f) < x ? float_step(f, true) : f;
}

// Most cells per axis a tet may occupy (the uniform grid with a huge tet): beyond this the tet
// is dropped and the frame flagged as overflowed. Below 2^17, so cell keys never alias
// within one tet (cell_hash.h).
constexpr int64_t kMaxCellsPerAxis = int64_t(1) << 16;

// Shared tet-hashing stage: `rule(lo, hi)` gives a tet's TetGridBlock and `level_code(block)`
// its grid's level code (level + 64, or 0 for the uniform grid). Visits the tets near a partner (every tet without the region of
// interest), fills state.hashed / blocks and the table, and updates the stats.
template <class Rule, class LevelCode>
void hash_tets_with_rule(const CollisionScene& scene, CollisionState& state, Rule&& rule,
                         LevelCode&& level_code) {
  constexpr uint32_t kNoCell = CollisionState::kNoCell;
  const uint32_t* coarse = state.vertex_coarse.data();
  const uint8_t* enabled = state.tet_enabled.data();
  const int32_t* tet_nodes = scene.tet_nodes.data();
  const bool roi = state.roi_active;
  const uint32_t frame = state.frame_stamp;
  CollisionState::HashedTet* hashed = state.hashed.data();
  CollisionState::TetBlock* blocks = state.blocks.data();
  int32_t nhashed = 0;
  int64_t total = 0;
  std::array<int64_t, 11> histogram{};
  std::array<std::array<uint64_t, 2>, CollisionScene::kMaxObjects> levels{};
  bool overflowed = false;

  const int64_t stride_x = state.roi_dims[1] * state.roi_dims[2], stride_y = state.roi_dims[2];
  int64_t visited = 0;
  auto process = [&](int32_t t, const int32_t* n, uint32_t o, uint32_t partners) {
    ++visited;
    if (!enabled[t]) return;
    const uint32_t c0 = coarse[n[0]], c1 = coarse[n[1]], c2 = coarse[n[2]], c3 = coarse[n[3]];
    if (c0 == kNoCell || c1 == kNoCell || c2 == kNoCell || c3 == kNoCell) return;  // not finite
    // The tet's block of coarse cells (the min / max of its nodes' cells, at most 2 per axis
    // because the cell is at least the tet's extent). Hash the tet only if a partner's query
    // vertex lies in one of them; then record the tet in them for the vertices' lookups.
    int64_t r0[3] = {0, 0, 0}, r1[3] = {0, 0, 0};
    if (roi) {
      const uint32_t shift[3] = {21, 10, 0}, mask[3] = {2047u, 2047u, 1023u};
      for (int k = 0; k < 3; ++k) {
        const uint32_t a = (c0 >> shift[k]) & mask[k], b = (c1 >> shift[k]) & mask[k];
        const uint32_t c = (c2 >> shift[k]) & mask[k], d = (c3 >> shift[k]) & mask[k];
        const uint32_t ab_lo = a < b ? a : b, ab_hi = a < b ? b : a;
        const uint32_t cd_lo = c < d ? c : d, cd_hi = c < d ? d : c;
        r0[k] = ab_lo < cd_lo ? ab_lo : cd_lo;
        r1[k] = ab_hi < cd_hi ? cd_hi : ab_hi;
      }
      uint32_t near = 0;
      for (int64_t x = r0[0]; x <= r1[0]; ++x)
        for (int64_t y = r0[1]; y <= r1[1]; ++y)
          for (int64_t z = r0[2]; z <= r1[2]; ++z) {
            const CollisionState::RoiCell& cell = state.roi_cells[static_cast<size_t>(x * stride_x + y * stride_y + z)];
            if (cell.stamp == frame) near |= cell.vertices;
          }
      if (!(near & partners)) return;
    }
    double lo[3], hi[3];
    tet_box_of_nodes(state, n, lo, hi);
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
      h.box.lo[k] = float_down(lo[k]);
      h.box.hi[k] = float_up(hi[k]);
      b.cell[k] = static_cast<int32_t>(wrap32(block.lowest[k]));
      b.count[k] = static_cast<int32_t>(block.count[k]);
    }
    h.tet = t;
    h.object = static_cast<int32_t>(o);
    for (int k = 0; k < 4; ++k) h.nodes[k] = n[k];
    const uint32_t lc = level_code(block);
    b.code = grid_code(lc, o);
    levels[o][lc >> 6] |= uint64_t(1) << (lc & 63);
    total += block.cells;
    ++histogram[block.cells <= 8 ? static_cast<size_t>(block.cells) : (block.cells <= 64 ? 9u : 10u)];
    if (roi) {
      const uint32_t bit = uint32_t(1) << o, level = uint32_t(1) << level_bit(state, block.level);
      for (int64_t x = r0[0]; x <= r1[0]; ++x)
        for (int64_t y = r0[1]; y <= r1[1]; ++y)
          for (int64_t z = r0[2]; z <= r1[2]; ++z) {
            CollisionState::RoiCell& cell =
                roi_touch(state.roi_cells, static_cast<size_t>(x * stride_x + y * stride_y + z), frame);
            cell.tets |= bit;
            cell.levels |= level;
          }
    }
  };

  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    if (!roi) {
      for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t)
        process(t, tet_nodes + 4 * static_cast<size_t>(t), static_cast<uint32_t>(o), obj.partners);
      continue;
    }
    const int32_t* offsets = scene.owned_tet_offsets.data();
    const int32_t* owned = scene.owned_tets.data();
    const int32_t* owned_nodes = scene.owned_tet_nodes.data();
    for (int32_t v = obj.vertex_offset; v < obj.vertex_offset + obj.nvertex; ++v) {
      if (offsets[v] == offsets[v + 1]) continue;
      const uint32_t c = coarse[v];
      if (c == kNoCell || !(roi_near(state, c) & obj.partners)) continue;
      for (int32_t k = offsets[v]; k < offsets[v + 1]; ++k)
        process(owned[k], owned_nodes + 4 * static_cast<size_t>(k), static_cast<uint32_t>(o), obj.partners);
    }
  }
  state.nhashed = nhashed;
  state.levels_in_use = levels;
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
  // One pass hashes every cell, counts its bucket and keeps (bucket, key) in the scratch
  // arrays, so placing reads them back in order instead of enumerating and hashing again.
  uint32_t* entry_bucket = state.entry_bucket.data();
  uint64_t* entry_key = state.entry_key.data();
  const int64_t scratch = static_cast<int64_t>(state.entry_bucket.size());
  int64_t e = 0;
  for (int32_t i = 0; i < nhashed; ++i) {
    const CollisionState::TetBlock& b = blocks[i];
    for_each_cell(b, [&](int64_t x, int64_t y, int64_t z) {
      const uint32_t bucket = cell_bucket(b.code, x, y, z, bits);
      table.count(bucket);
      if (e < scratch) {
        entry_bucket[e] = bucket;
        entry_key[e] = cell_key(b.code, x, y, z);
      }
      ++e;
    });
  }
  // end_counting fails (overflow) whenever e exceeds the table's capacity, which the scratch
  // arrays match, so every placed entry was kept.
  if (table.end_counting()) {
    e = 0;
    for (int32_t i = 0; i < nhashed; ++i) {
      const CollisionState::TetBlock& b = blocks[i];
      const CellHashTable::Box& box = hashed[i].box;
      const int64_t cells = int64_t(b.count[0]) * b.count[1] * b.count[2];
      for (int64_t c = 0; c < cells; ++c, ++e) table.place(entry_bucket[e], entry_key[e], i, box);
    }
  } else {
    st.overflowed = true;
  }
  st.tets_hashed = nhashed;
  st.tets_visited = visited;
  st.hash_entries = table.size();
  uint64_t any_level[2] = {0, 0};
  for (const auto& l : levels) {
    any_level[0] |= l[0];
    any_level[1] |= l[1];
  }
  st.levels_used = __builtin_popcountll(any_level[0]) + __builtin_popcountll(any_level[1]);
}

}  // namespace vessel::collision::detail
