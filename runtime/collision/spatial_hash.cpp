#include "runtime/collision/spatial_hash.h"

#include <cmath>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/detect_common.h"

namespace vessel::collision {

void hash_tets_adaptive(const CollisionScene& scene, CollisionState& state) {
  auto level_code = [](const TetGridBlock& b) { return static_cast<uint32_t>(b.level + 64); };
  auto inv_cell = [](const TetGridBlock& b) { return power_of_two(-b.level); };
  if (state.capacity.level_rule == LevelRule::extent) {
    detail::hash_tets_with_rule(
        scene, state, [](const double* lo, const double* hi) __attribute__((always_inline)) { return extent_tet_block(lo, hi); }, level_code,
        inv_cell);
  } else {
    detail::hash_tets_with_rule(
        scene, state, [](const double* lo, const double* hi) __attribute__((always_inline)) { return adaptive_tet_block(lo, hi); }, level_code,
        inv_cell);
  }
}

namespace {
// The next entry of the bucket range [i, end) with the cell key `key` whose quantized box holds
// the point (complemented point word `complement`; end if none); entries of other cells met on
// the way are counted in `other_cells`. A separate function so that the scan, which sees most
// candidates, runs with everything in registers.
inline uint32_t next_box_hit(const QuantizedCellTable::Entry* entries, uint32_t i, uint32_t end, uint64_t key,
                             uint64_t complement, int64_t& other_cells) {
  const QuantizedCellTable::Entry* e = entries + i;
  const QuantizedCellTable::Entry* const last = entries + end;
  int64_t other = 0;
  for (; e != last; ++e) {
    if (e->key != key) {
      ++other;
      continue;
    }
    if (box_word_contains_complement(e->box, complement)) break;
  }
  other_cells += other;
  return static_cast<uint32_t>(e - entries);
}
}  // namespace

void query_grid(const CollisionScene& scene, CollisionState& state, bool adaptive) {
  const QuantizedCellTable& table = state.table;
  if (table.size() == 0) return;
  const int bits = table.bits();
  const uint32_t* offsets = table.offsets();
  const QuantizedCellTable::Entry* entries = table.entries();
  const CollisionState::HashedTet* hashed = state.hashed.data();
  const uint8_t* valid = state.vertex_valid.data();
  const int32_t* query = scene.query_vertices.data();
  const double* x = state.positions.data();
  const bool roi = state.roi_active;
  const uint32_t* fine_tets = state.fine_tets.data();
  const uint8_t* fine_levels = state.fine_levels.data();
  int64_t queried = 0, lookups = 0, candidates = 0;
  detail::ContactSink sink(state);
  // The grids a vertex of one object visits: each level in use of each partner object.
  constexpr int kMaxGrids = 256;
  double inv_cell[kMaxGrids];
  uint32_t code[kMaxGrids];
  uint64_t level_mask[kMaxGrids];  // the grid's bit in fine_levels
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
        level_mask[ngrid] = detail::level_code_bit(c);
        code[ngrid++] = grid_code(c, b);
      }
    }
    if (ngrid == 0) continue;
    // One query vertex v: levels_here are the level bits it must visit.
    auto lookup = [&](int32_t v, uint64_t levels_here) {
      const double* p = x + 3 * static_cast<size_t>(v);
      const double px = p[0], py = p[1], pz = p[2];
      ++queried;
      for (int l = 0; l < ngrid; ++l) {
        if (!(levels_here & level_mask[l])) continue;
        // The same t = x * inv as the tets' cells and quantized boxes (detect_common.h).
        const double tx = px * inv_cell[l], ty = py * inv_cell[l], tz = pz * inv_cell[l];
        const int64_t fx = floor_to_cell(tx), fy = floor_to_cell(ty), fz = floor_to_cell(tz);
        const int64_t cx = detail::wrap32(fx), cy = detail::wrap32(fy), cz = detail::wrap32(fz);
        const uint64_t key = cell_key(code[l], cx, cy, cz);
        const uint32_t bucket = cell_bucket(code[l], cx, cy, cz, bits);
        // The point's word in its own cell: an entry of this key was quantized in the same
        // cell, so the word test is the quantized box test (cell_hash.h).
        const uint64_t word = point_word_complement(point_word(quantize_in_cell(tx, static_cast<double>(fx)),
                                                               quantize_in_cell(ty, static_cast<double>(fy)),
                                                               quantize_in_cell(tz, static_cast<double>(fz))));
        ++lookups;
        const uint32_t begin = offsets[bucket], end = offsets[bucket + 1];
        int64_t other_cells = 0;  // entries of other cells sharing the bucket (rare)
        // The quantized box test: three integer operations; most candidates fail it.
        for (uint32_t i = next_box_hit(entries, begin, end, key, word, other_cells); i < end;
             i = next_box_hit(entries, i + 1, end, key, word, other_cells)) {
          const CollisionState::HashedTet& h = hashed[entries[i].item];
          if (h.object == object && detail::skip_same_object(scene, v, h.tet)) continue;
          detail::test_candidate_nodes(h.nodes, x, v, h.tet, sink);
        }
        candidates += int64_t(end - begin) - other_cells;
      }
    };
    if (!roi) {
      for (int32_t q = obj.query_begin; q < obj.query_end; ++q) {
        const int32_t v = query[q];
        if (valid[v]) lookup(v, ~uint64_t(0));
      }
      continue;
    }
    const int32_t* cluster_queries = scene.cluster_queries.data();
    for (int32_t i = 0; i < state.nactive; ++i) {
      const size_t c = static_cast<size_t>(state.active_clusters[static_cast<size_t>(i)]);
      const CollisionScene::Cluster& cl = scene.clusters[c];
      if (cl.object != object || cl.query_begin == cl.query_end) continue;
      // The cluster's box holds its vertices: if it covers no partner's tet mark, none does.
      const double* box = state.cluster_own_box.data() + 6 * c;
      if (!detail::boxes_overlap(state.region_lo, state.region_hi, box) ||
          !detail::fine_box_marked(state, fine_tets, box, box + 3, partners))
        continue;
      for (int32_t k = cl.query_begin; k < cl.query_end; ++k) {
        const int32_t v = cluster_queries[k];
        const double* p = x + 3 * static_cast<size_t>(v);
        if (!valid[v] || !detail::boxes_overlap(p, p, state.region_lo, state.region_hi)) continue;
        const size_t cell = detail::fine_cell(state, p);
        if (fine_tets[cell] & partners) lookup(v, fine_levels[cell]);
      }
    }
  }
  sink.flush(state);
  state.stats.vertices_queried += queried;
  state.stats.cell_lookups += lookups;
  state.stats.candidate_pairs += candidates;
}

}  // namespace vessel::collision
