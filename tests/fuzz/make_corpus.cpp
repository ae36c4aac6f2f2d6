// vessel-make-fuzz-corpus ROOT: writes the fuzz seed corpora (ROOT/fuzz/corpus/<target>/) and
// the generated part of the bad-input corpus (ROOT/bad_inputs/) from the datasets/ shapes and
// the project's own writers (write_package, write_tet_mesh_msh, write_vtu, common/mesh_write.h).
// ROOT is the tests/ folder of the source tree. Rerun it after a format change; the outputs are
// committed. Deterministic: the same build writes the same bytes (except the package metadata's
// creation time).
//
// Seed layout per fuzz target (see tests/fuzz/*_fuzz.cpp):
//   package  : a .vpkg file as is.
//   mesh     : first byte selects the format (byte % 5: stl, obj, ply, off, gltf), the rest is the file.
//   tet_mesh : first byte selects the format (byte % 2: vtu, msh), the rest is the file.
#include <algorithm>
#include <cstdio>
#include <limits>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include <zlib.h>

#include "common/error.h"
#include "common/mesh_write.h"
#include "common/package.h"
#include "common/vtk_export.h"
#include "datasets/synthetic_vessels.h"
#include "prep/read_tet_mesh.h"

namespace fs = std::filesystem;
using namespace vessel;
using vessel::datasets::TubeOptions;
using vessel::datasets::make_synthetic_vessel;

namespace {

std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void spit(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path.string());
}

// Unit cube [0,10]^3 mm, 8 corners (index = x + 2y + 4z), 12 outward triangles.
SurfaceMesh cube_surface() {
  SurfaceMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << 10.0 * (i & 1), 10.0 * ((i >> 1) & 1), 10.0 * ((i >> 2) & 1);
  m.triangles.resize(12, 3);
  m.triangles << 0, 2, 1, 1, 2, 3,   // z = 0, normal -z
      4, 5, 6, 5, 7, 6,              // z = 10, +z
      0, 1, 4, 1, 5, 4,              // y = 0, -y
      2, 6, 3, 3, 6, 7,              // y = 10, +y
      0, 4, 2, 2, 4, 6,              // x = 0, -x
      1, 3, 5, 3, 7, 5;              // x = 10, +x
  return m;
}

// The same cube split into 6 positive tets around the diagonal 0-7 (Kuhn subdivision).
TetMesh cube_tets() {
  TetMesh t;
  t.nodes = cube_surface().vertices;
  t.tets.resize(6, 4);
  t.tets << 0, 1, 3, 7, 0, 1, 5, 7, 0, 2, 3, 7, 0, 2, 6, 7, 0, 4, 5, 7, 0, 4, 6, 7;
  for (int i = 0; i < 6; ++i) {
    const Vector3d a = t.nodes.row(t.tets(i, 0)), b = t.nodes.row(t.tets(i, 1)),
                   c = t.nodes.row(t.tets(i, 2)), d = t.nodes.row(t.tets(i, 3));
    if ((b - a).dot((c - a).cross(d - a)) < 0) std::swap(t.tets(i, 2), t.tets(i, 3));
  }
  return t;
}

SurfaceMesh without_rows(const SurfaceMesh& m, std::vector<int> drop) {
  SurfaceMesh r;
  r.vertices = m.vertices;
  r.triangles.resize(m.triangles.rows() - static_cast<Eigen::Index>(drop.size()), 3);
  Eigen::Index k = 0;
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    if (std::find(drop.begin(), drop.end(), int(f)) == drop.end()) r.triangles.row(k++) = m.triangles.row(f);
  return r;
}

SurfaceMesh with_extra_triangle(const SurfaceMesh& m, const Vector3d* new_vertex, int a, int b, int c) {
  SurfaceMesh r = m;
  if (new_vertex) {
    r.vertices.conservativeResize(m.vertices.rows() + 1, 3);
    r.vertices.row(m.vertices.rows()) = *new_vertex;
  }
  r.triangles.conservativeResize(m.triangles.rows() + 1, 3);
  r.triangles.row(m.triangles.rows()) << a, b, c;
  return r;
}

// A minimal glTF 2.0 file with the mesh's positions and indices as an embedded base64 buffer.
std::string format_gltf(const SurfaceMesh& m) {
  std::string bin;
  auto put = [&](const void* p, size_t n) { bin.append(static_cast<const char*>(p), n); };
  for (Eigen::Index v = 0; v < m.vertices.rows(); ++v)
    for (int k = 0; k < 3; ++k) { const float x = float(m.vertices(v, k)); put(&x, 4); }
  const size_t index_offset = bin.size();
  for (Eigen::Index f = 0; f < m.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) { const uint32_t i = uint32_t(m.triangles(f, k)); put(&i, 4); }
  static const char* digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string b64;
  for (size_t i = 0; i < bin.size(); i += 3) {
    uint32_t n = uint32_t(uint8_t(bin[i])) << 16;
    if (i + 1 < bin.size()) n |= uint32_t(uint8_t(bin[i + 1])) << 8;
    if (i + 2 < bin.size()) n |= uint32_t(uint8_t(bin[i + 2]));
    b64 += digits[(n >> 18) & 63];
    b64 += digits[(n >> 12) & 63];
    b64 += i + 1 < bin.size() ? digits[(n >> 6) & 63] : '=';
    b64 += i + 2 < bin.size() ? digits[n & 63] : '=';
  }
  const Vector3d lo = m.vertices.colwise().minCoeff(), hi = m.vertices.colwise().maxCoeff();
  nlohmann::json j = {
      {"asset", {{"version", "2.0"}}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}}}},
      {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}, {"mode", 4}}}}}}},
      {"buffers", {{{"byteLength", bin.size()}, {"uri", "data:application/octet-stream;base64," + b64}}}},
      {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", index_offset}, {"target", 34962}},
                       {{"buffer", 0}, {"byteOffset", index_offset}, {"byteLength", bin.size() - index_offset}, {"target", 34963}}}},
      {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", m.vertices.rows()}, {"type", "VEC3"},
                      {"min", {lo.x(), lo.y(), lo.z()}}, {"max", {hi.x(), hi.y(), hi.z()}}},
                     {{"bufferView", 1}, {"componentType", 5125}, {"count", 3 * m.triangles.rows()}, {"type", "SCALAR"}}}},
  };
  return j.dump(1);
}

uint32_t crc(const std::string& s, size_t begin, size_t n) {
  return uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(s.data() + begin), uInt(n)));
}
void put_u32(std::string& s, size_t at, uint32_t v) { for (int i = 0; i < 4; ++i) s[at + i] = char((v >> (8 * i)) & 0xff); }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: vessel-make-fuzz-corpus TESTS_DIR\n";
    return 2;
  }
  try {
    const fs::path root = argv[1];
    const fs::path corpus = root / "fuzz" / "corpus";
    const fs::path bad = root / "bad_inputs";
    const fs::path tmp = fs::temp_directory_path() / "vessel_make_corpus";
    fs::create_directories(tmp);
    for (const char* target : {"package", "mesh", "tet_mesh"}) fs::create_directories(corpus / target);
    fs::create_directories(bad);

    TubeOptions coarse;
    coarse.ring_points = 8;
    coarse.max_edge_mm = 6.0;
    const SurfaceMesh tube = make_synthetic_vessel("straight-tube", coarse).surface;
    const SurfaceMesh cube = cube_surface();
    const TetMesh tets = cube_tets();

    // --- package seeds -----------------------------------------------------------------
    Package surface_only;
    surface_only.metadata = default_metadata();
    surface_only.surface = SurfaceSection{cube.vertices, cube.triangles};
    write_package((corpus / "package" / "cube_surface.vpkg").string(), surface_only);

    Package with_tets = surface_only;
    TetMeshSection tet_section;
    tet_section.nodes = tets.nodes;
    tet_section.tets = tets.tets;
    tet_section.surface_node = VectorXi::LinSpaced(8, 0, 7);
    with_tets.tet_mesh = tet_section;
    with_tets.material = MaterialSection{};
    write_package((corpus / "package" / "cube_tets_material.vpkg").string(), with_tets);

    Package tube_package;
    tube_package.metadata = default_metadata();
    tube_package.surface = SurfaceSection{tube.vertices, tube.triangles};
    write_package((corpus / "package" / "coarse_tube.vpkg").string(), tube_package);

    // --- mesh seeds: selector byte + file ----------------------------------------------
    const char* const mesh_ext[] = {"stl", "obj", "ply", "off", "gltf"};
    for (const auto& [name, mesh] : {std::pair<std::string, SurfaceMesh>{"cube", cube}, {"tube", tube}}) {
      const std::string files[] = {format_stl_binary(mesh), format_obj(mesh), format_ply_ascii(mesh),
                                   format_off(mesh), format_gltf(mesh)};
      for (int k = 0; k < 5; ++k) spit(corpus / "mesh" / (name + "_" + mesh_ext[k]), std::string(1, char(k)) + files[k]);
      // ASCII STL of the cube only: the tube's is 146 KB, over the fuzzer's -max_len.
      if (name == "cube") spit(corpus / "mesh" / (name + "_stl_ascii"), std::string(1, char(0)) + format_stl_ascii(mesh));
    }

    // --- tet-mesh seeds ----------------------------------------------------------------
    prep::write_tet_mesh_msh((tmp / "cube.msh").string(), tets);
    write_vtu((tmp / "cube.vtu").string(), tets.nodes, tets.tets);
    spit(corpus / "tet_mesh" / "cube_vtu", std::string(1, char(0)) + slurp(tmp / "cube.vtu"));
    spit(corpus / "tet_mesh" / "cube_msh41", std::string(1, char(1)) + slurp(tmp / "cube.msh"));
    // Gmsh 2.2 ASCII, written out by hand (the project writes 4.1 only).
    std::string msh22 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n8\n";
    for (int i = 0; i < 8; ++i)
      msh22 += std::to_string(i + 1) + " " + std::to_string(tets.nodes(i, 0)) + " " + std::to_string(tets.nodes(i, 1)) +
               " " + std::to_string(tets.nodes(i, 2)) + "\n";
    msh22 += "$EndNodes\n$Elements\n6\n";
    for (int i = 0; i < 6; ++i)
      msh22 += std::to_string(i + 1) + " 4 2 1 1 " + std::to_string(tets.tets(i, 0) + 1) + " " +
               std::to_string(tets.tets(i, 1) + 1) + " " + std::to_string(tets.tets(i, 2) + 1) + " " +
               std::to_string(tets.tets(i, 3) + 1) + "\n";
    msh22 += "$EndElements\n";
    spit(corpus / "tet_mesh" / "cube_msh22", std::string(1, char(1)) + msh22);

    // --- bad packages ------------------------------------------------------------------
    const std::string good = slurp(corpus / "package" / "cube_surface.vpkg");
    spit(bad / "package_zero_length.vpkg", "");
    spit(bad / "package_truncated_header.vpkg", good.substr(0, 20));
    spit(bad / "package_truncated_half.vpkg", good.substr(0, good.size() / 2));
    std::string header_flip = good;
    header_flip[13] = char(header_flip[13] ^ 0x10);  // section count
    spit(bad / "package_bitflip_header.vpkg", header_flip);
    const PackageTable table = read_package_table((corpus / "package" / "cube_surface.vpkg").string());
    for (const SectionInfo& s : table.sections) {
      if (s.kind != uint32_t(SectionKind::surface)) continue;
      std::string section_flip = good;
      const size_t at = size_t(s.offset + s.size - 5);  // inside the last triangle's indices
      section_flip[at] = char(section_flip[at] ^ 0x01);
      spit(bad / "package_bitflip_surface.vpkg", section_flip);
    }
    std::string newer = good;
    put_u32(newer, 8, kPackageFormatVersion + 1);
    put_u32(newer, 36, crc(newer, 0, 36));
    spit(bad / "package_newer_version.vpkg", newer);
    spit(bad / "package_not_a_package.vpkg", "This is a text file, not a vessel-sim package.\n");

    // --- bad meshes --------------------------------------------------------------------
    spit(bad / "mesh_zero_length.stl", "");
    SurfaceMesh nan_cube = cube;
    nan_cube.vertices(3, 1) = std::numeric_limits<double>::quiet_NaN();
    spit(bad / "mesh_nan_vertex.obj", format_obj(nan_cube));
    spit(bad / "mesh_nan_vertex.stl", format_stl_ascii(nan_cube));
    spit(bad / "mesh_billion_vertices.ply",
         "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\nproperty float z\n"
         "element face 1\nproperty list uchar int vertex_indices\nend_header\n");
    spit(bad / "mesh_billion_vertices.off", "OFF\n1000000000 1 0\n");
    std::string billion_stl(84, '\0');
    put_u32(billion_stl, 80, 1000000000u);
    spit(bad / "mesh_billion_triangles.stl", billion_stl);
    spit(bad / "mesh_not_a_mesh.ply", "This is a README, not a mesh.\nIt has two lines.\n");
    spit(bad / "mesh_duplicated_face.obj", format_obj(with_extra_triangle(cube, nullptr, 1, 2, 3)));
    const Vector3d fin_tip(5.0, -8.0, 0.0);
    spit(bad / "mesh_fin.obj", format_obj(with_extra_triangle(cube, &fin_tip, 0, 1, 8)));
    SurfaceMesh inverted_patch = cube;
    std::swap(inverted_patch.triangles(4, 1), inverted_patch.triangles(4, 2));
    std::swap(inverted_patch.triangles(5, 1), inverted_patch.triangles(5, 2));
    spit(bad / "mesh_inverted_patch.obj", format_obj(inverted_patch));
    SurfaceMesh inside_out = cube;
    inside_out.triangles.col(1).swap(inside_out.triangles.col(2));
    spit(bad / "mesh_inside_out.obj", format_obj(inside_out));
    // Two adjacent faces (z = 10 and x = 10) removed: one hole whose loop bends by 90 degrees.
    spit(bad / "mesh_bent_hole.obj", format_obj(without_rows(cube, {2, 3, 10, 11})));

    // --- bad tet meshes ----------------------------------------------------------------
    const std::string msh41 = slurp(tmp / "cube.msh");
    spit(bad / "tet_truncated.msh", msh41.substr(0, msh41.size() * 2 / 3));
    std::string nan_msh = msh22;
    nan_msh.replace(nan_msh.find("\n2 10.000000 "), 13, "\n2 nan ");
    spit(bad / "tet_nan_node.msh", nan_msh);
    fs::remove_all(tmp);
    std::cout << "wrote " << corpus.string() << " and " << bad.string() << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << e.what() << "\n";
    return 1;
  }
}
