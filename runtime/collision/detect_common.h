// Internal to runtime/collision: the rules every detection method shares, so that the adaptive
// hash, the uniform hash and brute force differ only in which candidates they propose.
#pragma once

#include <algorithm>
#include <cstdint>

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

// The broad phase proposed (v, t), objects already known to be partners and the skip rule
// already applied: run the narrow phase and record a contact (or flag the overflow when the
// contact capacity is exhausted). The caller counts candidates.
inline void test_candidate(const CollisionScene& scene, CollisionState& state, int32_t v,
                           int32_t t) {
  const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
  const double* p = node_position(state, v);
  const double* a = node_position(state, n[0]);
  const double* b = node_position(state, n[1]);
  const double* c = node_position(state, n[2]);
  const double* d = node_position(state, n[3]);
  if (!point_in_box_of_tet(p, a, b, c, d)) return;
  ++state.stats.narrow_phase_tests;
  if (!point_in_closed_tet_exact(p, a, b, c, d)) return;
  if (state.ncontact >= static_cast<int32_t>(state.contact_vertex.size())) {
    state.stats.overflowed = true;
    return;
  }
  state.contact_vertex[static_cast<size_t>(state.ncontact)] = v;
  state.contact_tet[static_cast<size_t>(state.ncontact)] = t;
  ++state.ncontact;
}

// Cell coordinates enter the table wrapped to 32 bits, identically for tets and vertices.
inline int64_t wrap32(int64_t c) { return static_cast<int32_t>(static_cast<uint32_t>(c)); }

// --- region of interest --------------------------------------------------------------------
// A dense coarse grid over the nodes of the objects in pairs (power-of-two cells, so a cell
// index is an exact floor). Per cell: the objects whose query vertices lie in it, and the
// objects whose hashed tets overlap it. A tet of object B is hashed only if its box overlaps a
// cell holding query vertices of one of B's partners; a vertex of A looks itself up only if its
// cell is overlapped by a hashed tet of one of A's partners. Exact: a vertex inside a tet lies in
// the tet's box, and floor is monotone, so its coarse cell is among those the box overlaps.

inline int64_t roi_axis(const CollisionState& s, double x, int k) {
  int64_t c = floor_to_cell(x * s.roi_inv_cell) - s.roi_base[k];
  if (c < 0) c = 0;  // cannot happen for nodes inside the bounds; kept as a guard
  if (c >= s.roi_dims[k]) c = s.roi_dims[k] - 1;
  return c;
}
inline int64_t roi_index(const CollisionState& s, int64_t x, int64_t y, int64_t z) {
  return (x * s.roi_dims[1] + y) * s.roi_dims[2] + z;
}
inline int64_t roi_cell_of(const CollisionState& s, const double* p) {
  return roi_index(s, roi_axis(s, p[0], 0), roi_axis(s, p[1], 1), roi_axis(s, p[2], 2));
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

// Most cells per axis a tet may occupy (the uniform grid with a huge tet): beyond this the tet
// is dropped and the frame flagged as overflowed. Far below 2^19, so cell keys never alias
// within one tet (cell_hash.h).
constexpr int64_t kMaxCellsPerAxis = int64_t(1) << 16;

// Shared tet-hashing stage: `rule(lo, hi)` gives the tet's TetGridBlock; `level_code(block)`
// its key's level code. Fills state.tet_cells and the table, updates the stats.
template <class Rule, class LevelCode>
void hash_tets_with_rule(const CollisionScene& scene, CollisionState& state, Rule&& rule,
                         LevelCode&& level_code) {
  DetectStats& st = state.stats;
  state.ntet_cells = 0;
  state.levels_in_use[0] = state.levels_in_use[1] = 0;
  int64_t total = 0;
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const uint32_t bit = uint32_t(1) << o;
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
      if (!tet_usable(scene, state, t)) continue;
      double lo[3], hi[3];
      tet_box(scene, state, t, lo, hi);
      int64_t r0[3] = {0, 0, 0}, r1[3] = {0, 0, 0};
      if (state.roi_active) {
        for (int k = 0; k < 3; ++k) {
          r0[k] = roi_axis(state, lo[k], k);
          r1[k] = roi_axis(state, hi[k], k);
        }
        uint32_t near = 0;
        for (int64_t x = r0[0]; x <= r1[0]; ++x)
          for (int64_t y = r0[1]; y <= r1[1]; ++y)
            for (int64_t z = r0[2]; z <= r1[2]; ++z)
              near |= state.roi_vertex_objects[static_cast<size_t>(roi_index(state, x, y, z))];
        if (!(near & obj.partners)) continue;
      }
      const TetGridBlock block = rule(lo, hi);
      if (block.cells == 0) continue;
      if (block.count[0] > kMaxCellsPerAxis || block.count[1] > kMaxCellsPerAxis ||
          block.count[2] > kMaxCellsPerAxis) {
        st.overflowed = true;
        continue;
      }
      CollisionState::TetCells& tc = state.tet_cells[static_cast<size_t>(state.ntet_cells++)];
      tc.tet = t;
      for (int k = 0; k < 3; ++k) {
        tc.cell[k] = static_cast<int32_t>(wrap32(block.lowest[k]));
        tc.count[k] = static_cast<int32_t>(block.count[k]);
      }
      tc.level_code = level_code(block);
      state.levels_in_use[tc.level_code >> 6] |= uint64_t(1) << (tc.level_code & 63);
      total += block.cells;
      ++st.cells_per_tet[block.cells <= 8 ? static_cast<size_t>(block.cells)
                                          : (block.cells <= 64 ? 9u : 10u)];
      if (state.roi_active) {
        for (int64_t x = r0[0]; x <= r1[0]; ++x)
          for (int64_t y = r0[1]; y <= r1[1]; ++y)
            for (int64_t z = r0[2]; z <= r1[2]; ++z)
              state.roi_tet_objects[static_cast<size_t>(roi_index(state, x, y, z))] |= bit;
      }
    }
  }
  CellHashTable& table = state.table;
  table.begin_frame(table.bits_for(total, state.capacity.buckets_per_entry));
  const int bits = table.bits();
  for (int32_t i = 0; i < state.ntet_cells; ++i) {
    const CollisionState::TetCells& tc = state.tet_cells[static_cast<size_t>(i)];
    for (int32_t dx = 0; dx < tc.count[0]; ++dx) {
      const int64_t x = wrap32(int64_t(tc.cell[0]) + dx);
      for (int32_t dy = 0; dy < tc.count[1]; ++dy) {
        const int64_t y = wrap32(int64_t(tc.cell[1]) + dy);
        for (int32_t dz = 0; dz < tc.count[2]; ++dz) {
          const int64_t z = wrap32(int64_t(tc.cell[2]) + dz);
          if (!table.insert(cell_bucket(tc.level_code, x, y, z, bits),
                            cell_key(tc.level_code, x, y, z), tc.tet)) {
            st.overflowed = true;
          }
        }
      }
    }
  }
  st.tets_hashed = state.ntet_cells;
  st.hash_entries = table.size();
  int levels = 0;
  for (uint64_t w : state.levels_in_use) levels += __builtin_popcountll(w);
  st.levels_used = levels;
}

}  // namespace vessel::collision::detail
