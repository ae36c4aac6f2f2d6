#include "prep/run_prep.h"

#include "common/vessel_material.h"

#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "common/error.h"
#include "common/sha256.h"
#include "prep/analyze_mesh.h"
#include "prep/assign_spokes.h"
#include "prep/bind_visual_surface.h"
#include "prep/cap_holes.h"
#include "prep/extract_boundary_surface.h"
#include "prep/extract_centerline.h"
#include "prep/find_flat_caps.h"
#include "prep/find_rounded_caps.h"
#include "prep/import_mesh.h"
#include "prep/place_medial_atoms.h"
#include "prep/read_tet_mesh.h"
#include "prep/repair_mesh.h"
#include "prep/tet_quality.h"
#include "prep/tetrahedralize.h"
#include "prep/tetrahedralize_keeping_surface.h"
#include "prep/voxelize.h"

namespace vessel::prep {
namespace {

using Clock = std::chrono::steady_clock;

double peak_rss_mb() {
  struct rusage usage {};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

std::string fmt(const char* format, double value) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, value);
  return buf;
}

// Times the stages and reports them as they finish.
class StageClock {
 public:
  StageClock(const PrepOptions& options, int total) : options_(options), total_(total) {}
  void begin(const std::string& name) {
    name_ = name;
    ++index_;
    start_ = Clock::now();
  }
  // Ends the current stage with a one-line summary for the user.
  void end(const std::string& summary) {
    const double seconds = std::chrono::duration<double>(Clock::now() - start_).count();
    stages_.push_back({{"name", name_}, {"seconds", seconds}});
    say("[" + std::to_string(index_) + "/" + std::to_string(total_) + "] " + name_ + ": " + summary + " (" +
        fmt("%.2f", seconds) + " s)");
  }
  void say(const std::string& line) const {
    if (options_.progress) options_.progress(line);
  }
  const nlohmann::json& stages() const { return stages_; }

 private:
  const PrepOptions& options_;
  int total_;
  int index_ = 0;
  std::string name_;
  Clock::time_point start_;
  nlohmann::json stages_ = nlohmann::json::array();
};

// The smallest radius we can know before voxelizing: the smallest cap, if there are caps.
double smallest_cap_radius(const std::vector<Cap>& caps) {
  double r = 0;
  for (const auto& c : caps)
    if (c.radius > 0 && (r == 0 || c.radius < r)) r = c.radius;
  return r;
}

CenterlineCaps centerline_caps(const std::vector<Cap>& caps) {
  CenterlineCaps out;
  out.centre.resize(Eigen::Index(caps.size()), 3);
  out.normal.resize(Eigen::Index(caps.size()), 3);
  out.kind.resize(Eigen::Index(caps.size()));
  for (size_t i = 0; i < caps.size(); ++i) {
    out.centre.row(Eigen::Index(i)) = caps[i].centre.transpose();
    out.normal.row(Eigen::Index(i)) = caps[i].normal.transpose();
    out.kind(Eigen::Index(i)) = caps[i].kind == CapKind::inlet ? 0 : 1;
  }
  return out;
}

// Mesh_3's size where the user gave none: 0.4 x the smallest branch's lower-quartile radius, so
// that the narrowest vessel gets about five tets across its diameter (the aorta's iliacs give
// ~1.5 mm and ~18k tets, close to the paper's 17,887). A quartile, not the minimum, because the
// radius falls to zero where a free end meets its cap. Clamped so that absurd radii cannot ask
// for absurd meshes.
double default_tet_size(const CenterlineSection& c) {
  double smallest = 0;
  for (int b = 0; b < c.branch_count(); ++b) {
    std::vector<double> r;
    for (int32_t i = c.branch_offsets(b); i < c.branch_offsets(b + 1); ++i) r.push_back(c.radius(c.branch_points(i)));
    if (r.empty()) continue;
    std::nth_element(r.begin(), r.begin() + long(r.size() / 4), r.end());
    const double quartile = r[r.size() / 4];
    if (smallest == 0 || quartile < smallest) smallest = quartile;
  }
  return smallest > 0 ? std::clamp(0.4 * smallest, 0.05, 20.0) : 1.0;
}

}  // namespace

PrepResult run_prep(const std::string& input_path, const PrepOptions& options) {
  const auto start = Clock::now();
  const std::string ext = lower_extension(input_path);
  const bool tet_input = is_tet_mesh_path(input_path);
  StageClock clock(options, 8);
  nlohmann::json warnings = nlohmann::json::array();
  auto warn = [&](const std::string& w) {
    warnings.push_back(w);
    clock.say("  warning: " + w);
  };

  // 1. Import -----------------------------------------------------------------------------
  clock.begin("import");
  SurfaceMesh input_surface;
  std::optional<TetMesh> user_tets;
  if (tet_input) {
    ReadTetMeshReport read_report;
    user_tets = read_tet_mesh(input_path, &read_report);
    for (const auto& w : read_report.warnings) warn(w);
    BoundarySurface boundary = extract_boundary_surface(*user_tets, input_path);
    input_surface = boundary.surface;
    clock.end(std::to_string(user_tets->tets.rows()) + " tets, " + std::to_string(user_tets->nodes.rows()) +
              " nodes; boundary " + std::to_string(input_surface.triangles.rows()) + " triangles");
  } else {
    ImportReport import_report;
    input_surface = import_mesh(input_path, &import_report);
    for (const auto& w : import_report.warnings) warn(w);
    clock.end(std::to_string(input_surface.vertices.rows()) + " vertices, " +
              std::to_string(input_surface.triangles.rows()) + " triangles (" + import_report.format + ")");
  }

  // 2. Repair and cap ------------------------------------------------------------------------
  clock.begin("repair and cap");
  RepairPolicy policy;
  policy.keep_largest_component = options.keep_largest_component;
  policy.refuse_self_intersections = !options.allow_self_intersections;
  RepairResult repaired = repair_mesh(input_surface, policy, input_path);
  for (const auto& w : repaired.warnings) warn(w);
  std::vector<Cap> caps;
  SurfaceMesh closed = repaired.mesh;
  if (!repaired.report.boundary_loops.empty()) {
    CapResult capped = cap_holes(repaired.mesh, input_path);
    closed = capped.mesh;
    caps = capped.caps;
    warn("capped " + std::to_string(caps.size()) + " open end(s) flat");
  } else {
    // A closed vessel whose ends were already capped flat: its caps are where the centerline ends.
    caps = find_flat_caps(closed);
    if (!caps.empty()) clock.say("  found " + std::to_string(caps.size()) + " flat end cap(s) in the closed surface");
  }
  clock.end(std::to_string(closed.triangles.rows()) + " triangles, closed, " + std::to_string(caps.size()) +
            " cap(s)");

  // 3. Voxelize ----------------------------------------------------------------------------
  clock.begin("voxelize");
  VoxelizeOptions vox_options;
  vox_options.voxel_size_mm = options.voxel_size_mm;
  vox_options.smallest_radius_hint_mm = smallest_cap_radius(caps);
  vox_options.max_voxels = int64_t(options.max_voxels);
  vox_options.source_name = input_path;
  VoxelizeReport vox_report;
  DistanceField field = voxelize(closed, vox_options, &vox_report);
  clock.end(fmt("%.2f", double(vox_report.active_voxels) / 1e6) + " M voxels at " +
            fmt("%.3f", vox_report.voxel_size_mm) + " mm");

  // 4. Centerline ----------------------------------------------------------------------------
  clock.begin("centerline");
  CenterlineOptions cl_options;
  cl_options.source_name = input_path;
  CenterlineReport cl_report;
  CenterlineSection centerline = extract_centerline(field, centerline_caps(caps), cl_options, &cl_report);
  // Free ends that are capped after all, with rims rounded off by smoothing (the VMTK aorta):
  // record their caps and trace again, so the centerline ends at them and the runtime can hold them.
  size_t rounded_caps = 0;
  if (cl_report.free_ends > 0) {
    const std::vector<RoundedCap> rounded = find_rounded_caps(closed, centerline);
    if (!rounded.empty()) {
      const bool has_inlet = std::any_of(caps.begin(), caps.end(), [](const Cap& c) { return c.kind == CapKind::inlet; });
      std::vector<Cap> more;
      for (const RoundedCap& r : rounded) more.push_back(r.cap);
      std::stable_sort(more.begin(), more.end(), [](const Cap& a, const Cap& b) { return a.radius > b.radius; });
      for (size_t i = 0; i < more.size(); ++i)
        more[i].kind = (i == 0 && !has_inlet) ? CapKind::inlet : CapKind::outlet;
      caps.insert(caps.end(), more.begin(), more.end());
      rounded_caps = more.size();
      clock.say("  found " + std::to_string(rounded_caps) + " rounded end cap(s) at free ends; tracing again to them");
      cl_report = CenterlineReport{};
      centerline = extract_centerline(field, centerline_caps(caps), cl_options, &cl_report);
    }
  }
  clock.end(std::to_string(cl_report.end_points) + " end points, " + std::to_string(cl_report.junctions) +
            " junction(s), " + std::to_string(cl_report.branches) + " branch(es), " +
            std::to_string(cl_report.points) + " points; radius " + fmt("%.2f", cl_report.min_radius_mm) + " to " +
            fmt("%.2f", cl_report.max_radius_mm) + " mm");

  // 5. Tetrahedralize ------------------------------------------------------------------------
  clock.begin("tetrahedralize");
  double tet_size = options.tet_size_mm;
  if (tet_size <= 0) tet_size = default_tet_size(centerline);
  TetMesh tets;
  TetrahedralizeStats tet_stats;
  KeepSurfaceStats keep_stats;
  if (user_tets) {
    tets = std::move(*user_tets);
  } else if (options.keep_surface) {
    KeepSurfaceOptions keep_options;
    keep_options.interior_spacing_mm = tet_size;
    tets = tetrahedralize_keeping_surface(closed, keep_options, input_path, &keep_stats);
  } else {
    TetrahedralizeOptions tet_options;
    tet_options.tet_size_mm = tet_size;
    // Protect the rims of the caps prep added, so the caps stay flat (prep/README.md, stage 5:
    // rim deviation 0.109 mm against 0.318 mm unprotected on the open aorta).
    for (const Cap& cap : caps) {
      if (cap.loop.size() < 3) continue;
      MatrixX3d rim(Eigen::Index(cap.loop.size() + 1), 3);
      for (size_t i = 0; i <= cap.loop.size(); ++i)
        rim.row(Eigen::Index(i)) = closed.vertices.row(cap.loop[i % cap.loop.size()]);
      tet_options.protected_polylines.push_back(rim);
    }
    tets = tetrahedralize(closed, tet_options, input_path, &tet_stats);
  }
  SimulationMesh sim = make_simulation_mesh(tets, input_path);
  const TetQuality quality = tet_quality(tets, &closed);
  if (quality.inverted_tets > 0 || quality.degenerate_tets > 0)
    throw InputError(input_path, "tet mesh", std::to_string(quality.inverted_tets) + " inverted and " +
                                                 std::to_string(quality.degenerate_tets) + " degenerate tets");
  const std::string tet_method = user_tets ? std::string("user mesh: ")
                                 : options.keep_surface ? "Delaunay keeping the surface, interior " + fmt("%.2f", tet_size) + " mm: "
                                                        : "Mesh_3 at " + fmt("%.2f", tet_size) + " mm: ";
  clock.end(tet_method +
            std::to_string(sim.tet_mesh.tets.rows()) + " tets, " + std::to_string(sim.tet_mesh.nodes.rows()) +
            " nodes, " + std::to_string(sim.surface.vertices.rows()) + " surface nodes; dihedral " +
            fmt("%.1f", quality.min_dihedral_deg) + " to " + fmt("%.1f", quality.max_dihedral_deg) + " deg");

  // 6. Medial atoms and spokes -----------------------------------------------------------------
  clock.begin("atoms and spokes");
  PlaceMedialAtomsOptions atom_options;
  atom_options.atom_spacing_mm = options.atom_spacing_mm;
  PlacedMedialAtoms atoms = place_medial_atoms(centerline, atom_options, input_path);
  SurfaceMesh sim_surface{sim.surface.vertices, sim.surface.triangles};
  AssignSpokesReport spoke_report;
  SpokesSection spokes = assign_spokes(sim_surface, atoms, {}, input_path, &spoke_report);
  if (spoke_report.invisible > 0)
    warn(std::to_string(spoke_report.invisible) + " surface node(s) cannot be seen from any atom; given to the nearest");
  clock.end(std::to_string(atoms.atoms.position.rows()) + " atoms at " + fmt("%.2f", atoms.spacing_mm) + " mm, " +
            std::to_string(spokes.atom.size()) + " spokes, rest error " + fmt("%.1e", spoke_report.max_rest_error_mm) +
            " mm");

  // 7. Visual surface -----------------------------------------------------------------------
  clock.begin("visual surface");
  BindVisualStats bind_report;
  VisualSurfaceSection visual = bind_visual_surface(closed, sim.surface, input_path, &bind_report);
  clock.end(std::to_string(visual.vertices.rows()) + " vertices bound, max offset " +
            fmt("%.3f", bind_report.max_abs_offset_mm) + " mm");

  // 8. Package ------------------------------------------------------------------------------
  clock.begin("package");
  PrepResult result;
  Package& p = result.package;
  p.metadata = default_metadata();
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(input_path, ec);
  p.metadata["source"] = {{"file", std::filesystem::path(input_path).filename().string()},
                          {"path", input_path},
                          {"sha256", sha256_file_hex(input_path)},
                          {"bytes", ec ? 0 : int64_t(bytes)}};
  nlohmann::json parameters = {
      {"voxel_size_mm", vox_report.voxel_size_mm},
      {"voxel_size_automatic", vox_report.voxel_size_automatic},
      {"max_voxels", options.max_voxels},
      {"atom_spacing_mm", atoms.spacing_mm},
      {"atom_spacing_automatic", options.atom_spacing_mm <= 0},
      {"tet_size_mm", user_tets ? 0.0 : tet_size},
      {"tet_size_automatic", options.tet_size_mm <= 0},
      {"tet_input", tet_input},
      {"keep_surface", options.keep_surface},
      {"centerline_spacing_mm", cl_report.spacing_mm},
      {"centerline_penalty_scale", cl_options.penalty_scale},
      {"centerline_penalty_power", cl_options.penalty_power},
      {"keep_largest_component", options.keep_largest_component},
      {"allow_self_intersections", options.allow_self_intersections},
  };
  p.metadata["parameters"] = parameters;
  nlohmann::json caps_json = nlohmann::json::array();
  for (const auto& c : caps)
    caps_json.push_back({{"kind", c.kind == CapKind::inlet ? "inlet" : "outlet"},
                         {"centre", {c.centre.x(), c.centre.y(), c.centre.z()}},
                         {"normal", {c.normal.x(), c.normal.y(), c.normal.z()}},
                         {"radius_mm", c.radius}});
  p.metadata["caps"] = caps_json;
  p.surface = sim.surface;
  p.centerline = centerline;
  p.medial_atoms = atoms.atoms;
  p.spokes = spokes;
  p.tet_mesh = sim.tet_mesh;
  p.material = calibrated_vessel_material();  // common/vessel_material.h
  p.visual_surface = visual;
  clock.end("sections ready");

  nlohmann::json& r = result.report;
  r["input"] = input_path;
  r["stages"] = clock.stages();
  r["counts"] = {
      {"input_vertices", input_surface.vertices.rows()},
      {"input_triangles", input_surface.triangles.rows()},
      {"caps", caps.size()},
      {"rounded_caps", rounded_caps},
      {"caps_added", repaired.report.boundary_loops.size()},
      {"voxels", vox_report.active_voxels},
      {"interior_voxels", vox_report.interior_voxels},
      {"end_points", cl_report.end_points},
      {"junctions", cl_report.junctions},
      {"branches", cl_report.branches},
      {"centerline_points", cl_report.points},
      {"atoms", atoms.atoms.position.rows()},
      {"spokes", spokes.atom.size()},
      {"surface_nodes", sim.surface.vertices.rows()},
      {"surface_triangles", sim.surface.triangles.rows()},
      {"tet_nodes", sim.tet_mesh.nodes.rows()},
      {"tets", sim.tet_mesh.tets.rows()},
  };
  r["quality"] = {
      {"min_dihedral_deg", quality.min_dihedral_deg},
      {"max_dihedral_deg", quality.max_dihedral_deg},
      {"inverted_tets", quality.inverted_tets},
      {"degenerate_tets", quality.degenerate_tets},
      {"tet_volume_over_surface_volume", quality.volume_ratio},
      {"min_edge_mm", quality.min_edge_mm},
      {"mean_edge_mm", quality.mean_edge_mm},
      {"max_edge_mm", quality.max_edge_mm},
      {"spoke_max_rest_error_mm", spoke_report.max_rest_error_mm},
      {"spokes_invisible", spoke_report.invisible},
      {"centerline_min_radius_mm", cl_report.min_radius_mm},
      {"centerline_max_radius_mm", cl_report.max_radius_mm},
      {"visual_max_offset_mm", bind_report.max_abs_offset_mm},
  };
  r["parameters"] = parameters;
  r["warnings"] = warnings;
  r["total_seconds"] = std::chrono::duration<double>(Clock::now() - start).count();
  r["peak_rss_mb"] = peak_rss_mb();
  p.metadata["prep_report"] = r;
  clock.say("prep done in " + fmt("%.2f", r["total_seconds"].get<double>()) + " s, peak memory " +
            fmt("%.0f", r["peak_rss_mb"].get<double>()) + " MB");
  return result;
}

}  // namespace vessel::prep
