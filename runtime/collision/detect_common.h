// Internal to runtime/collision: the rules every detection method shares, so that the adaptive
// hash, the uniform hash and brute force differ only in which candidates they propose.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

// --- region of interest: two-level culling ---------------------------------------------------
// The paper hashes every tet every step; at 2 x 50k tets that alone costs more than the frame
// budget, so tets and vertices far from any partner are never touched. Exactly:
//  1. Clusters. The mesh is split once into clusters of about 32 tets grown on the topology
//     (CollisionScene::clusters). Per frame each cluster's box is the box of its valid nodes, so
//     it contains its tets' boxes and its query vertices.
//  2. The region R: the union over ordered pairs (a, b) of box(a's query vertices) intersected
//     with box(b's nodes). A vertex of a inside a tet of b lies in both. Clusters whose box
//     misses R are skipped whole (their tets cannot hold, and their vertices cannot be in, a
//     partner's element that matters).
//  3. A fine grid over R (power-of-two cells of about a mean edge; a cell of a point is the
//     monotone floor(x * inv) - base). Query vertices in R mark their cell with their object.
//     A tet is hashed only if its box, clamped to R, covers a cell marked by a partner: a
//     partner vertex inside the tet is in R and in the tet's box, so its cell is in that range
//     (clamping to R's cells is monotone and keeps every cell of a point of R). The hashed tet
//     marks the same cells with its object and grid level.
//  4. A query vertex in R looks itself up only if its cell is marked by a partner's hashed tet,
//     and only at the grid levels recorded there (Eitz and Lixu's "levels in use", per cell).

// The delta term delta_x + 2 delta_y + 4 delta_z (mod 8) of each 6-bit delta field, tabulated
// (one load per hashed tet instead of seven shifts, masks and adds).
struct LevelDeltaTerms {
  uint8_t term[64];
  constexpr LevelDeltaTerms() : term() {
    for (uint32_t d = 0; d < 64; ++d) term[d] = static_cast<uint8_t>(((d & 3u) + 2 * (d >> 2 & 3u) + 4 * (d >> 4 & 3u)) & 7u);
  }
};
inline constexpr LevelDeltaTerms kLevelDeltaTerms{};
// Bit of a grid's level code (spatial_hash.h adaptive_level_code: level + 64 and the per-axis
// deltas; 0 for the uniform grid) in fine_levels: the level plus delta_x + 2 delta_y + 4 delta_z,
// modulo 8, so neighbouring levels and the per-axis grids of one level (deltas 0 or 1) get
// different bits. Codes sharing a bit only add lookups.
inline uint8_t level_code_bit(uint32_t level_code) {
  return static_cast<uint8_t>(1u << ((level_code + kLevelDeltaTerms.term[level_code >> 7 & 63u]) & 7u));
}
inline uint8_t level_code_bit_reference(uint32_t level_code) {  // the formula, for the test
  const uint32_t d = level_code >> 7;
  return static_cast<uint8_t>(1u << ((level_code + (d & 3u) + 2 * (d >> 2 & 3u) + 4 * (d >> 4 & 3u)) & 7u));
}

// Whether box [lo, hi] overlaps box b (lo xyz, hi xyz), closed.
inline bool boxes_overlap(const double* lo, const double* hi, const double* b) {
  return (lo[0] <= b[3]) & (b[0] <= hi[0]) & (lo[1] <= b[4]) & (b[1] <= hi[1]) & (lo[2] <= b[5]) &
         (b[2] <= hi[2]);
}
inline bool boxes_overlap(const double* lo, const double* hi, const double* lo2, const double* hi2) {
  return (lo[0] <= hi2[0]) & (lo2[0] <= hi[0]) & (lo[1] <= hi2[1]) & (lo2[1] <= hi[1]) &
         (lo[2] <= hi2[2]) & (lo2[2] <= hi[2]);
}
// Fine cell coordinate of x on axis k, clamped to the grid's cells.
// Any monotone map works here (it is the same for boxes and points): truncation of the
// clamped offset from the region's corner plus one, which needs no floor. The grid has a margin
// of one cell per side that no vertex marks: x < region_lo maps to cell 0, points of the region
// to the cells between, x beyond the region by a cell or more to the last cell.
inline int64_t fine_coordinate(const CollisionState& s, double x, int k) {
  double v = (x - s.region_lo[k]) * s.fine_inv + 1.0;
  v = v > 0.0 ? v : 0.0;
  v = v < s.fine_top[k] ? v : s.fine_top[k];
  return static_cast<int64_t>(v);
}
// The same with every x > region_hi in the last cell: still monotone, and equal to
// fine_coordinate on the region (so on every vertex that marks a cell), so a tet box missing the
// region on some axis covers only margin cells there: for the packed node cells this is the
// region test.
inline int64_t fine_coordinate_strict(const CollisionState& s, double x, int k) {
  return x > s.region_hi[k] ? static_cast<int64_t>(s.fine_top[k]) : fine_coordinate(s, x, k);
}
// A node's fine cell packed for the per-tet culling: 16 bits per axis (x, y, z; the grid has
// fewer than 2^15 cells per axis), and in the top 16 bits 1 when the node is not valid.
// The fine coordinate is monotone, so over a tet's nodes the smallest (largest) coordinate is
// the coordinate of the box's low (high) side, exactly what fine_coordinate_strict(lo / hi)
// gives: a vertex of the region in the tet's box has its cell within that range.
inline uint64_t packed_fine_node(const CollisionState& s, const double* p, bool valid) {
  if (!valid) return uint64_t(1) << 48;
  return static_cast<uint64_t>(fine_coordinate_strict(s, p[0], 0)) |
         static_cast<uint64_t>(fine_coordinate_strict(s, p[1], 1)) << 16 |
         static_cast<uint64_t>(fine_coordinate_strict(s, p[2], 2)) << 32;
}
// Lane-wise minimum and maximum of four packed nodes (four unsigned 16-bit lanes, < 2^15):
// the portable version, and the one used (SSE2 where available; the test checks they agree).
inline void packed_min_max_portable(uint64_t a, uint64_t b, uint64_t c, uint64_t d, uint64_t& lo, uint64_t& hi) {
  lo = hi = 0;
  for (int k = 0; k < 4; ++k) {
    const int sh = 16 * k;
    const uint64_t x0 = a >> sh & 0xffff, x1 = b >> sh & 0xffff, x2 = c >> sh & 0xffff, x3 = d >> sh & 0xffff;
    lo |= std::min(std::min(x0, x1), std::min(x2, x3)) << sh;
    hi |= std::max(std::max(x0, x1), std::max(x2, x3)) << sh;
  }
}
__attribute__((always_inline)) inline void packed_min_max(uint64_t a, uint64_t b, uint64_t c, uint64_t d,
                                                          uint64_t& lo, uint64_t& hi) {
#if defined(__SSE2__)
  const __m128i va = _mm_cvtsi64_si128(static_cast<long long>(a)), vb = _mm_cvtsi64_si128(static_cast<long long>(b));
  const __m128i vc = _mm_cvtsi64_si128(static_cast<long long>(c)), vd = _mm_cvtsi64_si128(static_cast<long long>(d));
  lo = static_cast<uint64_t>(_mm_cvtsi128_si64(_mm_min_epi16(_mm_min_epi16(va, vb), _mm_min_epi16(vc, vd))));
  hi = static_cast<uint64_t>(_mm_cvtsi128_si64(_mm_max_epi16(_mm_max_epi16(va, vb), _mm_max_epi16(vc, vd))));
#else
  packed_min_max_portable(a, b, c, d, lo, hi);
#endif
}
// A tet's block of fine cells from its four nodes' packed cells (packed_fine_node): per axis
// the lane-wise minimum and maximum. `small` (at most 2 cells per axis, the usual case): the
// index of the lowest cell (base) and the index steps to the highest cell per axis (ox, oy,
// oz: 0 or one row / slab / cell), so the up to 8 cells are base plus sums of the steps;
// always the packed lowest and highest cells (lo, hi; cells() unpacks them). False when a
// node is not valid.
struct FineTetBlock {
  int64_t base, ox, oy, oz;
  uint64_t lo, hi;  // the packed lowest and highest cells
  bool small;
  // The lowest (f0) and highest (f1) cell per axis.
  void cells(int64_t* f0, int64_t* f1) const {
    for (int k = 0; k < 3; ++k) {
      f0[k] = static_cast<int64_t>(lo >> (16 * k) & 0xffff);
      f1[k] = static_cast<int64_t>(hi >> (16 * k) & 0xffff);
    }
  }
};
__attribute__((always_inline)) inline bool fine_tet_block(uint64_t a, uint64_t b, uint64_t c, uint64_t d,
                                                          int64_t stride_x, int64_t dim_z, FineTetBlock& fb) {
#if defined(__SSE2__)
  // The lanes stay in one register: the spans and the "at most 2 cells" test of all three
  // axes are one subtraction and one compare, and each coordinate one pextrw.
  const __m128i va = _mm_cvtsi64_si128(static_cast<long long>(a)), vb = _mm_cvtsi64_si128(static_cast<long long>(b));
  const __m128i vc = _mm_cvtsi64_si128(static_cast<long long>(c)), vd = _mm_cvtsi64_si128(static_cast<long long>(d));
  const __m128i lo = _mm_min_epi16(_mm_min_epi16(va, vb), _mm_min_epi16(vc, vd));
  const __m128i hi = _mm_max_epi16(_mm_max_epi16(va, vb), _mm_max_epi16(vc, vd));
  if (_mm_extract_epi16(hi, 3) != 0) return false;  // a node is not valid
  const __m128i span = _mm_sub_epi16(hi, lo);     // lanes 0..2: cells per axis - 1 (lane 3: 0)
  const int64_t x0 = _mm_extract_epi16(lo, 0), y0 = _mm_extract_epi16(lo, 1), z0 = _mm_extract_epi16(lo, 2);
  fb.small = (_mm_movemask_epi8(_mm_cmpgt_epi16(span, _mm_set1_epi16(1))) & 0x3F) == 0;
  fb.base = x0 * stride_x + y0 * dim_z + z0;
  fb.ox = static_cast<int64_t>(_mm_extract_epi16(span, 0)) * stride_x;
  fb.oy = static_cast<int64_t>(_mm_extract_epi16(span, 1)) * dim_z;
  fb.oz = _mm_extract_epi16(span, 2);
  fb.lo = static_cast<uint64_t>(_mm_cvtsi128_si64(lo));
  fb.hi = static_cast<uint64_t>(_mm_cvtsi128_si64(hi));
  return true;
#else
  packed_min_max_portable(a, b, c, d, fb.lo, fb.hi);
  if (fb.hi >> 48) return false;
  int64_t f0[3], f1[3];
  fb.cells(f0, f1);
  fb.small = f1[0] - f0[0] <= 1 && f1[1] - f0[1] <= 1 && f1[2] - f0[2] <= 1;
  fb.base = f0[0] * stride_x + f0[1] * dim_z + f0[2];
  fb.ox = (f1[0] - f0[0]) * stride_x;
  fb.oy = (f1[1] - f0[1]) * dim_z;
  fb.oz = f1[2] - f0[2];
  return true;
#endif
}
// Whether any fine cell of the box [lo, hi] (clamped to the region) has a bit of `mask` in
// `marks` (one word per cell).
inline bool fine_box_marked(const CollisionState& s, const uint32_t* marks, const double* lo, const double* hi,
                            uint32_t mask) {
  int64_t f0[3], f1[3];
  for (int k = 0; k < 3; ++k) {
    f0[k] = fine_coordinate(s, lo[k], k);
    f1[k] = fine_coordinate(s, hi[k], k);
  }
  const int64_t stride_x = s.fine_dims[1] * s.fine_dims[2], stride_y = s.fine_dims[2];
#if defined(__SSE2__)
  // Four cells per load. A row (f0[2]..f1[2]) is read as whole vectors from f0[2] and a last
  // vector of the four cells ending at f1[2], overlapping the others (OR is idempotent); a row
  // of fewer than four cells takes that last vector with the cells before f0[2] masked out. So
  // exactly the box's cells are tested, slab by slab as below. The last vector of the first row
  // must not start before the array (only at the grid's corner; then the scalar loop).
  const int64_t n = f1[2] - f0[2] + 1;
  if (n <= 0) return false;  // an empty box (the loops below would not run either)
  if (f0[0] * stride_x + f0[1] * stride_y + f1[2] >= 3) {
    alignas(16) static constexpr int32_t kKeepLast[8] = {0, 0, 0, 0, -1, -1, -1, -1};
    const __m128i keep = _mm_loadu_si128(reinterpret_cast<const __m128i*>(kKeepLast + (n >= 4 ? 4 : n)));
    const __m128i wanted = _mm_set1_epi32(static_cast<int32_t>(mask)), zero = _mm_setzero_si128();
    for (int64_t ix = f0[0]; ix <= f1[0]; ++ix) {
      __m128i any = zero;
      for (int64_t iy = f0[1]; iy <= f1[1]; ++iy) {
        const uint32_t* row = marks + ix * stride_x + iy * stride_y;
        for (int64_t iz = f0[2]; iz + 4 <= f1[2]; iz += 4)
          any = _mm_or_si128(any, _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + iz)));
        any = _mm_or_si128(any, _mm_and_si128(keep, _mm_loadu_si128(reinterpret_cast<const __m128i*>(row + f1[2] - 3))));
      }
      if (_mm_movemask_epi8(_mm_cmpeq_epi32(_mm_and_si128(any, wanted), zero)) != 0xFFFF) return true;
    }
    return false;
  }
#endif
  for (int64_t ix = f0[0]; ix <= f1[0]; ++ix) {
    uint32_t any = 0;  // over one slab of constant x, then stop at the first marked slab
    for (int64_t iy = f0[1]; iy <= f1[1]; ++iy) {
      const uint32_t* row = marks + ix * stride_x + iy * stride_y;
      for (int64_t iz = f0[2]; iz <= f1[2]; ++iz) any |= row[iz];
    }
    if (any & mask) return true;
  }
  return false;
}
// Index of the fine cell of a point (3 coordinates).
inline size_t fine_cell(const CollisionState& s, const double* p) {
  return static_cast<size_t>((fine_coordinate(s, p[0], 0) * s.fine_dims[1] + fine_coordinate(s, p[1], 1)) *
                                 s.fine_dims[2] +
                             fine_coordinate(s, p[2], 2));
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
#if defined(__SSE2__)
  // x and y in one lane pair, z alone: the scalar expressions below lane by lane, with the
  // operands in the same order (minpd(u, v) is u < v ? u : v, maxpd(v, u) is v > u ? v : u),
  // so even the sign of a zero is the same.
  const __m128d a_xy = _mm_loadu_pd(a), b_xy = _mm_loadu_pd(b), c_xy = _mm_loadu_pd(c), d_xy = _mm_loadu_pd(d);
  const __m128d a_z = _mm_load_sd(a + 2), b_z = _mm_load_sd(b + 2), c_z = _mm_load_sd(c + 2), d_z = _mm_load_sd(d + 2);
  _mm_storeu_pd(lo, _mm_min_pd(_mm_min_pd(a_xy, b_xy), _mm_min_pd(c_xy, d_xy)));
  _mm_storeu_pd(hi, _mm_max_pd(_mm_max_pd(d_xy, c_xy), _mm_max_pd(b_xy, a_xy)));
  _mm_store_sd(lo + 2, _mm_min_sd(_mm_min_sd(a_z, b_z), _mm_min_sd(c_z, d_z)));
  _mm_store_sd(hi + 2, _mm_max_sd(_mm_max_sd(d_z, c_z), _mm_max_sd(b_z, a_z)));
#else
  for (int k = 0; k < 3; ++k) {
    const double ab_lo = a[k] < b[k] ? a[k] : b[k], ab_hi = a[k] < b[k] ? b[k] : a[k];
    const double cd_lo = c[k] < d[k] ? c[k] : d[k], cd_hi = c[k] < d[k] ? d[k] : c[k];
    lo[k] = ab_lo < cd_lo ? ab_lo : cd_lo;
    hi[k] = ab_hi < cd_hi ? cd_hi : ab_hi;
  }
#endif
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
// is dropped and the frame flagged as overflowed. Below 2^15, so cell keys never alias
// within one tet (cell_hash.h).
constexpr int64_t kMaxCellsPerAxis = int64_t(1) << 14;

// The top 32 bits of Teschner's hash h finished by the Fibonacci multiply (cell_hash.h
// cell_bucket): a table of 2^bits buckets takes the top `bits` of them.
inline uint32_t pending_hash(uint64_t h) { return static_cast<uint32_t>((h * 0x9E3779B97F4A7C15ull) >> 32); }

// The quantized sides of a tet's box in its block (cell_hash.h quantize_in_cell): q_lo[k] in the
// lowest cell of axis k, q_hi[k] in the highest, from the same products t = x * inv as the
// cells. SSE2 pairs where available: each operation (subtract, exact scaling by 128, max with 0,
// min with 127, truncation) is the scalar one lane by lane, so the steps are the same.
__attribute__((always_inline)) inline void quantized_sides(const double* lo, const double* hi, const TetGridBlock& b,
                                                           uint64_t* q_lo, uint64_t* q_hi) {
#if defined(__SSE2__)
  const __m128d steps = _mm_set1_pd(kQuantSteps), zero = _mm_setzero_pd(), top = _mm_set1_pd(127.0);
  auto quantize2 = [&](double t0, double t1, double c0, double c1, uint64_t& q0, uint64_t& q1) {
    __m128d v = _mm_mul_pd(_mm_sub_pd(_mm_set_pd(t1, t0), _mm_set_pd(c1, c0)), steps);
    v = _mm_min_pd(_mm_max_pd(v, zero), top);
    const __m128i i = _mm_cvttpd_epi32(v);
    q0 = static_cast<uint64_t>(_mm_cvtsi128_si32(i));
    q1 = static_cast<uint64_t>(_mm_cvtsi128_si32(_mm_shuffle_epi32(i, 1)));
  };
  const double c_lo[3] = {static_cast<double>(b.lowest[0]), static_cast<double>(b.lowest[1]), static_cast<double>(b.lowest[2])};
  double c_hi[3];
  for (int k = 0; k < 3; ++k) c_hi[k] = static_cast<double>(b.lowest[k] + b.count[k] - 1);
  quantize2(lo[0] * b.inv[0], lo[1] * b.inv[1], c_lo[0], c_lo[1], q_lo[0], q_lo[1]);
  quantize2(lo[2] * b.inv[2], hi[2] * b.inv[2], c_lo[2], c_hi[2], q_lo[2], q_hi[2]);
  quantize2(hi[0] * b.inv[0], hi[1] * b.inv[1], c_hi[0], c_hi[1], q_hi[0], q_hi[1]);
#else
  for (int k = 0; k < 3; ++k) {
    q_lo[k] = quantize_in_cell(lo[k] * b.inv[k], static_cast<double>(b.lowest[k]));
    q_hi[k] = quantize_in_cell(hi[k] * b.inv[k], static_cast<double>(b.lowest[k] + b.count[k] - 1));
  }
#endif
}

// Shared tet-hashing stage: `rule(lo, hi, object)` gives a tet's TetGridBlock (with its grid's
// factors per axis, the same doubles query_grid multiplies vertices by) and `level_code(block, object)`
// its grid's level code (spatial_hash.h adaptive_level_code, or 0 for the uniform grid). Visits
// the tets near a partner (every tet without the region of interest), fills state.hashed, the
// grids in use and the table, and updates the stats.
template <class Rule, class LevelCode>
void hash_tets_with_rule(const CollisionScene& scene, CollisionState& state, Rule&& rule,
                         LevelCode&& level_code) {
  const uint8_t* enabled = state.tet_enabled.data();
  const uint8_t* valid = state.vertex_valid.data();
  const int32_t* tet_nodes = scene.tet_nodes.data();
  const bool roi = state.roi_active;
  CollisionState::HashedTet* hashed = state.hashed.data();
  CollisionState::PendingEntry* pending = state.pending.data();
  const int64_t scratch = static_cast<int64_t>(state.pending.size());
  int32_t nhashed = 0;
  int64_t total = 0;
  std::array<int64_t, 11> histogram{};
  uint64_t* grids = state.grids_in_use.data();  // (nobject x 128), cleared by detect()
  int64_t object_entries[CollisionScene::kMaxObjects] = {};
  bool overflowed = false;
  const uint32_t* fine_vertices = state.fine_vertices.data();
  uint32_t* fine_tets = state.fine_tets.data();
  uint8_t* fine_levels = state.fine_levels.data();
  const int64_t dim_z = state.fine_dims[2], stride_x = state.fine_dims[1] * state.fine_dims[2];
  uint64_t* node_fine = state.node_fine.data();

  int64_t visited = 0;
  uint32_t last_code = ~0u;  // grid code of the last hashed tet (~0: none; codes are < 2^18)
  uint8_t last_level_bit = 0;
  // Tet t (global nodes n) of object o passed the culling; box [lo, hi]; with `mark`, its fine
  // cells (fb) get the object's tet mark and the level's bit. Inlined at every call site
  // (GCC and Clang otherwise call it, spilling the loop's state).
  auto hash_one = [&](int32_t t, const int32_t* n, uint32_t o, const double* lo, const double* hi, bool mark,
                      const FineTetBlock* fb) __attribute__((always_inline)) {
    const TetGridBlock block = rule(lo, hi, o);
    // Dropped: no cells, or too many on an axis (flagged; its cell count may have wrapped).
    const bool too_many = (block.count[0] > kMaxCellsPerAxis) | (block.count[1] > kMaxCellsPerAxis) |
                          (block.count[2] > kMaxCellsPerAxis);
    if (too_many | (block.cells == 0)) {
      overflowed = overflowed | too_many;
      return;
    }
    const int32_t item = nhashed++;
    CollisionState::HashedTet& h = hashed[item];
    h.tet = t;
    h.object = static_cast<int32_t>(o);
    std::memcpy(h.nodes, n, sizeof h.nodes);  // one 16-byte copy
    const uint32_t lc = level_code(block, o);
    const uint32_t code = grid_code(lc, o);
    // Consecutive tets (of one cluster) mostly share their grid: mark the grid in use and
    // derive its fine-grid bit only when the code changes.
    if (code != last_code) {
      last_code = code;
      grids[128 * o + (lc & 127u)] |= uint64_t(1) << (lc >> 7);
      last_level_bit = level_code_bit(lc);
    }
    ++histogram[block.cells <= 8 ? static_cast<size_t>(block.cells) : (block.cells <= 64 ? 9u : 10u)];
    const int64_t first = total;
    total += block.cells;
    object_entries[o] += block.cells;
    const int32_t nx = static_cast<int32_t>(block.count[0]), ny = static_cast<int32_t>(block.count[1]),
                  nz = static_cast<int32_t>(block.count[2]);
    // (nx - 1) | (ny - 1) | (nz - 1) <= 1: every axis has 1 or 2 cells (nx | ny | nz <= 2,
    // used until session 10, sent every block mixing 1 and 2 cells per axis to the general
    // path below: the same entries, at about three times the instructions).
    if (total <= scratch && ((nx - 1) | (ny - 1) | (nz - 1)) <= 1) {
      // The usual block, 1 or 2 cells per axis: each axis's two cells' terms (key, hash, box
      // bytes) once, then the up to 8 entries in the general path's order (x, then y, then z).
      // The same values as below: a lone cell gets both quantized sides, the low cell of two
      // the low side and 127, the high cell 0 and the high side.
      uint64_t kt[3][2], ht[3][2], wt[3][2], q_lo_fast[3], q_hi_fast[3];
      const uint64_t primes[3] = {kTeschnerPrime1, kTeschnerPrime2, kTeschnerPrime3};
      quantized_sides(lo, hi, block, q_lo_fast, q_hi_fast);
      for (int k = 0; k < 3; ++k) {
        const int64_t c0 = block.lowest[k];
        const uint64_t u0 = static_cast<uint64_t>(wrap32(c0)), u1 = static_cast<uint64_t>(wrap32(c0 + 1));
        const bool two = block.count[k] == 2;
        ht[k][0] = u0 * primes[k];
        ht[k][1] = u1 * primes[k];
        kt[k][0] = (u0 & kKeyCoordinateMask) << ((2 - k) * kKeyCoordinateBits);
        kt[k][1] = (u1 & kKeyCoordinateMask) << ((2 - k) * kKeyCoordinateBits);
        wt[k][0] = axis_bytes(k, q_lo_fast[k], two ? 127u : q_hi_fast[k]);
        wt[k][1] = axis_bytes(k, 0u, q_hi_fast[k]);
      }
      const uint64_t hc = uint64_t(code) * kLevelPrime, kc = key_code_term(code);
      CollisionState::PendingEntry* out = pending + first;
      for (int32_t dx = 0; dx < nx; ++dx) {
        const uint64_t hx = hc ^ ht[0][dx], kx = kc | kt[0][dx], wx = wt[0][dx];
        for (int32_t dy = 0; dy < ny; ++dy) {
          const uint64_t hxy = hx ^ ht[1][dy], kxy = kx | kt[1][dy], wxy = wx | wt[1][dy];
          for (int32_t dz = 0; dz < nz; ++dz, ++out)
            *out = {kxy | kt[2][dz], wxy | wt[2][dz], pending_hash(hxy ^ ht[2][dz]), item};
        }
      }
    } else if (total <= scratch) {
      // The entries, written straight into the pending array: per (cell, tet) its key, the box
      // word and the bucket hash (cell_hash.h cell_key / cell_bucket term by term, each axis's
      // terms once). The box is quantized in its lowest and highest cell per axis
      // (cell_hash.h); every other cell of the block gets the full range [0, 127] on that axis,
      // which is what the quantization gives there (the box passes through it).
      uint64_t q_lo[3], q_hi[3];
      for (int k = 0; k < 3; ++k) {
        q_lo[k] = quantize_in_cell(lo[k] * block.inv[k], static_cast<double>(block.lowest[k]));
        q_hi[k] = quantize_in_cell(hi[k] * block.inv[k], static_cast<double>(block.lowest[k] + block.count[k] - 1));
      }
      auto axis_word = [&](int k, int32_t j, int32_t count) {
        return axis_bytes(k, j == 0 ? q_lo[k] : 0u, j == count - 1 ? q_hi[k] : 127u);
      };
      const uint64_t hc = uint64_t(code) * kLevelPrime, kc = key_code_term(code);
      CollisionState::PendingEntry* out = pending + first;
      if (nz <= 8) {
        // The z terms once per tet (the innermost loop only combines).
        uint64_t zw[8], zh[8], zk[8];
        for (int32_t dz = 0; dz < nz; ++dz) {
          const uint64_t z = static_cast<uint64_t>(wrap32(block.lowest[2] + dz));
          zw[dz] = axis_word(2, dz, nz);
          zh[dz] = z * kTeschnerPrime3;
          zk[dz] = key_z_term(static_cast<int64_t>(z));
        }
        for (int32_t dx = 0; dx < nx; ++dx) {
          const uint64_t x = static_cast<uint64_t>(wrap32(block.lowest[0] + dx));
          const uint64_t wx = axis_word(0, dx, nx), hx = hc ^ (x * kTeschnerPrime1), kx = kc | key_x_term(static_cast<int64_t>(x));
          for (int32_t dy = 0; dy < ny; ++dy) {
            const uint64_t y = static_cast<uint64_t>(wrap32(block.lowest[1] + dy));
            const uint64_t wxy = wx | axis_word(1, dy, ny), hxy = hx ^ (y * kTeschnerPrime2),
                           kxy = kx | key_y_term(static_cast<int64_t>(y));
            for (int32_t dz = 0; dz < nz; ++dz, ++out)
              *out = {kxy | zk[dz], wxy | zw[dz], pending_hash(hxy ^ zh[dz]), item};
          }
        }
      } else {
        for (int32_t dx = 0; dx < nx; ++dx) {
          const uint64_t x = static_cast<uint64_t>(wrap32(block.lowest[0] + dx));
          const uint64_t wx = axis_word(0, dx, nx), hx = hc ^ (x * kTeschnerPrime1), kx = kc | key_x_term(static_cast<int64_t>(x));
          for (int32_t dy = 0; dy < ny; ++dy) {
            const uint64_t y = static_cast<uint64_t>(wrap32(block.lowest[1] + dy));
            const uint64_t wxy = wx | axis_word(1, dy, ny), hxy = hx ^ (y * kTeschnerPrime2),
                           kxy = kx | key_y_term(static_cast<int64_t>(y));
            for (int32_t dz = 0; dz < nz; ++dz, ++out) {
              const uint64_t z = static_cast<uint64_t>(wrap32(block.lowest[2] + dz));
              *out = {kxy | key_z_term(static_cast<int64_t>(z)), wxy | axis_word(2, dz, nz), pending_hash(hxy ^ (z * kTeschnerPrime3)), item};
            }
          }
        }
      }
    }
    if (mark) {
      const uint32_t bit = uint32_t(1) << o;
      const uint8_t level = last_level_bit;
      if (fb->small) {
        // At most 2 cells per axis: the 8 corners (some twice; OR is idempotent), no loops.
        const int64_t base = fb->base, ox = fb->ox, oy = fb->oy, oz = fb->oz;
        const int64_t cells[8] = {base, base + oz, base + oy, base + oy + oz,
                                  base + ox, base + ox + oz, base + ox + oy, base + ox + oy + oz};
        for (int64_t c : cells) {
          fine_tets[c] |= bit;
          fine_levels[c] |= level;
        }
      } else {
        int64_t f0[3], f1[3];
        fb->cells(f0, f1);
        for (int64_t ix = f0[0]; ix <= f1[0]; ++ix)
          for (int64_t iy = f0[1]; iy <= f1[1]; ++iy) {
            const size_t row = static_cast<size_t>(ix * stride_x + iy * dim_z);
            for (int64_t iz = f0[2]; iz <= f1[2]; ++iz) {
              fine_tets[row + static_cast<size_t>(iz)] |= bit;
              fine_levels[row + static_cast<size_t>(iz)] |= level;
            }
          }
      }
    }
  };
  // Without the region of interest: every usable tet.
  auto process_all = [&](int32_t t, const int32_t* n, uint32_t o) __attribute__((always_inline)) {
    ++visited;
    if (!(enabled[t] & valid[n[0]] & valid[n[1]] & valid[n[2]] & valid[n[3]])) return;
    double lo[3], hi[3];
    tet_box_of_nodes(state, n, lo, hi);
    hash_one(t, n, o, lo, hi, false, nullptr);
  };
  // With it: the tet's fine cells from its nodes' packed cells (two SIMD min / max, no
  // doubles), hashed only if they cover a partner's vertex mark.
  auto process_roi = [&](int32_t t, const int32_t* n, uint32_t o, uint32_t partners) __attribute__((always_inline)) {
    ++visited;
    if (!enabled[t]) return;
    FineTetBlock fb;
    if (!fine_tet_block(node_fine[n[0]], node_fine[n[1]], node_fine[n[2]], node_fine[n[3]], stride_x, dim_z, fb))
      return;  // a node is not valid
    uint32_t marks = 0;
    if (fb.small) {
      // At most 2 cells per axis (the usual case): the 8 corners, some read twice, no loops.
      const int64_t base = fb.base, ox = fb.ox, oy = fb.oy, oz = fb.oz;
      marks = fine_vertices[base] | fine_vertices[base + oz] | fine_vertices[base + oy] |
              fine_vertices[base + oy + oz] | fine_vertices[base + ox] | fine_vertices[base + ox + oz] |
              fine_vertices[base + ox + oy] | fine_vertices[base + ox + oy + oz];
    } else {
      int64_t f0[3], f1[3];
      fb.cells(f0, f1);
      for (int64_t ix = f0[0]; ix <= f1[0]; ++ix)
        for (int64_t iy = f0[1]; iy <= f1[1]; ++iy) {
          const uint32_t* row = fine_vertices + ix * stride_x + iy * dim_z;
          for (int64_t iz = f0[2]; iz <= f1[2]; ++iz) marks |= row[iz];
        }
    }
    if (!(marks & partners)) return;
    double lo[3], hi[3];
    tet_box_of_nodes(state, n, lo, hi);
    hash_one(t, n, o, lo, hi, true, &fb);
  };

  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners || roi) continue;
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t)
      process_all(t, tet_nodes + 4 * static_cast<size_t>(t), static_cast<uint32_t>(o));
  }
  if (roi) {
    const int32_t* cluster_tets = scene.cluster_tets.data();
    const int32_t* cluster_tet_nodes = scene.cluster_tet_nodes.data();
    const int32_t* cluster_touch = scene.cluster_touch.data();
    const int32_t* cluster_nodes = scene.cluster_nodes.data();
    uint32_t* stamp = state.node_fine_stamp.data();
    const uint32_t now = state.node_fine_frame;
    const double* x = state.positions.data();
    for (int32_t i = 0; i < state.nactive; ++i) {
      const size_t c = static_cast<size_t>(state.active_clusters[static_cast<size_t>(i)]);
      const CollisionScene::Cluster& cl = scene.clusters[c];
      const uint32_t partners = scene.objects[static_cast<size_t>(cl.object)].partners;
      // The cluster's box holds its tets' boxes: if it covers no partner's vertex mark, none does.
      const double* box = state.cluster_box.data() + 6 * c;
      if (cl.tet_begin == cl.tet_end || !boxes_overlap(state.region_lo, state.region_hi, box) ||
          !fine_box_marked(state, fine_vertices, box, box + 3, partners))
        continue;
      // Its tets' nodes are owned by the clusters of its touch list: pack their fine cells
      // once per frame.
      for (int32_t j = cl.touch_begin; j < cl.touch_end; ++j) {
        const size_t owner = static_cast<size_t>(cluster_touch[j]);
        if (stamp[owner] == now) continue;
        stamp[owner] = now;
        const CollisionScene::Cluster& oc = scene.clusters[owner];
        for (int32_t k = oc.node_begin; k < oc.node_end; ++k) {
          const int32_t v = cluster_nodes[k];
          node_fine[v] = packed_fine_node(state, x + 3 * static_cast<size_t>(v), valid[v] != 0);
        }
      }
      for (int32_t k = cl.tet_begin; k < cl.tet_end; ++k)
        process_roi(cluster_tets[k], cluster_tet_nodes + 4 * static_cast<size_t>(k), static_cast<uint32_t>(cl.object),
                    partners);
    }
  }
  state.nhashed = nhashed;
  for (size_t o = 0; o < scene.objects.size(); ++o) state.object_entries[o] = object_entries[o];
  DetectStats& st = state.stats;
  for (size_t k = 0; k < histogram.size(); ++k) st.cells_per_tet[k] += histogram[k];
  st.overflowed = st.overflowed || overflowed;

  // Counting sort into the table: count every pending entry's bucket, then place them. When
  // the entries exceed the capacity (the pending array matches the table's), none was kept and
  // the table stays empty for this frame, flagged as overflowed.
  QuantizedCellTable& table = state.table;
  table.begin_frame(table.bits_for(total, state.capacity.entries_per_bucket));
  const int shift = 32 - table.bits();
  if (total <= scratch) {
    for (int64_t e = 0; e < total; ++e) table.count(pending[e].hash >> shift);
    if (table.end_counting()) {
      for (int64_t e = 0; e < total; ++e)
        table.place(pending[e].hash >> shift, pending[e].key, pending[e].box, pending[e].item);
    } else {
      st.overflowed = true;
    }
  } else {
    st.overflowed = true;
  }
  st.tets_hashed = nhashed;
  st.tets_visited = visited;
  st.hash_entries = table.size();
  // Grids in use over all objects (for the paper's and the extent rule: levels).
  int32_t used = 0;
  for (size_t c = 0; c < 128; ++c) {
    uint64_t any = 0;
    for (size_t o = 0; o < scene.objects.size(); ++o) any |= grids[128 * o + c];
    used += __builtin_popcountll(any);
  }
  st.levels_used = used;
}

}  // namespace vessel::collision::detail
