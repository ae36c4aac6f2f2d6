// Export of a triangle surface for inspection, in any format assimp can write.
#pragma once

#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

// Writes `mesh` (vertices #V by 3 in mm, triangles #F by 3) to `path` in the format its
// extension names, through assimp's Exporter: .stl (binary), .ply (binary), .obj, .gltf and
// .glb (glTF 2), .dae, .x3d, .3mf, .fbx, ... (export_mesh_extensions() lists them; assimp 5.2
// has no OFF writer). import_mesh reads back only .stl, .ply, .obj, .gltf and .glb of these (the
// others are for viewers; import_mesh.h says why). Positions are written as assimp's 32-bit floats. No normals, colours or materials beyond assimp's
// default material.
//
// Atomic: assimp writes into a fresh folder beside the target, and its files (the main file
// and any it references, e.g. a .bin next to a .gltf or a .mtl next to a .obj) are then renamed
// into place, the main one last. An interrupted export leaves no partial file at `path`, and a
// file already there survives a failed export.
//
// Throws vessel::InputError naming `path` for an extension assimp cannot export (listing the
// ones it can), an empty mesh, or a write failure (assimp's message included).
void export_mesh(const std::string& path, const SurfaceMesh& mesh);

// The file extensions export_mesh accepts, lowercase, without the dot, sorted.
std::vector<std::string> export_mesh_extensions();

}  // namespace vessel::prep
