// The adaptive multi-resolution spatial hash (paper section 3.1, after Eitz and Lixu 2007):
// every tet gets its own power-of-two cell size, its "level", and is hashed into the cells its
// bounding box overlaps at that level; a vertex looks itself up at every level in use.
//
// Level rule. The paper asks for "an optimal cell size ... when a tetrahedron is mapped into
// less than eight cells and more than four cells". With power-of-two cells the count of a box
// depends on where the box sits relative to the grid, and no level can always give 5..7 cells:
// a box around a point where grid planes of every level meet (e.g. the origin) covers 8 cells at
// every level, and a box covering 8 cells at one level may cover only 1 or 2 at the next coarser.
// The nearest achievable rule, which we use: take the FINEST level at which the box covers fewer
// than eight cells. Cell counts never grow with the level (each cell's parent covers it), so at
// that level the count is the largest one below eight: whenever any power-of-two level maps the
// box into 5..7 cells, this level does. When the finest level below eight gives 4 or fewer, no
// level satisfies the paper's window. The search runs over levels l0-3 .. l0+1, where 2^l0 is
// the smallest power of two >= the box's largest extent; if none of them gives fewer than eight
// (a box straddling a plane shared by all those levels), l0 is used (at most 2 cells per axis,
// so at most 8 cells). Hence a tet is never mapped into more than 8 cells, which bounds the
// table's entries by 8 x tets. The measured distribution of cells per tet is reported by
// DetectStats::cells_per_tet and in the design notes.
//
// Cell of a point at level l: floor(x * 2^-l) per axis. The multiplication by a power of two is
// exact, so the cell is exactly the mathematical one and every level nests in the next.
#pragma once

#include <cstdint>
#include <cstring>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/collision_world.h"

namespace vessel::collision {

constexpr int kMinLevel = -63;  // cells of 2^-63 mm .. 2^63 mm: level + 64 fits the key's 7 bits
constexpr int kMaxLevel = 63;

// 2^e exactly, for |e| <= 1022, built from the exponent bits (std::ldexp is a library call).
inline double power_of_two(int e) {
  const uint64_t bits = static_cast<uint64_t>(e + 1023) << 52;
  double d;
  std::memcpy(&d, &bits, sizeof d);
  return d;
}
// Smallest e with 2^e >= x, for finite x > 0 in the normal range.
inline int ceil_log2(double x) {
  uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  const int e = static_cast<int>((bits >> 52) & 2047) - 1023;  // x = 1.m 2^e
  return (bits & ((uint64_t(1) << 52) - 1)) ? e + 1 : e;
}

// One tet's block of cells in one grid.
struct TetGridBlock {
  int level = 0;              // cell size 2^level mm (per-axis rule: the coarsest axis's level,
                              // in units of the object's base cell)
  int delta[3] = {0, 0, 0};   // per-axis rule: axis k's level is level - delta[k] (0..3); else 0
  double inv[3] = {1, 1, 1};  // the grid's factor per axis: a point's cell is floor(x * inv[k])
  int64_t lowest[3] = {0, 0, 0};  // lowest cell index per axis
  int64_t count[3] = {0, 0, 0};   // cells per axis
  int64_t cells = 0;          // count[0] * count[1] * count[2]
};

// Most levels an axis may be finer than the tet's coarsest axis under the per-axis rule (the
// 2-bit fields of the level code).
constexpr int kMaxAxisDelta = 3;
// The level code of an adaptive grid (cell_hash.h grid_code): level + 64 in bits 0..6, delta[k]
// in bits 7 + 2k, 8 + 2k. The paper's and the extent rule have delta = 0, so their code is
// level + 64 as before.
// The per-axis deltas' bits of the level code (bits 7..12).
inline uint32_t axis_delta_bits(const int* delta) {
  return static_cast<uint32_t>(delta[0]) << 7 | static_cast<uint32_t>(delta[1]) << 9 |
         static_cast<uint32_t>(delta[2]) << 11;
}
inline uint32_t adaptive_level_code(const TetGridBlock& b) {
  return static_cast<uint32_t>(b.level + 64) | axis_delta_bits(b.delta);
}

// a * b modulo 2^64 (no signed overflow): a block with more than 2^14 cells on an axis is
// dropped (and the frame flagged) by the caller before its cell count is used, but a huge
// exploded tet may have counts whose product does not fit.
inline int64_t wrapping_product(int64_t a, int64_t b) {
  return static_cast<int64_t>(static_cast<uint64_t>(a) * static_cast<uint64_t>(b));
}

// The block of cells that [lo, hi] (mm) covers in the grid of factor inv (cell = 1 / inv mm),
// labelled `level`: the cells a vertex of the box would look itself up in (floor(x * inv)).
// The cells of [lo, hi] in b's grid (factors b.inv): b.lowest, count and cells, with
// floor_to_cell's cells. When no product reaches floor_to_cell's clamp, plain floors
// (truncation corrected) give the same cells with one magnitude test instead of six clamps.
__attribute__((always_inline)) inline void set_block_cells(const double* lo, const double* hi, TetGridBlock& b) {
  double t_lo[3], t_hi[3], magnitude = 0.0;
  for (int k = 0; k < 3; ++k) {
    t_lo[k] = lo[k] * b.inv[k];
    t_hi[k] = hi[k] * b.inv[k];
    magnitude = -t_lo[k] > magnitude ? -t_lo[k] : magnitude;
    magnitude = t_hi[k] > magnitude ? t_hi[k] : magnitude;
  }
  b.cells = 1;
  if (magnitude < static_cast<double>(kMaxCellCoordinate)) {
    for (int k = 0; k < 3; ++k) {
      const int64_t il = static_cast<int64_t>(t_lo[k]), ih = static_cast<int64_t>(t_hi[k]);
      b.lowest[k] = il - static_cast<int64_t>(t_lo[k] < static_cast<double>(il));
      b.count[k] = ih - static_cast<int64_t>(t_hi[k] < static_cast<double>(ih)) - b.lowest[k] + 1;
      b.cells = wrapping_product(b.cells, b.count[k]);
    }
  } else {
    for (int k = 0; k < 3; ++k) {
      b.lowest[k] = floor_to_cell(t_lo[k]);
      b.count[k] = floor_to_cell(t_hi[k]) - b.lowest[k] + 1;
      b.cells = wrapping_product(b.cells, b.count[k]);
    }
  }
}

inline TetGridBlock tet_block_at_factor(const double* lo, const double* hi, double inv, int level) {
  TetGridBlock b;
  b.level = level;
  for (int k = 0; k < 3; ++k) b.inv[k] = inv;
  set_block_cells(lo, hi, b);
  return b;
}

// The largest side of the box [lo, hi], mm.
inline double box_extent(const double* lo, const double* hi) {
  double extent = 0.0;
  for (int k = 0; k < 3; ++k) extent = hi[k] - lo[k] > extent ? hi[k] - lo[k] : extent;
  return extent;
}

// Cells covered, and the block, at `shift` levels above the level whose (unclamped) cell indices
// of the box's sides are f_lo, f_hi (3 each): a coarser level's index is an arithmetic right
// shift of a finer one's, exactly (floor division by 2^shift).
__attribute__((always_inline)) inline int64_t cells_at_shift(const int64_t* f_lo, const int64_t* f_hi, int shift) {
  return ((f_hi[0] >> shift) - (f_lo[0] >> shift) + 1) * ((f_hi[1] >> shift) - (f_lo[1] >> shift) + 1) *
         ((f_hi[2] >> shift) - (f_lo[2] >> shift) + 1);
}
__attribute__((always_inline)) inline TetGridBlock block_at_shift(const int64_t* f_lo, const int64_t* f_hi, int level,
                                                                  int shift) {
  TetGridBlock b;
  b.level = level + shift;
  const double inv = power_of_two(-b.level);
  for (int k = 0; k < 3; ++k) {
    b.inv[k] = inv;
    b.lowest[k] = f_lo[k] >> shift;
    b.count[k] = (f_hi[k] >> shift) - b.lowest[k] + 1;
  }
  b.cells = b.count[0] * b.count[1] * b.count[2];
  return b;
}

// The level rule above, for a box [lo, hi] (mm). Pure. A box of zero extent (all four nodes
// equal) gets cells == 0: it contains nothing and is not hashed. Inline: it runs once per
// hashed tet.
__attribute__((always_inline)) inline TetGridBlock adaptive_tet_block(const double* lo, const double* hi) {
  auto clamp_level = [](int l) { return l < kMinLevel ? kMinLevel : (l > kMaxLevel ? kMaxLevel : l); };
  const double extent = box_extent(lo, hi);
  if (!(extent > 0.0)) return TetGridBlock{};  // all four nodes coincide: contains nothing
  // 2^l0 is the smallest power of two >= extent.
  const int l0 = clamp_level(ceil_log2(extent));
  // Choose the level on cell indices of the finest candidate: a coarser level's indices are
  // arithmetic right shifts of them (floor division by 2^s), exactly, unless an index was
  // clamped; then the chosen block is recomputed directly at its level, the way a vertex
  // computes its cell, so hashing and lookup always agree.
  const int finest = clamp_level(l0 - 3);
  const double inv = power_of_two(-finest);
  // The usual case first, in registers: levels l0-3..l0+1 unclamped and every |x * inv| below
  // the cell-coordinate limit, so floor_to_cell would clamp nothing and plain floors give the
  // same cells (one magnitude test instead of six clamps).
  {
    double magnitude = 0.0;
    for (int k = 0; k < 3; ++k) {
      magnitude = -lo[k] > magnitude ? -lo[k] : magnitude;
      magnitude = hi[k] > magnitude ? hi[k] : magnitude;
    }
    if (finest == l0 - 3 && l0 + 1 <= kMaxLevel && magnitude * inv < static_cast<double>(kMaxCellCoordinate)) {
      auto floor_unclamped = [](double t) {
        const int64_t i = static_cast<int64_t>(t);  // truncates toward zero; |t| < 2^40
        return i - static_cast<int64_t>(t < static_cast<double>(i));
      };
      int64_t f_lo[3], f_hi[3];
      for (int k = 0; k < 3; ++k) {
        f_lo[k] = floor_unclamped(lo[k] * inv);
        f_hi[k] = floor_unclamped(hi[k] * inv);
      }
      auto cells_at = [&](int s) { return cells_at_shift(f_lo, f_hi, s); };
      // cells_at never grows with s (each cell's parent covers it), so the first s with fewer
      // than eight cells is found by testing s = 3 (level l0, the usual answer) first and then
      // only the finer shifts that can still be it: the same level as a scan from s = 0. If
      // neither s = 3 nor s = 4 gives fewer than eight: l0 when it gives exactly 8, else l0 + 1
      // (at most 2 cells per axis there), as in the general path below.
      int s = 4;
      if (cells_at(3) < 8) {
        s = 3;
        while (s > 0 && cells_at(s - 1) < 8) --s;
      } else if (!(cells_at(4) < 8) && cells_at(3) <= 8) {
        s = 3;
      }
      return block_at_shift(f_lo, f_hi, finest, s);
    }
  }
  int64_t c_lo[3], c_hi[3];
  bool clamped = false;
  for (int k = 0; k < 3; ++k) {
    c_lo[k] = floor_to_cell(lo[k] * inv);
    c_hi[k] = floor_to_cell(hi[k] * inv);
    clamped = clamped | (c_lo[k] <= -kMaxCellCoordinate) | (c_hi[k] >= kMaxCellCoordinate);  // no branches
  }
  auto block_at = [&](int level) {
    if (clamped || level < finest) return tet_block_at_factor(lo, hi, power_of_two(-level), level);
    return block_at_shift(c_lo, c_hi, finest, level - finest);
  };
  const int coarsest = clamp_level(l0 + 1);
  if (!clamped) {
    // No index clamped: the first shift s of the finest candidate giving fewer than eight cells.
    // Reached only when the fast path above could not run (levels clamped at kMin/kMaxLevel, or
    // a coordinate too large for plain floors): the plain scan, which the fast path's ordered
    // tests reproduce.
    for (int s = 0; s <= coarsest - finest; ++s)
      if (cells_at_shift(c_lo, c_hi, s) < 8) return block_at_shift(c_lo, c_hi, finest, s);
  } else {
    for (int level = finest; level <= coarsest; ++level) {
      const TetGridBlock b = block_at(level);
      if (b.cells < 8) return b;
    }
  }
  // None below eight: l0 (at most 2 cells per axis), or, if rounding of the extent pushed it
  // just past 2^l0, one level coarser, which certainly is.
  TetGridBlock b = block_at(l0);
  if (b.cells > 8 && l0 < kMaxLevel) b = block_at(l0 + 1);
  return b;
}

// The alternative rule LevelRule::extent (not the paper's): the level whose cell is the smallest
// power of two >= the box's largest extent, 2^l0 above, with no search. The box then covers at
// most 2 cells per axis (1 to 8 cells). Tets of one size share one level wherever they sit
// against the grid, so a region of similar tets uses one level (one lookup per vertex) instead
// of the two the paper's rule spreads them over (a box straddling a grid plane goes one level
// coarser). Pure; a box of zero extent gets cells == 0.
inline TetGridBlock extent_tet_block(const double* lo, const double* hi) {
  const double extent = box_extent(lo, hi);
  if (!(extent > 0.0)) return TetGridBlock{};
  const int l = ceil_log2(extent);
  const int level = l < kMinLevel ? kMinLevel : (l > kMaxLevel ? kMaxLevel : l);
  return tet_block_at_factor(lo, hi, power_of_two(-level), level);
}

// The smallest e with 2^e > x's successor, i.e. 2^e >= x(1 + 2^-52) for normal x >= 0 (+inf and
// 0 included: 2^e is then huge or tiny): a power of two that bounds x even when x is a rounded
// difference, so a box of that rounded extent covers at most 2 cells of that size per axis.
// Branch-free: the successor's bits are bits + 1, and the ceil log2 of a double with bits B (a
// non-negative finite or infinite value) is ((B + 2^52 - 1) >> 52) - 1023 (the exponent, plus
// one when the mantissa is not zero), so together ((bits + 2^52) >> 52) - 1023. The sign bit
// is masked, so -0 counts as +0.
inline int ceil_log2_above(double x) {
  uint64_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  bits &= ~(uint64_t(1) << 63);
  return static_cast<int>((bits + (uint64_t(1) << 52)) >> 52) - 1023;
}

// The per-axis rule LevelRule::axis (ours, not the paper's): anisotropic cells. The cells of an
// object's grids are base_k 2^(l - delta_k) mm on axis k: the base cell base_k (chosen from the
// rest tets, collision_world.cpp: the mesh's typical tet sits in the middle of a level, away from
// its ends) and per-axis deltas (0..3 levels finer than the coarsest axis), one set per object
// and frame (state.axis_delta, from the previous frame's tets: a tube stretched along x gets
// finer cells across). The level l of a tet is the smallest whose cells bound the box's extent
// on every axis: 1 or 2 cells per axis (1..8 cells). So a tet stretched along one axis keeps
// fine cells on the others, where the paper's cubic cells, sized by the longest extent, hold
// many thin tets; and the tets of a mesh share one (delta) set, so a vertex looks up few grids.
// inv_scaled[k] = 2^delta[k] / base_k (axis_scaled_factor). Pure; a box of zero extent gets
// cells == 0. The deltas are set per object and frame by axis_anisotropy (below).
inline double axis_scaled_factor(double inv_base, int delta) { return inv_base * power_of_two(delta); }
// The factor of the level-0 cell on an axis: the scaled factor times the object's cell scale
// this frame (inv_scale = 2^(-step / 4), CollisionState::cell_inv_scale); inv_cell[k] below.
inline double axis_cell_factor(double inv_base, int delta, double inv_scale) {
  return axis_scaled_factor(inv_base, delta) * inv_scale;
}
__attribute__((always_inline)) inline TetGridBlock axis_tet_block(const double* lo, const double* hi,
                                                                  const double* inv_scaled, const int* delta,
                                                                  const double* inv_cell) {
  const double s0 = (hi[0] - lo[0]) * inv_scaled[0], s1 = (hi[1] - lo[1]) * inv_scaled[1],
               s2 = (hi[2] - lo[2]) * inv_scaled[2];  // extents in scaled cells
  double smax = s0 > s1 ? s0 : s1;  // two maxsd (the nested form compiled to compares and blends)
  smax = smax > s2 ? smax : s2;
  if (!(smax > 0.0)) return TetGridBlock{};  // all four nodes coincide: contains nothing
  int top = ceil_log2_above(smax);
  top = top < kMinLevel ? kMinLevel : (top > kMaxLevel ? kMaxLevel : top);
  TetGridBlock b;
  b.level = top;
  b.cells = 1;
  const double scale = power_of_two(-top);
  for (int k = 0; k < 3; ++k) {
    b.delta[k] = delta[k];
    b.inv[k] = inv_cell[k] * scale;
  }
  set_block_cells(lo, hi, b);
  return b;
}
// A box's own anisotropy for the per-axis deltas: per axis, how many levels finer than its
// coarsest axis that axis's extent (in base cells, inv_base) allows, capped at kMaxAxisDelta.
inline void axis_anisotropy(const double* lo, const double* hi, const double* inv_base, int* natural) {
  int c[3];
  for (int k = 0; k < 3; ++k) c[k] = ceil_log2_above((hi[k] - lo[k]) * inv_base[k]);
  const int top = c[0] > c[1] ? (c[0] > c[2] ? c[0] : c[2]) : (c[1] > c[2] ? c[1] : c[2]);
  for (int k = 0; k < 3; ++k) natural[k] = top - c[k] < kMaxAxisDelta ? top - c[k] : kMaxAxisDelta;
}
// The factor of axis k of the per-axis grid with level code `code` of an object with base
// factors inv_base: the same expression as axis_tet_block, so tets and vertices agree.
inline double axis_grid_factor(const double* inv_base, double inv_scale, uint32_t code, int k) {
  const int top = static_cast<int>(code & 127u) - 64;
  const int delta = static_cast<int>(code >> (7 + 2 * k) & 3u);
  return axis_cell_factor(inv_base[k], delta, inv_scale) * power_of_two(-top);
}

// Stages of detect() for the hash methods (called by detect(); exposed for tests and tools).
// hash_tets_adaptive maps every usable tet of an object with partners (and within the region of
// interest) into the table; query_grid runs every query vertex's lookups and the narrow phase.
void hash_tets_adaptive(const CollisionScene& scene, CollisionState& state);
void query_grid(const CollisionScene& scene, CollisionState& state, bool adaptive);
// Per-axis rule, after query_grid: sets the next frame's per-axis deltas and level shifts from
// this frame's tets and costs (collision_world.h CollisionState::axis_delta, level_shift).
void update_axis_rule(const CollisionScene& scene, CollisionState& state);

}  // namespace vessel::collision
