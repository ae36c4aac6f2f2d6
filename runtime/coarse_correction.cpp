// The two-level CG preconditioner's aggregates, coarse matrix and coarse solve; see
// coarse_correction.h.
#include "runtime/coarse_correction.h"

#include <algorithm>
#include <vector>

#include "runtime/kernels/profile_ldlt.h"
#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime {
namespace {

// The other end of a node's spring entry (build_node_incidence: entry 2 s + e).
inline int32_t spring_neighbour(const MassSpringSystem& sys, int32_t entry) {
  return sys.spring_node(entry >> 1, 1 - (entry & 1));
}

// Breadth-first order of one connected component of `adjacency` from `start`, neighbours by
// ascending degree (Cuthill–McKee); appends to `order`, marks `seen`. Returns the last one reached.
int32_t cuthill_mckee(const std::vector<std::vector<int32_t>>& adjacency, int32_t start, std::vector<uint8_t>& seen,
                      std::vector<int32_t>& order) {
  const size_t head0 = order.size();
  order.push_back(start);
  seen[size_t(start)] = 1;
  std::vector<int32_t> next;
  for (size_t head = head0; head < order.size(); ++head) {
    next.clear();
    for (int32_t b : adjacency[size_t(order[head])])
      if (!seen[size_t(b)]) {
        seen[size_t(b)] = 1;
        next.push_back(b);
      }
    std::stable_sort(next.begin(), next.end(), [&](int32_t a, int32_t b) {
      return adjacency[size_t(a)].size() < adjacency[size_t(b)].size();
    });
    order.insert(order.end(), next.begin(), next.end());
  }
  return order.back();
}

}  // namespace

void build_coarse_space(MassSpringSystem& sys, int32_t target_count) {
  const int32_t n = sys.nnode;
  int32_t nfree = 0;
  for (int32_t i = 0; i < n; ++i) nfree += sys.inv_mass[i] > 0.0;
  const int32_t target_size =
      std::max(kCoarseMinAggregateSize, (nfree + std::max(1, target_count) - 1) / std::max(1, target_count));
  sys.naggregate = 0;
  sys.node_aggregate = VectorXi::Constant(n, -1);
  sys.coarse_profile_first.resize(0);
  sys.coarse_profile_start = VectorXi::Zero(1);
  auto is_free = [&](int32_t i) { return sys.inv_mass[i] > 0.0; };

  // Greedy breadth-first aggregates of up to target_size connected free nodes.
  std::vector<int32_t> aggregate(size_t(n), -1), size, queue;
  for (int32_t seed = 0; seed < n; ++seed) {
    if (!is_free(seed) || aggregate[size_t(seed)] >= 0) continue;
    const int32_t id = int32_t(size.size());
    queue.assign(1, seed);
    aggregate[size_t(seed)] = id;
    for (size_t head = 0; head < queue.size() && int32_t(queue.size()) < target_size; ++head) {
      const int32_t u = queue[head];
      for (int32_t k = sys.node_spring_offsets[u]; k < sys.node_spring_offsets[u + 1]; ++k) {
        const int32_t v = spring_neighbour(sys, sys.node_spring_entry[k]);
        if (!is_free(v) || aggregate[size_t(v)] >= 0 || int32_t(queue.size()) >= target_size) continue;
        aggregate[size_t(v)] = id;
        queue.push_back(v);
      }
    }
    size.push_back(int32_t(queue.size()));
  }
  if (size.empty()) return;
  // Fragments left between grown aggregates join a neighbouring full-size aggregate whole, so
  // every aggregate stays connected.
  const int32_t min_size = std::max<int32_t>(1, target_size / 4);
  std::vector<std::vector<int32_t>> members(size.size());
  for (int32_t u = 0; u < n; ++u)
    if (aggregate[size_t(u)] >= 0) members[size_t(aggregate[size_t(u)])].push_back(u);
  for (size_t a = 0; a < members.size(); ++a) {
    if (size[a] >= min_size) continue;
    int32_t into = -1;
    for (int32_t u : members[a]) {
      for (int32_t k = sys.node_spring_offsets[u]; k < sys.node_spring_offsets[u + 1] && into < 0; ++k) {
        const int32_t b = aggregate[size_t(spring_neighbour(sys, sys.node_spring_entry[k]))];
        if (b >= 0 && size_t(b) != a && size[size_t(b)] >= min_size) into = b;
      }
      if (into >= 0) break;
    }
    if (into < 0) continue;  // an isolated fragment stays an aggregate of its own
    for (int32_t u : members[a]) aggregate[size_t(u)] = into;
    size[size_t(into)] += size[a];
    size[a] = 0;
  }
  std::vector<int32_t> compact(size.size(), -1);
  int32_t count = 0;
  for (size_t a = 0; a < size.size(); ++a)
    if (size[a] > 0) compact[a] = count++;
  for (int32_t& a : aggregate)
    if (a >= 0) a = compact[size_t(a)];

  // Aggregate graph: every pair of distinct aggregates an element couples.
  std::vector<std::vector<int32_t>> adjacency(static_cast<size_t>(count));
  auto couple = [&](int32_t a, int32_t b) {
    if (a < 0 || b < 0 || a == b) return;
    adjacency[size_t(a)].push_back(b);
    adjacency[size_t(b)].push_back(a);
  };
  for (int32_t s = 0; s < sys.nspring; ++s)
    couple(aggregate[size_t(sys.spring_node(s, 0))], aggregate[size_t(sys.spring_node(s, 1))]);
  for (int32_t t = 0; t < sys.nterm(); ++t)
    for (int p = 0; p < 4; ++p)
      for (int q = p + 1; q < 4; ++q) couple(aggregate[size_t(sys.term_node(t, p))], aggregate[size_t(sys.term_node(t, q))]);
  for (auto& list : adjacency) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }

  // Reverse Cuthill–McKee from a pseudo-peripheral aggregate of each component.
  std::vector<uint8_t> seen(static_cast<size_t>(count), 0);
  std::vector<int32_t> order, probe;
  for (int32_t a = 0; a < count; ++a) {
    if (seen[size_t(a)]) continue;
    std::vector<uint8_t> probe_seen = seen;
    probe.clear();
    int32_t start = cuthill_mckee(adjacency, a, probe_seen, probe);
    probe_seen = seen;
    probe.clear();
    start = cuthill_mckee(adjacency, start, probe_seen, probe);
    cuthill_mckee(adjacency, start, seen, order);
  }
  std::reverse(order.begin(), order.end());
  std::vector<int32_t> rank(static_cast<size_t>(count));
  for (int32_t r = 0; r < count; ++r) rank[size_t(order[size_t(r)])] = r;

  sys.naggregate = count;
  for (int32_t i = 0; i < n; ++i) sys.node_aggregate[i] = aggregate[size_t(i)] < 0 ? -1 : rank[size_t(aggregate[size_t(i)])];
  sys.coarse_profile_first.resize(count);
  sys.coarse_profile_start.resize(count + 1);
  sys.coarse_profile_start[0] = 0;
  for (int32_t r = 0; r < count; ++r) {
    int32_t first = r;
    for (int32_t b : adjacency[size_t(order[size_t(r)])]) first = std::min(first, rank[size_t(b)]);
    sys.coarse_profile_first[r] = first;
    sys.coarse_profile_start[r + 1] = sys.coarse_profile_start[r] + r - first + 1;
  }
}

bool has_coarse_space(const MassSpringSystem& sys) {
  return sys.naggregate > 0 && sys.node_aggregate.size() == sys.nnode &&
         sys.coarse_profile_first.size() == sys.naggregate && sys.coarse_profile_start.size() == sys.naggregate + 1;
}

void make_coarse_state(const MassSpringSystem& sys, MassSpringState& st) {
  const bool on = has_coarse_space(sys);
  st.coarse_factor.setZero(on ? 9 * Eigen::Index(sys.coarse_profile_start[sys.naggregate]) : 0);
  st.coarse_vector.setZero(on ? sys.naggregate : 0, 3);
  st.coarse_h = 0.0;
  st.coarse_held_key = -1;
  st.coarse_last_iterations = 0;
}

int32_t factor_coarse_system(const MassSpringSystem& sys, MassSpringState& st, double h) {
  const int32_t* first = sys.coarse_profile_first.data();
  const int32_t* start = sys.coarse_profile_start.data();
  const int32_t* aggregate = sys.node_aggregate.data();
  const uint8_t* held = st.held.data();
  double* blocks = st.coarse_factor.data();
  st.coarse_factor.setZero();
  // Block (a, b) of the lower triangle, a >= b.
  auto block = [&](int32_t a, int32_t b) { return blocks + 9 * (start[a] + b - first[a]); };
  auto free_aggregate = [&](int32_t i) { return held[i] ? -1 : aggregate[i]; };

  const double mass_factor = 1.0 + h * sys.mass_damping;
  const double h2 = h * h;
  for (int32_t i = 0; i < sys.nnode; ++i) {
    const int32_t a = free_aggregate(i);
    if (a < 0) continue;
    const double d = mass_factor * sys.mass[i] + h2 * sys.anchor_stiffness[i];
    double* b = block(a, a);
    b[0] += d, b[4] += d, b[8] += d;
  }
  // A spring's system block B = c1 n nᵀ + c2 I couples its ends as [B −B; −B B].
  const double* dir = st.spring_direction.data();
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t a = free_aggregate(sys.spring_node(s, 0)), b = free_aggregate(sys.spring_node(s, 1));
    if (a == b) continue;  // both held, or both in one aggregate: the blocks cancel
    const double* nv = dir + 3 * s;
    const double c1 = st.spring_coef_nn[s], c2 = st.spring_coef_id[s];
    double B[9];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) B[3 * r + c] = c1 * nv[r] * nv[c] + (r == c ? c2 : 0.0);
    if (a >= 0)
      for (int k = 0; k < 9; ++k) block(a, a)[k] += B[k];
    if (b >= 0)
      for (int k = 0; k < 9; ++k) block(b, b)[k] += B[k];
    if (a >= 0 && b >= 0) {
      double* off = a > b ? block(a, b) : block(b, a);
      for (int k = 0; k < 9; ++k) off[k] -= B[k];
    }
  }
  // A four-node term's block coef g gᵀ: coef G_a G_bᵀ with G_a the sum of its gradient rows in a.
  const int32_t* tnode = sys.term_node.data();
  const double* grad = st.term_gradient.data();
  for (int32_t t = 0; t < sys.nterm(); ++t) {
    int32_t agg[4];
    double G[4][3];
    int m = 0, nfree = 0;
    for (int k = 0; k < 4; ++k) {
      const int32_t a = free_aggregate(tnode[4 * t + k]);
      if (a < 0) continue;
      ++nfree;
      const double* g = grad + 12 * t + 3 * k;
      int q = 0;
      while (q < m && agg[q] != a) ++q;
      if (q == m) {
        agg[m] = a;
        G[m][0] = G[m][1] = G[m][2] = 0.0;
        ++m;
      }
      G[q][0] += g[0], G[q][1] += g[1], G[q][2] += g[2];
    }
    if (m == 0 || (m == 1 && nfree == 4)) continue;  // translation-invariant term inside one aggregate
    const double coef = st.term_coef[t];
    for (int p = 0; p < m; ++p)
      for (int q = 0; q < m; ++q) {
        if (agg[p] < agg[q]) continue;
        double* o = block(agg[p], agg[q]);
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) o[3 * r + c] += coef * G[p][r] * G[q][c];
      }
  }
  // An aggregate whose nodes are all held has no coupling: identity, its coarse value stays 0.
  for (int32_t a = 0; a < sys.naggregate; ++a) {
    double* b = block(a, a);
    if (b[0] == 0.0 && b[4] == 0.0 && b[8] == 0.0) b[0] = b[4] = b[8] = 1.0;
  }
  return kernels::block_profile_ldlt_factor(sys.naggregate, first, start, blocks);
}

void solve_coarse_system(const MassSpringSystem& sys, MassSpringState& st, const MatrixX3d& r) {
  double* y = st.coarse_vector.data();
  st.coarse_vector.setZero();
  const int32_t* aggregate = sys.node_aggregate.data();
  const double* pr = r.data();
  for (int32_t i = 0; i < sys.nnode; ++i) {
    const int32_t a = st.held[size_t(i)] ? -1 : aggregate[i];
    if (a < 0) continue;
    y[3 * a] += pr[3 * i], y[3 * a + 1] += pr[3 * i + 1], y[3 * a + 2] += pr[3 * i + 2];
  }
  kernels::block_profile_ldlt_solve(sys.naggregate, sys.coarse_profile_first.data(), sys.coarse_profile_start.data(),
                                    st.coarse_factor.data(), y);
}

double add_coarse_correction(const MassSpringSystem& sys, const MassSpringState& st, const MatrixX3d& r, MatrixX3d& z) {
  const double* y = st.coarse_vector.data();
  const int32_t* aggregate = sys.node_aggregate.data();
  const double* pr = r.data();
  double* pz = z.data();
  double rz = 0.0;
  for (int32_t i = 0; i < sys.nnode; ++i) {
    const int32_t a = st.held[size_t(i)] ? -1 : aggregate[i];
    if (a >= 0) {
      pz[3 * i] += y[3 * a];
      pz[3 * i + 1] += y[3 * a + 1];
      pz[3 * i + 2] += y[3 * a + 2];
    }
    for (int c = 0; c < 3; ++c) rz += pr[3 * i + c] * pz[3 * i + c];
  }
  return rz;
}

}  // namespace vessel::runtime
