#include "common/package.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <csignal>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "common/error.h"

#include <zlib.h>

static uint32_t test_crc32(const char* data, size_t n) {
  return uint32_t(crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(data), uInt(n)));
}

namespace fs = std::filesystem;
using namespace vessel;

namespace {

// A small but complete package: a triangular prism surface, a two-branch centerline, atoms,
// spokes, one tet, material and a visual surface.
Package make_package() {
  Package p;
  p.metadata = default_metadata();
  p.metadata["source"] = {{"file", "prism.stl"}, {"sha256", "00"}};
  SurfaceSection s;
  s.vertices.resize(6, 3);
  s.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 2, 1, 0, 2, 0, 1, 2;
  s.triangles.resize(8, 3);
  s.triangles << 0, 2, 1, 3, 4, 5, 0, 1, 4, 0, 4, 3, 1, 2, 5, 1, 5, 4, 2, 0, 3, 2, 3, 5;
  p.surface = s;

  CenterlineSection c;
  c.points.resize(4, 3);
  c.points << 0.3, 0.3, 0, 0.3, 0.3, 1, 0.3, 0.3, 2, 0.5, 0.3, 1.5;
  c.radius = Eigen::Vector4d(0.2, 0.25, 0.2, 0.1);
  c.edges.resize(3, 2);
  c.edges << 0, 1, 1, 2, 1, 3;
  c.branch_offsets.resize(3);
  c.branch_offsets << 0, 3, 5;
  c.branch_points.resize(5);
  c.branch_points << 0, 1, 2, 1, 3;
  c.junctions.resize(1);
  c.junctions << 1;
  c.end_points.resize(3);
  c.end_points << 0, 2, 3;
  c.end_kind.resize(3);
  c.end_kind << 0, 1, 2;
  c.end_normals.resize(3, 3);
  c.end_normals << 0, 0, -1, 0, 0, 1, 0, 0, 0;
  p.centerline = c;

  MedialAtomsSection a;
  a.position = c.points.topRows(3);
  a.radius = c.radius.head(3);
  a.frame.resize(3, 9);
  for (int i = 0; i < 3; ++i) a.frame.row(i) << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  a.branch = VectorXi::Zero(3);
  a.springs.resize(2, 2);
  a.springs << 0, 1, 1, 2;
  a.junction.resize(3);
  a.junction << 0, 1, 0;
  p.medial_atoms = a;

  SpokesSection sp;
  const int n = 6;
  sp.atom.resize(n);
  sp.atom_prev.resize(n);
  sp.atom_next.resize(n);
  sp.vertex.resize(n);
  for (int i = 0; i < n; ++i) {
    sp.atom(i) = i < 3 ? 0 : 2;
    sp.atom_prev(i) = i < 3 ? -1 : 1;
    sp.atom_next(i) = i < 3 ? 1 : -1;
    sp.vertex(i) = i;
  }
  sp.rest_length = VectorXd::Constant(n, 0.5);
  sp.theta = VectorXd::Constant(n, M_PI / 2);
  sp.azimuth = VectorXd::LinSpaced(n, 0, 2);
  sp.lambda = VectorXd::Constant(n, 0.5);
  sp.plane_normal = MatrixX3d::Zero(n, 3);
  sp.plane_normal.col(0).setOnes();
  p.spokes = sp;

  TetMeshSection t;
  t.nodes = s.vertices;
  t.tets.resize(1, 4);
  t.tets << 0, 1, 2, 3;
  t.surface_node.resize(6);
  t.surface_node << 0, 1, 2, 3, 4, 5;
  p.tet_mesh = t;

  MaterialSection m;
  m.switch_force_mN = 77.5;
  p.material = m;

  VisualSurfaceSection v;
  v.vertices = s.vertices;
  v.triangles = s.triangles;
  v.bound_triangle = VectorXi::Zero(6);
  v.barycentric = MatrixX3d::Constant(6, 3, 1.0 / 3);
  v.normal_offset = VectorXd::Zero(6);
  p.visual_surface = v;
  return p;
}

class PackageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vessel_pkg_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  static std::string slurp(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  static void dump(const std::string& p, const std::string& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), std::streamsize(bytes.size()));
  }
  // The error message of reading `p`, or "" if it reads.
  static std::string read_error(const std::string& p, SectionMask mask = kAllSections) {
    try {
      read_package(p, mask);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(PackageTest, RoundTripsEverySection) {
  const Package in = make_package();
  write_package(path("a.vpkg"), in);
  const Package out = read_package(path("a.vpkg"));
  ASSERT_TRUE(out.surface && out.centerline && out.medial_atoms && out.spokes && out.tet_mesh &&
              out.material && out.visual_surface);
  EXPECT_EQ(out.surface->vertices, in.surface->vertices);
  EXPECT_EQ(out.surface->triangles, in.surface->triangles);
  EXPECT_EQ(out.centerline->points, in.centerline->points);
  EXPECT_EQ(out.centerline->radius, in.centerline->radius);
  EXPECT_EQ(out.centerline->edges, in.centerline->edges);
  EXPECT_EQ(out.centerline->branch_offsets, in.centerline->branch_offsets);
  EXPECT_EQ(out.centerline->branch_points, in.centerline->branch_points);
  EXPECT_EQ(out.centerline->junctions, in.centerline->junctions);
  EXPECT_EQ(out.centerline->end_points, in.centerline->end_points);
  EXPECT_EQ(out.centerline->end_kind, in.centerline->end_kind);
  EXPECT_EQ(out.centerline->end_normals, in.centerline->end_normals);
  EXPECT_EQ(out.medial_atoms->position, in.medial_atoms->position);
  EXPECT_EQ(out.medial_atoms->frame, in.medial_atoms->frame);
  EXPECT_EQ(out.medial_atoms->springs, in.medial_atoms->springs);
  EXPECT_EQ(out.medial_atoms->junction, in.medial_atoms->junction);
  EXPECT_EQ(out.spokes->atom_prev, in.spokes->atom_prev);
  EXPECT_EQ(out.spokes->azimuth, in.spokes->azimuth);
  EXPECT_EQ(out.spokes->plane_normal, in.spokes->plane_normal);
  EXPECT_EQ(out.tet_mesh->tets, in.tet_mesh->tets);
  EXPECT_EQ(out.tet_mesh->surface_node, in.tet_mesh->surface_node);
  EXPECT_EQ(out.material->switch_force_mN, 77.5);
  EXPECT_EQ(out.visual_surface->barycentric, in.visual_surface->barycentric);
  EXPECT_EQ(out.metadata["units"]["length"], "mm");
  EXPECT_EQ(out.metadata["units"]["force"], "mN");
  EXPECT_EQ(out.metadata["source"]["file"], "prism.stl");
  EXPECT_EQ(out.metadata["format_version"], kPackageFormatVersion);
}

TEST_F(PackageTest, ReadsOnlyTheSectionsAsked) {
  write_package(path("a.vpkg"), make_package());
  const Package out = read_package(path("a.vpkg"), section_bit(SectionKind::surface));
  EXPECT_TRUE(out.surface.has_value());
  EXPECT_FALSE(out.spokes.has_value());
  EXPECT_FALSE(out.tet_mesh.has_value());

  // A corrupted section that is not asked for is never read, so the read succeeds.
  std::string bytes = slurp(path("a.vpkg"));
  const PackageTable table = read_package_table(path("a.vpkg"));
  for (const auto& s : table.sections)
    if (s.kind == uint32_t(SectionKind::tet_mesh)) bytes[s.offset + s.size / 2] ^= 0x5a;
  dump(path("b.vpkg"), bytes);
  EXPECT_EQ(read_error(path("b.vpkg"), section_bit(SectionKind::surface)), "");
  EXPECT_NE(read_error(path("b.vpkg")).find("section 'tet_mesh': CRC mismatch"), std::string::npos);
}

TEST_F(PackageTest, TruncationAtEverySectionBoundaryIsReported) {
  write_package(path("a.vpkg"), make_package());
  const std::string bytes = slurp(path("a.vpkg"));
  const PackageTable table = read_package_table(path("a.vpkg"));
  std::vector<uint64_t> cuts = {0, 1, 39, 40, 41, bytes.size() - 1};
  for (const auto& s : table.sections) {
    cuts.push_back(s.offset);
    cuts.push_back(s.offset + s.size / 2);
    cuts.push_back(s.offset + s.size);
  }
  for (uint64_t cut : cuts) {
    if (cut >= bytes.size()) continue;
    dump(path("t.vpkg"), bytes.substr(0, cut));
    const std::string err = read_error(path("t.vpkg"));
    EXPECT_NE(err, "") << "cut at " << cut;
    EXPECT_NE(err.find(path("t.vpkg")), std::string::npos) << err;
    if (cut == 0) {
      EXPECT_NE(err.find("empty"), std::string::npos) << err;
    }
    if (cut >= 40) {
      EXPECT_NE(err.find("truncated"), std::string::npos) << err;
    }
  }
}

TEST_F(PackageTest, AFlippedByteInEachSectionFailsItsCrc) {
  write_package(path("a.vpkg"), make_package());
  const std::string bytes = slurp(path("a.vpkg"));
  const PackageTable table = read_package_table(path("a.vpkg"));
  ASSERT_EQ(table.sections.size(), 8u);
  for (const auto& s : table.sections) {
    std::string bad = bytes;
    bad[s.offset + s.size / 3] ^= 0x01;
    dump(path("f.vpkg"), bad);
    const std::string err = read_error(path("f.vpkg"));
    const std::string expected = std::string("section '") + section_name(SectionKind(s.kind)) + "': CRC mismatch";
    EXPECT_NE(err.find(expected), std::string::npos) << err;
  }
  // The header and the table are covered too.
  for (size_t at : {size_t(13), size_t(45)}) {
    std::string bad = bytes;
    bad[at] ^= 0x10;
    dump(path("f.vpkg"), bad);
    EXPECT_NE(read_error(path("f.vpkg")).find("CRC mismatch"), std::string::npos);
  }
}

TEST_F(PackageTest, WrongMagicAndNewerVersion) {
  write_package(path("a.vpkg"), make_package());
  std::string bytes = slurp(path("a.vpkg"));
  std::string bad = bytes;
  bad[0] = 'X';
  dump(path("m.vpkg"), bad);
  EXPECT_NE(read_error(path("m.vpkg")).find("wrong magic number"), std::string::npos);

  // A newer version with a valid header CRC, so that the version check is what fires.
  bad = bytes;
  const uint32_t newer = kPackageFormatVersion + 1;
  std::memcpy(bad.data() + 8, &newer, 4);
  // Recompute the header CRC over the first 36 bytes.
  const uint32_t crc = test_crc32(bad.data(), 36);
  std::memcpy(bad.data() + 36, &crc, 4);
  dump(path("v.vpkg"), bad);
  const std::string err = read_error(path("v.vpkg"));
  EXPECT_NE(err.find("format version 2 is newer than this reader supports (1)"), std::string::npos) << err;

  dump(path("text.vpkg"), std::string("solid not a package at all, just some text\n"));
  EXPECT_NE(read_error(path("text.vpkg")).find("wrong magic number"), std::string::npos);
  EXPECT_NE(read_error(path("missing.vpkg")).find("cannot open package"), std::string::npos);
}

TEST_F(PackageTest, IndexOutOfRangeAndNanAreRefusedOnWriteAndRead) {
  Package p = make_package();
  p.surface->triangles(3, 1) = 6;
  try {
    write_package(path("i.vpkg"), p);
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("section 'surface': array 'triangles': row 3 names vertex 6 but there are 6"),
              std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(path("i.vpkg")));

  p = make_package();
  p.spokes->vertex(2) = 100;
  EXPECT_THROW(write_package(path("i.vpkg"), p), InputError);

  p = make_package();
  p.medial_atoms->position(1, 2) = std::numeric_limits<double>::quiet_NaN();
  try {
    write_package(path("n.vpkg"), p);
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("section 'medial_atoms': array 'position': row 1 holds a non-finite value"),
              std::string::npos) << e.what();
  }
  p = make_package();
  p.material->surface_stiffness_mN_per_mm = -1;
  EXPECT_THROW(write_package(path("n.vpkg"), p), InputError);
}

// Corrupt a value inside a section on disk and fix up its CRC, so the reader's own range and
// finiteness checks (not the CRC) must catch it.
TEST_F(PackageTest, ReaderChecksValuesEvenWithValidCrc) {
  write_package(path("a.vpkg"), make_package());
  std::string bytes = slurp(path("a.vpkg"));
  const PackageTable table = read_package_table(path("a.vpkg"));
  auto patch_section = [&](SectionKind kind, const std::string& array, size_t element, const void* value,
                           size_t value_size) {
    std::string bad = bytes;
    for (size_t i = 0; i < table.sections.size(); ++i) {
      const auto& s = table.sections[i];
      if (s.kind != uint32_t(kind)) continue;
      const size_t pos = bad.find(array, s.offset);
      EXPECT_NE(pos, std::string::npos);
      std::memcpy(bad.data() + pos + 48 + element * value_size, value, value_size);
      const uint32_t crc = test_crc32(bad.data() + s.offset, s.size);
      std::memcpy(bad.data() + 40 + i * 32 + 24, &crc, 4);
    }
    // The table CRC changed: recompute it and the header CRC.
    const uint32_t table_crc = test_crc32(bad.data() + 40, table.sections.size() * 32);
    std::memcpy(bad.data() + 32, &table_crc, 4);
    const uint32_t header_crc = test_crc32(bad.data(), 36);
    std::memcpy(bad.data() + 36, &header_crc, 4);
    return bad;
  };
  const int32_t big = 1000;
  dump(path("r.vpkg"), patch_section(SectionKind::tet_mesh, "tets", 2, &big, 4));
  EXPECT_NE(read_error(path("r.vpkg")).find("section 'tet_mesh': array 'tets': row 0 names node 1000 but there are 6"),
            std::string::npos) << read_error(path("r.vpkg"));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  dump(path("n.vpkg"), patch_section(SectionKind::surface, "vertices", 4, &nan, 8));
  EXPECT_NE(read_error(path("n.vpkg")).find("section 'surface': array 'vertices': value 1 is not finite"),
            std::string::npos) << read_error(path("n.vpkg"));
  // A row count that would overflow: 2^62 rows.
  const uint64_t huge = uint64_t(1) << 62;
  std::string bad = bytes;
  for (size_t i = 0; i < table.sections.size(); ++i) {
    const auto& s = table.sections[i];
    if (s.kind != uint32_t(SectionKind::surface)) continue;
    const size_t pos = bad.find("vertices", s.offset);
    std::memcpy(bad.data() + pos + 40, &huge, 8);
    const uint32_t crc = test_crc32(bad.data() + s.offset, s.size);
    std::memcpy(bad.data() + 40 + i * 32 + 24, &crc, 4);
  }
  const uint32_t table_crc = test_crc32(bad.data() + 40, table.sections.size() * 32);
  std::memcpy(bad.data() + 32, &table_crc, 4);
  const uint32_t header_crc = test_crc32(bad.data(), 36);
  std::memcpy(bad.data() + 36, &header_crc, 4);
  dump(path("o.vpkg"), bad);
  EXPECT_NE(read_error(path("o.vpkg")).find("array 'vertices': claims 4611686018427387904 x 3 values"),
            std::string::npos) << read_error(path("o.vpkg"));
}

TEST_F(PackageTest, UnknownOptionalKindIsSkippedUnknownRequiredIsRefused) {
  write_package(path("a.vpkg"), make_package());
  std::string bytes = slurp(path("a.vpkg"));
  const PackageTable table = read_package_table(path("a.vpkg"));
  // Turn the visual_surface entry (the last, optional) into an unknown kind 99.
  for (uint32_t flags : {0u, 1u}) {
    std::string bad = bytes;
    const size_t entry = 40 + (table.sections.size() - 1) * 32;
    const uint32_t kind = 99;
    std::memcpy(bad.data() + entry, &kind, 4);
    std::memcpy(bad.data() + entry + 4, &flags, 4);
    const uint32_t table_crc = test_crc32(bad.data() + 40, table.sections.size() * 32);
    std::memcpy(bad.data() + 32, &table_crc, 4);
    const uint32_t header_crc = test_crc32(bad.data(), 36);
    std::memcpy(bad.data() + 36, &header_crc, 4);
    dump(path("u.vpkg"), bad);
    const std::string err = read_error(path("u.vpkg"));
    if (flags == 0) {
      EXPECT_EQ(err, "");
    } else {
      EXPECT_NE(err.find("section kind 99: is required but unknown"), std::string::npos) << err;
    }
  }
}

TEST_F(PackageTest, FailedWriteLeavesThePreviousFileIntact) {
  write_package(path("a.vpkg"), make_package());
  const std::string before = slurp(path("a.vpkg"));

  // A write that fails part-way: the file-size limit stops it after 4 KiB.
  Package big = make_package();
  big.visual_surface->vertices = MatrixX3d::Random(20000, 3);
  big.visual_surface->bound_triangle = VectorXi::Zero(20000);
  big.visual_surface->barycentric = MatrixX3d::Constant(20000, 3, 1.0 / 3);
  big.visual_surface->normal_offset = VectorXd::Zero(20000);
  struct rlimit old {};
  getrlimit(RLIMIT_FSIZE, &old);
  std::signal(SIGXFSZ, SIG_IGN);
  struct rlimit small = old;
  small.rlim_cur = 4096;
  ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &small), 0);
  bool threw = false;
  try {
    write_package(path("a.vpkg"), big);
  } catch (const InputError& e) {
    threw = true;
    EXPECT_NE(std::string(e.what()).find("cannot write"), std::string::npos) << e.what();
  }
  setrlimit(RLIMIT_FSIZE, &old);
  EXPECT_TRUE(threw);
  EXPECT_EQ(slurp(path("a.vpkg")), before);
  // No temporary file is left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir_)) files += e.is_regular_file();
  EXPECT_EQ(files, 1);

  // A write into a folder that does not exist names the path.
  EXPECT_THROW(write_package(path("no/such/dir/x.vpkg"), make_package()), InputError);
}

}  // namespace
