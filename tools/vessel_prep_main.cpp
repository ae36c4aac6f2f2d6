// vessel-prep: a vessel surface (or tet mesh) in, a simulation package out.
//   vessel-prep INPUT -o OUT.vpkg [--voxel-size MM] [--atom-spacing MM] [--tet-size MM]
//               [--report prep.json] [--quiet]
#include <CLI/CLI.hpp>

#include <iostream>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/package.h"
#include "prep/run_prep.h"

int main(int argc, char** argv) {
  CLI::App app{"vessel-prep: turn a vessel surface mesh (STL, OBJ, PLY, OFF, glTF 2: .stl .obj .ply .off .gltf .glb) or a tetrahedral mesh "
               "(.vtu, .msh) into a vessel-sim package. Units: mm."};
  std::string input, output, report_path;
  bool quiet = false;
  vessel::prep::PrepOptions options;
  app.add_option("INPUT", input, "input surface mesh, or tet mesh (.vtu, .msh)")->required();
  app.add_option("-o,--output", output, "output package (.vpkg)")->required();
  app.add_option("--voxel-size", options.voxel_size_mm, "voxel size of the distance field, mm (default: automatic)")
      ->check(CLI::PositiveNumber);
  app.add_option("--atom-spacing", options.atom_spacing_mm, "spacing of the medial atoms, mm (default: automatic)")
      ->check(CLI::PositiveNumber);
  app.add_option("--tet-size", options.tet_size_mm, "target tetrahedron size, mm (default: automatic)")
      ->check(CLI::PositiveNumber);
  app.add_flag("--keep-surface", options.keep_surface,
               "keep the input surface as the tet mesh's boundary (Delaunay with interior points every --tet-size mm) "
               "instead of Mesh_3's re-sampled one");
  app.add_option("--max-voxels", options.max_voxels, "memory guard: refuse a voxelization above this many voxels")
      ->check(CLI::PositiveNumber);
  app.add_flag("--allow-self-intersections", options.allow_self_intersections,
               "prep a surface that intersects itself instead of refusing it");
  app.add_option("--report", report_path, "write a JSON report (stage times, counts, quality, parameters)");
  app.add_flag("-q,--quiet", quiet, "no progress on stderr");
  CLI11_PARSE(app, argc, argv);

  if (!quiet) options.progress = [](const std::string& line) { std::cerr << line << std::endl; };
  try {
    vessel::prep::PrepResult result = vessel::prep::run_prep(input, options);
    vessel::write_package(output, result.package);
    if (!report_path.empty()) vessel::write_file_atomically(report_path, result.report.dump(2) + "\n");
    if (!quiet) std::cerr << "wrote " << output << std::endl;
  } catch (const vessel::InputError& e) {
    std::cerr << "vessel-prep: " << e.what() << std::endl;
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "vessel-prep: " << input << ": out of memory (try a larger --voxel-size or --tet-size)" << std::endl;
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "vessel-prep: " << input << ": " << e.what() << std::endl;
    return 1;
  }
  return 0;
}
