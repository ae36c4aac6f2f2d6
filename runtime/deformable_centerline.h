// The deformable centerline of the MM-Model (paper section 2.1): medial atoms as mass points
// joined by springs (eq. (1)), angular springs (kernels/angular_spring.h), return springs
// (kernels/return_spring.h) and dynamic assistant lines (DALs, Fig. 2(B)).
//
// Integrators (MMOptions::centerline_integrator):
// - implicit_euler (default): one linearised implicit step per call (backward Euler, then BDF2
//   once the run has a history: MMOptions::centerline_bdf2),
//     (M (1 + h d) + h² K) v⁺ = M v + h f,  x⁺ = x + h v⁺   (backward Euler),
//   solved directly by a block profile LDLᵀ in a preallocated buffer, with a lagged Jacobian
//   (runtime/centerline_implicit.cpp says how the unknowns are ordered, why the profile is
//   narrow and when K is refreshed). A call longer than MMOptions::max_implicit_step_s (2.5 ms)
//   is split into equal steps (one at the haptic rate): a single linearised step over ~10 ms
//   flings a new DAL's virtual atoms out of its plane (runtime/README.md, largest stable step).
// - substepped_explicit: semi-implicit (symplectic) Euler with substeps and implicit mass damping,
//     v ← (v + h M⁻¹ f(x)) / (1 + h d),   x ← x + h v,
//   with the substep h = safety · 2/ω̂ and ω̂² a Gershgorin bound on the largest eigenvalue of
//   M⁻¹K, recomputed from the current configuration. Exact for the nonlinear springs (no
//   Hessian) and stable for any caller dt because the number of substeps follows dt (up to
//   MMOptions::max_substeps), but its cost grows with dt (~17 substeps per ms on the artificial
//   vessel). Kept as the accurate reference the implicit step is tested against.
// Measured figures: runtime/README.md (MM-Model, Integrator) and /work/notes/mmspeed.md.
//
// None of these functions allocates or throws.
#pragma once

#include <vector>

#include "runtime/mm_model.h"

namespace vessel::runtime {

// Total force on every live centerline node (springs, angular springs, return springs, DAL
// springs, state.external) into state.force, mN.
void centerline_forces(const CenterlineModel& model, CenterlineState& state);
// The same forces, and in the same pass over the springs the lagged Jacobian's stale test of
// the implicit step (runtime/centerline_implicit.cpp): returns true when some centerline spring
// s, or DAL spring s (row nspring + s), has |(x_i − x_j) − reference_s|² > tol2_s, or NaN
// (reference: row-major 3-vectors, tol2: squared tolerances, both in that row order).
bool centerline_forces_and_stale_test(const CenterlineModel& model, CenterlineState& state, const double* reference,
                                      const double* tol2);

// The stable explicit substep at the current configuration, s (safety factor applied).
double centerline_stable_substep(const CenterlineModel& model, const CenterlineState& state);

// Advances the centerline by dt: one implicit step, or as many explicit substeps as stability
// needs (MMOptions::centerline_integrator). Returns the number of (sub)steps taken. Applies the blow-up guard afterwards. The directional angular springs aim
// at their rest binormals turned by the hub frames (state.atom_rotation), which are held for
// the whole call: refreshed first from the current positions when refresh_frames is set
// (mm_step passes false, its last reconstruction having just computed them).
int32_t advance_centerline(const CenterlineModel& model, CenterlineState& state, double dt,
                           bool refresh_frames = true);

// One linearised backward Euler step of length h (the implicit integrator, without frames,
// angles or the guard: advance_centerline does those).
void advance_centerline_implicit(const CenterlineModel& model, CenterlineState& state, double h);

// Build time (allocates): the solve order of the atoms (reverse Cuthill–McKee over springs and
// angular-spring ends) and the profile size with every virtual atom and DAL spring live, for
// CenterlineModel::solve_order and envelope_capacity (solve_order must be set first).
std::vector<int32_t> centerline_solve_order(const CenterlineModel& model);
int32_t centerline_envelope_capacity(const CenterlineModel& model);

// Atom frames carried along the centerline (state.tangent, state.atom_rotation; see
// CenterlineModel::frame_order): discrete parallel transport over the spanning tree of the
// springs, the root turning by the smallest rotation of its tangent.
void update_atom_frames(const CenterlineModel& model, CenterlineState& state);
// The same frames by the Eigen quaternion form (the form before session 7), equal to
// update_atom_frames up to round-off; update_spoke_axes uses it on a centerline exactly at rest.
void update_atom_frames_reference(const CenterlineModel& model, CenterlineState& state);

// Spreads the step's point forces over the atoms into state.external (paper section 2.2: "the
// force is directly transferred to the nearest three medial atoms"). Each force on surface node
// C goes to the three atoms nearest to C's current position (searched among the atoms within
// three springs of C's hub) with inverse-distance weights w_i = (1/d_i)/Σ(1/d_j), so the
// total force is preserved. Forces naming a missing node or not finite are skipped; returns
// how many were applied.
int32_t distribute_global_forces(const CenterlineModel& model, CenterlineState& state,
                                 const MMForces& forces);

// Builds the DAL for a global force of unit direction `direction` (paper section 2.1): for
// each atom a, two virtual atoms at x_a ± h_a ê_a, h_a = dal_offset_radius_factor · radius_a and
// ê_a the force direction made normal to the local tangent, so both layers run parallel to the
// centerline and perpendicular to the force. Springs (rest length = length at creation, so
// building the DAL exerts no force): each virtual atom to its atom, and for every centerline
// spring (i, j) and each side, the DAL line v_i–v_j and the diagonals i–v_j, j–v_i (a layered
// truss, Fig. 2(B)). An atom whose tangent is within 11.5° of the force gets no virtual atoms.
void build_dal(const CenterlineModel& model, CenterlineState& state,
               const Eigen::Vector3d& direction);
void release_dal(const CenterlineModel& model, CenterlineState& state);

// Energies of the centerline system, mN·mm.
struct CenterlineEnergy {
  double kinetic = 0;
  double spring = 0;   // centerline springs, eq. (1)
  double angular = 0;  // angular springs
  double ret = 0;      // return springs
  double dal = 0;      // DAL springs
  double potential() const { return spring + angular + ret + dal; }
  double total() const { return kinetic + potential(); }
};
CenterlineEnergy centerline_energy(const CenterlineModel& model, const CenterlineState& state);

// Unit tangent of atom a from its canonical axis neighbours (one-sided at ends), for any atom
// positions (at least natom rows); the rest frame's tangent if they coincide.
Eigen::Vector3d atom_tangent(const CenterlineModel& model, const MatrixX3d& positions, int32_t a);

}  // namespace vessel::runtime
