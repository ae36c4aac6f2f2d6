// The hash table shared by the adaptive (spatial_hash.h) and uniform (uniform_hash.h) grids,
// and by the boundary-triangle grid of contact_response.h.
//
// Teschner et al. (2003): grid cells are mapped into a hash table of fixed size by
//   H(x, y, z) = (x p1 xor y p2 xor z p3) mod n,   p1 = 73856093, p2 = 19349663, p3 = 83492791,
// and each bucket carries a timestamp so the table is never cleared: a bucket whose stamp is not
// the current frame's is empty. Eitz and Lixu (2007) add the grid level to the key with a fourth
// prime (we use p4 = 10000019). Our table size is a power of two (so "mod n" is a mask, not a
// division costing ~20 cycles per probe); because the low bits of the xor of products depend only
// on the low bits of the coordinates, the xor is finished by a Fibonacci multiplication and the
// top bits are taken.
//
// Buckets hold singly linked lists of entries (head index per bucket, next index per entry).
// Each entry stores the full cell key, so a lookup rejects entries of other cells that share
// its bucket: every (cell, item) pair is seen once, which is what makes the contact set free of
// duplicates. Capacity (buckets and entries) is fixed when the table is made; insert() reports
// overflow instead of growing, so a frame never allocates.
#pragma once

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
  if (x >= kLimit) return kMaxCellCoordinate;
  if (x <= -kLimit) return -kMaxCellCoordinate;
  const int64_t i = static_cast<int64_t>(x);  // truncates toward zero
  return i - static_cast<int64_t>(x < static_cast<double>(i));
}

// The full identity of a cell: 7 bits of level code and 19 bits per coordinate (coordinates
// wrap modulo 2^19; two cells of one tet never alias because a tet spans fewer than 2^19 cells
// per axis, and aliased cells of different tets are 2^19 cells apart, so the exact narrow phase
// rejects them).
inline uint64_t cell_key(uint32_t level_code, int64_t x, int64_t y, int64_t z) {
  constexpr uint64_t kMask = (uint64_t(1) << 19) - 1;
  return (uint64_t(level_code & 127u) << 57) | ((uint64_t(x) & kMask) << 38) |
         ((uint64_t(y) & kMask) << 19) | (uint64_t(z) & kMask);
}

// Teschner's hash with Eitz's level term, finished for a power-of-two table of 2^bits buckets.
inline uint32_t cell_bucket(uint32_t level_code, int64_t x, int64_t y, int64_t z, int bits) {
  const uint64_t h = (uint64_t(x) * kTeschnerPrime1) ^ (uint64_t(y) * kTeschnerPrime2) ^
                     (uint64_t(z) * kTeschnerPrime3) ^ (uint64_t(level_code) * kLevelPrime);
  return static_cast<uint32_t>((h * 0x9E3779B97F4A7C15ull) >> (64 - bits));
}

class CellHashTable {
 public:
  struct Entry {
    uint64_t key;   // cell_key() of the cell
    int32_t item;   // what was hashed (a tet or triangle index)
    int32_t next;   // next entry of the same bucket, -1 at the end
  };

  CellHashTable() = default;
  // max_bucket_bits: the table has at most 2^max_bucket_bits buckets; max_entries entries.
  CellHashTable(int max_bucket_bits, int32_t max_entries)
      : max_bits_(max_bucket_bits),
        buckets_(size_t(1) << max_bucket_bits),
        entries_(static_cast<size_t>(max_entries)) {}

  // Starts a new frame with 2^bits buckets (bits <= max_bucket_bits). O(1): the timestamp
  // empties every bucket.
  void begin_frame(int bits) {
    bits_ = bits < 1 ? 1 : (bits > max_bits_ ? max_bits_ : bits);
    nentry_ = 0;
    overflowed_ = false;
    if (++stamp_ == 0) {  // wrapped after 2^32 frames: really clear once
      for (Bucket& b : buckets_) b.stamp = 0;
      stamp_ = 1;
    }
  }

  // Chooses the bucket count for about `entries` entries at `buckets_per_entry` buckets each.
  int bits_for(int64_t entries, int buckets_per_entry) const {
    int bits = 1;
    while (bits < max_bits_ && (int64_t(1) << bits) < entries * buckets_per_entry) ++bits;
    return bits;
  }

  // Returns false (and remembers the overflow) when the entry capacity is exhausted.
  bool insert(uint32_t bucket, uint64_t key, int32_t item) {
    if (nentry_ >= static_cast<int32_t>(entries_.size())) {
      overflowed_ = true;
      return false;
    }
    Bucket& b = buckets_[bucket];
    if (b.stamp != stamp_) {
      b.stamp = stamp_;
      b.head = -1;
    }
    Entry& e = entries_[static_cast<size_t>(nentry_)];
    e.key = key;
    e.item = item;
    e.next = b.head;
    b.head = nentry_++;
    return true;
  }

  // First entry of a bucket this frame, or -1.
  int32_t head(uint32_t bucket) const {
    const Bucket& b = buckets_[bucket];
    return b.stamp == stamp_ ? b.head : -1;
  }
  const Entry& entry(int32_t i) const { return entries_[static_cast<size_t>(i)]; }

  int bits() const { return bits_; }
  int32_t size() const { return nentry_; }
  int32_t capacity() const { return static_cast<int32_t>(entries_.size()); }
  bool overflowed() const { return overflowed_; }

 private:
  struct Bucket {
    uint32_t stamp = 0;  // frame that last wrote this bucket
    int32_t head = -1;   // first entry, valid only when stamp is current
  };
  int max_bits_ = 1;
  int bits_ = 1;
  uint32_t stamp_ = 0;
  int32_t nentry_ = 0;
  bool overflowed_ = false;
  std::vector<Bucket> buckets_;  // (2^max_bucket_bits)
  std::vector<Entry> entries_;   // (max_entries)
};

}  // namespace vessel::collision
