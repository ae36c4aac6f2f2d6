// Two-level preconditioner for the implicit Euler step's conjugate gradients (runtime/integrator.h):
// block Jacobi plus a coarse correction on aggregates of nodes,
//   z = D⁻¹ r + P (Pᵀ A P)⁻¹ Pᵀ r,
// with P the piecewise-constant prolongation (an aggregate's translation moves each of its free
// nodes alike): additive two-level Schwarz with unsmoothed aggregation (Vaněk, Mandel and Brezina
// 1996; Saad, "Iterative Methods for Sparse Linear Systems", 2nd ed., section 14.5). Both terms
// are symmetric positive definite, so CG stays CG.
//
// Why: block Jacobi carries information one spring ring per iteration, but at a haptic step
// (h = 1 ms) the system matrix M + h C + h² K is dominated by h² K (a surface node weighs ~1e-6 kg,
// h² k ~ 1e-4), whose slow modes are the tube bending and moving as a whole between its held
// ends. Under a transient load those modes made CG run to its 40-iteration cap (runtime/README.md,
// Integrator). The coarse space holds exactly those smooth fields.
//
// The aggregates (built once with the Model): greedy breadth-first groups of about
// nfree / target_count connected free nodes over the springs; groups below a quarter of that are merged
// into a neighbour; then numbered by reverse Cuthill–McKee on the aggregate graph (springs and
// four-node terms), so the coarse matrix has a narrow block profile and its L D Lᵀ
// (kernels/profile_ldlt.h) has no fill outside it.
//
// The coarse matrix is assembled from the step's stored linearisation (MassSpringState) in
// O(springs + terms), without products: a spring with both ends in one aggregate adds nothing
// (its block rows cancel), a four-node term adds coef G_a G_bᵀ with G_a the sum of its gradient
// rows in aggregate a. Held nodes (pinned or held by Inputs) are left out of P, as the CG filters
// them. Nothing here allocates or throws at step time. Units: mm, s, kg, mN.
#pragma once

#include <cstdint>

#include "common/types.h"

namespace vessel::runtime {

struct MassSpringSystem;
struct MassSpringState;

// About kCoarseAggregates aggregates per system (at least kCoarseMinAggregateSize nodes each):
// 48 x 3 coarse unknowns keep the coarse solve at a few µs per CG iteration. On the artificial
// vessel that is ~24 surface nodes (a ~3 x 8 mm patch) or ~72 tet nodes per aggregate. Measured
// in runtime/README.md (Integrator, "Coarse correction").
constexpr int32_t kCoarseAggregates = 48;
constexpr int32_t kCoarseMinAggregateSize = 8;

// Fills system.naggregate, node_aggregate and coarse_profile_* (allocates: call when the system
// is built, after build_node_incidence(); both builders do). A system without free nodes gets
// no aggregates.
void build_coarse_space(MassSpringSystem& system, int32_t target_count = kCoarseAggregates);
// Whether build_coarse_space() has run for the system's current size.
bool has_coarse_space(const MassSpringSystem& system);

// Sizes state.coarse_* for the system (allocates: call with make_mass_spring_state).
void make_coarse_state(const MassSpringSystem& system, MassSpringState& state);

// Assembles Pᵀ A P (A = (1 + h alpha) M + h² K_anchor + the springs' and terms' blocks of
// state's linearisation, held rows and columns dropped) and factors it in state.coarse_factor.
// Returns the number of pivots the factorization had to fix (0 for an SPD matrix).
int32_t factor_coarse_system(const MassSpringSystem& system, MassSpringState& state, double h);

// state.coarse_vector = Pᵀ r (sums of r over each aggregate's free nodes), then solves the
// coarse system in place: state.coarse_vector = (Pᵀ A P)⁻¹ Pᵀ r.
void solve_coarse_system(const MassSpringSystem& system, MassSpringState& state, const MatrixX3d& r);

// z += P state.coarse_vector on the free rows. Returns r·z over all rows (summed row by row).
double add_coarse_correction(const MassSpringSystem& system, const MassSpringState& state, const MatrixX3d& r,
                             MatrixX3d& z);

}  // namespace vessel::runtime
