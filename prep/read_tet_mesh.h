// Read a tetrahedral mesh the user already has (issue 3: "INPUT may also be a tetrahedral mesh":
// its boundary is then the simulation surface and Mesh_3 is skipped), and write one in Gmsh
// format. No VTK or Gmsh dependency: both formats are parsed here. Units: the file's, taken as mm.
//
// Formats read:
//   .vtu  VTK XML UnstructuredGrid, one Piece; DataArrays in format="ascii", "binary" (inline
//         base64) or "appended" (raw or base64 AppendedData); header_type UInt32 or UInt64;
//         LittleEndian or BigEndian; uncompressed or vtkZLibDataCompressor.
//         Cell type 10 (VTK_TETRA) is kept; other cells are skipped and counted.
//   .msh  Gmsh 2.2 and 4.1, ASCII and binary. Element type 4 (4-node tet) is kept; other
//         elements are skipped and counted.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

// What reading did besides returning the mesh, for the prep report and the user's warnings.
struct ReadTetMeshReport {
  std::string format;             // e.g. "vtu (binary, zlib)", "msh 4.1 ascii"
  int64_t file_nodes = 0;         // nodes in the file
  int64_t ignored_cells = 0;      // cells or elements that are not linear tets, skipped
  int64_t dropped_nodes = 0;      // nodes no tet uses, removed (numbering compacted)
  bool flipped_orientation = false;  // every tet was negative: all were flipped (nodes 2 and 3)
  std::vector<std::string> warnings;  // one line each, naming the file
};

// True if `path` ends in .vtu or .msh (case-insensitive): the tet-mesh input path of vessel-prep.
bool is_tet_mesh_path(const std::string& path);

// Reads and validates a tet mesh. The result satisfies TetMesh's contract: every tet positive,
// every node used. Policy (issue 3, "a tet mesh with inverted or degenerate tets" is refused):
//   - NaN/Inf coordinates, a node index or tag out of range, a truncated or malformed file, an
//     unsupported format or encoding: refused.
//   - a degenerate tet (|6V| <= kDegenerateVolumeRatio * L^3, prep/tet_quality.h): refused,
//     naming the tet.
//   - orientation: if EVERY tet is negative the file just uses the opposite convention, and all
//     are flipped (warning); if orientation is MIXED, the negative ones are inverted: refused,
//     naming the first and the count.
//   - nodes no tet uses: removed, with a warning (they would be free-floating mass points).
//   - two used nodes at the same position: refused (the mesh has a crack or duplicate nodes).
//   - the boundary must be a closed manifold and tets must not overlap across a shared face
//     (checked by extract_boundary_surface): refused otherwise; those messages number tets and
//     nodes from 0 in file order (among the tets only) and say so.
// Throws InputError naming the file and the element ("cell 17", "element 345", "node tag 9").
TetMesh read_tet_mesh(const std::string& path, ReadTetMeshReport* report = nullptr);

// Writes `mesh` as Gmsh 4.1 ASCII (one volume entity, node tags 1..N, element tags 1..T, type 4),
// atomically. Gmsh and read_tet_mesh read it back exactly (coordinates in %.17g).
// Throws InputError naming `path` on I/O failure or an invalid mesh (index out of range, NaN).
void write_tet_mesh_msh(const std::string& path, const TetMesh& mesh);

}  // namespace vessel::prep
