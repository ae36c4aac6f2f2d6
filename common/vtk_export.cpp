#include "common/vtk_export.h"

#include <iomanip>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"

namespace vessel {
namespace {

void write_array(std::ostringstream& out, const VtkArray& a, size_t expected_count, const std::string& path) {
  if (a.components <= 0 || a.values.size() != expected_count * size_t(a.components))
    throw InputError(path, "array '" + a.name + "'", "has " + std::to_string(a.values.size()) +
                                                        " values, expected " + std::to_string(expected_count) + " x " +
                                                        std::to_string(a.components));
  out << "<DataArray type=\"Float64\" Name=\"" << a.name << "\" NumberOfComponents=\"" << a.components
      << "\" format=\"ascii\">\n";
  for (size_t i = 0; i < a.values.size(); ++i) out << a.values[i] << ((i + 1) % 9 == 0 ? '\n' : ' ');
  out << "\n</DataArray>\n";
}

void write_points(std::ostringstream& out, const MatrixX3d& p) {
  out << "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (Eigen::Index i = 0; i < p.rows(); ++i) out << p(i, 0) << ' ' << p(i, 1) << ' ' << p(i, 2) << '\n';
  out << "</DataArray>\n</Points>\n";
}

// One VTK cell block (Verts, Lines, Polys or Cells): connectivity and offsets.
void write_cells(std::ostringstream& out, const std::vector<std::vector<int32_t>>& cells) {
  out << "<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n";
  for (const auto& c : cells) {
    for (int32_t v : c) out << v << ' ';
    out << '\n';
  }
  out << "</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n";
  int64_t offset = 0;
  for (const auto& c : cells) out << (offset += int64_t(c.size())) << ' ';
  out << "\n</DataArray>\n";
}

void write_data_block(std::ostringstream& out, const char* tag, const std::vector<VtkArray>& arrays, size_t count,
                      const std::string& path) {
  if (arrays.empty()) return;
  out << '<' << tag << ">\n";
  for (const auto& a : arrays) write_array(out, a, count, path);
  out << "</" << tag << ">\n";
}

void check_indices(const std::string& path, const char* what, const int32_t* idx, size_t n, Eigen::Index npoints) {
  for (size_t i = 0; i < n; ++i)
    if (idx[i] < 0 || idx[i] >= npoints)
      throw InputError(path, what, "index " + std::to_string(idx[i]) + " out of range (" + std::to_string(npoints) + " points)");
}

}  // namespace

void write_vtp(const std::string& path, const VtkPolyData& d) {
  const Eigen::Index np = d.points.rows();
  check_indices(path, "triangles", d.triangles.data(), size_t(d.triangles.size()), np);
  for (const auto& l : d.lines) check_indices(path, "lines", l.data(), l.size(), np);
  std::ostringstream out;
  out << std::setprecision(17);
  const size_t nverts = d.points_as_vertices ? size_t(np) : 0;
  out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      << "<PolyData>\n<Piece NumberOfPoints=\"" << np << "\" NumberOfVerts=\"" << nverts << "\" NumberOfLines=\""
      << d.lines.size() << "\" NumberOfStrips=\"0\" NumberOfPolys=\"" << d.triangles.rows() << "\">\n";
  write_points(out, d.points);
  if (nverts > 0) {
    std::vector<std::vector<int32_t>> verts(nverts);
    for (size_t i = 0; i < nverts; ++i) verts[i] = {int32_t(i)};
    out << "<Verts>\n";
    write_cells(out, verts);
    out << "</Verts>\n";
  }
  if (!d.lines.empty()) {
    out << "<Lines>\n";
    write_cells(out, d.lines);
    out << "</Lines>\n";
  }
  if (d.triangles.rows() > 0) {
    std::vector<std::vector<int32_t>> polys(size_t(d.triangles.rows()));
    for (Eigen::Index t = 0; t < d.triangles.rows(); ++t)
      polys[size_t(t)] = {d.triangles(t, 0), d.triangles(t, 1), d.triangles(t, 2)};
    out << "<Polys>\n";
    write_cells(out, polys);
    out << "</Polys>\n";
  }
  write_data_block(out, "PointData", d.point_data, size_t(np), path);
  write_data_block(out, "CellData", d.cell_data, nverts + d.lines.size() + size_t(d.triangles.rows()), path);
  out << "</Piece>\n</PolyData>\n</VTKFile>\n";
  write_file_atomically(path, out.str());
}

void write_vtu(const std::string& path, const MatrixX3d& nodes, const MatrixX4i& tets,
               const std::vector<VtkArray>& point_data, const std::vector<VtkArray>& cell_data) {
  check_indices(path, "tets", tets.data(), size_t(tets.size()), nodes.rows());
  std::ostringstream out;
  out << std::setprecision(17);
  out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      << "<UnstructuredGrid>\n<Piece NumberOfPoints=\"" << nodes.rows() << "\" NumberOfCells=\"" << tets.rows() << "\">\n";
  write_points(out, nodes);
  std::vector<std::vector<int32_t>> cells(size_t(tets.rows()));
  for (Eigen::Index t = 0; t < tets.rows(); ++t) cells[size_t(t)] = {tets(t, 0), tets(t, 1), tets(t, 2), tets(t, 3)};
  out << "<Cells>\n";
  write_cells(out, cells);
  out << "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
  for (Eigen::Index t = 0; t < tets.rows(); ++t) out << "10 ";  // VTK_TETRA
  out << "\n</DataArray>\n</Cells>\n";
  write_data_block(out, "PointData", point_data, size_t(nodes.rows()), path);
  write_data_block(out, "CellData", cell_data, size_t(tets.rows()), path);
  out << "</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
  write_file_atomically(path, out.str());
}

}  // namespace vessel
