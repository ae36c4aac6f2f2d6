// Edge and connectivity helpers shared by analyze_mesh, repair_mesh and cap_holes (internal
// to prep/; the public functions are the ones named after their files).
#pragma once

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <vector>

#include "common/types.h"

namespace vessel::prep::topology {

// One use of an undirected edge {a, b} (a < b) by a triangle.
struct EdgeUse {
  int32_t a, b;       // the edge's vertices, a < b
  int32_t triangle;   // the triangle using it
  bool forward;       // the triangle runs a -> b (else b -> a)
};

inline bool has_repeated_index(const MatrixX3i& F, Eigen::Index f) {
  return F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 2) == F(f, 0);
}

// Every edge use of every triangle without a repeated index, sorted by (a, b, triangle): the
// uses of one edge are contiguous. A triangle with a repeated index has no proper edges and
// is skipped (analyze_mesh reports it as degenerate).
inline std::vector<EdgeUse> sorted_edge_uses(const MatrixX3i& F) {
  std::vector<EdgeUse> uses;
  uses.reserve(static_cast<size_t>(F.rows()) * 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (has_repeated_index(F, f)) continue;
    for (int k = 0; k < 3; ++k) {
      const int32_t u = F(f, k), v = F(f, (k + 1) % 3);
      uses.push_back({std::min(u, v), std::max(u, v), static_cast<int32_t>(f), u < v});
    }
  }
  std::sort(uses.begin(), uses.end(), [](const EdgeUse& x, const EdgeUse& y) {
    if (x.a != y.a) return x.a < y.a;
    if (x.b != y.b) return x.b < y.b;
    return x.triangle < y.triangle;
  });
  return uses;
}

// Calls visit(first, last) for each group [first, last) of uses of one edge.
template <class Visit>
void for_each_edge(const std::vector<EdgeUse>& uses, Visit&& visit) {
  for (size_t i = 0; i < uses.size();) {
    size_t j = i + 1;
    while (j < uses.size() && uses[j].a == uses[i].a && uses[j].b == uses[i].b) ++j;
    visit(i, j);
    i = j;
  }
}

// Union-find with path halving; the root of a set is its smallest element, so results do not
// depend on the order of the unions.
class UnionFind {
 public:
  // (one spare element: GCC 12's -Warray-bounds misfires on a vector that may be empty)
  explicit UnionFind(size_t n) : parent_(n + 1) { std::iota(parent_.begin(), parent_.end(), 0); }
  int64_t find(int64_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void unite(int64_t x, int64_t y) {
    x = find(x);
    y = find(y);
    if (x == y) return;
    if (x < y) parent_[y] = x; else parent_[x] = y;
  }

 private:
  std::vector<int64_t> parent_;
};

}  // namespace vessel::prep::topology
