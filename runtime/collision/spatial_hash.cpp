#include "runtime/collision/spatial_hash.h"

#include <cmath>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/detect_common.h"

namespace vessel::collision {

void hash_tets_adaptive(const CollisionScene& scene, CollisionState& state) {
  detail::hash_tets_with_rule(
      scene, state, [](const double* lo, const double* hi) { return adaptive_tet_block(lo, hi); },
      [](const TetGridBlock& b) { return static_cast<uint32_t>(b.level + 64); });
}

void query_grid(const CollisionScene& scene, CollisionState& state, bool adaptive) {
  const CellHashTable& table = state.table;
  if (table.size() == 0) return;
  const int bits = table.bits();
  const uint32_t* offsets = table.offsets();
  const CellHashTable::Entry* entries = table.entries();
  const CollisionState::HashedTet* hashed = state.hashed.data();
  const uint32_t* coarse = state.vertex_coarse.data();
  const int32_t* query = scene.query_vertices.data();
  const double* x = state.positions.data();
  const bool roi = state.roi_active;
  int64_t queried = 0, lookups = 0, candidates = 0;
  detail::ContactSink sink(state);
  // The grids a vertex of one object visits: each level in use of each partner object.
  constexpr int kMaxGrids = 256;
  double inv_cell[kMaxGrids];
  uint32_t code[kMaxGrids];
  uint32_t level_mask[kMaxGrids];  // the grid's bit in RoiCell::levels
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const int32_t object = static_cast<int32_t>(o);
    const uint32_t partners = obj.partners;
    int ngrid = 0;
    for (uint32_t b = 0; b < scene.objects.size(); ++b) {
      if (!(partners >> b & 1u)) continue;
      for (uint32_t c = 0; c < 128 && ngrid < kMaxGrids; ++c) {
        if (!(state.levels_in_use[b][c >> 6] >> (c & 63) & 1u)) continue;
        const int level = adaptive ? static_cast<int>(c) - 64 : 0;
        inv_cell[ngrid] = adaptive ? power_of_two(-level) : 1.0 / state.uniform_cell_mm;
        level_mask[ngrid] = uint32_t(1) << detail::level_bit(state, level);
        code[ngrid++] = grid_code(c, b);
      }
    }
    if (ngrid == 0) continue;
    for (int32_t q = obj.query_begin; q < obj.query_end; ++q) {
      const int32_t v = query[q];
      const uint32_t c = coarse[v];
      if (c == CollisionState::kNoCell) continue;
      uint32_t levels_here = ~0u;
      if (roi) {
        const CollisionState::RoiCell* cell = detail::roi_fine(state, c);
        if (!cell || !(cell->tets & partners)) continue;
        levels_here = cell->levels;
      }
      const double* p = x + 3 * static_cast<size_t>(v);
      const double px = p[0], py = p[1], pz = p[2];
      // The point as a float interval [lo, hi] containing it: comparing it with the entries'
      // outward-rounded float boxes rejects only points outside the tet's true box (if
      // box_lo <= p <= box_hi then float box lo <= p <= p_hi and p_lo <= p <= float box hi).
      const float px_lo = detail::float_down(px), px_hi = detail::float_up(px);
      const float py_lo = detail::float_down(py), py_hi = detail::float_up(py);
      const float pz_lo = detail::float_down(pz), pz_hi = detail::float_up(pz);
      ++queried;
      for (int l = 0; l < ngrid; ++l) {
        if (!(levels_here & level_mask[l])) continue;
        const int64_t cx = detail::wrap32(floor_to_cell(px * inv_cell[l]));
        const int64_t cy = detail::wrap32(floor_to_cell(py * inv_cell[l]));
        const int64_t cz = detail::wrap32(floor_to_cell(pz * inv_cell[l]));
        const uint64_t key = cell_key(code[l], cx, cy, cz);
        const uint32_t bucket = cell_bucket(code[l], cx, cy, cz, bits);
        ++lookups;
        for (uint32_t i = offsets[bucket], end = offsets[bucket + 1]; i < end; ++i) {
          const CellHashTable::Entry& entry = entries[i];
          if (entry.key != key) continue;
          ++candidates;
          // The entry's conservative float box first: contiguous memory, no gathers.
          // Evaluated without short-circuits: most candidates fail it, unpredictably.
          const CellHashTable::Box& b = entry.box;
          const bool inside = (px_hi >= b.lo[0]) & (px_lo <= b.hi[0]) & (py_hi >= b.lo[1]) &
                              (py_lo <= b.hi[1]) & (pz_hi >= b.lo[2]) & (pz_lo <= b.hi[2]);
          if (!inside) continue;
          const CollisionState::HashedTet& h = hashed[entry.item];
          if (h.object == object && detail::skip_same_object(scene, v, h.tet)) continue;
          detail::test_candidate_nodes(h.nodes, x, v, h.tet, sink);
        }
      }
    }
  }
  sink.flush(state);
  state.stats.vertices_queried += queried;
  state.stats.cell_lookups += lookups;
  state.stats.candidate_pairs += candidates;
}

}  // namespace vessel::collision
