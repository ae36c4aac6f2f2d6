// The boundary surface of a tet mesh, and the simulation mesh built from it (issue 3, stage 5).
// Used by both input paths: Mesh_3's output and a tet mesh the user brings (.vtu, .msh).
// Units: millimetres.
#pragma once

#include <cstdint>
#include <string>

#include "common/package.h"
#include "common/types.h"

namespace vessel::prep {

// The faces that exactly one tet uses, oriented outward (counter-clockwise seen from outside),
// with their own compact vertex numbering.
struct BoundarySurface {
  SurfaceMesh surface;    // boundary vertices (nvert x 3, mm) and triangles (ntri x 3)
  VectorXi surface_node;  // tet node of each boundary vertex (nvert)
  VectorXi face_tet;      // the tet each boundary triangle is a face of (ntri)
};

// Boundary faces are listed in the order of their tets (and the face opposite local node
// 0, 1, 2, 3 within a tet); boundary vertices are numbered in order of first use by them.
// Requires positively oriented tets (TetMesh's contract); a negative tet's faces would point in.
// Throws InputError (naming `file`) when:
//   - a tet names a node that does not exist;
//   - a face is shared by more than two tets (non-manifold volume);
//   - two tets sharing a face lie on the same side of it (they overlap: the mesh folds);
//   - the boundary is not a closed manifold surface: an edge used by other than two boundary
//     triangles, or a vertex whose boundary triangles do not form a single fan (two parts of
//     the volume touching at one vertex).
BoundarySurface extract_boundary_surface(const TetMesh& mesh, const std::string& file = "");

// The two package sections every model shares (issue 3, stage 5): the tet mesh and its
// boundary, the simulation surface.
struct SimulationMesh {
  SurfaceSection surface;    // boundary of tet_mesh, compact numbering, outward CCW
  TetMeshSection tet_mesh;   // nodes, tets, and surface_node: tet node of each surface vertex
  int64_t dropped_nodes = 0; // input nodes that no tet used (removed)
};

// Builds the simulation mesh from a positively oriented tet mesh. Nodes are renumbered so that
// the surface vertices come first, in the surface's order: surface vertex i is tet node i
// (surface_node is then the identity, and it is stored anyway, since the package contract
// allows any map). Interior nodes follow in their input order; nodes no tet uses are dropped.
// Throws InputError as extract_boundary_surface does.
SimulationMesh make_simulation_mesh(const TetMesh& mesh, const std::string& file = "");

}  // namespace vessel::prep
