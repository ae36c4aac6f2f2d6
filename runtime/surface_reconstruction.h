// Surface reconstruction of the MM-Model from the moving centerline (paper section 2.2).
//
// Basic mechanism (eq. (2)): every spoke keeps its rest (r, theta, azimuth) relative to its axis
// u = (A − B)/|A − B|; the reference normal is carried from rest by the smallest rotation taking
// the rest axis to the current one (spoke::transport: "translation and rotation ... but no spin").
//
// Advanced mechanism: the spoke's frame is the tangent frame (t, tn, tb) at its hub, t the
// bisector of the subsections, carried from rest without spin; the spoke keeps its degree ratio
// lambda (theta = lambda theta_i in its plane, kernels::spoke_advanced); then crossing spokes
// along each surface line are re-spaced (the paper's V1/V2 algorithm, respace_crossed_spokes).
//
// Surface lines: spokes of one branch grouped by azimuth sector around the rest tangent, ordered
// by their rest position along the branch (CenterlineModel::line_offsets/line_spokes). Two
// consecutive spokes of a line with different hubs "intersect" when kernels::spokes_cross says
// so: their segments, projected on the plane through the hubs' chord containing their mean
// direction, cross properly.
//
// None of these functions allocates or throws.
#pragma once

#include "runtime/mm_model.h"

namespace vessel::runtime {

// Current axis frames of every spoke axis for `mechanism` (state.axis_*), from state.position.
void update_spoke_axes(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism);
// The same axes by the Eigen quaternion form (before session 7), equal up to round-off; used on
// a centerline exactly at rest and as the tests' reference.
void update_spoke_axes_reference(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism);
// The same axes in plain doubles, one axis at a time (session 7's form): update_spoke_axes
// computes the advanced mechanism's axes four at a time (vector lanes, the same operations), and
// the tests check that the two agree bit for bit, all but the bend angle (axis_k column 2: a
// rational atan in the lanes, libm's atan2 here; within a few ulp). At rest both use the
// reference form.
void update_spoke_axes_plain(const CenterlineModel& model, CenterlineState& state, Reconstruction mechanism);

// False when a bound over each pair of neighbouring axes of the surface lines shows that no two
// consecutive spokes of a line can pass kernels::spokes_cross's necessary test for the spokes
// the advanced mechanism builds from the current axes (update_spoke_axes(advanced) first):
// reconstruct_surface then skips the crossing scan, which would find nothing. True otherwise
// (also on NaN). The bound: surface_reconstruction.cpp, no_crossing_possible_impl.
bool spoke_crossings_possible(const CenterlineModel& model, CenterlineState& state);  // uses state.axis_scratch

// Rebuilds state.surface_base with model.options.reconstruction (axes updated first); for the
// advanced mechanism with options.respace_crossings, crossings are then re-spaced.
void reconstruct_surface(const CenterlineModel& model, CenterlineState& state);

// Same with an explicit mechanism (for comparisons): basic, or advanced with or without
// re-spacing.
void reconstruct_surface(const CenterlineModel& model, CenterlineState& state,
                         Reconstruction mechanism, bool respace);

// Both of the above, also writing the reconstruction to `mirror` (row-major nvert x 3, e.g. the
// caller's output surface; null for none): mm_step's output without a copy of surface_base.
void reconstruct_surface(const CenterlineModel& model, CenterlineState& state, double* mirror);
void reconstruct_surface(const CenterlineModel& model, CenterlineState& state,
                         Reconstruction mechanism, bool respace, double* mirror);

// The paper's re-spacing on every surface line of state.surface_base: at the first crossing
// pair, the first spoke is V1; the following spokes that cross V1 are discarded until the first
// one that does not (V2); the discarded spokes' ends are put at equal divisions of the segment
// from V1's end to V2's end. Scanning resumes at V2. A line that was changed is scanned again
// (at most 8 passes); on pass p a crossing found again takes V1 p spokes further back (V1 itself
// may lean into the bend, and the chord from it then still crosses). Sets
// state.last_crossings (crossings that started a repair in the first pass), last_respaced and
// spoke_respaced. Returns the crossings still left.
int32_t respace_crossed_spokes(const CenterlineModel& model, CenterlineState& state);

// Number of consecutive spoke pairs along the surface lines that intersect, for any surface
// (nvert x 3) and atom positions (at least natom rows).
int32_t count_spoke_crossings(const CenterlineModel& model, const Eigen::Ref<const MatrixX3d>& atom_positions,
                              const Eigen::Ref<const MatrixX3d>& surface);

}  // namespace vessel::runtime
