// runtime::Model: everything a package holds that the simulation needs, compiled once and
// immutable afterwards (STYLE.md section 1, MuJoCo's mjModel). Everything that changes lives in
// runtime::State (runtime/state.h). Units: mm, s, kg; stiffness mN/mm, damping mN·s/mm.
//
// Flat arrays, one row per element; the shape of each is given at its declaration.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "common/package.h"
#include "common/types.h"
#include "runtime/inputs.h"
#include "runtime/local_patch.h"
#include "runtime/mm_model.h"

namespace vessel::runtime {

// How step() integrates the mass-spring models (see runtime/integrator.h for the reasons).
enum class Integrator : uint8_t {
  implicit_euler = 0,       // backward Euler, one Newton step solved by conjugate gradients
  semi_implicit_euler = 1,  // symplectic Euler (explicit): cheap, only conditionally stable
};
const char* integrator_name(Integrator integrator);  // "implicit-euler", "semi-implicit-euler"

// How the implicit step's conjugate gradients apply the system matrix (runtime/integrator.h,
// runtime/kernels/system_matrix.h).
enum class CgProduct : uint8_t {
  automatic = 0,    // assembled where it is estimated cheaper (system_matrix_pays), else matrix-free
  matrix_free = 1,  // spring by spring and term by term from the stored linearisation
  assembled = 2,    // the 3x3-block sparse matrix, filled once per step
};

struct ModelOptions {
  // Which models to build; a model whose package sections are missing is not built.
  bool build_surface_ms = true;
  bool build_volume_ms = true;
  bool build_mm = true;

  // Replaces the package's material section (or the defaults when it has none).
  std::optional<MaterialSection> material;

  Integrator integrator = Integrator::implicit_euler;
  int substeps = 1;                // integrator steps per step() call, >= 1
  int cg_max_iterations = 40;      // implicit Euler: conjugate-gradient iteration cap
  double cg_tolerance = 1e-3;      // implicit Euler: relative residual |r|/|b| (preconditioned norm)
  double cg_force_tolerance_mN = 1e-3;  // ... or absolute: RMS residual force per free node, mN
  bool cg_warm_start = false;      // implicit Euler: start CG from the previous step's Δv (measured: no gain, see integrator.h)
  // implicit Euler: add a coarse correction on node aggregates to the block-Jacobi
  // preconditioner (runtime/coarse_correction.h), refactored when the last step needed more than
  // cg_coarse_refresh_iterations CG iterations (or dt or the held nodes changed).
  bool cg_coarse_correction = true;
  int cg_coarse_refresh_iterations = 20;
  // implicit Euler: how CG applies the system matrix (CgProduct). The assembled matrix is filled
  // before a step's first CG iteration when the last step needed at least
  // cg_assemble_from_iteration iterations, otherwise only when the CG reaches that iteration (the
  // iterations before it run matrix-free), so steps that converge at once do not pay the fill.
  // 0: always filled before the first iteration.
  CgProduct cg_product = CgProduct::automatic;
  int cg_assemble_from_iteration = 5;
  // implicit Euler: lag the linearisation (runtime/integrator.h, "Lagged linearisation"). A step
  // keeps the system matrix, its preconditioner and coarse factor of the last step that
  // relinearised while every node is within this fraction of the mean rest spring length of its
  // position then (and no spring turned by more than 0.02 rad or changed its transverse stiffness
  // by more than 1 % of k, the last step's CG needed at most cg_coarse_refresh_iterations, h and the
  // held nodes are the same, the product assembled, no warm start);
  // it evaluates the forces and the right-hand side h f − h² K v exactly, at today's positions, and
  // solves with the kept matrix. 0: relinearise every step (the former step bit for bit).
  // 0.01 (14 µm on the artificial vessel's surface): chosen by measurement, runtime/README.md.
  double relinearize_fraction = 0.01;

  // Stiffness-proportional (Rayleigh) damping: each spring's damper is d = beta k (mN·s/mm),
  // likewise for the bending hinges and tet volume terms.
  double stiffness_damping_s = 2e-3;
  // Return ("anchor") spring from every surface node of the mass-spring models to its rest
  // position, mN/mm: the tissue around the vessel, and what brings a released surface back to
  // rest. (MaterialSection::return_stiffness_mN_per_mm is the MM-Model's atom return spring.)
  double anchor_stiffness_mN_per_mm = 0.1;
  // Volume-preservation stiffness of each tet of the volume model (runtime/kernels/tet_volume.h),
  // mN/mm; 0 = edge springs only, as in the paper.
  double tet_volume_stiffness_mN_per_mm = 0.0;

  // The paper's vessel is held at its ends: pin every node of each cap (on or beyond its plane,
  // found from the centerline's capped end points and cap normals). Without a centerline nothing is pinned
  // by this rule. The MM-Model's centerline is held at the same ends: the atom nearest to each
  // capped end point is pinned (added to mm.pinned_atoms).
  bool hold_ends = true;
  std::vector<int32_t> pinned_vertices;  // more surface vertices to pin (each also pins its tet node)

  // The MM-Model's own options (runtime/mm_model.h).
  MMOptions mm;

  // The surface mass-spring model: step only its moving part, the same local patch as the
  // MM-Model's local mode (runtime/local_patch.h; within 2 % of the full step, runtime/README.md
  // "Local patch"). Off by default: the surface-ms model is the paper's baseline, a full-surface
  // step per update, and Table 1 compares against that.
  LocalPatchOptions surface_local_patch = disabled_local_patch();

  // Sleeping: a mass-spring model with no force on it whose nodes are all within
  // sleep_distance_mm of rest and slower than sleep_speed_mm_per_s is snapped to rest and not
  // integrated until a force arrives (Box2D's sleeping bodies). It lets the MM-Model skip its
  // idle local part, and a released vessel settle exactly at rest.
  double sleep_distance_mm = 1e-6;
  double sleep_speed_mm_per_s = 1e-4;

  // Blow-up guard (like MuJoCo's mj_checkPos/mj_checkVel): a node with a non-finite position
  // or velocity, a speed above this, or a displacement from rest above max_displacement_mm is
  // reset to rest with zero velocity and counted in State::stats.
  double max_speed_mm_per_s = 1e5;
  double max_displacement_mm = 1e4;
};

// A mass-spring system over nnode nodes (paper eq. (1)): the surface model and the volume model
// are both one of these, so they share the integrator.
struct MassSpringSystem {
  int32_t nnode = 0;
  int32_t nspring = 0;
  int32_t ntet = 0;    // volume-preservation terms (0 for the surface)
  int32_t nhinge = 0;  // bending hinges (0 for the volume)
  int32_t nterm() const { return ntet + nhinge; }

  MatrixX3d rest_position;      // rest position of each node, mm (nnode x 3)
  VectorXd mass;                // lumped mass, kg (nnode)
  VectorXd inv_mass;            // 1/mass, 0 = pinned, 1/kg (nnode)
  VectorXd anchor_stiffness;    // return spring to the rest position, mN/mm (nnode)

  MatrixX2i spring_node;        // the two nodes of each spring (nspring x 2)
  VectorXd spring_rest_length;  // mm (nspring)
  VectorXd spring_stiffness;    // k of eq. (1), mN/mm (nspring)
  VectorXd spring_damping;      // damper along the spring, mN·s/mm (nspring)

  // Four-node terms, solved like the springs: term t in [0, ntet) is the volume term of tet t,
  // term ntet + h the bending hinge h (kernels/bending.h layout: x0, x1 the edge, x2, x3 the
  // wings). term_node holds both (nterm = ntet + nhinge).
  MatrixX4i term_node;          // nodes of each four-node term (nterm x 4)
  VectorXd tet_rest_volume;     // mm³ (ntet)
  VectorXd tet_stiffness;       // k, mN/mm (ntet), kernels/tet_volume.h
  VectorXd tet_force_coef;      // derived: k V0^(-1/3), force factor = coef (V/V0 − 1), mN/mm² (ntet)
  VectorXd tet_hessian_coef;    // derived: k V0^(-4/3), ∂²E/∂V², mN/mm⁵ (ntet)
  VectorXd hinge_rest_angle;    // rest dihedral angle θ0, rad (nhinge)
  VectorXd hinge_rest_cos;      // derived: cos θ0 (nhinge)
  VectorXd hinge_rest_sin;      // derived: sin θ0 (nhinge)
  VectorXd hinge_stiffness;     // k ℓ² of E = k ℓ² (1 − cos(θ − θ0)), mN·mm/rad² (nhinge)

  double mass_damping = 0.0;    // mass-proportional damping d_i = alpha m_i of eq. (1), 1/s
  double term_damping = 0.0;    // stiffness-proportional damping of the four-node terms, beta, s
  double mean_spring_length = 0.0;  // derived by build_node_incidence(): mean rest length, mm (the lag's scale)

  // Derived by build_node_incidence() (runtime/kernels/implicit_passes.h), which the builders
  // call: each node's springs and four-node terms, ascending, for the integrator's per-node
  // gathers (CSR). An entry encodes the element and the node's place in it.
  VectorXi node_spring_offsets;  // node i's springs: node_spring_entry[offsets[i]..offsets[i+1]) (nnode + 1)
  VectorXi node_spring_entry;    // 2 s + e: spring s, node i its end e (0 or 1) (2 nspring)
  VectorXi node_term_offsets;    // node i's four-node terms: node_term_entry[offsets[i]..offsets[i+1]) (nnode + 1)
  VectorXi node_term_entry;      // 4 t + a: term t, node i its node a (0..3) (4 nterm)

  // Derived by build_system_matrix_pattern() (runtime/kernels/system_matrix.h), which
  // build_node_incidence() calls: the block pattern of the implicit step's system matrix (BSR,
  // 3x3 blocks; the values are MassSpringState::matrix_block). nblock = matrix_row_offsets[nnode].
  VectorXi matrix_row_offsets;   // row i's blocks: [offsets[i], offsets[i+1]) (nnode + 1)
  VectorXi matrix_column;        // block column (node) of each block, ascending within a row (nblock)
  VectorXi matrix_diagonal;      // index of row i's diagonal block (nnode)
  MatrixX2i spring_matrix_block; // spring s = (i, j): its blocks (i, j) and (j, i) (nspring x 2)
  VectorXi term_matrix_block;    // term t: block (node a, node b) at 16 t + 4 a + b (16 nterm)

  // Derived by build_coarse_space() (runtime/coarse_correction.h), which the builders call: the
  // aggregates of the CG's two-level preconditioner, numbered so that the coarse matrix has a
  // narrow block profile. naggregate = 0: block Jacobi only.
  int32_t naggregate = 0;
  VectorXi node_aggregate;        // aggregate of each node, −1 for a pinned node (nnode)
  VectorXi coarse_profile_first;  // first block column of each coarse block row (naggregate)
  VectorXi coarse_profile_start;  // coarse row r's blocks start at block start[r] (naggregate + 1)
};

// Surface mass-spring: nodes are the simulation-surface vertices (node i = vertex i), a spring
// on every edge, a bending hinge on every interior edge (system.nhinge).
struct SurfaceMassSpring {
  MassSpringSystem system;
  LocalPatchTopology patch;  // node adjacency for the MM-Model's local patch step (runtime/local_patch.h)
};

// Volume mass-spring: springs on the tet edges, lumped tet masses, optional volume terms.
struct VolumeMassSpring {
  MassSpringSystem system;
  VectorXi surface_node;  // tet node of each simulation-surface vertex (nvert)
};

struct Model {
  ModelOptions options;
  MaterialSection material;  // the constants used (package's, or options.material)
  std::string source;        // package path, or "<memory>"

  // The simulation surface: every model reports its deformation on these vertices.
  int32_t nvert = 0;
  int32_t ntri = 0;
  MatrixX3d surface_rest;  // rest position of each surface vertex, mm (nvert x 3)
  MatrixX3i triangles;     // outward counter-clockwise (ntri x 3)
  VectorXi vertex_pinned;  // 1 if the vertex is pinned (held ends, options.pinned_vertices) (nvert)

  std::optional<SurfaceMassSpring> surface_ms;
  std::optional<VolumeMassSpring> volume_ms;

  // The MM-Model (paper section 2): the deformable centerline and the spokes. Built when the
  // package has medial_atoms and spokes and the surface mass-spring is built too: the MM-Model
  // carries local (below-threshold) displacements on the surface mass-spring, in rest space
  // (runtime/mm_model.h, "How the two models combine").
  std::optional<CenterlineModel> mm;

  bool has(ModelKind kind) const;  // is that model built?
};

// Compiles a package into a Model. Needs the surface section; the volume model needs tet_mesh,
// the MM-Model needs medial_atoms and spokes (and the surface mass-spring); models whose
// sections are missing are skipped. Throws InputError (file = package_name) on inconsistent input (bad indices,
// degenerate springs, inverted tets).
Model build_model(const Package& package, const ModelOptions& options = {},
                  const std::string& package_name = "<memory>");

// The sections build_model() reads for these options (for read_package's mask).
SectionMask sections_needed(const ModelOptions& options);

// Reads only the sections the options need from a .vpkg file, then build_model().
Model load_model(const std::string& path, const ModelOptions& options = {});

}  // namespace vessel::runtime
