// The hash table shared by the adaptive (spatial_hash.h) and uniform (uniform_hash.h) grids,
// and by the boundary-triangle grid of contact_response.h.
//
// Teschner et al. (2003): grid cells are mapped into a hash table by
//   H(x, y, z) = (x p1 xor y p2 xor z p3) mod n,   p1 = 73856093, p2 = 19349663, p3 = 83492791.
// Eitz and Lixu (2007) add the grid level to the key with a fourth prime (we use p4 = 10000019).
// Teschner keeps a timestamp per bucket so the table is never cleared; we rebuild it by counting
// sort instead (below), which also makes each bucket contiguous. Our table size is a power of two (so "mod n" is a mask, not a
// division costing ~20 cycles per probe); because the low bits of the xor of products depend only
// on the low bits of the coordinates, the xor is finished by a Fibonacci multiplication and the
// top bits are taken.
//
// Each entry stores the full cell key, so a lookup rejects entries of other cells that share
// its bucket: every (cell, item) pair is seen once, which is what makes the contact set free of
// duplicates. Capacity (buckets and entries) is fixed when the table is made; a frame that
// would exceed it reports overflow instead of growing, so a frame never allocates.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

namespace vessel::collision {

constexpr uint64_t kTeschnerPrime1 = 73856093u;
constexpr uint64_t kTeschnerPrime2 = 19349663u;
constexpr uint64_t kTeschnerPrime3 = 83492791u;
constexpr uint64_t kLevelPrime = 10000019u;  // Eitz and Lixu's fourth prime for the level

// Integer cell coordinates are clamped to this magnitude before use, so that positions far from
// the origin (up to 1e300 mm) still give a defined cell. Clamping is monotone, so the broad phase
// stays conservative (see spatial_hash.h).
constexpr int64_t kMaxCellCoordinate = int64_t(1) << 40;

// floor(x) as an integer, clamped to +-kMaxCellCoordinate. x must not be NaN. Written out rather
// than calling std::floor, which is a library call without SSE4.1.
inline int64_t floor_to_cell(double x) {
  constexpr double kLimit = double(kMaxCellCoordinate);
  // Clamp first (min / max, no branches; +-inf clamp too), then truncate and correct.
  x = x < kLimit ? x : kLimit;
  x = x > -kLimit ? x : -kLimit;
  const int64_t i = static_cast<int64_t>(x);  // truncates toward zero
  return i - static_cast<int64_t>(x < static_cast<double>(i));
}

// Which grid a cell belongs to: the grid's level code (13 bits: 0 for the uniform grid; for the
// adaptive grid level + 64 in the low 7 bits and, for per-axis levels, how many levels finer
// than that each axis is, 2 bits per axis above them; spatial_hash.h) and the object whose tets
// it holds (5 bits). With the object in the key, a vertex looks up only its partner objects'
// cells, so objects that are not a pair cost nothing at lookup.
constexpr int kGridCodeBits = 18;
inline uint32_t grid_code(uint32_t level_code, uint32_t object) { return (level_code & 8191u) << 5 | (object & 31u); }

// The full identity of a cell: its grid code (18 bits) and 15 bits per coordinate (coordinates
// wrap modulo 2^15; two cells of one tet never alias because a tet spans at most 2^14 cells per
// axis, and aliased cells of different tets are 2^15 cells apart, so the exact narrow phase
// rejects them).
constexpr int kKeyCoordinateBits = 15;
constexpr uint64_t kKeyCoordinateMask = (uint64_t(1) << kKeyCoordinateBits) - 1;
// The key's terms, so that a loop over a block of cells can build each axis's term once.
inline uint64_t key_code_term(uint32_t code) {
  return uint64_t(code & ((1u << kGridCodeBits) - 1)) << (3 * kKeyCoordinateBits);
}
inline uint64_t key_x_term(int64_t x) { return (uint64_t(x) & kKeyCoordinateMask) << (2 * kKeyCoordinateBits); }
inline uint64_t key_y_term(int64_t y) { return (uint64_t(y) & kKeyCoordinateMask) << kKeyCoordinateBits; }
inline uint64_t key_z_term(int64_t z) { return uint64_t(z) & kKeyCoordinateMask; }
inline uint64_t cell_key(uint32_t code, int64_t x, int64_t y, int64_t z) {
  return key_code_term(code) | key_x_term(x) | key_y_term(y) | key_z_term(z);
}

// Teschner's hash with Eitz's level term (here the whole grid code), finished for a
// power-of-two table of 2^bits buckets.
inline uint32_t cell_bucket(uint32_t code, int64_t x, int64_t y, int64_t z, int bits) {
  const uint64_t h = (uint64_t(x) * kTeschnerPrime1) ^ (uint64_t(y) * kTeschnerPrime2) ^
                     (uint64_t(z) * kTeschnerPrime3) ^ (uint64_t(code) * kLevelPrime);
  return static_cast<uint32_t>((h * 0x9E3779B97F4A7C15ull) >> (64 - bits));
}

// A hash table rebuilt from scratch every frame by counting sort: count the entries of each
// bucket, turn the counts into offsets, then place each entry. A bucket's entries end up
// contiguous, so a lookup scans one run of memory instead of chasing a linked list. The bucket
// count is chosen per frame from that frame's entry count, so zeroing the counts costs
// O(entries), like writing them; nothing is cleared at the table's full capacity and nothing is
// allocated after construction. EntryT is the record stored per (cell, item).
template <class EntryT>
class CountingSortTable {
 public:
  using Entry = EntryT;
  CountingSortTable() = default;
  // The table holds at most 2^max_bucket_bits buckets and max_entries entries.
  CountingSortTable(int max_bucket_bits, int32_t max_entries)
      : max_bits_(max_bucket_bits),
        offset_((size_t(1) << max_bucket_bits) + 1, 0),
        entries_(static_cast<size_t>(max_entries)) {}

  // 1. Starts a frame with 2^bits buckets (clamped to the capacity) and zero counts.
  void begin_frame(int bits) {
    bits_ = bits < 1 ? 1 : (bits > max_bits_ ? max_bits_ : bits);
    std::fill(offset_.begin(), offset_.begin() + (size_t(1) << bits_) + 1, 0u);
    size_ = 0;
    overflowed_ = false;
  }
  // 2. Counts one future entry of `bucket`.
  void count(uint32_t bucket) { ++offset_[bucket]; }
  // 3. Turns counts into offsets. Returns false (overflowed) when the entries do not fit;
  //    the table then stays empty for this frame.
  bool end_counting() {
    const size_t n = size_t(1) << bits_;
    uint32_t running = 0;
    for (size_t b = 0; b < n; ++b) {
      running += offset_[b];
      offset_[b] = running;  // one past the end of bucket b, until entries are placed
    }
    offset_[n] = running;
    if (running > entries_.size()) {
      overflowed_ = true;
      std::fill(offset_.begin(), offset_.begin() + n + 1, 0u);
      return false;
    }
    size_ = static_cast<int32_t>(running);
    return true;
  }
  // 4. The slot of a new entry of `bucket`, to be filled (each counted entry exactly once, in
  //    any order).
  Entry& place(uint32_t bucket) { return entries_[--offset_[bucket]]; }

  // After placing: bucket b holds entries [begin(b), end(b)).
  uint32_t begin(uint32_t bucket) const { return offset_[bucket]; }
  uint32_t end(uint32_t bucket) const { return offset_[bucket + 1]; }
  // Raw arrays for tight loops: offsets (2^bits + 1) and entries (size()).
  const uint32_t* offsets() const { return offset_.data(); }
  const Entry* entries() const { return entries_.data(); }

  int bits() const { return bits_; }
  int32_t size() const { return size_; }
  int32_t capacity() const { return static_cast<int32_t>(entries_.size()); }
  bool overflowed() const { return overflowed_; }

 protected:
  int max_bits_ = 1;

 private:
  int bits_ = 1;
  int32_t size_ = 0;
  bool overflowed_ = false;
  std::vector<uint32_t> offset_;  // bucket offsets (2^max_bucket_bits + 1)
  std::vector<Entry> entries_;    // the entries, by bucket (max_entries)
};

// A float bounding box carried by each entry of CellHashTable, so that a lookup can reject an
// entry whose item cannot contain the point while scanning the bucket's contiguous entries,
// without touching the item itself.
struct CellBox {
  float lo[3], hi[3];
};
// One entry: stored together (one 40-byte record), because a lookup reads the key and then,
// for almost every entry of its bucket, the box: one random memory access instead of three.
struct CellBoxEntry {
  uint64_t key;  // cell_key() of the entry's cell
  CellBox box;   // bounding box of the item, mm
  int32_t item;  // what the entry refers to
};

// The boundary-triangle grid of contact_response.h: entries with a float box.
class CellHashTable : public CountingSortTable<CellBoxEntry> {
 public:
  using Box = CellBox;
  using CountingSortTable::CountingSortTable;
  // Bucket count for about `entries` entries at `buckets_per_entry` buckets each.
  int bits_for(int64_t entries, int buckets_per_entry) const {
    int bits = 1;
    while (bits < max_bits_ && (int64_t(1) << bits) < entries * buckets_per_entry) ++bits;
    return bits;
  }
  void place(uint32_t bucket, uint64_t key, int32_t item, const Box& box) {
    Entry& e = CountingSortTable::place(bucket);
    e.key = key;
    e.box = box;
    e.item = item;
  }
  uint64_t key(uint32_t i) const { return entries()[i].key; }
  int32_t item(uint32_t i) const { return entries()[i].item; }
  const Box& box(uint32_t i) const { return entries()[i].box; }
};

// One entry of the tet-vertex detection's table (spatial_hash.h): 24 bytes instead of 40, with
// the tet's box QUANTIZED relative to the entry's own cell (box word, below) instead of a float
// box. A lookup's candidate test is then one 64-bit compare of the key and three integer
// operations on one word (box_word_contains), branch-free; see spatial_hash.cpp.
struct QuantizedEntry {
  uint64_t key;  // cell_key() of the entry's cell
  uint64_t box;  // the item's box in this cell's coordinates (box word, below)
  int32_t item;  // index of the hashed tet
  int32_t pad;
};

class QuantizedCellTable : public CountingSortTable<QuantizedEntry> {
 public:
  using CountingSortTable::CountingSortTable;
  // Bucket count for `entries` entries at about `entries_per_bucket` entries each (a cell's
  // entries share a bucket, and a cell holds several, so fewer buckets than entries suffice).
  int bits_for(int64_t entries, int entries_per_bucket) const {
    int bits = 1;
    while (bits < max_bits_ && (int64_t(1) << bits) * entries_per_bucket < entries) ++bits;
    return bits;
  }
  void place(uint32_t bucket, uint64_t key, uint64_t box, int32_t item) {
    Entry& e = CountingSortTable::place(bucket);
    e.key = key;
    e.box = box;
    e.item = item;
  }
};

// --- quantized boxes (exact, conservative) -----------------------------------------------------
// Within the cell c (integer coordinate, per axis) of a grid with factor inv (cell = 1 / inv mm),
// a coordinate x maps to the step
//   q_c(x) = clamp(floor((fl(x * inv) - c) * 128), 0, 127),
// 7 bits. Rounded multiplication, rounded subtraction of a constant, the exact scaling by 128,
// floor and clamping are each monotone non-decreasing, so q_c is: lo <= p <= hi implies
// q_c(lo) <= q_c(p) <= q_c(hi). A tet's box and a vertex use the same expression (the same t =
// fl(x * inv) that gives their cells), so the quantized test never rejects a point of the box;
// it only admits points within 1/128 cell of it, which the exact narrow phase then rejects.
constexpr double kQuantSteps = 128.0;
inline uint64_t quantize_in_cell(double t, double c) {
  double v = (t - c) * kQuantSteps;  // t = x * inv, finite or +-inf (never NaN)
  v = v > 0.0 ? v : 0.0;  // clamp, then truncate (= floor for v >= 0): min / max, no branches
  v = v < 127.0 ? v : 127.0;
  return static_cast<uint64_t>(static_cast<int64_t>(v));
}
// The 64-bit words compared per candidate: byte k (k = 0, 1, 2 for x, y, z) holds a low step,
// byte 4 + k the complement 127 - (high step). For a box: (q(lo), 127 - q(hi)); for a point p:
// (q(p), 127 - q(p)). The point is inside iff every byte of the point's word is >= the box's:
// q(lo) <= q(p) and q(p) <= q(hi). All bytes are < 128, so one subtraction compares all eight
// without borrows (SWAR): byte i of (P | 0x80..) - B keeps its high bit iff P_i >= B_i.
// axis_bytes: the two bytes of axis k (low step lo, high step hi) in their places.
inline uint64_t axis_bytes(int k, uint64_t lo, uint64_t hi) { return (lo | (127u - hi) << 32) << (8 * k); }
inline uint64_t point_word(uint64_t qx, uint64_t qy, uint64_t qz) {
  return axis_bytes(0, qx, qx) | axis_bytes(1, qy, qy) | axis_bytes(2, qz, qz);
}
inline bool box_word_contains(uint64_t box, uint64_t point) {
  constexpr uint64_t kHigh = 0x8080808080808080ull;
  return (((point | kHigh) - box) & kHigh) == kHigh;
}
// The same test with the point's word complemented once per lookup (point_word_complement):
// byte i of complement + box is (127 - P_i) + B_i <= 254, so no carry crosses a byte, and its
// high bit is set iff B_i > P_i. One addition and one test per candidate.
inline uint64_t point_word_complement(uint64_t point) { return 0x7F7F7F7F7F7F7F7Full - point; }
inline bool box_word_contains_complement(uint64_t box, uint64_t complement) {
  return ((complement + box) & 0x8080808080808080ull) == 0;
}

}  // namespace vessel::collision
