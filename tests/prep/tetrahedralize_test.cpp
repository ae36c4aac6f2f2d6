// Tests of prep/tetrahedralize (CGAL Mesh_3), prep/extract_boundary_surface and prep/tet_quality.
#include "prep/tetrahedralize.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>

#include "common/error.h"
#include "datasets/synthetic_vessels.h"
#include "prep/bind_visual_surface.h"
#include "prep/cap_holes.h"
#include "prep/extract_boundary_surface.h"
#include "prep/import_mesh.h"
#include "prep/repair_mesh.h"
#include "prep/tet_quality.h"
#include "tet_test_shapes.h"

namespace vessel::prep {
namespace {

using test::capped_tube;
using test::capped_tube_volume;
using test::icosphere;

constexpr double kTubeRadius = 3.0, kTubeLength = 20.0;
constexpr int kRingPoints = 48, kRings = 41;

// The invariants every simulation mesh must satisfy, whatever the input.
void expect_valid_simulation_mesh(const SimulationMesh& sim, const TetQuality& q) {
  EXPECT_EQ(q.inverted_tets, 0);
  EXPECT_EQ(q.degenerate_tets, 0);
  EXPECT_GT(q.min_dihedral_deg, 0.0);
  EXPECT_LT(q.max_dihedral_deg, 180.0);
  // Every node is used (Mesh_3's far points and outside vertices are gone).
  EXPECT_EQ(q.nodes, sim.tet_mesh.nodes.rows());
  // Every surface vertex maps to a tet node at the same position.
  ASSERT_EQ(sim.tet_mesh.surface_node.size(), sim.surface.vertices.rows());
  for (Eigen::Index v = 0; v < sim.surface.vertices.rows(); ++v) {
    const int32_t n = sim.tet_mesh.surface_node(v);
    ASSERT_GE(n, 0);
    ASSERT_LT(n, sim.tet_mesh.nodes.rows());
    EXPECT_EQ(sim.surface.vertices.row(v), sim.tet_mesh.nodes.row(n));
  }
  // Outward: the boundary encloses exactly the tets' volume (divergence theorem), positively.
  const double enclosed = enclosed_volume(SurfaceMesh{sim.surface.vertices, sim.surface.triangles});
  EXPECT_GT(enclosed, 0.0);
  EXPECT_NEAR(enclosed, q.tet_volume_mm3, 1e-9 * q.tet_volume_mm3);
  // Closed surface of genus 0: V - E + F = 2 with E = 3F/2.
  const Eigen::Index V = sim.surface.vertices.rows(), F = sim.surface.triangles.rows();
  EXPECT_EQ(V - 3 * F / 2 + F, 2);
}

TEST(Tetrahedralize, CappedTubeIsValidAndFillsTheVolume) {
  const SurfaceMesh tube = capped_tube(kTubeRadius, kTubeLength, kRingPoints, kRings);
  TetrahedralizeOptions options;
  options.tet_size_mm = 1.0;
  TetrahedralizeStats stats;
  const TetMesh mesh = tetrahedralize(tube, options, "tube", &stats);
  const SimulationMesh sim = make_simulation_mesh(mesh, "tube");
  const TetQuality q = tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &tube);
  expect_valid_simulation_mesh(sim, q);
  EXPECT_EQ(sim.dropped_nodes, 0);  // tetrahedralize already dropped them
  EXPECT_NEAR(q.surface_volume_mm3, capped_tube_volume(kTubeRadius, kTubeLength, kRingPoints),
              1e-9);
  EXPECT_NEAR(q.volume_ratio, 1.0, 0.02);
  // The two cap rims are sharp (90 degrees) and were protected: 2 * 48 rim edges.
  EXPECT_EQ(stats.sharp_input_edges, 2 * kRingPoints);
  EXPECT_GE(stats.feature_polylines, 2);
  // Mesh_3 puts boundary nodes on the input surface.
  for (Eigen::Index v = 0; v < sim.surface.vertices.rows(); ++v)
    ASSERT_LT(test::point_surface_distance(sim.surface.vertices.row(v), tube), 1e-6) << v;
}

// With the rims protected, the caps stay flat and the rims sharp: every input rim vertex lies
// on the tet boundary. Without protection Mesh_3 cuts the rims off.
TEST(Tetrahedralize, ProtectedRimsKeepTheCapsFlat) {
  const SurfaceMesh tube = capped_tube(kTubeRadius, kTubeLength, kRingPoints, kRings);
  auto rim_deviation = [&](bool protect) {
    TetrahedralizeOptions options;
    options.tet_size_mm = 1.0;
    options.protect_sharp_edges = protect;
    const SimulationMesh sim = make_simulation_mesh(tetrahedralize(tube, options, "tube"));
    const SurfaceMesh boundary{sim.surface.vertices, sim.surface.triangles};
    double worst = 0.0;
    for (int ring : {0, kRings - 1})
      for (int j = 0; j < kRingPoints; ++j)
        worst = std::max(worst, test::point_surface_distance(
                                    tube.vertices.row(ring * kRingPoints + j), boundary));
    return worst;
  };
  const double protected_rim = rim_deviation(true);
  const double unprotected_rim = rim_deviation(false);
  std::printf("rim deviation: protected %.4f mm, unprotected %.4f mm\n", protected_rim,
              unprotected_rim);
  // Protected rim nodes are at most edge_size = 1 mm apart along the 3 mm circle, so an input
  // rim vertex can be off the chord by the sagitta 1^2 / (8 * 3) = 0.042 mm, and no more.
  EXPECT_LT(protected_rim, 1.0 * 1.0 / (8.0 * kTubeRadius) + 1e-3);
  EXPECT_GT(unprotected_rim, 2.0 * protected_rim);
}

TEST(Tetrahedralize, SphereIsValid) {
  // Boundary facets are inscribed, so the volume falls short by about 3 d / R, d the mean
  // facet-to-surface distance (bounded by facet_distance = 0.1 x size): at size 1 mm that is
  // ~3% on R = 5 mm and ~1.5% on R = 8 mm.
  const SurfaceMesh sphere = icosphere(8.0, 4, Vector3d(10, -20, 30));
  TetrahedralizeOptions options;
  options.tet_size_mm = 1.0;
  TetrahedralizeStats stats;
  const SimulationMesh sim = make_simulation_mesh(tetrahedralize(sphere, options, "", &stats));
  const TetQuality q = tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &sphere);
  expect_valid_simulation_mesh(sim, q);
  EXPECT_EQ(stats.sharp_input_edges, 0);  // a smooth sphere has nothing to protect
  EXPECT_EQ(stats.feature_polylines, 0);
  EXPECT_NEAR(q.volume_ratio, 1.0, 0.02);
}

TEST(Tetrahedralize, IsDeterministic) {
  const SurfaceMesh tube = capped_tube(kTubeRadius, kTubeLength, kRingPoints, kRings);
  TetrahedralizeOptions options;
  options.tet_size_mm = 1.5;
  const TetMesh a = tetrahedralize(tube, options);
  const TetMesh b = tetrahedralize(tube, options);
  ASSERT_EQ(a.nodes.rows(), b.nodes.rows());
  ASSERT_EQ(a.tets.rows(), b.tets.rows());
  EXPECT_TRUE(a.nodes == b.nodes);  // bit for bit
  EXPECT_TRUE(a.tets == b.tets);
}

TEST(Tetrahedralize, SmallerSizeGivesMoreTets) {
  const SurfaceMesh tube = capped_tube(kTubeRadius, kTubeLength, kRingPoints, kRings);
  TetrahedralizeOptions coarse, fine;
  coarse.tet_size_mm = 2.0;
  fine.tet_size_mm = 1.0;
  const Eigen::Index n_coarse = tetrahedralize(tube, coarse).tets.rows();
  const Eigen::Index n_fine = tetrahedralize(tube, fine).tets.rows();
  // Tet count scales like size^-3 for a volume-dominated mesh; at these sizes the boundary
  // dominates, so ask only for a clear increase.
  EXPECT_GT(n_fine, 3 * n_coarse);
}

TEST(Tetrahedralize, RefusesBadInput) {
  const SurfaceMesh tube = capped_tube(kTubeRadius, kTubeLength, kRingPoints, kRings);
  TetrahedralizeOptions options;
  options.tet_size_mm = 0.0;
  try {
    tetrahedralize(tube, options, "tube.stl");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "tube.stl: tetrahedralize: tet size must be a positive number of mm (--tet-size), "
              "got 0.000000");
  }

  // An open tube: drop the cap triangles (the last 2 * ring_points).
  SurfaceMesh open = tube;
  open.triangles.conservativeResize(tube.triangles.rows() - 2 * kRingPoints, 3);
  try {
    tetrahedralize(open, TetrahedralizeOptions{}, "open.stl");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "open.stl: tetrahedralize: the surface has open ends; cap it before tetrahedralizing");
  }

  SurfaceMesh nan_surface = tube;
  nan_surface.vertices(7, 1) = std::nan("");
  try {
    tetrahedralize(nan_surface, TetrahedralizeOptions{}, "nan.stl");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), "nan.stl: vertex 7: coordinate is NaN or infinite");
  }

  try {
    tetrahedralize(SurfaceMesh{}, TetrahedralizeOptions{}, "empty.stl");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("empty.stl: tetrahedralize: the surface is empty"),
              std::string::npos);
  }
}

// The real aorta (closed, 12,932 triangles) at the default size.
TEST(Tetrahedralize, RealAortaAtDefaultSize) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no shared data at " << path;
  SurfaceMesh aorta = test::read_binary_stl_welded(path);
  ASSERT_EQ(aorta.vertices.rows(), 6468);
  ASSERT_EQ(aorta.triangles.rows(), 12932);
  if (enclosed_volume(aorta) < 0.0) aorta.triangles.col(1).swap(aorta.triangles.col(2));

  TetrahedralizeStats stats;
  const SimulationMesh sim =
      make_simulation_mesh(tetrahedralize(aorta, TetrahedralizeOptions{}, path, &stats));
  const TetQuality q = tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &aorta);
  expect_valid_simulation_mesh(sim, q);
  // REFERENCES.md measured 18,384 tets / 3,916 nodes at 1.5 mm without feature protection;
  // the paper's artificial vessel had 17,887 tets / 3,564 nodes.
  EXPECT_GT(q.tets, 14000);
  EXPECT_LT(q.tets, 24000);
  EXPECT_GT(q.nodes, 3000);
  EXPECT_LT(q.nodes, 5000);
  EXPECT_NEAR(q.volume_ratio, 1.0, 0.02);
  EXPECT_GT(q.min_dihedral_deg, 5.0);  // perturbation is on by default (0.7 degrees without)
  std::printf("aorta at 1.5 mm: %lld tets, %lld nodes, %lld surface nodes, dihedral %.2f..%.2f "
              "deg, volume ratio %.4f, %lld sharp edges, %lld polylines, %lld of %lld "
              "triangulation vertices dropped, %.2f s\n",
              (long long)q.tets, (long long)q.nodes, (long long)sim.surface.vertices.rows(),
              q.min_dihedral_deg, q.max_dihedral_deg, q.volume_ratio,
              (long long)stats.sharp_input_edges, (long long)stats.feature_polylines,
              (long long)stats.dropped_nodes, (long long)stats.triangulation_vertices,
              stats.seconds);
}

// The open aorta capped flat by cap_holes: its three rims are sharp. Protecting them (detected,
// or given as the cap loops) keeps every rim vertex on the tet boundary.
struct CappedOpenAorta {
  SurfaceMesh closed;
  std::vector<Cap> caps;
};

const CappedOpenAorta* capped_open_aorta() {
  static const CappedOpenAorta* result = []() -> const CappedOpenAorta* {
    const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface-open-ends.stl";
    if (!std::filesystem::exists(path)) return nullptr;
    const RepairResult repaired = repair_mesh(import_mesh(path), RepairPolicy{}, path);
    CapResult capped = cap_holes(repaired.mesh, path);
    return new CappedOpenAorta{capped.mesh, capped.caps};
  }();
  return result;
}

std::vector<MatrixX3d> cap_rims(const CappedOpenAorta& a) {
  std::vector<MatrixX3d> rims;
  for (const Cap& cap : a.caps) {
    MatrixX3d rim(Eigen::Index(cap.loop.size() + 1), 3);
    for (size_t i = 0; i <= cap.loop.size(); ++i)
      rim.row(Eigen::Index(i)) = a.closed.vertices.row(cap.loop[i % cap.loop.size()]);
    rims.push_back(rim);
  }
  return rims;
}

// Largest distance of a cap-rim vertex of the input from the tet boundary, mm.
double rim_deviation(const CappedOpenAorta& a, const SimulationMesh& sim) {
  const VisualSurfaceSection bound = bind_visual_surface(a.closed, sim.surface);
  double worst = 0.0;
  for (const Cap& cap : a.caps)
    for (int32_t v : cap.loop) worst = std::max(worst, std::abs(bound.normal_offset(v)));
  return worst;
}

TEST(Tetrahedralize, OpenAortaCapRimsAreProtected) {
  const CappedOpenAorta* aorta = capped_open_aorta();
  if (!aorta) GTEST_SKIP() << "no shared data";
  ASSERT_EQ(aorta->caps.size(), 3u);
  TetrahedralizeOptions given;
  given.protected_polylines = cap_rims(*aorta);
  TetrahedralizeStats stats;
  const SimulationMesh sim = make_simulation_mesh(tetrahedralize(aorta->closed, given, "", &stats));
  EXPECT_EQ(stats.feature_polylines, 3);
  const double protected_rim = rim_deviation(*aorta, sim);
  TetrahedralizeOptions none;
  none.protect_sharp_edges = false;
  const double unprotected_rim =
      rim_deviation(*aorta, make_simulation_mesh(tetrahedralize(aorta->closed, none)));
  std::printf("open aorta rim deviation: protected %.4f mm, unprotected %.4f mm\n", protected_rim,
              unprotected_rim);
  // Protected rim nodes are at most edge_size = 1.5 mm apart, so a rim vertex between two of
  // them is off the chord by the sagitta 1.5^2 / (8 r) of the rim (0.06 mm for the smallest
  // cap's r = 4.4 mm) plus the scanned rim's own wiggle: 0.109 mm measured. Unprotected,
  // Mesh_3 cuts the rim corner off: 0.318 mm.
  EXPECT_LT(protected_rim, 0.15);
  EXPECT_GT(unprotected_rim, 2.0 * protected_rim);
  const TetQuality q = tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &aorta->closed);
  expect_valid_simulation_mesh(sim, q);
}

// Not a test: the measurements in /work/notes/tets.md. Run with
//   tetrahedralize_test --gtest_also_run_disabled_tests --gtest_filter='*DISABLED_Measure*'
TEST(Tetrahedralize, DISABLED_MeasureAortaSizes) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  if (!std::filesystem::exists(path)) GTEST_SKIP();
  SurfaceMesh aorta = test::read_binary_stl_welded(path);
  if (enclosed_volume(aorta) < 0.0) aorta.triangles.col(1).swap(aorta.triangles.col(2));
  std::printf("size protect perturb exude | tets nodes surf | min_dih max_dih min_shape | "
              "vol_ratio | seconds\n");
  for (double size : {2.0, 1.5, 1.05, 1.0})
    for (int protect = 1; protect >= 0; --protect)
      for (int opt = 0; opt < 3; ++opt) {
        TetrahedralizeOptions o;
        o.tet_size_mm = size;
        o.protect_sharp_edges = protect;
        o.perturb = opt >= 1;
        o.exude = opt >= 2;
        TetrahedralizeStats stats;
        const SimulationMesh sim = make_simulation_mesh(tetrahedralize(aorta, o, path, &stats));
        const TetQuality q = tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &aorta);
        std::printf("%.2f %d %d %d | %lld %lld %lld | %.2f %.2f %.5f | %.4f | %.2f\n", size,
                    protect, int(o.perturb), int(o.exude), (long long)q.tets, (long long)q.nodes,
                    (long long)sim.surface.vertices.rows(), q.min_dihedral_deg,
                    q.max_dihedral_deg, q.min_shape_ratio, q.volume_ratio, stats.seconds);
        std::fflush(stdout);
      }

  const CappedOpenAorta* open = capped_open_aorta();
  if (!open) return;
  std::printf("open aorta capped: protection | sharp polylines | tets nodes surf | min_dih | "
              "vol_ratio | rim_dev_mm | seconds\n");
  for (int mode = 0; mode < 3; ++mode) {
    TetrahedralizeOptions o;
    o.protect_sharp_edges = mode > 0;
    if (mode == 2) o.protected_polylines = cap_rims(*open);
    TetrahedralizeStats stats;
    const SimulationMesh sim = make_simulation_mesh(tetrahedralize(open->closed, o, "", &stats));
    const TetQuality q = tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &open->closed);
    std::printf("%s | %lld %lld | %lld %lld %lld | %.2f | %.4f | %.4f | %.2f\n",
                mode == 0 ? "none" : mode == 1 ? "detect 60" : "cap loops",
                (long long)stats.sharp_input_edges, (long long)stats.feature_polylines,
                (long long)q.tets, (long long)q.nodes, (long long)sim.surface.vertices.rows(),
                q.min_dihedral_deg, q.volume_ratio, rim_deviation(*open, sim), stats.seconds);
  }
}

// Not a test: which tet size gives the paper's volume mesh of its artificial vessel (section 4:
// 3,564 points, 1,142 on the surface, 17,887 tets). Run as DISABLED_MeasureAortaSizes.
TEST(Tetrahedralize, DISABLED_MeasurePaperVesselSizes) {
  const datasets::SyntheticVessel vessel = datasets::paper_artificial_vessel();
  std::printf("paper vessel: %lld vertices, %lld triangles\n", (long long)vessel.surface.vertices.rows(),
              (long long)vessel.surface.triangles.rows());
  std::printf("size perturb exude | tets nodes surf | min_dih max_dih | vol_ratio | seconds\n");
  for (double size : {1.5, 1.2, 1.0, 0.95, 0.9, 0.88, 0.85})
    for (int opt = 0; opt < 2; ++opt) {
      TetrahedralizeOptions o;
      o.tet_size_mm = size;
      o.perturb = opt >= 1;
      o.exude = opt >= 2;
      TetrahedralizeStats stats;
      const SimulationMesh sim =
          make_simulation_mesh(tetrahedralize(vessel.surface, o, vessel.name, &stats));
      const TetQuality q =
          tet_quality(TetMesh{sim.tet_mesh.nodes, sim.tet_mesh.tets}, &vessel.surface);
      std::printf("%.2f %d %d | %lld %lld %lld | %.2f %.2f | %.4f | %.2f\n", size, int(o.perturb),
                  int(o.exude), (long long)q.tets, (long long)q.nodes,
                  (long long)sim.surface.vertices.rows(), q.min_dihedral_deg, q.max_dihedral_deg,
                  q.volume_ratio, stats.seconds);
      std::fflush(stdout);
    }
}

// Not a test: the aorta sizes around the paper's collision case (49,848 tets), with the
// defaults (perturb on, exude off). Run as DISABLED_MeasureAortaSizes.
TEST(Tetrahedralize, DISABLED_MeasureAortaPaperCount) {
  const std::string path = std::string(VESSEL_SHARED_DATA_DIR) + "/vmtk/aorta-surface.stl";
  if (!std::filesystem::exists(path)) GTEST_SKIP();
  SurfaceMesh aorta = test::read_binary_stl_welded(path);
  for (double size : {1.08, 1.07, 1.06}) {
    TetrahedralizeOptions o;
    o.tet_size_mm = size;
    TetrahedralizeStats stats;
    const SimulationMesh sim = make_simulation_mesh(tetrahedralize(aorta, o, path, &stats));
    std::printf("aorta %.2f mm: %lld tets, %lld nodes, %lld surface nodes, %.2f s\n", size,
                (long long)sim.tet_mesh.tets.rows(), (long long)sim.tet_mesh.nodes.rows(),
                (long long)sim.surface.vertices.rows(), stats.seconds);
  }
}

}  // namespace
}  // namespace vessel::prep
