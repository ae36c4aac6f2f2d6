#include "runtime/collision/spatial_hash.h"

#include <cmath>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/detect_common.h"

namespace vessel::collision {

namespace {

inline int clamp_level(int l) { return l < kMinLevel ? kMinLevel : (l > kMaxLevel ? kMaxLevel : l); }

TetGridBlock block_at_level(const double* lo, const double* hi, int level) {
  TetGridBlock b;
  b.level = level;
  const double inv = power_of_two(-level);  // exact
  b.cells = 1;
  for (int k = 0; k < 3; ++k) {
    b.lowest[k] = floor_to_cell(lo[k] * inv);
    b.count[k] = floor_to_cell(hi[k] * inv) - b.lowest[k] + 1;
    b.cells *= b.count[k];
  }
  return b;
}

}  // namespace

TetGridBlock adaptive_tet_block(const double* lo, const double* hi) {
  double extent = 0.0;
  for (int k = 0; k < 3; ++k) extent = hi[k] - lo[k] > extent ? hi[k] - lo[k] : extent;
  if (!(extent > 0.0)) return TetGridBlock{};  // all four nodes coincide: contains nothing
  // 2^l0 is the smallest power of two >= extent.
  const int l0 = clamp_level(ceil_log2(extent));
  // Choose the level on cell indices of the finest candidate: a coarser level's indices are
  // arithmetic right shifts (floor division by 2^k). The chosen block is then computed directly
  // at its level, the same way a vertex computes its cell, so hashing and lookup agree exactly
  // even where indices are clamped.
  const int finest = clamp_level(l0 - 3);
  const double inv = power_of_two(-finest);
  int64_t c_lo[3], c_hi[3];
  for (int k = 0; k < 3; ++k) {
    c_lo[k] = floor_to_cell(lo[k] * inv);
    c_hi[k] = floor_to_cell(hi[k] * inv);
  }
  int chosen = l0;
  for (int level = finest; level <= clamp_level(l0 + 1); ++level) {
    const int s = level - finest;
    const int64_t cells = ((c_hi[0] >> s) - (c_lo[0] >> s) + 1) *
                          ((c_hi[1] >> s) - (c_lo[1] >> s) + 1) *
                          ((c_hi[2] >> s) - (c_lo[2] >> s) + 1);
    if (cells < 8) {
      chosen = level;
      break;
    }
  }
  TetGridBlock b = block_at_level(lo, hi, chosen);
  // Guard for the fallback: l0 covers the largest extent in at most 2 cells per axis unless
  // the extent's rounding pushed it just past 2^l0; then one level coarser certainly does.
  if (b.cells > 8 && chosen < kMaxLevel) b = block_at_level(lo, hi, chosen + 1);
  return b;
}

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
  const uint64_t* keys = table.keys();
  const CellHashTable::Box* boxes = table.boxes();
  const int32_t* items = table.items();
  const CollisionState::HashedTet* hashed = state.hashed.data();
  const uint32_t* coarse = state.vertex_coarse.data();
  const int32_t* query = scene.query_vertices.data();
  const int32_t* tet_nodes = scene.tet_nodes.data();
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
          if (keys[i] != key) continue;
          ++candidates;
          // The entry's conservative float box first: contiguous memory, no gathers.
          const CellHashTable::Box& b = boxes[i];
          if (px < b.lo[0] || px > b.hi[0] || py < b.lo[1] || py > b.hi[1] || pz < b.lo[2] || pz > b.hi[2])
            continue;
          const CollisionState::HashedTet& h = hashed[items[i]];
          if (h.object == object && detail::skip_same_object(scene, v, h.tet)) continue;
          detail::test_candidate(tet_nodes, x, v, h.tet, sink);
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
