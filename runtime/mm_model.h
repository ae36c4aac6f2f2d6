// The MM-Model of paper section 2: a deformable centerline (medial atoms as mass points, eq. (1),
// with angular springs, return springs and dynamic assistant lines) and a surface rebuilt from
// the spokes (eq. (2), basic and advanced mechanisms), switched against the surface mass-spring
// by the magnitude of the applied force.
//
// Model / State split (STYLE.md section 1): CenterlineModel is compiled once from a package and
// never changes; CenterlineState holds everything that moves and is sized by
// make_centerline_state(), so mm_step() never allocates, never throws and is deterministic.
//
// Units: mm, s, kg; forces mN; stiffness mN/mm (angular: mN·mm/rad); energies mN·mm.
//
// Node numbering of the centerline system: nodes [0, natom) are the medial atoms, nodes
// [natom, natom + nvirtual_capacity) are the DAL virtual atoms (two per atom: index
// natom + 2 a + side, side 0 on the force side, 1 opposite), live only while a DAL is active.
//
// How the two models combine (the switching rule; details in /work/notes/mm.md):
//   surface position of node s = reconstruction(centerline)_s + Q_s (y_s − rest_s)
// where y is the surface mass-spring's node positions expressed in the rest (undeformed) space,
// rest_s the rest surface and Q_s the rotation of the hub atom's frame since rest. A force above
// MaterialSection::switch_force_mN (total of the step's point forces) moves the centerline
// (mm_step applies it to the three nearest atoms); a smaller force goes to the surface
// mass-spring in rest space (mm_force_to_rest_space rotates it there). Neither part jumps when
// the rule switches, so the surface does not jump either.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "common/package.h"
#include "common/types.h"
#include "runtime/inputs.h"
#include "runtime/local_patch.h"

namespace vessel::runtime {

using MatrixX9dMM = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;

// Which surface reconstruction of paper section 2.2 runs.
enum class Reconstruction : uint8_t {
  basic = 0,     // eq. (2): spokes rotate with the subsection AB, constant theta
  advanced = 1,  // theta = lambda theta_i, spokes turn about the tangents, crossings re-spaced
};

// How the deformable centerline is integrated (runtime/deformable_centerline.h).
enum class CenterlineIntegrator : uint8_t {
  implicit_euler = 0,      // one linearised backward Euler step per call, profile LDLᵀ (default)
  substepped_explicit = 1, // semi-implicit Euler with stability-bounded substeps (session 1-2 default)
};

struct MMOptions {
  Reconstruction reconstruction = Reconstruction::advanced;
  CenterlineIntegrator centerline_integrator = CenterlineIntegrator::implicit_euler;
  // Implicit step (runtime/centerline_implicit.cpp): second-order BDF2 after the first step of a
  // run (default; backward Euler, the first step's scheme, damps the slow bending modes visibly at
  // dt = 1 ms); and the lagged Jacobian: the stiffness matrix is re-assembled and re-factorized
  // only when a spring (or DAL spring) has turned or stretched by more than this fraction of its
  // rest length since the last factorization, scaled down by min(1, m/(k h²)) for stiff springs
  // (0 = every step), or when the pattern or the step changed. (0.2 was measured too loose:
  // Stability.TimeStepsFrom1e4To1over30 then saw 2.1% between dt = 1e-4 and 1e-3 s.)
  bool centerline_bdf2 = true;
  double jacobian_refresh_strain = 0.1;
  // The same rule for the DAL's springs, looser: the DAL's lines parallel to the centerline
  // turned past 0.1 in 443 of the 444 refactorizations of Table 1's 1,000 GF(400) updates. At 0.3
  // there are 167 (the median update is then a non-refactorizing one with margin: 11.4 against
  // 12.0 µs), and against the substepped reference (MMImplicit.AgreesWith...) the rise's rms error
  // goes from 0.563 to 0.615 mm of 8.98 and the held one from 0.02 % to 0.10 % (session 9).
  double dal_jacobian_refresh_strain = 0.3;
  // Longest implicit step, s: a longer call is split into equal steps no longer than this. One
  // linearised step over ~10 ms flings a new DAL's virtual atoms out of its plane (the planar
  // truss has no out-of-plane stiffness at rest length, so only their mass holds them): measured
  // on the artificial vessel under GF(400), a vertical DAL spring stretched from 4 to 20.7 mm in
  // one 1/30 s step, the centerline stored 100x the load's work, and the energy bound failed
  // from 9.5 ms (the aorta from ~10 ms; at 5 ms its worst DAL stretch was 35 %, at 3 ms 6 %).
  double max_implicit_step_s = 0.0025;
  bool respace_crossings = true;  // advanced only: the paper's V1/V2 re-spacing of crossed spokes

  // Dynamic assistant lines (paper section 2.1, Fig. 2(B)).
  bool use_dal = true;
  double dal_offset_radius_factor = 1.0;  // virtual atom offset from its atom = factor x atom radius
  double dal_stiffness_factor = 1.0;      // DAL spring stiffness = factor x centerline stiffness
  double dal_mass_factor = 1.0;           // virtual atom mass = factor x its atom's mass
  double dal_rebuild_angle_rad = 0.35;    // rebuild the DAL when the force direction turns more
  int32_t dal_reach_springs = 8;          // DAL spans atoms within this many springs of a loaded atom; 0 = all

  // Explicit substepping (semi-implicit Euler, see deformable_centerline.h), when
  // centerline_integrator is substepped_explicit.
  double substep_safety = 0.8;  // fraction of the Gershgorin bound on the critical step (0.95
                                // measured: the artificial vessel released after GF(400) kept
                                // 0.8 mm of 12 mm after 4 s, so the margin is needed)
  int32_t max_substeps = 20000;  // per mm_step call; beyond it the step is clamped (counted)

  // Surface lines for the crossing test: number of azimuth sectors; 0 = estimated from the mesh.
  int32_t surface_lines = 0;

  // Blow-up guard: an atom further than this from rest (or non-finite) resets the centerline
  // to rest. 0 = 100 x the model's bounding-box diagonal.
  double blowup_distance_mm = 0.0;

  // Sleeping (like ModelOptions::sleep_*): in local mode, a centerline whose atoms are all
  // within sleep_distance_mm of rest and slower than sleep_speed_mm_per_s is snapped to rest,
  // its surface rebuilt once, and then neither integrated nor rebuilt until a global force
  // arrives (a resting centerline with no force stays exactly at rest, so this skips no motion).
  double sleep_distance_mm = 1e-6;
  double sleep_speed_mm_per_s = 1e-4;

  // Angular springs on every pair of neighbours of every atom (also across junctions), paper
  // section 2.1; and return springs on every atom. Set to false to study Fig. 2(A).
  bool use_angular_springs = true;
  bool use_return_springs = true;

  // Atoms held at their rest position (inverse mass 0), e.g. where the vessel is held: the end
  // atoms (one spring only) when pin_end_atoms is set, plus the listed atom indices.
  bool pin_end_atoms = false;
  std::vector<int32_t> pinned_atoms;

  // Local mode (paper section 2.2, a force below the threshold): step only the moving part of
  // the surface mass-spring, a local patch (runtime/local_patch.h; figures in runtime/README.md).
  LocalPatchOptions local_patch;

  // Global mode (a force above the threshold): the paper rebuilds the surface from the spokes
  // alone, so the local displacement left from local mode is not simulated there but fades to
  // rest, y ← rest + (y − rest) e^(−dt/τ) with τ = this, s (no jump at the switch). 0: the local
  // surface mass-spring keeps integrating its free spring-back instead (measured under
  // vessel-bench haptic: ~20 CG iterations per update for ~0.3 s after the switch).
  double global_local_fade_s = 0.05;
};

// The compiled MM-Model: everything the package's medial_atoms, spokes, surface and material
// sections say, in the form the step needs. Immutable after build_centerline_model().
struct CenterlineModel {
  MMOptions options;
  MaterialSection material;

  // ---- medial atoms: the mass points of the deformable centerline (paper section 2.1) ----
  int32_t natom = 0;
  MatrixX3d rest_position;  // rest position of each atom, mm (natom x 3)
  VectorXd radius;          // inscribed radius at the atom, mm (natom)
  MatrixX9dMM rest_frame;   // package rest frame (tangent, normal, binormal) (natom x 9)
  VectorXd mass;            // lumped mass: the wall mass its spokes carry, kg (natom)
  VectorXd inv_mass;        // 1/mass, 1/kg; 0 = pinned (MMOptions::pin_end_atoms, pinned_atoms) (natom)
  VectorXi junction;        // 1 if the atom sits on a centerline junction (natom)
  VectorXi atom_branch;     // branch of the atom (package medial_atoms.branch) (natom)
  VectorXi neighbour_offsets;  // atom a's spring neighbours: neighbours[offsets[a]..offsets[a+1]) (natom + 1)
  VectorXi neighbours;         // (2 nspring)
  VectorXi load_candidate_offsets;  // atoms searched for the three nearest to a load on a's spokes (natom + 1)
  VectorXi load_candidates;         // atoms within 3 spring hops of a, a included
  MatrixX2i atom_axis;      // canonical (prev, next) neighbours of each atom, -1 = mirrored (natom x 2)

  // ---- frame propagation: atom frames are carried along the centerline (discrete parallel
  // transport over a spanning tree of the springs from a root per component), so neighbouring
  // atoms never twist against each other; the root turns with the smallest rotation of its
  // tangent (the paper's "no spin") ----
  VectorXi frame_order;          // atoms, parents before children (natom)
  VectorXi frame_parent;         // tree parent, -1 for a root (natom)
  MatrixX3d atom_rest_tangent;   // rest tangent from the canonical axis (natom x 3)
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> frame_rest_step;  // inverse rest transport parent->atom, quaternion (x, y, z, w) (natom x 4)

  // ---- centerline springs, eq. (1) ----
  int32_t nspring = 0;
  MatrixX2i spring_atoms;       // the two atoms of each spring (nspring x 2)
  VectorXd spring_rest_length;  // mm (nspring)
  VectorXd spring_stiffness;    // k, mN/mm (nspring)

  // ---- angular springs (kernels/angular_spring.h, directional form): one per pair of neighbours of an atom ----
  int32_t nangular = 0;
  MatrixX3i angular_atoms;      // (a, b, c): the angle is at hub b between b->a and b->c (nangular x 3)
  VectorXd angular_rest_angle;  // phi0, rad (nangular)
  MatrixX3d angular_rest_binormal;  // rest curvature binormal kb0 of (a, b, c), world rest coordinates (nangular x 3)
  VectorXi angular_directional;  // 1: directional spring (chain hub); 0: cosine spring (junction hub, whose
                                 // three pairwise angles already fix the arms' plane) (nangular)
  VectorXd angular_stiffness;   // mN·mm/rad² (nangular)
  VectorXi angular_count;       // angular springs each atom takes part in (as hub or end), for the substep bound (natom)

  // ---- return springs (kernels/return_spring.h): each atom to its rest position ----
  VectorXd return_stiffness;  // mN/mm (natom); 0 = none
  double damping_per_s = 0;   // mass-proportional damping of eq. (1), d_i = damping m_i, 1/s

  // ---- implicit step (runtime/centerline_implicit.cpp): unknowns ordered atom by atom along
  // solve_order (reverse Cuthill–McKee over springs and angular-spring ends), each atom's live
  // virtual atoms first, so the matrix is a narrow profile ----
  VectorXi solve_order;        // atoms in solve order (natom)
  int32_t envelope_capacity = 0;  // profile values (9 per 3x3 block) with every node and DAL spring live

  // ---- DAL capacity (fixed: no allocation when a DAL is built) ----
  int32_t nvirtual_capacity = 0;    // 2 natom
  int32_t ndal_spring_capacity = 0; // 2 (natom + 3 nspring)
  double dal_spring_stiffness = 0;  // mN/mm
  double dal_rebuild_cos = 1;       // cos(options.dal_rebuild_angle_rad)

  // ---- spoke axes: one per distinct (hub B, A, D) triple used by spokes ----
  int32_t naxis = 0;
  MatrixX3i axis_atoms;      // (B, A, D); A or D = -1 when mirrored through B (naxis x 3)
  MatrixX3d axis_rest_u;     // rest (A − B)/|A − B| (naxis x 3)
  MatrixX3d axis_rest_n;     // rest reference normal for the basic mechanism (naxis x 3)
  MatrixX3d axis_rest_t;     // rest tangent (bisector (D − B)/|D−B| − (A − B)/|A−B|, normalised) (naxis x 3)
  MatrixX3d axis_rest_tn;    // rest tangent-frame normal (naxis x 3)
  MatrixX3d axis_rest_tb;    // rest tangent-frame binormal t x tn (naxis x 3)
  VectorXd axis_rest_theta_i;  // rest included angle ABD, rad (naxis)

  // ---- spokes (paper section 2.2), sorted by axis ----
  int32_t nspoke = 0;
  VectorXi spoke_vertex;   // surface node C (nspoke)
  VectorXi spoke_axis;     // axis of the spoke (nspoke)
  VectorXi axis_spoke_offsets;  // axis g's spokes: [offsets[g], offsets[g + 1]) (naxis + 1)
  VectorXi axis_vertex_start;   // axis g's spokes' nodes when consecutive: spoke offsets[g] + k on node start + k; else -1 (naxis)
  MatrixX3d spoke_basic;   // eq. (2) coefficients r(cos θ, sin θ cos az, sin θ sin az) (nspoke x 3)
  VectorXd spoke_r;        // |BC| at rest, mm (nspoke)
  VectorXd spoke_cos_phi;  // azimuth of the spoke around the rest tangent frame (nspoke)
  VectorXd spoke_sin_phi;  // (nspoke)
  VectorXd spoke_beta0;    // rest elevation of the spoke from the tangent's normal plane, rad (nspoke)
  VectorXd spoke_r_cos_beta0;  // r cos beta0, mm (nspoke)
  VectorXd spoke_r_sin_beta0;  // r sin beta0, mm (nspoke)
  VectorXd spoke_inv_room0;  // 1/θ_i0(φ), the rest angular room on the spoke's side, 1/rad (nspoke)
  // −β0/θ_i0(φ) = −(spoke_beta0 spoke_inv_room0), computed once (the same double the spoke runs
  // formed per update): δ = gain (cos φ dkn + sin φ dkb) (surface_reconstruction.cpp) (nspoke)
  VectorXd spoke_delta_gain;

  // ---- surface lines for the crossing test of the advanced mechanism ----
  int32_t nline = 0;
  VectorXi line_offsets;  // line l's spokes: line_spokes[offsets[l]..offsets[l+1]) (nline + 1)
  VectorXi line_spokes;   // spoke indices ordered along the centerline (nspoke)
  VectorXi line_hub;      // hub atom of each entry of line_spokes (same length)
  VectorXi line_vertex;   // surface node of each entry of line_spokes (same length)
  VectorXi spoke_line_entry;  // the entry of line_spokes holding spoke s, -1 if on no line (nspoke)
  // Crossing guard (surface_reconstruction.cpp): the distinct (axis of entry j, axis of entry
  // j + 1) of consecutive entries of a line with different hubs (nline_axis_pair x 2), and per
  // axis (min r sin β0, max r sin β0, max r, max |β0| / min θ_i0(φ), rest bend·kn, rest bend·kb)
  // over its spokes, mm, mm, mm, 1, rad, rad (naxis x 6)
  int32_t nline_axis_pair = 0;
  MatrixX2i line_axis_pairs;
  Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor> axis_crossing_bound;

  // ---- the simulation surface ----
  int32_t nvert = 0;
  MatrixX3d surface_rest;  // rest surface, mm (nvert x 3)
  VectorXi vertex_spoke;   // the spoke of each surface node (nvert)

  double switch_force_mN = 50.0;  // paper section 2.2 threshold (material.switch_force_mN)
  double blowup_distance_mm = 0;  // resolved guard distance
};

// The changing part of the MM-Model. Sized once by make_centerline_state().
struct CenterlineState {
  // Centerline nodes: atoms then virtual atoms (see the numbering above).
  MatrixX3d position;  // mm (natom + nvirtual_capacity) x 3
  MatrixX3d velocity;  // mm/s (same)
  MatrixX3d force;     // total force of the last substep, mN (same)
  VectorXd node_inv_mass;  // 1/kg; 0 for a virtual atom not in use (same rows)
  MatrixX3d external;  // global force distributed to each atom this step, mN (natom x 3)
  MatrixX3d angular_target;  // kb* = Q_b kb0, the hub-frame-turned rest binormal, set per step (nangular x 3)

  // Dynamic assistant lines (live part of a fixed-capacity pool).
  bool dal_active = false;
  Eigen::Vector3d dal_direction = Eigen::Vector3d::Zero();  // unit force direction it was built for
  int32_t ndal_spring = 0;
  MatrixX2i dal_spring_nodes;  // (ndal_spring_capacity x 2), first ndal_spring used
  VectorXd dal_rest_length;    // mm (ndal_spring_capacity)
  VectorXi dal_hops;           // scratch: springs from the nearest loaded atom (natom)
  VectorXi dal_queue;          // scratch: breadth-first queue (natom)

  // Implicit step (profile LDLᵀ, runtime/centerline_implicit.cpp). The pattern (which nodes
  // are unknowns, the profile) is rebuilt when solver_pattern_dirty (a DAL was built or dropped).
  bool solver_pattern_dirty = true;
  int32_t nslot = 0;         // unknowns: one 3-vector (block row) per live, unpinned node
  VectorXi node_slot;        // block row of each node, -1 if not an unknown (natom + nvirtual_capacity)
  VectorXi slot_first;       // first block column of each block row's profile (natom + nvirtual_capacity)
  VectorXi slot_start;       // first block of each block row in solver_envelope (natom + nvirtual_capacity + 1)
  VectorXd solver_envelope;  // the matrix M (1 + h d) + h² K in 3x3 blocks, then its LDLᵀ factor (envelope_capacity + 4:
                             // the vector solve reads up to 3 doubles past the last block)
  VectorXd solver_factor_columns;  // the factor's blocks, each transposed (same size)
  VectorXd solver_lanes;     // scratch of the vector solve: 4 values per block row, mm/s (4 (natom + nvirtual_capacity))
  VectorXd solver_rhs;       // right-hand side, then Δv, per block row, for the scalar solve (compilers without vector
                             // extensions; GCC/Clang use solver_lanes), mm/s (3 (natom + nvirtual_capacity))
  // Where each element's 3x3 blocks go in solver_envelope, set with the pattern: (9 block
  // index) << 1 | transposed, -1 when a node is not an unknown. Centerline spring s: 3 s + (ii,
  // jj, ij); angular spring g: 3 nspring + 6 g + (aa, bb, cc, ba, ca, cb); DAL spring s:
  // 3 nspring + 6 nangular + 3 s + (ii, jj, ij); node i's diagonal block:
  // 3 nspring + 6 nangular + 3 ndal_spring_capacity + i.
  // (3 nspring + 6 nangular + 3 ndal_spring_capacity + natom + nvirtual_capacity)
  VectorXi element_block;
  VectorXd solver_stiffness;  // K at the last assembly, same profile (envelope_capacity)
  VectorXd node_mass;         // 1/node_inv_mass of each node, set with the pattern, kg (natom + nvirtual_capacity)
  // Squared refresh tolerance of each centerline spring, then each DAL spring, at h' =
  // refresh_tolerance_h (0: to be computed), mm² (nspring + ndal_spring_capacity)
  VectorXd refresh_tolerance2;
  double refresh_tolerance_h = 0;
  MatrixX3d bdf2_shift;       // scratch: w = (x − x₋)/3 of the step, mm (natom + nvirtual_capacity) x 3
  // x_i − x_j of each spring, then each DAL spring, when K was assembled (the stale test's
  // reference), mm ((nspring + ndal_spring_capacity) x 3)
  MatrixX3d factor_spring_vector;
  double factor_h = 0;        // h' of the factor M (1 + h' d) + h'² K (h, or 2h/3 for BDF2), s
  bool factor_valid = false;  // solver_envelope holds the factor of K at factor_spring_vector and factor_h
  MatrixX3d previous_position;  // x_{n-1} for BDF2, mm (natom + nvirtual_capacity) x 3
  MatrixX3d previous_velocity;  // v_{n-1}, mm/s (same)
  MatrixX3d stepped_position;   // x_n as the last implicit step left it (anything else restarts BDF2) (same)
  double previous_h = 0;        // dt of the last implicit step, s
  bool history_valid = false;   // previous_* belong to this run (same pattern, same dt)
  int64_t refactorizations = 0;  // assemblies + factorizations of the implicit matrix (never reset)
  int64_t pivot_fixes = 0;   // non-SPD pivot blocks replaced (0 on an SPD matrix; counted, never reset)

  // Atom frames as moved by the centerline (computed by the reconstruction).
  MatrixX3d tangent;  // current tangent of each atom (natom x 3)
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> atom_rotation;  // rotation since rest, quaternion (x, y, z, w) (natom x 4)

  // Spoke axes as moved by the centerline (computed by the reconstruction).
  MatrixX3d axis_u;   // current (A − B)/|A − B| (naxis x 3)
  MatrixX3d axis_n;   // current basic reference normal (transported without spin) (naxis x 3)
  MatrixX3d axis_t;   // current tangent (naxis x 3)
  MatrixX3d axis_tn;  // current tangent-frame normal (naxis x 3)
  MatrixX3d axis_k;   // (k·tn, k·tb, π − θ_i): bend direction in the tangent frame (naxis x 3)
  MatrixX9dMM axis_rotation;  // rotation since rest of the frame the mechanism uses, row-major (naxis x 9)
  // Scratch of the reconstruction: update_spoke_axes between its two passes (qa t0, k = u + v,
  // |k|, |v − u|), then column 0 = |bend k − bend0 k0| for the small-change and crossing bounds and
  // columns 1-2 its (n, b) components for the spokes' elevation change (naxis x 8)
  Eigen::Matrix<double, Eigen::Dynamic, 8, Eigen::RowMajor> axis_scratch;

  MatrixX3d surface_base;   // reconstruction of the surface from the centerline, mm (nvert x 3)
  // Scratch of the advanced reconstruction, the spokes of the axis being rebuilt from index 0 (each
  // axis reuses the start, which stays in L1): the spoke's end C by the small-change formula, mm,
  // and 1.0 where that formula holds (|delta| < 0.1, |beta| <= pi/2), else 0.0 (the end then
  // comes from the full kernel). Doubles, so that the loop vectorises. (nspoke each: room for
  // any axis's run rounded up to 4)
  VectorXd spoke_end_x, spoke_end_y, spoke_end_z, spoke_small_change;
  std::vector<uint8_t> spoke_respaced;  // 1 if the last reconstruction re-spaced this spoke (nspoke)
  // Scratch of the crossing scan, one column per entry j of the flat surface-line arrays
  // (line_offsets[nline] <= nspoke columns): rows 0-2 the hub B of the entry, rows 3-5 its
  // spoke's end C (copies of position and surface_base, contiguous so that the pair test
  // vectorises), row 6 = 1.0 when the pair (j, j + 1) may cross (it passes the cheap necessary
  // test of kernels::spokes_cross with a round-off margin), else 0.0: only those pairs get the
  // full test. mm (7 x line_offsets[nline])
  Eigen::Matrix<double, 7, Eigen::Dynamic, Eigen::RowMajor> line_scan;

  // Switching.
  bool global_mode = false;  // the last step's force was above the threshold
  bool asleep = true;        // at rest with no global force: not integrated (MMOptions::sleep_*)

  // Counters (never reset by the step).
  int64_t steps = 0;
  int64_t substeps = 0;
  int32_t last_substeps = 0;
  int64_t clamped_steps = 0;    // steps that needed more than max_substeps
  int64_t guard_resets = 0;     // blow-up guard resets
  int32_t last_crossings = 0;   // crossing pairs found by the last advanced reconstruction
  int32_t last_respaced = 0;    // spokes moved by the last re-spacing
};

// The forces of one step. Points at caller storage (e.g. Inputs::forces): no copy.
struct MMForces {
  const PointForce* forces = nullptr;
  int32_t count = 0;
};
inline MMForces mm_forces(const Inputs& inputs) { return {inputs.forces.data(), inputs.nforce}; }

// Compiles the MM-Model. Needs the medial_atoms, spokes and surface sections (material is
// optional: MaterialSection defaults). Throws InputError(file, section, problem) when one is
// missing or inconsistent (an index out of range, a node without exactly one spoke, coincident
// atoms, a spring joining an atom to itself).
CenterlineModel build_centerline_model(const Package& package, const MMOptions& options = {},
                                       const std::string& file = "<memory>");

// A state at rest (allocates: call once).
CenterlineState make_centerline_state(const CenterlineModel& model);
// Back to rest; keeps sizes and counters. No allocation.
void reset_centerline_state(const CenterlineModel& model, CenterlineState& state);

// True when the step's total force is above the switch threshold (paper section 2.2).
bool mm_is_global(const CenterlineModel& model, const MMForces& forces);

// One MM-Model update, the entry point of the Table 1 bench:
//  1. if the forces are global, they go to the three nearest atoms (inverse-distance weights)
//     and a DAL is built (or kept); otherwise the centerline gets no force and the DAL is dropped;
//  2. the centerline advances by dt (explicit substeps, stable for any dt);
//  3. the surface is rebuilt from the spokes (options.reconstruction) into state.surface_base;
//  4. surface_positions (nvert x 3) = surface_base + Q (local_rest_positions − surface_rest);
//     pass an empty matrix (0 rows) as local_rest_positions for no local displacement.
// Local (sub-threshold) forces are NOT applied here: the caller's surface mass-spring applies
// them in rest space (mm_force_to_rest_space). Never allocates or throws.
void mm_step(const CenterlineModel& model, CenterlineState& state, const MMForces& forces,
             double dt, const Eigen::Ref<const MatrixX3d>& local_rest_positions,
             Eigen::Ref<MatrixX3d> surface_positions);

// Same, without local displacement.
void mm_step(const CenterlineModel& model, CenterlineState& state, const MMForces& forces,
             double dt, Eigen::Ref<MatrixX3d> surface_positions);

// Composition only (step 4 above), e.g. after the surface mass-spring moved.
void mm_compose_surface(const CenterlineModel& model, const CenterlineState& state,
                        const Eigen::Ref<const MatrixX3d>& local_rest_positions,
                        Eigen::Ref<MatrixX3d> surface_positions);

// A world-space force on surface node `vertex`, rotated into rest space (Q_sᵀ f) for the
// surface mass-spring that carries the local displacement.
Eigen::Vector3d mm_force_to_rest_space(const CenterlineModel& model, const CenterlineState& state,
                                       int32_t vertex, const Eigen::Vector3d& force_mN);

}  // namespace vessel::runtime
