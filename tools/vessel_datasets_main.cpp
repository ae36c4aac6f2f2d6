// vessel-datasets: writes the synthetic vessels of datasets/ (shapes with a known centerline and
// radius) as mesh files, with their true centerlines as CSV.
//
//   vessel-datasets list
//   vessel-datasets write NAME -o FILE [--open] [--centerline-csv CSV] [--ring-points N] [--max-edge MM]
//   vessel-datasets write-all DIR
//
// The mesh format follows FILE's extension (.stl binary, .obj, .ply, .off). Errors: one line on
// stderr naming the problem, exit code 1 (2 for a bad command line).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <stdexcept>
#include <string>
#include <system_error>

#include "common/error.h"
#include "common/mesh_write.h"
#include "datasets/synthetic_vessels.h"
#include "datasets/truth_csv.h"

namespace {

using vessel::datasets::SyntheticVessel;

void print_written(const SyntheticVessel& v, const std::string& path) {
  std::printf("%s: %s, %lld vertices, %lld triangles, %s, volume %.1f mm^3\n", path.c_str(), v.name.c_str(),
              static_cast<long long>(v.surface.vertices.rows()), static_cast<long long>(v.surface.triangles.rows()),
              v.capped ? "capped" : "open", v.volume);
}

int run_list() {
  for (const std::string& name : vessel::datasets::synthetic_vessel_names()) {
    std::printf("%-17s %s\n", name.c_str(), vessel::datasets::synthetic_vessel_description(name).c_str());
  }
  return 0;
}

int run_write(const std::string& name, const std::string& output, const std::string& csv,
              const vessel::datasets::TubeOptions& options) {
  const SyntheticVessel v = vessel::datasets::make_synthetic_vessel(name, options);
  vessel::write_mesh(output, v.surface);
  print_written(v, output);
  if (!csv.empty()) {
    vessel::datasets::write_centerline_csv(csv, v.truth);
    std::printf("%s: true centerline of %s, %zu branches\n", csv.c_str(), v.name.c_str(), v.truth.branches.size());
  }
  return 0;
}

int run_write_all(const std::string& dir) {
  std::error_code error;
  std::filesystem::create_directories(dir, error);
  if (error || !std::filesystem::is_directory(dir)) {
    throw vessel::InputError(dir, "", "cannot create the output folder" + (error ? ": " + error.message() : std::string()));
  }
  const std::filesystem::path folder(dir);
  for (const std::string& name : vessel::datasets::synthetic_vessel_names()) {
    for (bool capped : {true, false}) {
      const SyntheticVessel v = vessel::datasets::make_synthetic_vessel(name, capped);
      const std::string mesh_path = (folder / (v.name + ".stl")).string();
      vessel::write_stl_binary(mesh_path, v.surface);
      print_written(v, mesh_path);
      if (capped) {  // the open variant has the same truth
        const std::string csv_path = (folder / (name + "-centerline.csv")).string();
        vessel::datasets::write_centerline_csv(csv_path, v.truth);
        std::printf("%s: true centerline of %s\n", csv_path.c_str(), name.c_str());
      }
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"vessel-datasets: synthetic vessels with known centerlines (units mm)"};
  app.require_subcommand(1);

  CLI::App* list = app.add_subcommand("list", "list the shapes and their sizes");

  CLI::App* write = app.add_subcommand("write", "write one shape as a mesh file (format by extension)");
  std::string name, output, csv;
  bool open = false;
  vessel::datasets::TubeOptions options;
  write->add_option("NAME", name, "shape name (see 'list')")->required();
  write->add_option("-o,--output", output, "output mesh: .stl (binary), .obj, .ply or .off")->required();
  write->add_flag("--open", open, "leave the ends open (boundary loops) instead of capped");
  write->add_option("--centerline-csv", csv, "also write the true centerline: branch,x,y,z,radius");
  write->add_option("--ring-points", options.ring_points, "points around each ring (default 48)")
      ->check(CLI::Range(8, 4096));
  write->add_option("--max-edge", options.max_edge_mm, "largest edge length, mm (default: from the radius)")
      ->check(CLI::PositiveNumber);

  CLI::App* write_all = app.add_subcommand("write-all", "write every shape, capped and open, as binary STL plus CSV truth");
  std::string dir;
  write_all->add_option("DIR", dir, "output folder (created if missing)")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "vessel-datasets: " << e.what() << " (see --help)\n";
    return 2;
  }

  try {
    if (*list) return run_list();
    if (*write) {
      options.capped = !open;
      return run_write(name, output, csv, options);
    }
    if (*write_all) return run_write_all(dir);
  } catch (const vessel::InputError& e) {
    std::cerr << "vessel-datasets: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "vessel-datasets: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
