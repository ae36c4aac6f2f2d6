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
  const double inv = std::ldexp(1.0, -level);  // exact power of two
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
  for (int k = 0; k < 3; ++k) extent = std::fmax(extent, hi[k] - lo[k]);
  if (!(extent > 0.0)) return TetGridBlock{};  // all four nodes coincide: contains nothing
  // 2^l0 is the smallest power of two >= extent: frexp gives extent = m 2^e, m in [0.5, 1).
  int e = 0;
  const double m = std::frexp(extent, &e);
  const int l0 = clamp_level(m == 0.5 ? e - 1 : e);
  // Choose the level on cell indices of the finest candidate: a coarser level's indices are
  // arithmetic right shifts (floor division by 2^k). The chosen block is then computed directly
  // at its level, the same way a vertex computes its cell, so hashing and lookup agree exactly
  // even where indices are clamped.
  const int finest = clamp_level(l0 - 3);
  const double inv = std::ldexp(1.0, -finest);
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
  // The levels to visit: every level in use (adaptive) or the single uniform level.
  double inv_cell[128];
  uint32_t code[128];
  int nlevel = 0;
  if (adaptive) {
    for (uint32_t c = 0; c < 128; ++c) {
      if (state.levels_in_use[c >> 6] >> (c & 63) & 1u) {
        inv_cell[nlevel] = std::ldexp(1.0, -(static_cast<int>(c) - 64));
        code[nlevel++] = c;
      }
    }
  } else if (state.ntet_cells > 0) {
    inv_cell[0] = 1.0 / state.uniform_cell_mm;
    code[0] = 0;
    nlevel = 1;
  }
  if (nlevel == 0) return;

  DetectStats& st = state.stats;
  const CellHashTable& table = state.table;
  const int bits = table.bits();
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const int32_t object = static_cast<int32_t>(o);
    for (int32_t q = obj.query_begin; q < obj.query_end; ++q) {
      const int32_t v = scene.query_vertices[static_cast<size_t>(q)];
      if (!state.vertex_valid[static_cast<size_t>(v)]) continue;
      const double* p = detail::node_position(state, v);
      if (state.roi_active &&
          !(state.roi_tet_objects[static_cast<size_t>(detail::roi_cell_of(state, p))] & obj.partners))
        continue;
      ++st.vertices_queried;
      for (int l = 0; l < nlevel; ++l) {
        const int64_t x = detail::wrap32(floor_to_cell(p[0] * inv_cell[l]));
        const int64_t y = detail::wrap32(floor_to_cell(p[1] * inv_cell[l]));
        const int64_t z = detail::wrap32(floor_to_cell(p[2] * inv_cell[l]));
        const uint64_t key = cell_key(code[l], x, y, z);
        ++st.cell_lookups;
        for (int32_t e = table.head(cell_bucket(code[l], x, y, z, bits)); e >= 0;) {
          const CellHashTable::Entry& entry = table.entry(e);
          e = entry.next;
          if (entry.key != key) continue;
          const int32_t t = entry.item;
          const int32_t tet_object = scene.tet_object[static_cast<size_t>(t)];
          if (!(obj.partners >> tet_object & 1u)) continue;
          if (tet_object == object && detail::skip_same_object(scene, v, t)) continue;
          ++st.candidate_pairs;
          detail::test_candidate(scene, state, v, t);
        }
      }
    }
  }
}

}  // namespace vessel::collision
