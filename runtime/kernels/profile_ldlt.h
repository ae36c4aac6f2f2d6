// Block profile (envelope, "skyline") LDLᵀ of a symmetric positive definite matrix made of 3x3
// blocks, for the implicit step of the deformable centerline (runtime/centerline_implicit.cpp):
// one block row per node. Pure functions on caller storage: no allocation, no throw.
//
// Storage (lower triangle, block row by block row): block row r holds block columns first[r] .. r
// contiguously, 9 doubles per block (row-major 3x3), from blocks + 9 start[r]; the diagonal
// block last (full, symmetric). start has n + 1 entries, start[r + 1] = start[r] + r − first[r] + 1.
// The factor L (unit block lower triangular) has the same profile as A (no fill outside it,
// George and Liu 1981), so the factorization overwrites A in place: block row r then holds L_rc
// for c < r, and the diagonal block holds D_r⁻¹ (D block diagonal, SPD 3x3 blocks).
//
// Why blocks rather than scalars: the scalar profile's inner products are short serial chains
// (latency-bound: measured ~15 µs for the artificial vessel's 216 unknowns); 3x3 block products
// are 27 independent multiply-adds.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>

namespace vessel::runtime::kernels {

using Block3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

/// Inverse of a symmetric 3x3 block by its adjugate. Returns false (and leaves out unchanged)
/// when the block is not positive definite to working precision or not finite.
inline bool invert_spd_block(const Block3& a, Block3& out) {
  const double c00 = a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1);
  const double c01 = a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2);
  const double c02 = a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0);
  const double det = a(0, 0) * c00 + a(0, 1) * c01 + a(0, 2) * c02;
  const double scale = std::abs(a(0, 0)) * std::abs(a(1, 1)) * std::abs(a(2, 2));
  if (!(a(0, 0) > 0) || !(c00 > 0) || !(det > 1e-14 * scale) || !std::isfinite(det)) return false;
  const double inv = 1.0 / det;
  out(0, 0) = c00 * inv;
  out(0, 1) = (a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2)) * inv;
  out(0, 2) = (a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1)) * inv;
  out(1, 0) = c01 * inv;
  out(1, 1) = (a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0)) * inv;
  out(1, 2) = (a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2)) * inv;
  out(2, 0) = c02 * inv;
  out(2, 1) = (a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1)) * inv;
  out(2, 2) = (a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0)) * inv;
  return true;
}

// s −= Σ_j A_j B_jᵀ over `count` consecutive 3x3 blocks (row-major) from a and b; the nine sums
// stay in registers (27 independent multiply-adds per block).
inline void subtract_block_products(double* s, const double* a, const double* b, int32_t count) {
  double s00 = s[0], s01 = s[1], s02 = s[2], s10 = s[3], s11 = s[4], s12 = s[5], s20 = s[6], s21 = s[7], s22 = s[8];
  for (int32_t j = 0; j < count; ++j, a += 9, b += 9) {
    for (int k = 0; k < 3; ++k) {
      const double a0 = a[k], a1 = a[3 + k], a2 = a[6 + k];
      const double b0 = b[k], b1 = b[3 + k], b2 = b[6 + k];
      s00 -= a0 * b0; s01 -= a0 * b1; s02 -= a0 * b2;
      s10 -= a1 * b0; s11 -= a1 * b1; s12 -= a1 * b2;
      s20 -= a2 * b0; s21 -= a2 * b1; s22 -= a2 * b2;
    }
  }
  s[0] = s00; s[1] = s01; s[2] = s02; s[3] = s10; s[4] = s11; s[5] = s12; s[6] = s20; s[7] = s21; s[8] = s22;
}

/// In-place block LDLᵀ of the profile matrix (see above). A diagonal block whose Schur
/// complement is not positive definite (round-off on a nearly singular system; the centerline's
/// matrix is SPD by construction) is replaced by the diagonal of its original block and counted:
/// returns the number of such blocks (0 on an SPD matrix).
inline int32_t block_profile_ldlt_factor(int32_t n, const int32_t* first, const int32_t* start, double* blocks) {
  int32_t fixed = 0;
  for (int32_t r = 0; r < n; ++r) {
    const int32_t fr = first[r];
    double* row_r = blocks + 9 * start[r];  // block c of row r at row_r + 9 (c − fr), c in [fr, r]
    // U_rc = A_rc − Σ_k U_rk L_ckᵀ; row r keeps U until scaled by D_c⁻¹ below.
    for (int32_t c = fr; c < r; ++c) {
      const int32_t fc = first[c];
      const int32_t k0 = std::max(fr, fc);
      subtract_block_products(row_r + 9 * (c - fr), row_r + 9 * (k0 - fr), blocks + 9 * (start[c] + k0 - fc), c - k0);
    }
    double* diag_r = row_r + 9 * (r - fr);
    const Block3 a_rr = Eigen::Map<const Block3>(diag_r);
    // L_rc = U_rc D_c⁻¹ and D_r = A_rr − Σ_c U_rc L_rcᵀ.
    for (int32_t c = fr; c < r; ++c) {
      double* u = row_r + 9 * (c - fr);
      const double* dinv = blocks + 9 * (start[c + 1] - 1);
      double l[9];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) l[3 * i + j] = u[3 * i] * dinv[j] + u[3 * i + 1] * dinv[3 + j] + u[3 * i + 2] * dinv[6 + j];
      subtract_block_products(diag_r, u, l, 1);
      for (int q = 0; q < 9; ++q) u[q] = l[q];
    }
    const Block3 d = Eigen::Map<const Block3>(diag_r);
    Block3 inv;
    if (!invert_spd_block(d, inv)) {
      ++fixed;
      inv.setZero();
      for (int i = 0; i < 3; ++i) inv(i, i) = a_rr(i, i) > 0 && std::isfinite(a_rr(i, i)) ? 1.0 / a_rr(i, i) : 1.0;
    }
    Eigen::Map<Block3> diag_out(diag_r);
    diag_out = inv;
  }
  return fixed;
}

/// Solves L D Lᵀ x = b in place (x holds b on entry, 3 n values), with the factor of
/// block_profile_ldlt_factor.
inline void block_profile_ldlt_solve(int32_t n, const int32_t* first, const int32_t* start, const double* blocks,
                                     double* x) {
  for (int32_t r = 0; r < n; ++r) {  // L y = b, then z = D⁻¹ y
    const int32_t fr = first[r];
    const double* l = blocks + 9 * start[r];
    double s0 = x[3 * r], s1 = x[3 * r + 1], s2 = x[3 * r + 2];
    for (int32_t k = fr; k < r; ++k, l += 9) {
      const double y0 = x[3 * k], y1 = x[3 * k + 1], y2 = x[3 * k + 2];
      s0 -= l[0] * y0 + l[1] * y1 + l[2] * y2;
      s1 -= l[3] * y0 + l[4] * y1 + l[5] * y2;
      s2 -= l[6] * y0 + l[7] * y1 + l[8] * y2;
    }
    x[3 * r] = s0;
    x[3 * r + 1] = s1;
    x[3 * r + 2] = s2;
  }
  for (int32_t r = 0; r < n; ++r) {
    const double* dinv = blocks + 9 * (start[r + 1] - 1);
    const double y0 = x[3 * r], y1 = x[3 * r + 1], y2 = x[3 * r + 2];
    x[3 * r] = dinv[0] * y0 + dinv[1] * y1 + dinv[2] * y2;
    x[3 * r + 1] = dinv[3] * y0 + dinv[4] * y1 + dinv[5] * y2;
    x[3 * r + 2] = dinv[6] * y0 + dinv[7] * y1 + dinv[8] * y2;
  }
  for (int32_t r = n - 1; r >= 0; --r) {  // Lᵀ x = z
    const int32_t fr = first[r];
    const double* l = blocks + 9 * start[r];
    const double x0 = x[3 * r], x1 = x[3 * r + 1], x2 = x[3 * r + 2];
    for (int32_t k = fr; k < r; ++k, l += 9) {
      x[3 * k] -= l[0] * x0 + l[3] * x1 + l[6] * x2;
      x[3 * k + 1] -= l[1] * x0 + l[4] * x1 + l[7] * x2;
      x[3 * k + 2] -= l[2] * x0 + l[5] * x1 + l[8] * x2;
    }
  }
}

}  // namespace vessel::runtime::kernels
