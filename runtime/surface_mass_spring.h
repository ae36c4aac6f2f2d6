// The surface mass-spring model (paper section 2.1, Fig. 1(A), eq. (1)) on the simulation
// surface: a node per vertex, a spring per edge, and a bending hinge on each interior edge so
// that the tube keeps its shape. Also the deformation model of the MM-Model under a local
// force (paper section 2.2, "Switching"). Units: mm, kg, mN/mm.
#pragma once

#include <string>

#include "common/package.h"
#include "runtime/model.h"

namespace vessel::runtime {

// Builds the model:
// - edge springs (eq. (1)): k = material.surface_stiffness_mN_per_mm, l0 = rest edge length;
// - bending hinges (kernels/bending.h), one per edge shared by two triangles:
//   E = ½ k_b ℓ² (θ − θ0)², k_b = material.bending_stiffness_mN_per_mm, ℓ the rest edge length,
//   θ0 the rest dihedral angle. They keep the cross-section round under a local dent; springs
//   across the edge would resist a dent only to second order where the wall is nearly flat;
// - lumped masses: density x wall thickness x one third of the area of each incident triangle;
// - return springs of stiffness options.anchor_stiffness_mN_per_mm from every node to its rest
//   position (the surrounding tissue; also what brings the surface back to rest);
// - Rayleigh damping: mass part material.damping_per_s, stiffness part beta
//   (options.stiffness_damping_s) on every spring and hinge;
// - vertices with pinned[v] != 0 get inverse mass 0.
// Throws InputError(file, "section 'surface'", ...) on an index out of range, a zero-length
// edge, an edge shared by more than two triangles, or two triangles oriented inconsistently.
SurfaceMassSpring build_surface_mass_spring(const MatrixX3d& vertices, const MatrixX3i& triangles,
                                            const MaterialSection& material,
                                            const ModelOptions& options, const VectorXi& pinned,
                                            const std::string& file);

}  // namespace vessel::runtime
