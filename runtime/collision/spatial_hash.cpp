#include "runtime/collision/spatial_hash.h"

#include <cmath>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/detect_common.h"

namespace vessel::collision {

void hash_tets_adaptive(const CollisionScene& scene, CollisionState& state) {
  auto level_code = [](const TetGridBlock& b, uint32_t) __attribute__((always_inline)) {
    return static_cast<uint32_t>(b.level + 64);
  };
  if (state.capacity.level_rule == LevelRule::axis) {
    // This frame's per-axis deltas per object: their scaled factors and their bits of the code.
    const size_t nobject = scene.objects.size();
    int delta[CollisionScene::kMaxObjects][3];
    double inv_scaled[CollisionScene::kMaxObjects][3];
    uint32_t delta_code[CollisionScene::kMaxObjects];
    double inv_cell[CollisionScene::kMaxObjects][3];
    // A cell scale below 1 (at least 1/2) allows 3 cells per axis (27 per tet): only while the
    // tets that can be hashed this frame (those of the clusters meeting the region) fit the
    // table at that count; otherwise scale 1 this frame.
    int64_t bound = 0;
    for (size_t o = 0; o < nobject; ++o) bound += state.active_tets[o] * (state.cell_scale_step[o] < 0 ? 27 : 8);
    const bool finer_fits = bound <= static_cast<int64_t>(state.pending.size());
    static constexpr double kQuarterOctave[4] = {1.0, 0.84089641525371454, 0.70710678118654752, 0.59460355750136054};
    for (size_t o = 0; o < nobject; ++o) {
      const int step = state.cell_scale_step[o] < 0 && !finer_fits ? 0 : state.cell_scale_step[o];
      // 2^(-step / 4): an exact power of two times a quarter-octave constant.
      state.cell_inv_scale[o] = kQuarterOctave[step & 3] * power_of_two(-(step >> 2));
      for (int k = 0; k < 3; ++k) {
        delta[o][k] = state.axis_delta[3 * o + static_cast<size_t>(k)];
        inv_scaled[o][k] = axis_scaled_factor(state.level_inv_base[3 * o + static_cast<size_t>(k)], delta[o][k]);
        inv_cell[o][k] =
            axis_cell_factor(state.level_inv_base[3 * o + static_cast<size_t>(k)], delta[o][k], state.cell_inv_scale[o]);
      }
      delta_code[o] = axis_delta_bits(delta[o]);
    }
    detail::hash_tets_with_rule(
        scene, state,
        [&](const double* lo, const double* hi, uint32_t o) __attribute__((always_inline)) {
          return axis_tet_block(lo, hi, inv_scaled[o], delta[o], inv_cell[o]);
        },
        [&](const TetGridBlock& b, uint32_t o) __attribute__((always_inline)) {
          return static_cast<uint32_t>(b.level + 64) | delta_code[o];
        });
  } else if (state.capacity.level_rule == LevelRule::extent) {
    detail::hash_tets_with_rule(
        scene, state,
        [](const double* lo, const double* hi, uint32_t) __attribute__((always_inline)) { return extent_tet_block(lo, hi); },
        level_code);
  } else {
    detail::hash_tets_with_rule(
        scene, state,
        [](const double* lo, const double* hi, uint32_t) __attribute__((always_inline)) { return adaptive_tet_block(lo, hi); },
        level_code);
  }
}

void update_axis_rule(const CollisionScene& scene, CollisionState& state) {
  const size_t nobject = scene.objects.size();
  // The deltas: per object, the rounded mean anisotropy of up to 64 of the tets hashed this
  // frame, evenly spread over them (deterministic; a tube stretched along x gets finer cells
  // across as it stretches).
  int64_t sum[CollisionScene::kMaxObjects][4] = {};  // per axis, and the tets sampled
  const int32_t n = state.nhashed;
  const int32_t stride = n > 64 ? n / 64 : 1;
  for (int32_t i = 0; i < n; i += stride) {
    const CollisionState::HashedTet& h = state.hashed[static_cast<size_t>(i)];
    double lo[3], hi[3];
    detail::tet_box_of_nodes(state, h.nodes, lo, hi);
    int natural[3];
    axis_anisotropy(lo, hi, state.level_inv_base.data() + 3 * static_cast<size_t>(h.object), natural);
    int64_t* s = sum[static_cast<size_t>(h.object)];
    for (int k = 0; k < 3; ++k) s[k] += natural[k];
    ++s[3];
  }
  for (size_t o = 0; o < nobject; ++o) {
    if (sum[o][3] == 0) continue;
    for (int k = 0; k < 3; ++k)
      state.axis_delta[3 * o + static_cast<size_t>(k)] = static_cast<int32_t>((2 * sum[o][k] + sum[o][3]) / (2 * sum[o][3]));
  }
  // The cell scale: a finer cell trades entries for candidates. With x the cell over the tets'
  // extent, entries per tet go as (1 + 1/x)^3 and candidates per lookup as (x + 1)^3 times the
  // partners' vertex density, so the frame's cost, entries x C_e + candidates x C_c, is least
  // where (candidate cost) / (entry cost) = 1 / x. A typical tet has x = 1.41 2^(step / 4)
  // (the base puts it in the middle of its level); a quarter octave changes that balance about
  // 2-fold, so the step moves only when the balance times x is off by more than 2 either way
  // (no oscillation). C_e / C_c = 4: an entry (rule, enumeration, count, place) costs 20-35
  // instructions, a candidate scanned about 10, and the entries' scattered writes miss the cache
  // more (measured: C_e / C_c from 2 to 6 gives the same instructions within 1% on the
  // benchmark scenes).
  constexpr double kEntryOverCandidate = 4.0;
  constexpr int kMinStep = -4, kMaxStep = 8;
  for (size_t o = 0; o < nobject; ++o) {
    const int64_t entries = state.object_entries[o], candidates = state.object_candidates[o];
    if (entries == 0) continue;
    const double x = 1.41 / state.cell_inv_scale[o];
    const double balance = static_cast<double>(candidates) / (kEntryOverCandidate * static_cast<double>(entries)) * x;
    int32_t& step = state.cell_scale_step[o];
    if (balance > 2.0 && step > kMinStep) --step;
    else if (balance < 0.5 && step < kMaxStep) ++step;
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
  int64_t object_candidates[CollisionScene::kMaxObjects] = {};
  detail::ContactSink sink(state);
  // The grids a vertex of one object visits: each grid in use of each partner object (at most
  // one per hashed tet, so grid_refs holds them all).
  CollisionState::GridRef* grid = state.grid_refs.data();
  const size_t max_grids = state.grid_refs.size();
  const bool per_axis = adaptive && state.capacity.level_rule == LevelRule::axis;
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const int32_t object = static_cast<int32_t>(o);
    const uint32_t partners = obj.partners;
    int ngrid = 0;
    for (uint32_t b = 0; b < scene.objects.size(); ++b) {
      if (!(partners >> b & 1u)) continue;
      const double* inv_base = state.level_inv_base.data() + 3 * static_cast<size_t>(b);
      for (uint32_t c = 0; c < 128; ++c) {
        for (uint64_t deltas = state.grids_in_use[128 * b + c]; deltas != 0; deltas &= deltas - 1) {
          const uint32_t lc = c | static_cast<uint32_t>(__builtin_ctzll(deltas)) << 7;
          if (static_cast<size_t>(ngrid) >= max_grids) break;  // cannot happen: one grid per hashed tet at most
          CollisionState::GridRef& g = grid[ngrid++];
          for (int k = 0; k < 3; ++k)
            g.inv[k] = !adaptive ? 1.0 / state.uniform_cell_mm
                                 : (per_axis ? axis_grid_factor(inv_base, state.cell_inv_scale[b], lc, k)
                                             : power_of_two(-(static_cast<int>(c) - 64)));
          g.bit = detail::level_code_bit(lc);
          g.code = grid_code(lc, b);
          g.object = b;
        }
      }
    }
    if (ngrid == 0) continue;
    // One query vertex v: levels_here are the level bits it must visit.
    auto lookup = [&](int32_t v, uint64_t levels_here) {
      const double* p = x + 3 * static_cast<size_t>(v);
      const double px = p[0], py = p[1], pz = p[2];
      ++queried;
      for (int l = 0; l < ngrid; ++l) {
        const CollisionState::GridRef& g = grid[l];
        if (!(levels_here & g.bit)) continue;
        // The same t = x * inv as the tets' cells and quantized boxes (detect_common.h).
        const double tx = px * g.inv[0], ty = py * g.inv[1], tz = pz * g.inv[2];
        const int64_t fx = floor_to_cell(tx), fy = floor_to_cell(ty), fz = floor_to_cell(tz);
        const int64_t cx = detail::wrap32(fx), cy = detail::wrap32(fy), cz = detail::wrap32(fz);
        const uint64_t key = cell_key(g.code, cx, cy, cz);
        const uint32_t bucket = cell_bucket(g.code, cx, cy, cz, bits);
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
        object_candidates[g.object] += int64_t(end - begin) - other_cells;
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
    const int32_t* query_cell = state.query_fine_cell.data();
    for (int32_t i = 0; i < state.nactive; ++i) {
      const size_t c = static_cast<size_t>(state.active_clusters[static_cast<size_t>(i)]);
      const CollisionScene::Cluster& cl = scene.clusters[c];
      if (cl.object != object || cl.query_begin == cl.query_end) continue;
      // The cluster's box holds its vertices: if it covers no partner's tet mark, none does.
      const double* box = state.cluster_own_box.data() + 6 * c;
      if (!detail::boxes_overlap(state.region_lo, state.region_hi, box) ||
          !detail::fine_box_marked(state, fine_tets, box, box + 3, partners))
        continue;
      // Each vertex's fine cell, from the region stage (-1: not valid or outside the region).
      for (int32_t k = cl.query_begin; k < cl.query_end; ++k) {
        const int32_t cell = query_cell[k];
        if (cell < 0) continue;
        if (fine_tets[cell] & partners) lookup(cluster_queries[k], fine_levels[cell]);
      }
    }
  }
  sink.flush(state);
  for (size_t o = 0; o < scene.objects.size(); ++o) state.object_candidates[o] = object_candidates[o];
  state.stats.vertices_queried += queried;
  state.stats.cell_lookups += lookups;
  state.stats.candidate_pairs += candidates;
}

}  // namespace vessel::collision
