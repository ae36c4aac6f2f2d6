// Simple writers of a SurfaceMesh for other tools: STL (binary and ASCII), OBJ, PLY (ASCII) and
// OFF. Coordinates are written in mm as they are (no unit conversion). Text formats print 17
// significant digits, so a re-read gives the same doubles; binary STL holds 32-bit floats.
// Each write_* builds the file in memory and writes it with write_file_atomically: a failure
// leaves no half-written file, and throws InputError naming the path.
#pragma once

#include <string>

#include "common/types.h"

namespace vessel {

// The file contents, for tests and for callers that write elsewhere.
std::string format_stl_binary(const SurfaceMesh& mesh);  // 80-byte header, u32 count, 50 B/triangle
std::string format_stl_ascii(const SurfaceMesh& mesh, const std::string& solid_name = "vessel");
std::string format_obj(const SurfaceMesh& mesh);
std::string format_ply_ascii(const SurfaceMesh& mesh);
std::string format_off(const SurfaceMesh& mesh);

void write_stl_binary(const std::string& path, const SurfaceMesh& mesh);
void write_stl_ascii(const std::string& path, const SurfaceMesh& mesh);
void write_obj(const std::string& path, const SurfaceMesh& mesh);
void write_ply_ascii(const std::string& path, const SurfaceMesh& mesh);
void write_off(const std::string& path, const SurfaceMesh& mesh);

// Chooses the format by the path's extension, case-insensitively: .stl (binary), .obj, .ply,
// .off. Throws InputError naming the path on any other extension.
void write_mesh(const std::string& path, const SurfaceMesh& mesh);

}  // namespace vessel
