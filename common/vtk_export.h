// VTK XML export for inspection in ParaView: .vtp for surfaces, point clouds and centerlines,
// .vtu for tet meshes. ASCII, written atomically. Throws InputError (naming the path) on I/O failure.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "common/types.h"

namespace vessel {

// A named per-point (or per-cell) data array with 1 or 3 components (#rows x components).
struct VtkArray {
  std::string name;
  int components = 1;
  std::vector<double> values;  // row-major, size = count x components
};

// Polygonal data: points, optional triangles, optional polylines (each a list of point indices),
// optional vertices (single points drawn as dots).
struct VtkPolyData {
  MatrixX3d points;
  MatrixX3i triangles;
  std::vector<std::vector<int32_t>> lines;
  bool points_as_vertices = false;
  std::vector<VtkArray> point_data;
  std::vector<VtkArray> cell_data;  // in VTK cell order: vertices, then lines, then triangles
};

void write_vtp(const std::string& path, const VtkPolyData& data);

void write_vtu(const std::string& path, const MatrixX3d& nodes, const MatrixX4i& tets,
               const std::vector<VtkArray>& point_data = {},
               const std::vector<VtkArray>& cell_data = {});

}  // namespace vessel
