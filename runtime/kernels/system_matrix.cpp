// The assembled (BSR) system matrix of the implicit Euler step; see system_matrix.h.
#include "runtime/kernels/system_matrix.h"

// The 4-double vectors below are passed between inline functions only; their ABI does not matter.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#include <algorithm>
#include <cstring>
#include <vector>

#include "runtime/avx2_clone.h"

#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime {
namespace {
// CG iterations a filled matrix is expected to serve (CgProduct::automatic).
constexpr double kAutomaticExpectedIterations = 8.0;
}  // namespace

void build_system_matrix_pattern(MassSpringSystem& sys) {
  const int32_t n = sys.nnode;
  const int32_t nterm = sys.nterm();
  // Each node's neighbours through springs and four-node terms, with itself.
  std::vector<std::vector<int32_t>> columns(size_t(std::max(0, n)));
  for (int32_t i = 0; i < n; ++i) columns[size_t(i)].push_back(i);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = sys.spring_node(s, 0), j = sys.spring_node(s, 1);
    columns[size_t(i)].push_back(j);
    columns[size_t(j)].push_back(i);
  }
  for (int32_t t = 0; t < nterm; ++t)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) columns[size_t(sys.term_node(t, a))].push_back(sys.term_node(t, b));
  sys.matrix_row_offsets = VectorXi::Zero(n + 1);
  for (int32_t i = 0; i < n; ++i) {
    auto& c = columns[size_t(i)];
    std::sort(c.begin(), c.end());
    c.erase(std::unique(c.begin(), c.end()), c.end());
    sys.matrix_row_offsets[i + 1] = sys.matrix_row_offsets[i] + int32_t(c.size());
  }
  sys.matrix_column.resize(sys.matrix_row_offsets[n]);
  sys.matrix_diagonal.resize(n);
  for (int32_t i = 0; i < n; ++i) {
    const auto& c = columns[size_t(i)];
    std::copy(c.begin(), c.end(), sys.matrix_column.data() + sys.matrix_row_offsets[i]);
    sys.matrix_diagonal[i] = sys.matrix_row_offsets[i] + int32_t(std::lower_bound(c.begin(), c.end(), i) - c.begin());
  }
  auto block = [&](int32_t i, int32_t j) {
    const auto& c = columns[size_t(i)];
    return sys.matrix_row_offsets[i] + int32_t(std::lower_bound(c.begin(), c.end(), j) - c.begin());
  };
  sys.spring_matrix_block.resize(sys.nspring, 2);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = sys.spring_node(s, 0), j = sys.spring_node(s, 1);
    sys.spring_matrix_block(s, 0) = block(i, j);
    sys.spring_matrix_block(s, 1) = block(j, i);
  }
  sys.term_matrix_block.resize(16 * Eigen::Index(nterm));
  for (int32_t t = 0; t < nterm; ++t)
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        sys.term_matrix_block[16 * t + 4 * a + b] = block(sys.term_node(t, a), sys.term_node(t, b));
}

bool has_system_matrix(const MassSpringSystem& sys) {
  return sys.matrix_row_offsets.size() == sys.nnode + 1 && sys.matrix_diagonal.size() == sys.nnode &&
         sys.matrix_column.size() == sys.matrix_row_offsets[sys.nnode] &&
         sys.spring_matrix_block.rows() == sys.nspring &&
         sys.term_matrix_block.size() == 16 * Eigen::Index(sys.nterm());
}

int32_t system_matrix_blocks(const MassSpringSystem& sys) {
  return has_system_matrix(sys) ? sys.matrix_row_offsets[sys.nnode] : 0;
}

bool system_matrix_pays(const MassSpringSystem& sys, double expected_iterations) {
  if (!has_system_matrix(sys)) return false;
  // Instructions per CG iteration and per fill (callgrind, AVX2 clone, runtime/README.md,
  // Integrator): the matrix-free product per spring and per four-node term; the assembled one per
  // block and per row; the fill per block (zeroing), per spring and per term.
  constexpr double kFreeSpring = 45, kFreeTerm = 120, kBlock = 17, kRow = 10;
  constexpr double kFillBlock = 5, kFillSpring = 64, kFillTerm = 220;
  const double free_product = kFreeSpring * sys.nspring + kFreeTerm * sys.nterm();
  const double nblock = system_matrix_blocks(sys);
  const double product = kBlock * nblock + kRow * sys.nnode;
  const double fill = kFillBlock * nblock + kFillSpring * sys.nspring + kFillTerm * sys.nterm();
  return product + fill / std::max(1.0, expected_iterations) < free_product;
}

bool uses_system_matrix(const MassSpringSystem& sys, CgProduct product) {
  switch (product) {
    case CgProduct::matrix_free: return false;
    case CgProduct::assembled: return has_system_matrix(sys);
    case CgProduct::automatic: break;
  }
  return system_matrix_pays(sys, kAutomaticExpectedIterations);
}

namespace kernels {

void system_matrix_init_rows(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                             int32_t count) {
  const double mass_factor = 1.0 + h * sys.mass_damping;
  const double h2 = h * h;
  const int32_t* off = sys.matrix_row_offsets.data();
  double* val = st.matrix_block.data();
  for (int32_t k = 0; k < count; ++k) {
    const int32_t i = list ? list[k] : k;
    std::fill(val + 9 * Eigen::Index(off[i]), val + 9 * Eigen::Index(off[i + 1]), 0.0);
    const double dd = mass_factor * sys.mass[i] + h2 * sys.anchor_stiffness[i];
    double* b = val + 9 * Eigen::Index(sys.matrix_diagonal[i]);
    b[0] = dd, b[4] = dd, b[8] = dd;
  }
}

namespace {

// Four doubles (GCC/Clang vector extension): one AVX instruction in the AVX2 clone
// (runtime/avx2_clone.h), two SSE2 ones otherwise; the same IEEE operations lane by lane, so the
// same bits either way.
typedef double v4d __attribute__((vector_size(32)));
// Vectors pass by reference only: a 32-byte vector by value or as a return value changes the ABI
// between the default and the AVX2 clone (clang 14 refuses it as an argument, -Wpsabi).
inline void load4(const double* p, v4d& v) { std::memcpy(&v, p, sizeof v); }
inline void store4(double* p, const v4d& v) { std::memcpy(p, &v, sizeof v); }

// blk (9, one block) += the block whose entries 0..3 are lo, 4..7 hi and 8 last.
inline void add_block(double* blk, const v4d& lo, const v4d& hi, double last) {
  v4d a, b;
  load4(blk, a), load4(blk + 4, b);
  store4(blk, a + lo);
  store4(blk + 4, b + hi);
  blk[8] += last;
}

}  // namespace

VESSEL_AVX2_CLONE void system_matrix_add_springs(const MassSpringSystem& sys, MassSpringState& st,
                                                 const int32_t* list, int32_t count) {
  const int32_t* ends = sys.spring_node.data();
  const int32_t* blocks = sys.spring_matrix_block.data();
  const int32_t* diag = sys.matrix_diagonal.data();
  const double* dir = st.spring_direction.data();
  const double* c1s = st.spring_coef_nn.data();
  const double* c2s = st.spring_coef_id.data();
  double* val = st.matrix_block.data();
  for (int32_t k = 0; k < count; ++k) {
    const int32_t s = list ? list[k] : k;
    const double* n = dir + 3 * s;
    const double c1 = c1s[s], c2 = c2s[s];
    const double n0 = n[0], n1 = n[1], n2 = n[2];
    // kernels/implicit_assembly.h spring_element's block, in the same arithmetic (symmetric).
    const double b00 = c1 * n0 * n0 + c2, b01 = c1 * n0 * n1, b02 = c1 * n0 * n2;
    const double b11 = c1 * n1 * n1 + c2, b12 = c1 * n1 * n2, b22 = c1 * n2 * n2 + c2;
    const v4d lo = {b00, b01, b02, b01}, hi = {b11, b12, b02, b12};
    add_block(val + 9 * Eigen::Index(diag[ends[2 * s]]), lo, hi, b22);
    add_block(val + 9 * Eigen::Index(diag[ends[2 * s + 1]]), lo, hi, b22);
    add_block(val + 9 * Eigen::Index(blocks[2 * s]), -lo, -hi, -b22);
    add_block(val + 9 * Eigen::Index(blocks[2 * s + 1]), -lo, -hi, -b22);
  }
}

VESSEL_AVX2_CLONE void system_matrix_add_terms(const MassSpringSystem& sys, MassSpringState& st,
                                               const int32_t* list, int32_t count) {
  const int32_t* blocks = sys.term_matrix_block.data();
  const double* grad = st.term_gradient.data();
  const double* coefs = st.term_coef.data();
  double* val = st.matrix_block.data();
  for (int32_t k = 0; k < count; ++k) {
    const int32_t t = list ? list[k] : k;
    const double* g = grad + 12 * Eigen::Index(t);
    const double coef = coefs[t];
    // Block (a, b) = (coef g_a) g_bᵀ, stored column by column: entry 3 c + r = (coef g_a[r]) g_b[c]
    // (the product of kernels/implicit_assembly.h gather_term_force on the diagonal). Entries 0..3
    // are u_a ∘ w_b, 4..7 u'_a ∘ w'_b, 8 the last.
    v4d u[4], u2[4], w[4], w2[4];
    double last_a[4], last_b[4];
    for (int a = 0; a < 4; ++a) {
      const double ga0 = g[3 * a], ga1 = g[3 * a + 1], ga2 = g[3 * a + 2];
      const double c0 = coef * ga0, c1 = coef * ga1, c2 = coef * ga2;
      u[a] = v4d{c0, c1, c2, c0};
      u2[a] = v4d{c1, c2, c0, c1};
      w[a] = v4d{ga0, ga0, ga0, ga1};
      w2[a] = v4d{ga1, ga1, ga2, ga2};
      last_a[a] = c2;
      last_b[a] = ga2;
    }
    const int32_t* tb = blocks + 16 * Eigen::Index(t);
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b)
        add_block(val + 9 * Eigen::Index(tb[4 * a + b]), u[a] * w[b], u2[a] * w2[b], last_a[a] * last_b[b]);
  }
}

namespace {

// Row i of the product: Σ over its blocks in column order, each block (column-major) applied as
// col0 q0 + col1 q1 + col2 q2. Lane 3 of each 4-wide load reads the next entry (the value array
// has one padding block) and is dropped.
inline void product_row(const int32_t* off, const int32_t* col, const double* val, const double* p, int32_t i,
                        double* o) {
  v4d s = {0.0, 0.0, 0.0, 0.0};
  for (int32_t k = off[i]; k < off[i + 1]; ++k) {
    const double* b = val + 9 * Eigen::Index(k);
    const double* q = p + 3 * Eigen::Index(col[k]);
    v4d c0, c1, c2;
    load4(b, c0), load4(b + 3, c1), load4(b + 6, c2);
    s += c0 * q[0] + c1 * q[1] + c2 * q[2];
  }
  o[0] = s[0], o[1] = s[1], o[2] = s[2];
}

}  // namespace

VESSEL_AVX2_CLONE double system_matrix_product(const MassSpringSystem& sys, const MassSpringState& st,
                                               const double* p, double* out) {
  const int32_t* off = sys.matrix_row_offsets.data();
  const int32_t* col = sys.matrix_column.data();
  const double* val = st.matrix_block.data();
  const uint8_t* held = st.held.data();
  double pap = 0.0;
  for (int32_t i = 0; i < sys.nnode; ++i) {
    double* o = out + 3 * Eigen::Index(i);
    if (held[i])
      o[0] = o[1] = o[2] = 0.0;
    else
      product_row(off, col, val, p, i, o);
    const double* pi = p + 3 * Eigen::Index(i);
    pap += pi[0] * o[0];
    pap += pi[1] * o[1];
    pap += pi[2] * o[2];
  }
  return pap;
}

VESSEL_AVX2_CLONE void system_matrix_product_rows(const MassSpringSystem& sys, const MassSpringState& st,
                                                  const int32_t* rows, int32_t count, const double* p, double* out) {
  const int32_t* off = sys.matrix_row_offsets.data();
  const int32_t* col = sys.matrix_column.data();
  const double* val = st.matrix_block.data();
  for (int32_t k = 0; k < count; ++k) product_row(off, col, val, p, rows[k], out + 3 * Eigen::Index(rows[k]));
}

}  // namespace kernels
}  // namespace vessel::runtime
