// The volume mass-spring model, the paper's baseline (section 4, Fig. 7(C)): a node per tet-mesh
// node and a spring on every tet edge (eq. (1)), optionally a volume-preservation term per tet
// (runtime/kernels/tet_volume.h). Units: mm, kg, mN/mm.
#pragma once

#include <string>

#include "common/package.h"
#include "runtime/model.h"

namespace vessel::runtime {

// Builds the model:
// - a spring on each distinct tet edge, k = material.volume_stiffness_mN_per_mm, l0 = rest length;
// - lumped masses: density x a quarter of the volume of each incident tet (the mesh fills the
//   vessel, as the paper's 3,564-point, 17,887-tet mesh does);
// - return springs (options.anchor_stiffness_mN_per_mm) on the nodes of the simulation surface
//   only: the surrounding tissue touches the outside;
// - volume terms, one per tet, of stiffness options.tet_volume_stiffness_mN_per_mm when > 0;
// - Rayleigh damping as in the surface model; nodes with pinned_node[n] != 0 get inverse mass 0.
// Throws InputError(file, "section 'tet_mesh'", ...) on an index out of range, a tet of zero or
// negative volume, or a surface_node map whose size differs from the surface's vertex count.
VolumeMassSpring build_volume_mass_spring(const TetMeshSection& tets, int32_t nvert,
                                          const MaterialSection& material,
                                          const ModelOptions& options, const VectorXi& pinned_node,
                                          const std::string& file);

}  // namespace vessel::runtime
