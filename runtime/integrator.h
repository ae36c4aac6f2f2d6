// Time integration of a MassSpringSystem (paper eq. (1)).
//
// The paper integrates eq. (1) explicitly, which is only conditionally stable: the time step
// must stay below about 2/omega_max (omega_max the highest natural frequency, sqrt(k/m) of the
// stiffest spring on the lightest node, times a small factor for the node's valence), and it
// falls as the stiffness ratio grows. Two integrators are provided:
//
// - Implicit (backward) Euler, the default. One Newton step per time step (Baraff and Witkin
//   1998, "Large steps in cloth simulation"):
//     (M + h C + h² K) Δv = h (f(x, v) − h K v),   v' = v + Δv,   x' = x + h v'
//   where K = −∂f/∂x and C = −∂f/∂v. Each spring's K block drops its compressive transverse
//   part (kernels/spring.h) and each four-node term (tet volume, bending hinge) uses its
//   Gauss–Newton block, so the system matrix is symmetric positive definite and is solved by
//   preconditioned conjugate gradients (block Jacobi plus a coarse correction on node aggregates,
//   runtime/coarse_correction.h; started from Δv = 0).
//   ModelOptions::cg_warm_start (vessel-bench table1 --warm-start) starts from the previous
//   step's Δv instead; measured no better here (7.83e9 against 6.72e9 instructions for 400
//   updates of GF(400) on the artificial vessel: Δv rings with the stiff modes from step to
//   step). Rebuilding the preconditioner only every 8 steps saved 4.5% of the instructions but
//   raised CG iterations from 10.5 to 16.8 per update, so it is rebuilt with every
//   linearisation. CG applies A·p with the matrix assembled as 3x3 blocks (kernels/system_matrix.h,
//   ModelOptions::cg_product), filled once per linearisation from the linearisation stored in MassSpringState (spring n, c1, c2; term
//   gradient and coefficient), before the first iteration when the last step needed at least
//   cg_assemble_from_iteration iterations, else when CG reaches that iteration (the iterations
//   before run matrix-free, spring by spring and term by term, from the same stored numbers).
//   Lagged linearisation (ModelOptions::relinearize_fraction, on by default): while every node
//   is within that fraction of the mean rest spring length of where the last relinearising step
//   evaluated it, no spring has turned by more than 0.02 rad or changed its transverse stiffness
//   by more than 1 % of k, the last step needed at most coarse_refresh_iterations CG iterations,
//   and h, the held nodes and the coarse factor are the same, a step keeps that step's assembled
//   matrix, block-Jacobi blocks and the coarse factor and evaluates only the forces
//   and the right-hand side, exactly as above at today's positions; CG then applies the kept
//   matrix from its first iteration. A held load's equilibrium is the same (the forces are
//   exact); the transient moves within the CG tolerance's band (runtime/README.md, Integrator).
//   The force evaluation runs as element passes and a per-node gather (kernels/implicit_passes.h;
//   the scatter for systems too large for the cache; the same bits either way), and each CG
//   iteration as the product plus one fused pass (the assembled product adds a pass for the
//   direction update). Backward Euler is unconditionally stable for springs and damps the high
//   frequencies the explicit scheme blows up on; the price is numerical damping of the fastest
//   modes, which a surgical trainer does not miss.
// - Semi-implicit (symplectic) Euler: v' = v + h M⁻¹ f(x, v), x' = x + h v'. One force
//   evaluation per substep, stable only for h below the limit above; kept as the paper's
//   explicit baseline and for the measured stable-step comparison in runtime/README.md.
//
// Pinned nodes (inverse mass 0) and nodes held by Inputs keep their position and get zero
// velocity: their rows are filtered out of the CG system (Baraff and Witkin's constraint filter).
//
// Blow-up guard, after every integrator step (like MuJoCo's mj_checkPos / mj_checkVel): a node
// whose position or velocity is not finite, whose speed exceeds max_speed or whose displacement
// from rest exceeds max_displacement is put back at rest with zero velocity and counted.
//
// Nothing here allocates, throws or reads a clock: the result depends only on the inputs.
#pragma once

#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime {

struct IntegratorSettings {
  Integrator kind = Integrator::implicit_euler;
  int substeps = 1;
  int cg_max_iterations = 40;
  double cg_tolerance = 1e-3;
  double cg_force_tolerance_mN = 1e-3;
  bool warm_start = false;
  bool coarse_correction = true;      // two-level preconditioner (runtime/coarse_correction.h)
  int coarse_refresh_iterations = 20;  // rebuild its factor after a step with more CG iterations
  CgProduct product = CgProduct::automatic;  // matrix-free or assembled CG product (kernels/system_matrix.h)
  int assemble_from_iteration = 5;     // fill the assembled matrix at once if the last step needed this many
                                       // iterations, else when CG reaches this iteration (ModelOptions)
  double relinearize_fraction = 0.0;   // lagged linearisation (ModelOptions::relinearize_fraction); 0 = off
  double max_speed_mm_per_s = 1e5;
  double max_displacement_mm = 1e4;
};
IntegratorSettings integrator_settings(const ModelOptions& options);

// Sizes every array of `state` for `system` and puts it at rest (allocates: call at creation).
// The assembled system matrix (state.matrix_block) is sized only when `product` uses it.
void make_mass_spring_state(const MassSpringSystem& system, MassSpringState& state,
                            CgProduct product = CgProduct::automatic);
// Positions back to rest, velocities and forces to zero. No allocation.
void reset_mass_spring_state(const MassSpringSystem& system, MassSpringState& state);

// Advances by dt (split into settings.substeps steps). Reads state.external (mN, nnode x 3) and
// state.held (nnode) as this step's inputs. Never allocates or throws.
void advance_mass_spring(const MassSpringSystem& system, MassSpringState& state,
                         const IntegratorSettings& settings, double dt, StepStats& stats);

// Total force on each node at the current positions and velocities, including state.external,
// into state.force (mN). Used by the integrators and by tests. Drops a kept linearisation.
void compute_mass_spring_forces(const MassSpringSystem& system, MassSpringState& state);

// out = A p, the implicit step's system matrix (M + h C + h² K of the last force evaluation with
// this h, held rows zeroed) applied to p without assembling it; returns p·out. p is not changed.
// For tests (the coarse correction's Galerkin product is checked against it).
// After a step that kept the linearisation, the stored directions and gradients are that step's
// and the coefficients the kept ones: call linearize_mass_spring first for a true linearisation.
double apply_implicit_system(const MassSpringSystem& system, const MassSpringState& state, double h, MatrixX3d& p,
                             MatrixX3d& out);

// The CG iteration at which this step fills the assembled matrix: 0 when the last step needed at
// least settings.assemble_from_iteration iterations (state.last_cg_iterations), else that iteration.
int assemble_from_iteration(const MassSpringState& state, const IntegratorSettings& settings);

// The same product with the assembled system matrix (kernels/system_matrix.h), filled here from
// the stored linearisation; state.matrix_block must be sized (make_mass_spring_state with
// CgProduct::assembled). For tests: the same matrix up to round-off. Drops a kept linearisation.
double apply_assembled_system(const MassSpringSystem& system, MassSpringState& state, double h, MatrixX3d& p,
                              MatrixX3d& out);

// The force evaluation with the implicit step's linearisation for step h (what the step does
// before its CG solve): st.force, st.rhs, the stored blocks and the block-Jacobi preconditioner.
// Drops a kept linearisation (the next step relinearises).
void linearize_mass_spring(const MassSpringSystem& system, MassSpringState& state, double h);

struct MassSpringEnergy {
  double kinetic = 0;  // ½ Σ m v², mN·mm
  double spring = 0;   // Σ ½ k (l − l0)²
  double anchor = 0;   // Σ ½ k_a |x − x0|²
  double volume = 0;   // Σ tet volume terms
  double bending = 0;  // Σ hinge terms
  double potential() const { return spring + anchor + volume + bending; }
  double total() const { return kinetic + potential(); }
};
MassSpringEnergy mass_spring_energy(const MassSpringSystem& system, const MassSpringState& state);

}  // namespace vessel::runtime
