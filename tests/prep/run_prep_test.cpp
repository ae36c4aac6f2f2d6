// The whole pipeline on real and synthetic vessels, and the tool's refusals.
#include "prep/run_prep.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "common/mesh_write.h"
#include "common/package.h"
#include "common/vtk_export.h"
#include "prep/read_tet_mesh.h"
#include "datasets/synthetic_vessels.h"

namespace fs = std::filesystem;
using namespace vessel;

namespace {

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("vessel_run_prep_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void expect_complete_package(const Package& p) {
  ASSERT_TRUE(p.surface && p.centerline && p.medial_atoms && p.spokes && p.tet_mesh && p.material && p.visual_surface);
  // One spoke per simulation-surface node, and the tet mesh's boundary is that surface.
  EXPECT_EQ(p.spokes->atom.size(), p.surface->vertices.rows());
  EXPECT_EQ(p.tet_mesh->surface_node.size(), p.surface->vertices.rows());
  for (Eigen::Index v = 0; v < p.surface->vertices.rows(); ++v)
    EXPECT_EQ(p.tet_mesh->nodes.row(p.tet_mesh->surface_node(v)), p.surface->vertices.row(v));
  EXPECT_EQ(p.metadata["units"]["length"], "mm");
  EXPECT_TRUE(p.metadata["source"].contains("sha256"));
  EXPECT_TRUE(p.metadata["parameters"].contains("voxel_size_mm"));
}

TEST(RunPrep, RealAortaOpenAndClosedWithoutFlags) {
  for (const char* name : {"aorta-surface.stl", "aorta-surface-open-ends.stl"}) {
    const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/" + name;
    if (!fs::exists(path)) GTEST_SKIP() << "no " << path;
    const prep::PrepResult r = prep::run_prep(path, {});
    SCOPED_TRACE(name);
    expect_complete_package(r.package);
    EXPECT_EQ(r.report["counts"]["end_points"], 3);
    EXPECT_EQ(r.report["counts"]["junctions"], 1);
    EXPECT_EQ(r.report["counts"]["branches"], 3);
    EXPECT_EQ(r.report["quality"]["inverted_tets"], 0);
    EXPECT_NEAR(r.report["quality"]["tet_volume_over_surface_volume"].get<double>(), 1.0, 0.03);
    for (const char* key : {"total_seconds", "peak_rss_mb", "stages", "counts", "quality", "parameters"})
      EXPECT_TRUE(r.report.contains(key)) << key;
    // The package survives the round trip through the file.
    const fs::path dir = temp_dir("aorta");
    write_package((dir / "a.vpkg").string(), r.package);
    expect_complete_package(read_package((dir / "a.vpkg").string()));
    fs::remove_all(dir);
  }
}

TEST(RunPrep, PaperVesselKeepingItsSurface) {
  const fs::path dir = temp_dir("paper");
  const auto vessel = datasets::paper_artificial_vessel();
  write_stl_binary((dir / "paper.stl").string(), vessel.surface);
  prep::PrepOptions options;
  options.keep_surface = true;
  options.tet_size_mm = 1.2;
  const prep::PrepResult r = prep::run_prep((dir / "paper.stl").string(), options);
  expect_complete_package(r.package);
  EXPECT_EQ(r.package.surface->vertices.rows(), 1142);
  EXPECT_EQ(r.package.surface->triangles.rows(), 2280);
  EXPECT_EQ(r.report["counts"]["end_points"], 2);
  EXPECT_EQ(r.report["counts"]["branches"], 1);
  fs::remove_all(dir);
}

TEST(RunPrep, OpenSyntheticTubeIsCappedAndEndsAtTheCaps) {
  const fs::path dir = temp_dir("open");
  const auto vessel = datasets::make_synthetic_vessel("curved-tube", /*capped=*/false);
  write_stl_binary((dir / "open.stl").string(), vessel.surface);
  const prep::PrepResult r = prep::run_prep((dir / "open.stl").string(), {});
  expect_complete_package(r.package);
  EXPECT_EQ(r.report["counts"]["caps"], 2);
  const auto& c = *r.package.centerline;
  ASSERT_EQ(c.end_points.size(), 2);
  // Each centerline end is at a true end (a cap centre), within a voxel.
  const double voxel = r.report["parameters"]["voxel_size_mm"].get<double>();
  for (Eigen::Index e = 0; e < 2; ++e) {
    double best = 1e9;
    for (Eigen::Index t = 0; t < vessel.truth.end_points.rows(); ++t)
      best = std::min(best, (c.points.row(c.end_points(e)) - vessel.truth.end_points.row(t)).norm());
    EXPECT_LT(best, voxel) << "end " << e;
  }
  fs::remove_all(dir);
}

// A user's tet mesh (.msh or .vtu) as INPUT: Mesh_3 is skipped, the tets are kept as they are,
// and the mesh's boundary becomes the simulation surface that atoms, spokes and collision share.
TEST(RunPrep, UsersTetMeshIsKeptAndItsBoundaryIsTheSurface) {
  const fs::path dir = temp_dir("tetinput");
  write_stl_binary((dir / "tube.stl").string(), datasets::straight_tube().surface);
  prep::PrepOptions coarse;
  coarse.tet_size_mm = 2.0;
  const prep::PrepResult first = prep::run_prep((dir / "tube.stl").string(), coarse);
  TetMesh tets;
  tets.nodes = first.package.tet_mesh->nodes;
  tets.tets = first.package.tet_mesh->tets;
  prep::write_tet_mesh_msh((dir / "tube.msh").string(), tets);
  write_vtu((dir / "tube.vtu").string(), tets.nodes, tets.tets);
  for (const char* name : {"tube.msh", "tube.vtu"}) {
    const prep::PrepResult r = prep::run_prep((dir / name).string(), {});
    expect_complete_package(r.package);
    EXPECT_EQ(r.report["parameters"]["tet_input"], true) << name;
    EXPECT_EQ(r.package.tet_mesh->tets.rows(), tets.tets.rows()) << name;
    EXPECT_EQ(r.package.tet_mesh->nodes.rows(), tets.nodes.rows()) << name;
    EXPECT_EQ(r.package.surface->vertices.rows(), first.package.surface->vertices.rows()) << name;
    EXPECT_EQ(r.report["counts"]["end_points"], 2) << name;
    EXPECT_EQ(r.report["quality"]["inverted_tets"], 0) << name;
    // The nodes are the user's nodes (a .msh round trip prints 17 digits).
    EXPECT_LT((r.package.tet_mesh->nodes - tets.nodes).cwiseAbs().maxCoeff(), 1e-6) << name;
  }
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// Issue 3's bad inputs, through the tool as a user meets them: each gives one line naming the file
// and the problem, a nonzero exit (not a signal), and no package; a package already at the target
// path survives byte-identical.

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// A closed latitude-longitude sphere, outward.
SurfaceMesh sphere_mesh(double radius, int rings) {
  const int sectors = 2 * rings;
  SurfaceMesh m;
  m.vertices.resize(2 + (rings - 1) * sectors, 3);
  m.vertices.row(0) << 0, 0, radius;
  for (int i = 1; i < rings; ++i)
    for (int j = 0; j < sectors; ++j) {
      const double th = M_PI * i / rings, ph = 2 * M_PI * j / sectors;
      m.vertices.row(1 + (i - 1) * sectors + j) << radius * std::sin(th) * std::cos(ph),
          radius * std::sin(th) * std::sin(ph), radius * std::cos(th);
    }
  const int south = static_cast<int>(m.vertices.rows()) - 1;
  m.vertices.row(south) << 0, 0, -radius;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * sectors + (j % sectors); };
  std::vector<Eigen::Vector3i> t;
  for (int j = 0; j < sectors; ++j) t.emplace_back(0, ring(1, j), ring(1, j + 1));
  for (int i = 1; i < rings - 1; ++i)
    for (int j = 0; j < sectors; ++j) {
      t.emplace_back(ring(i, j), ring(i + 1, j), ring(i + 1, j + 1));
      t.emplace_back(ring(i, j), ring(i + 1, j + 1), ring(i, j + 1));
    }
  for (int j = 0; j < sectors; ++j) t.emplace_back(south, ring(rings - 1, j + 1), ring(rings - 1, j));
  m.triangles.resize(static_cast<Eigen::Index>(t.size()), 3);
  for (size_t k = 0; k < t.size(); ++k) m.triangles.row(static_cast<Eigen::Index>(k)) = t[k].transpose();
  return m;
}

// A closed box, outward: a flat plate when one side is thin.
SurfaceMesh box_mesh(double sx, double sy, double sz) {
  SurfaceMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << sx * (i >> 2 & 1), sy * (i >> 1 & 1), sz * (i & 1);
  m.triangles.resize(12, 3);
  m.triangles << 0, 1, 3, 0, 3, 2, 4, 6, 7, 4, 7, 5, 0, 4, 5, 0, 5, 1, 2, 3, 7, 2, 7, 6, 0, 2, 6, 0, 6, 4, 1, 5, 7,
      1, 7, 3;
  return m;
}

// The straight tube with its wall pushed through the opposite wall over a short section: one
// component that intersects itself, which no repair can undo.
SurfaceMesh folded_tube() {
  SurfaceMesh m = datasets::straight_tube().surface;
  Eigen::Index axis = 0;
  const Eigen::RowVector3d extent = m.vertices.colwise().maxCoeff() - m.vertices.colwise().minCoeff();
  extent.maxCoeff(&axis);
  const Eigen::Index across = (axis + 1) % 3;
  const double mid = 0.5 * (m.vertices.col(axis).maxCoeff() + m.vertices.col(axis).minCoeff());
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v) {
    const double d = std::abs(m.vertices(v, axis) - mid);
    if (d < 3.0 && m.vertices(v, across) > 0) m.vertices(v, across) -= 10.0 * (1.0 - d / 3.0);
  }
  return m;
}

// Two tetrahedra on one face; the fifth node is above (degenerate: coplanar) or below (inverted).
std::string two_tet_msh(double fifth_z, double fifth_x) {
  std::ostringstream s;
  s << "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 " << fifth_x
    << " 1 " << fifth_z << "\n$EndNodes\n$Elements\n2\n1 4 0 1 2 3 4\n2 4 0 1 2 3 5\n$EndElements\n";
  return s.str();
}

struct BadInput {
  std::string file;                  // written into the test folder (or missing)
  std::string extra_flags;           // vessel-prep flags for this case
  std::vector<std::string> expected; // every one must be in the message
};

TEST(VesselPrepTool, RefusesEveryBadInputOfIssue3AndLeavesNoOutput) {
  const std::string tool = std::string(VESSEL_BINARY_DIR) + "/tools/vessel-prep";
  if (!fs::exists(tool)) GTEST_SKIP() << "vessel-prep not built";
  const fs::path dir = temp_dir("tool");

  std::ofstream(dir / "empty.stl").close();
  write_text(dir / "notes.obj", "these are my notes, not a mesh\n");
  write_text(dir / "points.xyz", "1 2 3\n4 5 6\n");
  write_mesh((dir / "sphere.obj").string(), sphere_mesh(10.0, 24));
  write_mesh((dir / "plate.obj").string(), box_mesh(40.0, 40.0, 1.0));
  write_mesh((dir / "folded.obj").string(), folded_tube());
  write_mesh((dir / "tube.obj").string(), datasets::straight_tube().surface);
  {  // A NaN coordinate: OBJ is text, so write it by hand.
    std::string obj = format_obj(datasets::straight_tube().surface);
    const size_t v = obj.find("\nv ", obj.find("\nv ") + 1);
    obj.replace(v + 1, obj.find('\n', v + 1) - v - 1, "v nan 0 0");
    write_text(dir / "nan.obj", obj);
  }
  {  // Non-manifold: a fourth triangle on one edge of a tetrahedron-shaped closed surface is a fin
     // that repair removes; two closed tetrahedra sharing one edge cannot be repaired.
    SurfaceMesh m;
    m.vertices.resize(6, 3);
    m.vertices << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10, 0, -10, 0, 0, 0, -10;
    m.triangles.resize(8, 3);
    m.triangles << 0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2,  // tet (0,1,2,3), outward
        0, 1, 4, 0, 5, 1, 1, 5, 4, 0, 4, 5;            // tet (0,1,4,5) on edge 0-1
    write_mesh((dir / "bowtie.obj").string(), m);
  }
  write_text(dir / "billion.ply",
             "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\n"
             "property float z\nelement face 1000000000\nproperty list uchar int vertex_indices\nend_header\n");
  write_text(dir / "degenerate.msh", two_tet_msh(0.0, 1.0));
  write_text(dir / "inverted.msh", two_tet_msh(-1.0, 0.0));

  const std::vector<BadInput> cases = {
      {"empty.stl", "", {"empty"}},
      {"notes.obj", "", {"no triangles"}},
      {"missing.stl", "", {"missing.stl"}},
      {"points.xyz", "", {"unsupported format '.xyz'"}},
      {"sphere.obj", "", {"no tube-like structure"}},
      {"plate.obj", "", {"no tube-like structure", "flat"}},
      {"folded.obj", "", {"intersects itself"}},
      {"nan.obj", "", {"non-finite"}},
      {"bowtie.obj", "", {"non-manifold"}},
      {"billion.ply", "", {"1000000000", "truncated"}},
      {"tube.obj", "--voxel-size 5", {"thinner than two voxels", "--voxel-size 0.6"}},
      {"tube.obj", "--voxel-size 0.002", {"memory guard", "--voxel-size"}},
      {"degenerate.msh", "", {"degenerate"}},
      {"inverted.msh", "", {"inverted"}},
  };
  const std::string previous = "a package from an earlier run\n";
  int index = 0;
  for (const BadInput& c : cases) {
    // The target already holds a package from an earlier run: it must survive byte-identical.
    const std::string label = c.file + " " + c.extra_flags;
    const fs::path target = dir / ("kept" + std::to_string(index++) + ".vpkg");
    write_text(target, previous);
    const std::string cmd = "timeout 120 " + tool + " " + (dir / c.file).string() + " -o " + target.string() + " " +
                            c.extra_flags + " -q 2> " + (dir / "err.txt").string();
    const int rc = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(rc)) << label << ": killed by a signal";
    EXPECT_NE(WEXITSTATUS(rc), 0) << label;
    EXPECT_NE(WEXITSTATUS(rc), 124) << label << ": ran past 120 s";
    const std::string text = read_all(dir / "err.txt");
    for (const std::string& e : c.expected) EXPECT_NE(text.find(e), std::string::npos) << label << ": " << text;
    EXPECT_NE(text.find(c.file), std::string::npos) << label << ": the message must name the file: " << text;
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << label << ": one line expected: " << text;
    EXPECT_EQ(read_all(target), previous) << label;
  }
  // Nothing else was left behind (no temporaries beside the targets).
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    EXPECT_TRUE(name.find(".tmp") == std::string::npos && name.find(".vpkg.") == std::string::npos) << name;
  }
  fs::remove_all(dir);
}

}  // namespace
