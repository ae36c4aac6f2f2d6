// Import of a triangle surface from any file format that assimp reads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

// What import_mesh found and did, for the prep report and the user's warnings.
struct ImportReport {
  std::string format;              // the assimp importer that read the file, e.g. "Stereolithography (STL) Importer"
  int64_t meshes = 0;              // mesh instances merged (a mesh used by two nodes counts twice)
  int64_t triangles = 0;           // triangles kept (rows of the returned mesh's triangles)
  int64_t corners = 0;             // triangle corners before welding (3 x triangles)
  int64_t vertices = 0;            // vertices after welding by position
  int64_t triangulated_polygons = 0;   // polygons of more than 3 corners split into triangles
  int64_t dropped_points = 0;      // point primitives dropped (only triangles are kept)
  int64_t dropped_lines = 0;       // line primitives dropped
  std::vector<std::string> warnings;   // one line each, e.g. "dropped 4 line primitives"
};

// Reads a surface mesh through assimp: STL (binary and ASCII), OBJ, PLY, OFF and glTF 2 (.gltf
// and .glb), chosen by the file's extension. Units are taken as millimetres, as written.
// Other extensions are refused, although assimp 5.2 has readers for them: those readers trust
// what they read (assimp's issue tracker has crashes on corrupt 3DS, COLLADA, X, FBX... files),
// and only these formats have input checks here and are exercised by tests/fuzz/mesh_fuzz.cpp.
//
// What it does, and why:
// - Normals, texture coordinates and materials are ignored. Corners are welded by exact
//   position with weld_vertices (not assimp's JoinIdenticalVertices, which also compares
//   normals, so STL's per-facet normals would keep every corner apart).
// - Every mesh of the scene is merged, placed by its node's accumulated transform.
// - Only triangles are kept: polygons are triangulated (assimp's aiProcess_Triangulate),
//   points and lines are dropped and counted in the report.
// - No other repair: degenerate or duplicated triangles, open ends and the like are left for
//   analyze_mesh and repair_mesh to report and fix.
//
// Output: vertices (#V by 3, mm) and triangles (#F by 3, with the file's orientation).
//
// Throws vessel::InputError naming `path` when the file is missing, is not a regular file, is
// empty, has another extension than those above, is not a mesh its reader can read (assimp's
// message is included), holds no triangles,
// has a NaN or infinite coordinate, or has a header that claims more elements than the file
// has bytes for (checked for PLY, OFF and binary STL before assimp allocates anything). The
// reader is chosen here by assimp's own rule, and the content checks are those of that reader,
// not of the name: a file that the readers of its extension do not recognise is refused
// (assimp would hand it to whichever reader sniffs it). OFF must be in the canonical layout
// (validate_off_text.h) and PLY must start with "ply" and have a header of known lines, and
// its body is walked before assimp reads it, because assimp 5.2's readers trust what they
// read (the fuzzing findings in tests/README.md).
SurfaceMesh import_mesh(const std::string& path, ImportReport* report = nullptr);

// True for the extensions import_mesh reads (".stl", ".obj", ".ply", ".off", ".gltf", ".glb",
// any case, with the dot).
bool is_supported_mesh_extension(const std::string& extension);
// "STL, OBJ, PLY, OFF and glTF 2 (.stl .obj .ply .off .gltf .glb)", for messages and help texts.
std::string supported_mesh_formats();

}  // namespace vessel::prep
