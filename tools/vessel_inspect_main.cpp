// vessel-inspect: what a package holds, and exports for looking at it.
//   vessel-inspect PKG [--json] [--export DIR] [--centerline-csv FILE] [--svg FILE]
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/package.h"
#include "common/vtk_export.h"

namespace fs = std::filesystem;
using namespace vessel;

namespace {

nlohmann::json summarize(const std::string& path, const PackageTable& table, const Package& p) {
  nlohmann::json j;
  j["file"] = path;
  j["format_version"] = table.format_version;
  j["file_bytes"] = table.file_size;
  j["sections"] = nlohmann::json::array();
  for (const auto& s : table.sections) {
    nlohmann::json e = {{"kind", section_name(SectionKind(s.kind))}, {"kind_id", s.kind}, {"required", s.required},
                        {"offset", s.offset}, {"bytes", s.size}, {"crc32", s.crc32}};
    nlohmann::json arrays = nlohmann::json::array();
    for (const auto& a : read_section_arrays(path, s))
      arrays.push_back({{"name", a.name}, {"type", a.dtype == 1 ? "f64" : "i32"}, {"rows", a.rows}, {"cols", a.cols}});
    if (!arrays.empty()) e["arrays"] = arrays;
    j["sections"].push_back(e);
  }
  nlohmann::json c;
  if (p.surface) {
    c["surface_vertices"] = p.surface->vertices.rows();
    c["surface_triangles"] = p.surface->triangles.rows();
  }
  if (p.centerline) {
    c["centerline_points"] = p.centerline->points.rows();
    c["branches"] = p.centerline->branch_count();
    c["junctions"] = p.centerline->junctions.size();
    c["end_points"] = p.centerline->end_points.size();
  }
  if (p.medial_atoms) c["atoms"] = p.medial_atoms->position.rows();
  if (p.spokes) c["spokes"] = p.spokes->atom.size();
  if (p.tet_mesh) {
    c["tet_nodes"] = p.tet_mesh->nodes.rows();
    c["tets"] = p.tet_mesh->tets.rows();
  }
  if (p.visual_surface) {
    c["visual_vertices"] = p.visual_surface->vertices.rows();
    c["visual_triangles"] = p.visual_surface->triangles.rows();
  }
  j["counts"] = c;
  j["metadata"] = p.metadata;
  return j;
}

void print_text(const nlohmann::json& j) {
  std::cout << j["file"].get<std::string>() << ": vessel-sim package, format version " << j["format_version"] << ", "
            << j["file_bytes"] << " bytes\n";
  std::cout << "sections:\n";
  for (const auto& s : j["sections"]) {
    std::printf("  %-15s %10llu bytes  crc32 %08x%s\n", s["kind"].get<std::string>().c_str(),
                static_cast<unsigned long long>(s["bytes"].get<uint64_t>()), s["crc32"].get<uint32_t>(),
                s["required"].get<bool>() ? "" : "  (optional)");
    if (s.contains("arrays"))
      for (const auto& a : s["arrays"])
        std::printf("      %-18s %s %llu x %llu\n", a["name"].get<std::string>().c_str(),
                    a["type"].get<std::string>().c_str(), static_cast<unsigned long long>(a["rows"].get<uint64_t>()),
                    static_cast<unsigned long long>(a["cols"].get<uint64_t>()));
  }
  std::cout << "counts:\n";
  for (const auto& [k, v] : j["counts"].items()) std::cout << "  " << k << ": " << v << "\n";
  const auto& m = j["metadata"];
  if (m.contains("units")) std::cout << "units: " << m["units"].dump() << "\n";
  if (m.contains("source")) std::cout << "source: " << m["source"].dump() << "\n";
  if (m.contains("tool_version")) std::cout << "tool version: " << m["tool_version"].get<std::string>() << "\n";
  if (m.contains("created_utc")) std::cout << "created: " << m["created_utc"].get<std::string>() << "\n";
  if (m.contains("parameters")) std::cout << "parameters: " << m["parameters"].dump() << "\n";
}

std::vector<double> flat(const MatrixX3d& m) { return std::vector<double>(m.data(), m.data() + m.size()); }
template <typename V>
std::vector<double> as_doubles(const V& v) {
  std::vector<double> out(size_t(v.size()));
  for (Eigen::Index i = 0; i < v.size(); ++i) out[size_t(i)] = double(v(i));
  return out;
}

void export_vtk(const Package& p, const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError(dir.string(), "", "cannot create folder: " + ec.message());
  if (p.surface) {
    VtkPolyData d;
    d.points = p.surface->vertices;
    d.triangles = p.surface->triangles;
    write_vtp((dir / "surface.vtp").string(), d);
  }
  if (p.centerline) {
    const auto& c = *p.centerline;
    VtkPolyData d;
    d.points = c.points;
    std::vector<double> branch_id;
    for (int b = 0; b < c.branch_count(); ++b) {
      std::vector<int32_t> line;
      for (int32_t i = c.branch_offsets(b); i < c.branch_offsets(b + 1); ++i) line.push_back(c.branch_points(i));
      d.lines.push_back(line);
      branch_id.push_back(b);
    }
    d.point_data.push_back({"MaximumInscribedSphereRadius", 1, as_doubles(c.radius)});
    d.cell_data.push_back({"BranchId", 1, branch_id});
    write_vtp((dir / "centerline.vtp").string(), d);
  }
  if (p.medial_atoms) {
    const auto& a = *p.medial_atoms;
    VtkPolyData d;
    d.points = a.position;
    d.points_as_vertices = true;
    for (Eigen::Index s = 0; s < a.springs.rows(); ++s) d.lines.push_back({a.springs(s, 0), a.springs(s, 1)});
    d.point_data.push_back({"radius", 1, as_doubles(a.radius)});
    MatrixX3d tangent = a.frame.leftCols(3), normal = a.frame.middleCols(3, 3);
    d.point_data.push_back({"tangent", 3, flat(tangent)});
    d.point_data.push_back({"normal", 3, flat(normal)});
    d.point_data.push_back({"junction", 1, as_doubles(a.junction)});
    write_vtp((dir / "atoms.vtp").string(), d);
    if (p.spokes && p.surface) {
      // Spokes as line segments hub -> surface node.
      const auto& s = *p.spokes;
      VtkPolyData sd;
      sd.points.resize(2 * s.atom.size(), 3);
      std::vector<double> theta;
      for (Eigen::Index i = 0; i < s.atom.size(); ++i) {
        sd.points.row(2 * i) = a.position.row(s.atom(i));
        sd.points.row(2 * i + 1) = p.surface->vertices.row(s.vertex(i));
        sd.lines.push_back({int32_t(2 * i), int32_t(2 * i + 1)});
        theta.push_back(s.theta(i));
      }
      sd.cell_data.push_back({"theta", 1, theta});
      write_vtp((dir / "spokes.vtp").string(), sd);
    }
  }
  if (p.tet_mesh) write_vtu((dir / "tets.vtu").string(), p.tet_mesh->nodes, p.tet_mesh->tets);
  if (p.visual_surface) {
    VtkPolyData d;
    d.points = p.visual_surface->vertices;
    d.triangles = p.visual_surface->triangles;
    write_vtp((dir / "visual_surface.vtp").string(), d);
  }
}

void write_centerline_csv(const Package& p, const std::string& path) {
  if (!p.centerline) throw InputError(path, "", "the package has no centerline section to write");
  const auto& c = *p.centerline;
  std::ostringstream out;
  out.precision(17);  // round-trips every double: re-reading gives the package's values
  out << "branch,x,y,z,radius\n";
  for (int b = 0; b < c.branch_count(); ++b)
    for (int32_t i = c.branch_offsets(b); i < c.branch_offsets(b + 1); ++i) {
      const int32_t k = c.branch_points(i);
      out << b << ',' << c.points(k, 0) << ',' << c.points(k, 1) << ',' << c.points(k, 2) << ',' << c.radius(k) << '\n';
    }
  write_file_atomically(path, out.str());
}

// An orthographic projection onto the plane of the two largest extents: surface edges in grey,
// centerline branches in colour, atoms as dots sized by nothing but visibility.
void write_svg(const Package& p, const std::string& path) {
  if (!p.surface && !p.centerline) throw InputError(path, "", "the package has neither a surface nor a centerline to draw");
  MatrixX3d all = p.surface ? p.surface->vertices : p.centerline->points;
  const Eigen::RowVector3d lo = all.colwise().minCoeff(), hi = all.colwise().maxCoeff();
  const Eigen::RowVector3d ext = hi - lo;
  int ax[3] = {0, 1, 2};
  std::sort(ax, ax + 3, [&](int a, int b) { return ext(a) > ext(b); });
  const int u = ax[0], v = ax[1];
  const double scale = 800.0 / std::max(ext(u), 1e-9);
  const double width = ext(u) * scale + 40, height = ext(v) * scale + 40;
  auto X = [&](double x) { return 20 + (x - lo(u)) * scale; };
  auto Y = [&](double y) { return height - 20 - (y - lo(v)) * scale; };
  std::ostringstream o;
  o.precision(6);
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height << "\" viewBox=\"0 0 "
    << width << ' ' << height << "\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  o << "<!-- projection on axes " << "xyz"[u] << " (right) and " << "xyz"[v] << " (up), mm scaled by " << scale << " -->\n";
  if (p.surface) {
    o << "<g stroke=\"#bbbbbb\" stroke-width=\"0.3\" fill=\"none\">\n";
    const auto& V = p.surface->vertices;
    for (Eigen::Index t = 0; t < p.surface->triangles.rows(); ++t) {
      const auto f = p.surface->triangles.row(t);
      o << "<polygon points=\"";
      for (int k = 0; k < 3; ++k) o << X(V(f(k), u)) << ',' << Y(V(f(k), v)) << ' ';
      o << "\"/>\n";
    }
    o << "</g>\n";
  }
  if (p.centerline) {
    static const char* colours[] = {"#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"};
    const auto& c = *p.centerline;
    for (int b = 0; b < c.branch_count(); ++b) {
      o << "<polyline fill=\"none\" stroke-width=\"2\" stroke=\"" << colours[b % 6] << "\" points=\"";
      for (int32_t i = c.branch_offsets(b); i < c.branch_offsets(b + 1); ++i) {
        const int32_t k = c.branch_points(i);
        o << X(c.points(k, u)) << ',' << Y(c.points(k, v)) << ' ';
      }
      o << "\"/>\n";
    }
    for (Eigen::Index j = 0; j < c.junctions.size(); ++j)
      o << "<circle r=\"6\" fill=\"none\" stroke=\"black\" stroke-width=\"2\" cx=\"" << X(c.points(c.junctions(j), u))
        << "\" cy=\"" << Y(c.points(c.junctions(j), v)) << "\"/>\n";
  }
  if (p.medial_atoms) {
    o << "<g fill=\"black\">\n";
    for (Eigen::Index a = 0; a < p.medial_atoms->position.rows(); ++a)
      o << "<circle r=\"2.5\" cx=\"" << X(p.medial_atoms->position(a, u)) << "\" cy=\""
        << Y(p.medial_atoms->position(a, v)) << "\"/>\n";
    o << "</g>\n";
  }
  o << "</svg>\n";
  write_file_atomically(path, o.str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"vessel-inspect: print what a vessel-sim package (.vpkg) holds, and export it for viewing"};
  std::string package_path, export_dir, csv_path, svg_path;
  bool json = false;
  app.add_option("PKG", package_path, "package file (.vpkg)")->required();
  app.add_flag("--json", json, "print a machine-readable summary");
  app.add_option("--export", export_dir, "write VTK files (.vtp/.vtu) of every section into DIR");
  app.add_option("--centerline-csv", csv_path, "write the centerline as CSV: branch,x,y,z,radius");
  app.add_option("--svg", svg_path, "write an SVG projection of the surface, centerline graph and atoms");
  CLI11_PARSE(app, argc, argv);
  try {
    const PackageTable table = read_package_table(package_path);
    const Package p = read_package(package_path);
    const nlohmann::json summary = summarize(package_path, table, p);
    if (json) {
      std::cout << summary.dump(2) << "\n";
    } else {
      print_text(summary);
    }
    if (!export_dir.empty()) export_vtk(p, export_dir);
    if (!csv_path.empty()) write_centerline_csv(p, csv_path);
    if (!svg_path.empty()) write_svg(p, svg_path);
  } catch (const InputError& e) {
    std::cerr << "vessel-inspect: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "vessel-inspect: " << package_path << ": " << e.what() << "\n";
    return 1;
  }
  return 0;
}
