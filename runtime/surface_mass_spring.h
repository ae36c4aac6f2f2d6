// The surface mass-spring model (paper section 2.1, Fig. 1(A), eq. (1)) on the simulation
// surface: a node per vertex, a spring per edge, and a bending spring across each interior edge
// so that the tube keeps its shape. Also the deformation model of the MM-Model under a local
// force (paper section 2.2, "Switching"). Units: mm, kg, mN/mm.
#pragma once

#include <string>

#include "common/package.h"
#include "runtime/model.h"

namespace vessel::runtime {

// Builds the model:
// - edge springs: k = material.surface_stiffness_mN_per_mm, l0 = rest edge length;
// - bending springs: for every edge shared by two triangles, a spring between the two vertices
//   opposite it, k = material.bending_stiffness_mN_per_mm (duplicates of an edge or of another
//   bending spring are dropped). On a curved tube these resist the change of the dihedral angle
//   to first order, which keeps the cross-section round under a local dent;
// - lumped masses: density x wall thickness x one third of the area of each incident triangle;
// - return springs of stiffness material.return_stiffness_mN_per_mm from every node to its rest
//   position (the surrounding tissue; also what brings the surface back to rest);
// - Rayleigh damping: mass part material.damping_per_s, spring part beta k
//   (options.stiffness_damping_s);
// - vertices with pinned[v] != 0 get inverse mass 0.
// Throws InputError(file, "section 'surface'", ...) on an index out of range, a zero-length
// edge, or an edge shared by more than two triangles.
SurfaceMassSpring build_surface_mass_spring(const MatrixX3d& vertices, const MatrixX3i& triangles,
                                            const MaterialSection& material,
                                            const ModelOptions& options, const VectorXi& pinned,
                                            const std::string& file);

}  // namespace vessel::runtime
