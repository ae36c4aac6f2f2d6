// The .vpkg package: the contract between prep and the runtime, and the file a trainer ships.
//
// File layout (all integers little-endian; see common/README.md for the byte-level table):
//   header   : magic "VSLPKG01", u32 format_version, u32 section_count, u64 table_offset,
//              u64 file_size, u32 header_crc (CRC-32 of the preceding 32 bytes), u32 reserved
//   table    : section_count entries of {u32 kind, u32 flags, u64 offset, u64 size, u32 crc32,
//              u32 reserved}; flags bit 0 = required
//   sections : each a list of named flat arrays {char name[32], u32 dtype, u32 cols, u64 rows,
//              data padded to 8 bytes}, except metadata, which is UTF-8 JSON text.
//
// Units: millimetres, seconds, kilograms (forces in mN). The metadata records them.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "common/types.h"

namespace vessel {

constexpr uint32_t kPackageFormatVersion = 1;

enum class SectionKind : uint32_t {
  metadata = 1,
  surface = 2,
  centerline = 3,
  medial_atoms = 4,
  spokes = 5,
  tet_mesh = 6,
  material = 7,
  visual_surface = 8,
};
const char* section_name(SectionKind kind);  // "metadata", "surface", ...; "unknown" otherwise

// A set of section kinds: what a caller wants read.
using SectionMask = uint32_t;
constexpr SectionMask section_bit(SectionKind k) { return 1u << static_cast<uint32_t>(k); }
constexpr SectionMask kAllSections = ~0u;

// The simulation surface: the boundary of the tet mesh when there is one. Surface mass-spring
// nodes, spoke ends and collision vertices are these vertices.
struct SurfaceSection {
  MatrixX3d vertices;   // rest position of each surface node, mm (nvert x 3)
  MatrixX3i triangles;  // vertex indices, outward counter-clockwise (ntri x 3)
};

// Centerline graph. Points are ordered along each branch; a junction point is shared by the
// branches that meet there (it appears in each of their point lists).
struct CenterlineSection {
  MatrixX3d points;            // centerline point positions, mm (npoint x 3)
  VectorXd radius;             // maximal inscribed sphere radius at each point, mm (npoint)
  MatrixX2i edges;             // consecutive points of a branch (nedge x 2)
  VectorXi branch_offsets;     // branch b's points are branch_points[offsets[b] .. offsets[b+1]) (nbranch + 1)
  VectorXi branch_points;      // point indices, in order along each branch (sum of branch lengths)
  VectorXi junctions;          // point index of each junction (njunction)
  VectorXi end_points;         // point index of each end point (nend)
  VectorXi end_kind;           // 0 = inlet cap, 1 = outlet cap, 2 = free end (no cap) (nend)
  MatrixX3d end_normals;       // outward normal of the end's cap plane, zero for a free end (nend x 3)

  int32_t branch_count() const { return branch_offsets.size() > 0 ? int32_t(branch_offsets.size() - 1) : 0; }
};

// Medial atoms (paper section 2.2): the mass points of the deformable centerline.
struct MedialAtomsSection {
  MatrixX3d position;  // rest position of each atom, mm (natom x 3)
  VectorXd radius;     // inscribed radius at the atom, mm (natom)
  MatrixX9d frame;     // rest frame (tangent, normal, binormal), each a unit 3-vector, row-major (natom x 9)
  VectorXi branch;     // branch the atom lies on; a junction atom gives its first branch (natom)
  MatrixX2i springs;   // atom pairs linked by a centerline spring (nspring x 2)
  VectorXi junction;   // 1 if the atom sits on a centerline junction, else 0 (natom)
};

// Spokes (paper section 2.2, eq. (2)): one per simulation-surface node. The geometry of the
// encoding is in common/spoke_geometry.h, shared by prep (encode) and runtime (decode).
struct SpokesSection {
  VectorXi atom;         // hub atom B (nspoke)
  VectorXi atom_prev;    // atom A before B along the spoke's branch, -1 = mirror of atom_next (nspoke)
  VectorXi atom_next;    // atom D after B along the spoke's branch, -1 = mirror of atom_prev (nspoke)
  VectorXi vertex;       // surface node C (nspoke)
  VectorXd rest_length;  // r = |BC| at rest, mm (nspoke)
  VectorXd theta;        // rest angle between AB and BC, rad (nspoke)
  VectorXd azimuth;      // angle of BC around AB from the reference normal, rad (nspoke)
  VectorXd lambda;       // degree ratio theta / theta_i, theta_i the rest included angle at B (nspoke)
  MatrixX3d plane_normal;  // unit normal of the rotation plane F(V, AB) at rest (nspoke x 3)
};

// Tetrahedral mesh for the volume mass-spring model and collision.
struct TetMeshSection {
  MatrixX3d nodes;        // rest position of each node, mm (nnode x 3)
  MatrixX4i tets;         // node indices, positive orientation (ntet x 4)
  VectorXi surface_node;  // tet node of each simulation-surface vertex (nvert)
};

// Full-resolution input surface for drawing, bound to the simulation surface.
struct VisualSurfaceSection {
  MatrixX3d vertices;     // rest positions, mm (nvis x 3)
  MatrixX3i triangles;    // (nvistri x 3)
  VectorXi bound_triangle;  // simulation-surface triangle each vertex is bound to (nvis)
  MatrixX3d barycentric;  // barycentric coordinates in that triangle (nvis x 3)
  VectorXd normal_offset; // signed distance along the triangle normal, mm (nvis)
};

// Material defaults (SI-mm units). Scalars, stored as 1x1 arrays named after the field.
struct MaterialSection {
  double density_kg_per_mm3 = 1.06e-6;       // blood vessel wall ~1060 kg/m^3
  double wall_thickness_mm = 1.5;
  double surface_stiffness_mN_per_mm = 50.0;  // edge spring stiffness
  double bending_stiffness_mN_per_mm = 5.0;
  double volume_stiffness_mN_per_mm = 20.0;
  double centerline_stiffness_mN_per_mm = 200.0;
  double angular_stiffness_mN_mm_per_rad = 2000.0;
  double return_stiffness_mN_per_mm = 2.0;
  double damping_per_s = 5.0;                 // mass-proportional damping, 1/s
  double switch_force_mN = 50.0;              // paper section 2.2: above this, force goes to the centerline
};

// What a package holds. Absent sections are std::nullopt.
struct Package {
  nlohmann::json metadata = nlohmann::json::object();
  std::optional<SurfaceSection> surface;
  std::optional<CenterlineSection> centerline;
  std::optional<MedialAtomsSection> medial_atoms;
  std::optional<SpokesSection> spokes;
  std::optional<TetMeshSection> tet_mesh;
  std::optional<MaterialSection> material;
  std::optional<VisualSurfaceSection> visual_surface;
};

// One entry of the section table, as read from a file.
struct SectionInfo {
  uint32_t kind = 0;
  bool required = false;
  uint64_t offset = 0;
  uint64_t size = 0;
  uint32_t crc32 = 0;
};

// One named array inside a section, for inspection.
struct ArrayInfo {
  std::string name;
  uint32_t dtype = 0;  // 1 = f64, 2 = i32
  uint32_t cols = 0;
  uint64_t rows = 0;
};

struct PackageTable {
  uint32_t format_version = 0;
  uint64_t file_size = 0;
  std::vector<SectionInfo> sections;
};

// Metadata every package carries: units, tool version and creation time. Callers add the
// source file, its hash and the prep parameters.
nlohmann::json default_metadata();

// Writes atomically: a temporary file in the same folder, flushed and fsynced, then renamed
// over `path`. Validates the package first (same checks as reading). Throws InputError.
void write_package(const std::string& path, const Package& package);

// Reads only the sections in `wanted` (metadata is always read); the others are never read
// from disk. Checks magic, version, bounds, CRCs, index ranges, NaN/Inf and overflow.
// Throws InputError naming the file, the section and the problem.
Package read_package(const std::string& path, SectionMask wanted = kAllSections);

// Reads the header and section table only (plus the arrays' names and shapes for inspect).
PackageTable read_package_table(const std::string& path);
std::vector<ArrayInfo> read_section_arrays(const std::string& path, const SectionInfo& section);

// Checks a package in memory (index ranges across sections, finite values, shapes).
// `file` is used in the error message. Throws InputError.
void validate_package(const Package& package, const std::string& file);

}  // namespace vessel
