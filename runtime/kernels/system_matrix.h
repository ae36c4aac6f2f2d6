// The implicit Euler step's system matrix A = (1 + h alpha) M + h² K_anchor + Σ spring blocks +
// Σ four-node term blocks (runtime/integrator.h), assembled as a 3x3-block sparse matrix (BSR),
// for the conjugate-gradient product (issue 4: the mass-spring step's cost).
//
// Why: the matrix-free product applies each spring's block c1 n nᵀ + c2 I and each four-node
// term's coef g gᵀ from the stored linearisation, ~120 instructions per hinge, and a surface CG
// iteration runs it once. The assembled product reads each 3x3 block once per iteration
// (9 multiply-adds, one row after the other, no scatter); the blocks are filled once per step
// from the same stored linearisation. It pays where the four-node terms dominate (the surface:
// each hinge is 16 blocks to fill but only 2 new ones in the pattern); for springs alone (the
// volume model without volume terms) a spring's 5 stored numbers are a cheaper product than its
// 2 off-diagonal blocks, so ModelOptions::cg_product (automatic) chooses by the instruction
// estimate system_matrix_pays().
//
// Pattern (MassSpringSystem::matrix_*, built with the Model by build_system_matrix_pattern(),
// which build_node_incidence() calls): row i holds its diagonal block and one block per node
// that shares a spring or a four-node term with it, column-sorted. The values are
// MassSpringState::matrix_block (nblock + 1 padding x 9; each 3x3 block stored column by column,
// which is its transpose's row-major layout), filled every step.
//
// Fill order: each row's blocks start at zero with (1 + h alpha) m + h² ka on the diagonal, then
// the springs add in ascending order, then the four-node terms, so each block is summed in the
// same order by the full step and by the local patch step (which fills only the rows of its
// awake and frontier nodes from its active elements, ascending: every element of an awake row is
// active). The product sums row i's blocks in column order; with the same blocks, the patch's
// awake rows are the full step's bit for bit. Nothing here allocates or throws, except
// build_system_matrix_pattern. Units: mm, s, kg, mN.
#pragma once

#include <cstdint>

#include "runtime/model.h"

namespace vessel::runtime {

struct MassSpringState;

// Fills system.matrix_* from spring_node and term_node (allocates: with the Model).
void build_system_matrix_pattern(MassSpringSystem& system);
// Whether the pattern matches the system's current sizes.
bool has_system_matrix(const MassSpringSystem& system);
// Blocks of the pattern (0 without one).
int32_t system_matrix_blocks(const MassSpringSystem& system);
// Rows of MassSpringState::matrix_block: the blocks plus one padding block (zero), which the
// product's 4-wide loads of the last block reach into.
inline int32_t system_matrix_value_rows(const MassSpringSystem& system) { return system_matrix_blocks(system) + 1; }
// Whether an assembled product is expected to cost fewer instructions per CG iteration than the
// matrix-free one, including its fill amortised over `expected_iterations` iterations
// (estimates from callgrind, runtime/README.md, Integrator).
bool system_matrix_pays(const MassSpringSystem& system, double expected_iterations);
// Whether the step's CG uses the assembled product for this choice (automatic: system_matrix_pays).
bool uses_system_matrix(const MassSpringSystem& system, CgProduct product);

namespace kernels {

// The fill. `list` = nullptr: every row (spring, term) [0, count); else the listed ones.
// init: row i's blocks to zero, its diagonal block to ((1 + h alpha) m_i + h² ka_i) I.
void system_matrix_init_rows(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                             int32_t count);
// Adds each spring's block c1 n nᵀ + c2 I (from st.spring_direction, spring_coef_nn, spring_coef_id)
// at (i, i) and (j, j), minus it at (i, j) and (j, i).
void system_matrix_add_springs(const MassSpringSystem& sys, MassSpringState& st, const int32_t* list,
                               int32_t count);
// Adds each four-node term's coef g_a g_bᵀ (st.term_coef, st.term_gradient) at (a, b).
void system_matrix_add_terms(const MassSpringSystem& sys, MassSpringState& st, const int32_t* list, int32_t count);

// out_i = Σ_k B_ik p_k for every row i (0 on the held rows, st.held); returns p·out summed row by
// row (as integrator.cpp's dot_all). p (nnode x 3, row-major) is read, out written.
double system_matrix_product(const MassSpringSystem& sys, const MassSpringState& st, const double* p, double* out);
// The same on the listed rows only (the local patch's awake nodes; none of them held).
void system_matrix_product_rows(const MassSpringSystem& sys, const MassSpringState& st, const int32_t* rows,
                                int32_t count, const double* p, double* out);

}  // namespace kernels
}  // namespace vessel::runtime
