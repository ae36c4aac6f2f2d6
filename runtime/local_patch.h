// Local patch stepping of a surface mass-spring (paper eq. (1)): the MM-Model's local mode
// (paper section 2.2: a force below the switching threshold is handled by the surface
// mass-spring) integrates only the part of the surface that moves.
//
// Which nodes are awake (runtime/README.md, MM-Model, "Local patch", for the measured figures):
//   - the core: every free node within LocalPatchOptions::core_radius_mm (rest distance,
//     reached through springs) of a loaded node;
//   - every node awake in the last step that still moves: faster than wake_speed_mm_per_s, or out
//     of balance (net force above wake_force_mN), or, with no load, farther than
//     wake_distance_mm from rest;
//   - growth: every free neighbour of such a moving node, so the patch grows by one spring ring
//     per step while its boundary still moves (a long or large poke spreads the patch);
//   - resync: every free node, when the load changed by more than resync_load_fraction since the
//     last resync (a new poke, a release, a ramp): the static response of the surface to a load
//     is global (on the artificial vessel LF(10) moves nodes 10-15 mm away by half as much as the
//     loaded point: the whole tube bends), so the far field must settle under the new load
//     before it is frozen.
// Everything else is held where it is (its displacement frozen, its velocity zero): the patch
// boundary is a Dirichlet boundary. An awake node that stops moving is frozen where it settled;
// when no node is awake and no force acts, the part is snapped to rest (every node is then within
// wake_distance_mm of it).
//
// The step is the same implicit Euler step as runtime/integrator.h (one Newton step, block-
// Jacobi preconditioned CG, started from zero, with the same stopping rule) restricted to the
// awake nodes: the springs and four-node terms that touch an awake node are evaluated, held
// nodes enter as fixed; with the assembled CG product (runtime/kernels/system_matrix.h) the awake
// rows are filled from those elements and applied with the full step's row kernel. The patch
// keeps block Jacobi alone: the full step's coarse correction
// (runtime/coarse_correction.h) is for the whole tube's slow modes, which a settled patch with a
// held boundary does not have. With every free node awake and the full step's coarse
// correction off it gives the full step bit for bit (tests/runtime/mm_local_patch_test.cpp). More awake nodes than the capacity (max_awake_fraction
// of the nodes, fixed when the state is made; 0 = always) → the full-surface step runs instead
// (runtime/integrator.h) and every free node counts as awake for the next step; so does a patch
// that is expected to cost more than the full step (compare_work: its size and the CG counts last
// seen for each kind of step, counted work, no clock, so the choice is deterministic). The semi-implicit
// integrator and the warm start always run the full step.
//
// Model / State split (STYLE.md section 1): LocalPatchTopology is built once from the
// MassSpringSystem (CSR neighbour lists), LocalPatchState holds the awake flags and the lists,
// sized by make_local_patch_state(): the step never allocates, never throws and is
// deterministic. Units: mm, s, kg, mN.
#pragma once

#include <cstdint>
#include <vector>

#include "common/types.h"

namespace vessel::runtime {

struct MassSpringSystem;
struct MassSpringState;
struct StepStats;
struct IntegratorSettings;

constexpr int32_t kLocalPatchMaxLoads = 64;  // loaded nodes remembered for the resync test (= kMaxPointForces)

struct LocalPatchOptions {
  bool enabled = true;               // false: the local part runs the full-surface step
  double core_radius_mm = 2.0;       // always awake around each loaded node (rest distance, through springs)
  double wake_speed_mm_per_s = 1e-1; // a node faster than this stays awake, and wakes its neighbours
  double wake_force_mN = 2e-3;       // ... or whose net force is above this (out of balance; twice the CG stop of 1e-3 mN RMS, so the solver residual does not keep nodes awake)
  double wake_distance_mm = 1e-3;    // ... or, with no load, farther than this from rest
  // Every free node wakes (a full step) when the load has changed by more than this fraction of
  // the load the frozen nodes settled under (Σ over nodes of |f − f_ref| > fraction Σ |f_ref|),
  // e.g. at a new poke and at release: the static response of the surface to a load is global.
  // Infinity: never (the patch then only grows from its core, one ring per step).
  double resync_load_fraction = 0.01;
  double max_awake_fraction = 0.6;   // capacity, fraction of the nodes; beyond it the full step runs
  // Below the capacity, run the full step instead when it is expected to be cheaper: a patch of a
  // fraction a of the nodes that last needed k_p CG iterations (block Jacobi) against the full step
  // that last needed k_f (two-level), in units of one full force evaluation (full_step_is_cheaper).
  bool compare_work = true;
};

inline LocalPatchOptions disabled_local_patch() {
  LocalPatchOptions options;
  options.enabled = false;
  return options;
}

// Adjacency of a MassSpringSystem's nodes through its springs, in CSR form (built once).
struct LocalPatchTopology {
  int32_t nnode = 0;
  VectorXi neighbour_offsets;  // node i's neighbours: neighbours[offsets[i]..offsets[i+1]) (nnode + 1)
  VectorXi neighbours;         // the other end of each spring at each node, ascending per node (2 nspring)
  VectorXi spring_offsets;     // node i's springs: springs[spring_offsets[i]..spring_offsets[i+1]) (nnode + 1)
  VectorXi springs;            // (2 nspring)
  VectorXi term_offsets;       // node i's four-node terms: terms[term_offsets[i]..term_offsets[i+1]) (nnode + 1)
  VectorXi terms;              // (4 nterm)
};

LocalPatchTopology build_local_patch_topology(const MassSpringSystem& system);

// The changing part: which nodes are awake, and the lists of one step.
struct LocalPatchState {
  int32_t capacity = 0;            // most awake nodes a patch step takes (max_awake_fraction x nnode)
  std::vector<uint8_t> awake;      // 1 if the node was integrated by the last step (nnode)
  std::vector<uint8_t> next;       // scratch: the awake set being built (nnode)
  std::vector<uint8_t> touched;    // scratch: 1 = awake, 2 = held node of an active element (nnode)
  std::vector<uint8_t> spring_listed;  // scratch: 1 if the spring is in active_springs (nspring)
  std::vector<uint8_t> term_listed;    // scratch: 1 if the term is in active_terms (nterm)
  VectorXi awake_nodes;            // the awake nodes of the step, ascending, first nawake used (capacity)
  VectorXi frontier_nodes;         // held nodes that an active element touches, first nfrontier (nnode)
  VectorXi active_springs;         // springs with an awake end, ascending, first nactive_spring (nspring)
  VectorXi active_terms;           // four-node terms with an awake node, ascending (nterm)
  VectorXi queue;                  // scratch: breadth-first queue of the core search (nnode)
  VectorXi reference_nodes;        // the loaded nodes at the last resync (kLocalPatchMaxLoads), first nreference
  MatrixX3d reference_force;       // their external force then, mN (kLocalPatchMaxLoads x 3)
  int32_t nreference = 0;
  int32_t nawake = 0, nfrontier = 0, nactive_spring = 0, nactive_term = 0;

  bool last_full = false;          // the last step ran the full-surface step
  int32_t last_patch_cg = 0;       // CG iterations of the last patch step that integrated, less one per
                                   // full step the work rule chose since (compare_work)
  int32_t last_full_cg = -1;       // CG iterations of the last full step, −1 before the first (compare_work)
  int64_t work_full_steps = 0;     // full steps chosen by compare_work below the capacity (never reset)
  int64_t patch_steps = 0;         // steps integrated as a patch (never reset)
  int64_t full_steps = 0;          // steps that ran the full-surface step (capacity, work rule, integrator) (never reset)
  int64_t resyncs = 0;             // steps that woke every node because the load changed (never reset)
  int32_t max_awake = 0;           // largest awake set seen by a patch step (never reset)
};

// Sizes every array (allocates: call when the State is made) and puts it at rest.
void make_local_patch_state(const MassSpringSystem& system, const LocalPatchOptions& options,
                            LocalPatchState& patch);
// Nothing awake, the work rule's CG counts forgotten (keeps sizes and the step counters). No allocation.
void reset_local_patch_state(LocalPatchState& patch);

// Advances `state` by dt like advance_mass_spring (runtime/integrator.h), integrating only the
// awake nodes (see above). `loaded` lists the nodes with an external force this step (nloaded
// entries; state.external holds the forces, state.held the held flags). Never allocates or
// throws; the blow-up guard of runtime/integrator.h runs on the awake nodes.
void advance_local_patch(const MassSpringSystem& system, const LocalPatchTopology& topology,
                         const LocalPatchOptions& options, MassSpringState& state, LocalPatchState& patch,
                         const int32_t* loaded, int32_t nloaded, const IntegratorSettings& settings, double dt,
                         StepStats& stats);

}  // namespace vessel::runtime
