// runtime::State: everything that changes during a simulation (STYLE.md section 1, MuJoCo's
// mjData). make_state() sizes every array from the Model, so step() never allocates. A State
// can be copied to rewind, and several States can run on one Model.
// Units: mm, mm/s, mN.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "common/types.h"
#include "runtime/inputs.h"
#include "runtime/model.h"

namespace vessel::runtime {

using MatrixX9dRow = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;
using MatrixX12d = Eigen::Matrix<double, Eigen::Dynamic, 12, Eigen::RowMajor>;
using MatrixX6dRow = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;

// What step() counts. Never reset by step(); callers may zero it.
struct StepStats {
  int64_t steps = 0;              // step() calls that advanced the state
  int64_t rejected_steps = 0;     // step() calls ignored: bad dt, or the model is not built
  int64_t node_resets = 0;        // nodes reset to rest by the blow-up guard
  int64_t ignored_inputs = 0;     // forces/holds naming a missing vertex or with non-finite values
  int64_t cg_iterations = 0;      // total conjugate-gradient iterations
  int32_t last_cg_iterations = 0; // in the last integrator step
  double last_cg_residual = 0.0;  // relative preconditioned residual at the last CG exit
  int64_t cg_unconverged = 0;     // integrator steps whose CG hit the iteration cap
  int64_t relinearizations = 0;   // implicit steps that evaluated the linearisation (full or patch)
  int64_t lagged_steps = 0;       // implicit steps that kept the last one (ModelOptions::relinearize_fraction)
};

// The changing part of one MassSpringSystem, with the integrator's scratch.
struct MassSpringState {
  MatrixX3d position;  // node positions, mm (nnode x 3)
  MatrixX3d velocity;  // node velocities, mm/s (nnode x 3)
  MatrixX3d force;     // total force at the start of the last integrator step, mN (nnode x 3)

  // Inputs of one step, filled by step() from Inputs.
  MatrixX3d external;          // external force on each node, mN (nnode x 3)
  std::vector<uint8_t> held;   // 1 = fixed this step: pinned in the model or held by Inputs (nnode)

  // Implicit-Euler scratch (runtime/integrator.cpp), recomputed every step; a step that keeps the
  // linearisation (lag_* below) keeps the coefficients, the blocks in precond and matrix_block;
  // the gather overwrites the directions and gradients (the lanes' scatter leaves them).
  MatrixX3d spring_direction;  // unit direction n of each spring (nspring x 3)
  VectorXd spring_coef_nn;     // c1 of the spring's system block c1 n nᵀ + c2 I (nspring)
  VectorXd spring_coef_id;     // c2 (nspring)
  MatrixX12d term_gradient;    // ∂V/∂x or ∂θ/∂x of each four-node term's nodes (nterm x 12)
  VectorXd term_coef;          // h² s of each four-node term's block s g gᵀ (nterm)
  MatrixX9dRow precond;        // inverse of each node's 3x3 diagonal block, row-major (nnode x 9)
  // Per-element results of the element passes, which the per-node gathers add up
  // (runtime/kernels/implicit_passes.h).
  VectorXd spring_force;       // fs: force along n on the spring's first node, mN (nspring)
  MatrixX3d spring_kv;         // the spring's K v at its first node (minus at the second) (nspring x 3)
  MatrixX6dRow spring_block;   // the distinct entries b00 b01 b02 b11 b12 b22 of its system block (nspring x 6)
  VectorXd term_force;         // fc of each four-node term, f_a = −fc g_a (nterm)
  VectorXd term_kv;            // s (g·v) of each four-node term, K v share s (g·v) g_a (nterm)
  MatrixX3d rhs, dv, residual, z, direction, product;  // CG vectors (nnode x 3 each)
  // The assembled system matrix (runtime/kernels/system_matrix.h): one 3x3 block per block of
  // MassSpringSystem::matrix_column, stored column by column, plus one zero padding block
  // ((nblock + 1) x 9; empty when the product is matrix-free).
  MatrixX9dRow matrix_block;
  int32_t last_cg_iterations = 0;  // CG iterations of the last implicit step (full or patch); 0 after a reset
  // The two-level preconditioner (runtime/coarse_correction.h): the coarse matrix Pᵀ A P over
  // the aggregates, factored in place (block profile L D Lᵀ, MassSpringSystem::coarse_profile_*),
  // and its right-hand side / solution.
  VectorXd coarse_factor;         // 9 doubles per profile block (9 coarse_profile_start[naggregate])
  MatrixX3d coarse_vector;        // (naggregate x 3)
  double coarse_h = 0.0;          // the step h the factor was assembled for; 0 = no factor
  int64_t coarse_held_key = -1;   // which nodes were held then (count and index sum)
  int32_t coarse_last_iterations = 0;  // CG iterations of the last step with it

  // The lagged linearisation (runtime/integrator.h, ModelOptions::relinearize_fraction): the
  // positions, h and held nodes of the last full step that relinearised, and whether
  // matrix_block holds its matrix. lag_h = 0: none kept (the next step relinearises).
  MatrixX3d lag_position;         // (nnode x 3)
  MatrixX3d lag_spring_length2;  // each spring's squared-length interval of a kept step, and its squared
                                 // length then (−1: no stiffness) (nspring x 3)
  double lag_h = 0.0;
  int64_t lag_held_key = -1;
  bool lag_matrix_filled = false;

  bool asleep = true;  // at rest with no force: not integrated (ModelOptions::sleep_*)
};

struct State {
  double time = 0.0;  // s
  ModelKind last_model = ModelKind::surface_ms;  // the model the last step ran

  // The simulation surface as the last step's model left it, mm (nvert x 3). This is what
  // rendering and collision read, whichever model runs.
  MatrixX3d surface;

  MassSpringState surface_ms;  // sized when the model has the surface mass-spring, else empty
  LocalPatchState surface_patch;  // which nodes of surface_ms the local patch steps (ModelOptions::surface_local_patch)
  MassSpringState volume_ms;   // sized when the model has the volume mass-spring, else empty

  // The MM-Model: the centerline and spokes, and the local displacement it carries on the
  // surface mass-spring in rest space (sized when the model has the MM-Model, else empty).
  CenterlineState mm;
  MassSpringState mm_local;
  LocalPatchState mm_patch;  // which nodes of mm_local the local patch steps (MMOptions::local_patch)
  std::array<PointForce, kMaxPointForces> mm_forces{};  // the step's valid forces (scratch)

  StepStats stats;
};

// A State at rest: positions = rest positions, zero velocities, every buffer sized.
State make_state(const Model& model);

// Back to rest (keeps the sizes; does not touch stats).
void reset_state(const Model& model, State& state);

}  // namespace vessel::runtime
