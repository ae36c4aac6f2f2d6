// The .vpkg reader and writer. Layout in common/package.h and common/README.md.
#include "common/package.h"

#include <zlib.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "vessel-sim packages are little-endian; this reader assumes a little-endian host"
#endif

namespace vessel {
namespace {

constexpr char kMagic[8] = {'V', 'S', 'L', 'P', 'K', 'G', '0', '1'};
constexpr size_t kHeaderBytes = 40;
constexpr size_t kTableEntryBytes = 32;
constexpr size_t kArrayHeaderBytes = 48;
constexpr size_t kArrayNameBytes = 32;
constexpr uint32_t kMaxSections = 1024;
constexpr uint32_t kMaxArraysPerSection = 256;
constexpr uint32_t kFlagRequired = 1;

enum : uint32_t { kDtypeF64 = 1, kDtypeI32 = 2 };

size_t dtype_bytes(uint32_t dtype) { return dtype == kDtypeF64 ? 8 : dtype == kDtypeI32 ? 4 : 0; }
const char* dtype_name(uint32_t dtype) { return dtype == kDtypeF64 ? "f64" : dtype == kDtypeI32 ? "i32" : "?"; }

uint32_t crc32_of(const void* data, size_t n) {
  uLong crc = crc32(0L, Z_NULL, 0);
  const auto* p = static_cast<const Bytef*>(data);
  // zlib takes uInt lengths: feed large buffers in chunks.
  while (n > 0) {
    const uInt chunk = uInt(std::min<size_t>(n, 1u << 30));
    crc = crc32(crc, p, chunk);
    p += chunk;
    n -= chunk;
  }
  return uint32_t(crc);
}

template <typename T>
void put(std::string& out, T value) {
  char buf[sizeof(T)];
  std::memcpy(buf, &value, sizeof(T));
  out.append(buf, sizeof(T));
}

template <typename T>
T get(const char* p) {
  T value;
  std::memcpy(&value, p, sizeof(T));
  return value;
}

void pad8(std::string& out) {
  while (out.size() % 8 != 0) out.push_back('\0');
}

// ---------------------------------------------------------------------------------------------
// Writing: a section is a list of named arrays.

class SectionWriter {
 public:
  template <typename Derived>
  void add(const std::string& name, const Eigen::DenseBase<Derived>& array) {
    using Scalar = typename Derived::Scalar;
    static_assert(std::is_same_v<Scalar, double> || std::is_same_v<Scalar, int32_t>,
                  "package arrays are f64 or i32");
    const uint32_t dtype = std::is_same_v<Scalar, double> ? kDtypeF64 : kDtypeI32;
    // Vectors are stored as one column; matrices row by row.
    const uint64_t rows = uint64_t(array.rows());
    const uint32_t cols = uint32_t(array.cols());
    std::string header(kArrayNameBytes, '\0');
    std::memcpy(header.data(), name.data(), std::min(name.size(), kArrayNameBytes - 1));
    body_ += header;
    put<uint32_t>(body_, dtype);
    put<uint32_t>(body_, cols);
    put<uint64_t>(body_, rows);
    for (Eigen::Index r = 0; r < array.rows(); ++r)
      for (Eigen::Index c = 0; c < array.cols(); ++c) put<Scalar>(body_, array.derived().coeff(r, c));
    pad8(body_);
    ++count_;
  }
  void add_scalar(const std::string& name, double value) {
    Eigen::Matrix<double, 1, 1> m;
    m(0, 0) = value;
    add(name, m);
  }
  std::string finish() const {
    std::string out;
    put<uint32_t>(out, count_);
    put<uint32_t>(out, 0);
    return out + body_;
  }

 private:
  std::string body_;
  uint32_t count_ = 0;
};

std::string encode_section(const SurfaceSection& s) {
  SectionWriter w;
  w.add("vertices", s.vertices);
  w.add("triangles", s.triangles);
  return w.finish();
}
std::string encode_section(const CenterlineSection& s) {
  SectionWriter w;
  w.add("points", s.points);
  w.add("radius", s.radius);
  w.add("edges", s.edges);
  w.add("branch_offsets", s.branch_offsets);
  w.add("branch_points", s.branch_points);
  w.add("junctions", s.junctions);
  w.add("end_points", s.end_points);
  w.add("end_kind", s.end_kind);
  w.add("end_normals", s.end_normals);
  return w.finish();
}
std::string encode_section(const MedialAtomsSection& s) {
  SectionWriter w;
  w.add("position", s.position);
  w.add("radius", s.radius);
  w.add("frame", s.frame);
  w.add("branch", s.branch);
  w.add("springs", s.springs);
  w.add("junction", s.junction);
  return w.finish();
}
std::string encode_section(const SpokesSection& s) {
  SectionWriter w;
  w.add("atom", s.atom);
  w.add("atom_prev", s.atom_prev);
  w.add("atom_next", s.atom_next);
  w.add("vertex", s.vertex);
  w.add("rest_length", s.rest_length);
  w.add("theta", s.theta);
  w.add("azimuth", s.azimuth);
  w.add("lambda", s.lambda);
  w.add("plane_normal", s.plane_normal);
  return w.finish();
}
std::string encode_section(const TetMeshSection& s) {
  SectionWriter w;
  w.add("nodes", s.nodes);
  w.add("tets", s.tets);
  w.add("surface_node", s.surface_node);
  return w.finish();
}
std::string encode_section(const VisualSurfaceSection& s) {
  SectionWriter w;
  w.add("vertices", s.vertices);
  w.add("triangles", s.triangles);
  w.add("bound_triangle", s.bound_triangle);
  w.add("barycentric", s.barycentric);
  w.add("normal_offset", s.normal_offset);
  return w.finish();
}

// Material fields by name: one table drives writing, reading and validation.
struct MaterialField {
  const char* name;
  double MaterialSection::*member;
  bool may_be_zero;
};
constexpr MaterialField kMaterialFields[] = {
    {"density_kg_per_mm3", &MaterialSection::density_kg_per_mm3, false},
    {"wall_thickness_mm", &MaterialSection::wall_thickness_mm, false},
    {"surface_stiffness_mN_per_mm", &MaterialSection::surface_stiffness_mN_per_mm, false},
    {"bending_stiffness_mN_per_mm", &MaterialSection::bending_stiffness_mN_per_mm, true},
    {"volume_stiffness_mN_per_mm", &MaterialSection::volume_stiffness_mN_per_mm, false},
    {"centerline_stiffness_mN_per_mm", &MaterialSection::centerline_stiffness_mN_per_mm, false},
    {"angular_stiffness_mN_mm_per_rad", &MaterialSection::angular_stiffness_mN_mm_per_rad, true},
    {"return_stiffness_mN_per_mm", &MaterialSection::return_stiffness_mN_per_mm, true},
    {"damping_per_s", &MaterialSection::damping_per_s, true},
    {"switch_force_mN", &MaterialSection::switch_force_mN, false},
};

std::string encode_section(const MaterialSection& s) {
  SectionWriter w;
  for (const auto& f : kMaterialFields) w.add_scalar(f.name, s.*(f.member));
  return w.finish();
}

// ---------------------------------------------------------------------------------------------
// Reading.

struct RawArray {
  std::string name;
  uint32_t dtype = 0;
  uint32_t cols = 0;
  uint64_t rows = 0;
  const char* data = nullptr;  // points into the section buffer
};

class SectionReader {
 public:
  SectionReader(const std::string& file, const std::string& section, const std::string& bytes)
      : file_(file), section_(section) {
    const size_t n = bytes.size();
    if (n < 8) fail("", "section is " + std::to_string(n) + " bytes, too short for its array count");
    const uint32_t count = get<uint32_t>(bytes.data());
    if (count > kMaxArraysPerSection)
      fail("", "claims " + std::to_string(count) + " arrays (at most " + std::to_string(kMaxArraysPerSection) + ")");
    size_t at = 8;
    for (uint32_t i = 0; i < count; ++i) {
      if (n - at < kArrayHeaderBytes)
        fail("", "array " + std::to_string(i) + " header runs past the end of the section");
      RawArray a;
      const char* h = bytes.data() + at;
      const char* name_end = static_cast<const char*>(std::memchr(h, '\0', kArrayNameBytes));
      if (!name_end) fail("", "array " + std::to_string(i) + " has an unterminated name");
      a.name.assign(h, name_end);
      a.dtype = get<uint32_t>(h + 32);
      a.cols = get<uint32_t>(h + 36);
      a.rows = get<uint64_t>(h + 40);
      at += kArrayHeaderBytes;
      const size_t elem = dtype_bytes(a.dtype);
      if (elem == 0) fail(a.name, "unknown element type " + std::to_string(a.dtype));
      if (a.cols == 0 || a.cols > 64) fail(a.name, "has " + std::to_string(a.cols) + " columns");
      // Overflow-safe: rows * cols * elem must fit in what remains.
      const uint64_t remaining = n - at;
      if (a.rows > remaining / (uint64_t(a.cols) * elem))
        fail(a.name, "claims " + std::to_string(a.rows) + " x " + std::to_string(a.cols) +
                         " values but the section has only " + std::to_string(remaining) + " bytes left");
      a.data = bytes.data() + at;
      at += size_t(a.rows * a.cols * elem);
      at = (at + 7) & ~size_t(7);
      if (at > n) at = n;
      if (arrays_.count(a.name)) fail(a.name, "appears twice");
      arrays_[a.name] = a;
    }
  }

  bool has(const std::string& name) const { return arrays_.count(name) != 0; }

  template <typename Matrix>
  void read(const std::string& name, Matrix& out, int expected_cols) const {
    using Scalar = typename Matrix::Scalar;
    const uint32_t dtype = std::is_same_v<Scalar, double> ? kDtypeF64 : kDtypeI32;
    auto it = arrays_.find(name);
    if (it == arrays_.end()) fail(name, "required array is missing");
    const RawArray& a = it->second;
    if (a.dtype != dtype)
      fail(name, std::string("has element type ") + dtype_name(a.dtype) + ", expected " + dtype_name(dtype));
    if (int(a.cols) != expected_cols)
      fail(name, "has " + std::to_string(a.cols) + " columns, expected " + std::to_string(expected_cols));
    if (a.rows > uint64_t(std::numeric_limits<int32_t>::max()))
      fail(name, "has " + std::to_string(a.rows) + " rows, more than this reader indexes");
    out.resize(Eigen::Index(a.rows), expected_cols);
    Scalar* dst = out.data();
    // Matrices here are row-major or vectors, so storage order matches the file. An empty
    // array has no storage (dst is null), and memcpy from or to null is undefined even for 0
    // bytes (UBSan, found by tests/reliability/sigkill_prep_test under the sanitizer build).
    if (a.rows > 0) std::memcpy(dst, a.data, size_t(a.rows) * a.cols * sizeof(Scalar));
    if constexpr (std::is_same_v<Scalar, double>) {
      for (Eigen::Index i = 0; i < out.size(); ++i)
        if (!std::isfinite(dst[i]))
          fail(name, "value " + std::to_string(i / expected_cols) + " is not finite (" + std::to_string(dst[i]) + ")");
    }
  }

  double read_scalar(const std::string& name) const {
    Eigen::Matrix<double, Eigen::Dynamic, 1> v;
    read(name, v, 1);
    if (v.size() != 1) fail(name, "must hold exactly one value, holds " + std::to_string(v.size()));
    return v(0);
  }

  std::vector<ArrayInfo> infos() const {
    std::vector<ArrayInfo> out;
    for (const auto& [name, a] : arrays_) out.push_back({name, a.dtype, a.cols, a.rows});
    return out;
  }

  [[noreturn]] void fail(const std::string& array, const std::string& problem) const {
    std::string where = "section '" + section_ + "'";
    if (!array.empty()) where += ": array '" + array + "'";
    throw InputError(file_, where, problem);
  }

 private:
  std::string file_, section_;
  std::map<std::string, RawArray> arrays_;
};

SurfaceSection decode_surface(const SectionReader& r) {
  SurfaceSection s;
  r.read("vertices", s.vertices, 3);
  r.read("triangles", s.triangles, 3);
  return s;
}
CenterlineSection decode_centerline(const SectionReader& r) {
  CenterlineSection s;
  r.read("points", s.points, 3);
  r.read("radius", s.radius, 1);
  r.read("edges", s.edges, 2);
  r.read("branch_offsets", s.branch_offsets, 1);
  r.read("branch_points", s.branch_points, 1);
  r.read("junctions", s.junctions, 1);
  r.read("end_points", s.end_points, 1);
  r.read("end_kind", s.end_kind, 1);
  r.read("end_normals", s.end_normals, 3);
  return s;
}
MedialAtomsSection decode_atoms(const SectionReader& r) {
  MedialAtomsSection s;
  r.read("position", s.position, 3);
  r.read("radius", s.radius, 1);
  r.read("frame", s.frame, 9);
  r.read("branch", s.branch, 1);
  r.read("springs", s.springs, 2);
  r.read("junction", s.junction, 1);
  return s;
}
SpokesSection decode_spokes(const SectionReader& r) {
  SpokesSection s;
  r.read("atom", s.atom, 1);
  r.read("atom_prev", s.atom_prev, 1);
  r.read("atom_next", s.atom_next, 1);
  r.read("vertex", s.vertex, 1);
  r.read("rest_length", s.rest_length, 1);
  r.read("theta", s.theta, 1);
  r.read("azimuth", s.azimuth, 1);
  r.read("lambda", s.lambda, 1);
  r.read("plane_normal", s.plane_normal, 3);
  return s;
}
TetMeshSection decode_tets(const SectionReader& r) {
  TetMeshSection s;
  r.read("nodes", s.nodes, 3);
  r.read("tets", s.tets, 4);
  r.read("surface_node", s.surface_node, 1);
  return s;
}
VisualSurfaceSection decode_visual(const SectionReader& r) {
  VisualSurfaceSection s;
  r.read("vertices", s.vertices, 3);
  r.read("triangles", s.triangles, 3);
  r.read("bound_triangle", s.bound_triangle, 1);
  r.read("barycentric", s.barycentric, 3);
  r.read("normal_offset", s.normal_offset, 1);
  return s;
}
MaterialSection decode_material(const SectionReader& r) {
  MaterialSection s;
  for (const auto& f : kMaterialFields)
    if (r.has(f.name)) s.*(f.member) = r.read_scalar(f.name);
  return s;
}

// ---------------------------------------------------------------------------------------------
// Validation of the decoded package.

class Validator {
 public:
  explicit Validator(const std::string& file) : file_(file) {}

  [[noreturn]] void fail(const std::string& section, const std::string& array, const std::string& problem) const {
    std::string where = "section '" + section + "'";
    if (!array.empty()) where += ": array '" + array + "'";
    throw InputError(file_, where, problem);
  }

  template <typename Derived>
  void finite(const std::string& section, const std::string& array, const Eigen::DenseBase<Derived>& m) const {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c)
        if (!std::isfinite(m.derived().coeff(r, c)))
          fail(section, array, "row " + std::to_string(r) + " holds a non-finite value");
  }

  // Every entry must be in [lo, count); `what` names what the index refers to.
  template <typename Derived>
  void indices(const std::string& section, const std::string& array, const Eigen::DenseBase<Derived>& m,
               int64_t count, const std::string& what, int64_t lo = 0) const {
    for (Eigen::Index r = 0; r < m.rows(); ++r)
      for (Eigen::Index c = 0; c < m.cols(); ++c) {
        const int64_t v = m.derived().coeff(r, c);
        if (v < lo || v >= count)
          fail(section, array, "row " + std::to_string(r) + " names " + what + " " + std::to_string(v) +
                                   " but there are " + std::to_string(count));
      }
  }

  void rows(const std::string& section, const std::string& array, Eigen::Index got, Eigen::Index expected,
            const std::string& what) const {
    if (got != expected)
      fail(section, array, "has " + std::to_string(got) + " rows, expected " + std::to_string(expected) + " (" + what + ")");
  }

 private:
  std::string file_;
};

void validate_surface(const Validator& v, const SurfaceSection& s) {
  v.finite("surface", "vertices", s.vertices);
  v.indices("surface", "triangles", s.triangles, s.vertices.rows(), "vertex");
  for (Eigen::Index t = 0; t < s.triangles.rows(); ++t) {
    const auto f = s.triangles.row(t);
    if (f(0) == f(1) || f(1) == f(2) || f(0) == f(2))
      v.fail("surface", "triangles", "row " + std::to_string(t) + " repeats a vertex");
  }
}

void validate_centerline(const Validator& v, const CenterlineSection& s) {
  const auto n = s.points.rows();
  v.finite("centerline", "points", s.points);
  v.rows("centerline", "radius", s.radius.rows(), n, "one per point");
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(s.radius(i) > 0)) v.fail("centerline", "radius", "point " + std::to_string(i) + " has radius " + std::to_string(s.radius(i)));
  v.indices("centerline", "edges", s.edges, n, "point");
  if (s.branch_offsets.size() == 0 && s.branch_points.size() != 0)
    v.fail("centerline", "branch_offsets", "is empty but branch_points is not");
  if (s.branch_offsets.size() > 0) {
    if (s.branch_offsets(0) != 0) v.fail("centerline", "branch_offsets", "must start at 0");
    for (Eigen::Index b = 1; b < s.branch_offsets.size(); ++b)
      if (s.branch_offsets(b) < s.branch_offsets(b - 1))
        v.fail("centerline", "branch_offsets", "decreases at branch " + std::to_string(b - 1));
    if (s.branch_offsets(s.branch_offsets.size() - 1) != s.branch_points.size())
      v.fail("centerline", "branch_offsets", "ends at " + std::to_string(s.branch_offsets(s.branch_offsets.size() - 1)) +
                                                 " but branch_points has " + std::to_string(s.branch_points.size()));
  }
  v.indices("centerline", "branch_points", s.branch_points, n, "point");
  v.indices("centerline", "junctions", s.junctions, n, "point");
  v.indices("centerline", "end_points", s.end_points, n, "point");
  v.rows("centerline", "end_kind", s.end_kind.rows(), s.end_points.rows(), "one per end point");
  v.indices("centerline", "end_kind", s.end_kind, 3, "end kind");
  v.rows("centerline", "end_normals", s.end_normals.rows(), s.end_points.rows(), "one per end point");
  v.finite("centerline", "end_normals", s.end_normals);
}

void validate_atoms(const Validator& v, const MedialAtomsSection& s) {
  const auto n = s.position.rows();
  v.finite("medial_atoms", "position", s.position);
  v.rows("medial_atoms", "radius", s.radius.rows(), n, "one per atom");
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(s.radius(i) > 0)) v.fail("medial_atoms", "radius", "atom " + std::to_string(i) + " has radius " + std::to_string(s.radius(i)));
  v.rows("medial_atoms", "frame", s.frame.rows(), n, "one per atom");
  v.finite("medial_atoms", "frame", s.frame);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      const double len = Eigen::Vector3d(s.frame(i, 3 * k), s.frame(i, 3 * k + 1), s.frame(i, 3 * k + 2)).norm();
      if (std::abs(len - 1.0) > 1e-6)
        v.fail("medial_atoms", "frame", "atom " + std::to_string(i) + " has a frame vector of length " + std::to_string(len));
    }
  v.rows("medial_atoms", "branch", s.branch.rows(), n, "one per atom");
  v.indices("medial_atoms", "branch", s.branch, std::numeric_limits<int32_t>::max(), "branch");
  v.indices("medial_atoms", "springs", s.springs, n, "atom");
  v.rows("medial_atoms", "junction", s.junction.rows(), n, "one per atom");
  v.indices("medial_atoms", "junction", s.junction, 2, "flag");
}

void validate_spokes(const Validator& v, const SpokesSection& s, const Package& p) {
  const auto n = s.atom.rows();
  v.rows("spokes", "atom_prev", s.atom_prev.rows(), n, "one per spoke");
  v.rows("spokes", "atom_next", s.atom_next.rows(), n, "one per spoke");
  v.rows("spokes", "vertex", s.vertex.rows(), n, "one per spoke");
  v.rows("spokes", "rest_length", s.rest_length.rows(), n, "one per spoke");
  v.rows("spokes", "theta", s.theta.rows(), n, "one per spoke");
  v.rows("spokes", "azimuth", s.azimuth.rows(), n, "one per spoke");
  v.rows("spokes", "lambda", s.lambda.rows(), n, "one per spoke");
  v.rows("spokes", "plane_normal", s.plane_normal.rows(), n, "one per spoke");
  v.finite("spokes", "rest_length", s.rest_length);
  v.finite("spokes", "theta", s.theta);
  v.finite("spokes", "azimuth", s.azimuth);
  v.finite("spokes", "lambda", s.lambda);
  v.finite("spokes", "plane_normal", s.plane_normal);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(s.rest_length(i) >= 0)) v.fail("spokes", "rest_length", "spoke " + std::to_string(i) + " is negative");
    if (s.atom_prev(i) < 0 && s.atom_next(i) < 0)
      v.fail("spokes", "atom_prev", "spoke " + std::to_string(i) + " has neither a previous nor a next atom");
  }
  const int64_t natom = p.medial_atoms ? p.medial_atoms->position.rows() : std::numeric_limits<int32_t>::max();
  v.indices("spokes", "atom", s.atom, natom, "atom");
  v.indices("spokes", "atom_prev", s.atom_prev, natom, "atom", -1);
  v.indices("spokes", "atom_next", s.atom_next, natom, "atom", -1);
  const int64_t nvert = p.surface ? p.surface->vertices.rows() : std::numeric_limits<int32_t>::max();
  v.indices("spokes", "vertex", s.vertex, nvert, "surface vertex");
}

void validate_tets(const Validator& v, const TetMeshSection& s, const Package& p) {
  v.finite("tet_mesh", "nodes", s.nodes);
  v.indices("tet_mesh", "tets", s.tets, s.nodes.rows(), "node");
  v.indices("tet_mesh", "surface_node", s.surface_node, s.nodes.rows(), "node");
  if (p.surface) v.rows("tet_mesh", "surface_node", s.surface_node.rows(), p.surface->vertices.rows(), "one per surface vertex");
}

void validate_visual(const Validator& v, const VisualSurfaceSection& s, const Package& p) {
  const auto n = s.vertices.rows();
  v.finite("visual_surface", "vertices", s.vertices);
  v.indices("visual_surface", "triangles", s.triangles, n, "vertex");
  v.rows("visual_surface", "bound_triangle", s.bound_triangle.rows(), n, "one per vertex");
  v.rows("visual_surface", "barycentric", s.barycentric.rows(), n, "one per vertex");
  v.rows("visual_surface", "normal_offset", s.normal_offset.rows(), n, "one per vertex");
  v.finite("visual_surface", "barycentric", s.barycentric);
  v.finite("visual_surface", "normal_offset", s.normal_offset);
  const int64_t ntri = p.surface ? p.surface->triangles.rows() : std::numeric_limits<int32_t>::max();
  v.indices("visual_surface", "bound_triangle", s.bound_triangle, ntri, "surface triangle");
}

void validate_material(const Validator& v, const MaterialSection& s) {
  for (const auto& f : kMaterialFields) {
    const double x = s.*(f.member);
    if (!std::isfinite(x) || x < 0 || (!f.may_be_zero && x == 0))
      v.fail("material", f.name, "must be a finite " + std::string(f.may_be_zero ? "non-negative" : "positive") +
                                     " number, is " + std::to_string(x));
  }
}

std::string read_exact(std::ifstream& in, const std::string& file, uint64_t offset, uint64_t size,
                       const std::string& what) {
  std::string out(size_t(size), '\0');
  in.clear();
  in.seekg(std::streamoff(offset));
  in.read(out.data(), std::streamsize(size));
  if (uint64_t(in.gcount()) != size) throw InputError(file, what, "could not read " + std::to_string(size) + " bytes at offset " + std::to_string(offset));
  return out;
}

struct OpenedPackage {
  std::ifstream in;
  PackageTable table;
};

OpenedPackage open_package(const std::string& path) {
  OpenedPackage p;
  p.in.open(path, std::ios::binary);
  if (!p.in) throw InputError(path, "", "cannot open package (" + std::string(std::strerror(errno)) + ")");
  p.in.seekg(0, std::ios::end);
  const std::streamoff end = p.in.tellg();
  if (end < 0) throw InputError(path, "", "cannot determine the file size");
  const uint64_t file_size = uint64_t(end);
  if (file_size == 0) throw InputError(path, "header", "file is empty (0 bytes), not a package");
  if (file_size < kHeaderBytes)
    throw InputError(path, "header", "file is " + std::to_string(file_size) + " bytes, shorter than the " +
                                         std::to_string(kHeaderBytes) + "-byte header (truncated?)");
  const std::string h = read_exact(p.in, path, 0, kHeaderBytes, "header");
  if (std::memcmp(h.data(), kMagic, 6) != 0) throw InputError(path, "header", "wrong magic number: not a vessel-sim package");
  if (std::memcmp(h.data(), kMagic, 8) != 0) throw InputError(path, "header", "unknown package magic variant");
  const uint32_t header_crc = get<uint32_t>(h.data() + 36);
  if (crc32_of(h.data(), 36) != header_crc) throw InputError(path, "header", "CRC mismatch: the header is corrupted");
  p.table.format_version = get<uint32_t>(h.data() + 8);
  const uint32_t count = get<uint32_t>(h.data() + 12);
  const uint64_t table_offset = get<uint64_t>(h.data() + 16);
  p.table.file_size = get<uint64_t>(h.data() + 24);
  const uint32_t table_crc = get<uint32_t>(h.data() + 32);
  if (p.table.format_version == 0) throw InputError(path, "header", "format version 0 is not valid");
  if (p.table.format_version > kPackageFormatVersion)
    throw InputError(path, "header", "format version " + std::to_string(p.table.format_version) +
                                         " is newer than this reader supports (" + std::to_string(kPackageFormatVersion) +
                                         "): update vessel-sim");
  if (p.table.file_size != file_size)
    throw InputError(path, "header", "file is " + std::to_string(file_size) + " bytes but the header says " +
                                         std::to_string(p.table.file_size) + " (truncated or padded)");
  if (count > kMaxSections) throw InputError(path, "section table", "claims " + std::to_string(count) + " sections");
  if (table_offset < kHeaderBytes || table_offset > file_size ||
      uint64_t(count) * kTableEntryBytes > file_size - table_offset)
    throw InputError(path, "section table", "runs past the end of the file");
  const std::string t = read_exact(p.in, path, table_offset, uint64_t(count) * kTableEntryBytes, "section table");
  if (crc32_of(t.data(), t.size()) != table_crc) throw InputError(path, "section table", "CRC mismatch: the table is corrupted");
  const uint64_t data_start = table_offset + uint64_t(count) * kTableEntryBytes;
  for (uint32_t i = 0; i < count; ++i) {
    const char* e = t.data() + i * kTableEntryBytes;
    SectionInfo s;
    s.kind = get<uint32_t>(e);
    s.required = (get<uint32_t>(e + 4) & kFlagRequired) != 0;
    s.offset = get<uint64_t>(e + 8);
    s.size = get<uint64_t>(e + 16);
    s.crc32 = get<uint32_t>(e + 24);
    const std::string name = "section '" + std::string(section_name(SectionKind(s.kind))) + "' (kind " + std::to_string(s.kind) + ")";
    if (s.offset < data_start || s.offset > file_size || s.size > file_size - s.offset)
      throw InputError(path, name, "runs past the end of the file (offset " + std::to_string(s.offset) + ", " +
                                       std::to_string(s.size) + " bytes, file " + std::to_string(file_size) + " bytes)");
    for (const auto& other : p.table.sections)
      if (other.kind == s.kind) throw InputError(path, name, "appears twice");
    p.table.sections.push_back(s);
  }
  return p;
}

bool known_kind(uint32_t kind) { return kind >= 1 && kind <= 8; }

}  // namespace

const char* section_name(SectionKind kind) {
  switch (kind) {
    case SectionKind::metadata: return "metadata";
    case SectionKind::surface: return "surface";
    case SectionKind::centerline: return "centerline";
    case SectionKind::medial_atoms: return "medial_atoms";
    case SectionKind::spokes: return "spokes";
    case SectionKind::tet_mesh: return "tet_mesh";
    case SectionKind::material: return "material";
    case SectionKind::visual_surface: return "visual_surface";
  }
  return "unknown";
}

nlohmann::json default_metadata() {
  const auto now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return {
      {"units", {{"length", "mm"}, {"time", "s"}, {"mass", "kg"}, {"force", "mN"}, {"angle", "rad"}}},
      {"tool", "vessel-sim"},
      {"tool_version", VESSEL_VERSION},
      {"format_version", kPackageFormatVersion},
      {"created_utc", stamp},
  };
}

void validate_package(const Package& p, const std::string& file) {
  const Validator v(file);
  if (p.surface) validate_surface(v, *p.surface);
  if (p.centerline) validate_centerline(v, *p.centerline);
  if (p.medial_atoms) validate_atoms(v, *p.medial_atoms);
  if (p.spokes) validate_spokes(v, *p.spokes, p);
  if (p.tet_mesh) validate_tets(v, *p.tet_mesh, p);
  if (p.visual_surface) validate_visual(v, *p.visual_surface, p);
  if (p.material) validate_material(v, *p.material);
}

void write_package(const std::string& path, const Package& package) {
  validate_package(package, path);
  struct Pending {
    SectionKind kind;
    bool required;
    std::string bytes;
  };
  std::vector<Pending> sections;
  sections.push_back({SectionKind::metadata, true, package.metadata.dump(2)});
  if (package.surface) sections.push_back({SectionKind::surface, true, encode_section(*package.surface)});
  if (package.centerline) sections.push_back({SectionKind::centerline, true, encode_section(*package.centerline)});
  if (package.medial_atoms) sections.push_back({SectionKind::medial_atoms, true, encode_section(*package.medial_atoms)});
  if (package.spokes) sections.push_back({SectionKind::spokes, true, encode_section(*package.spokes)});
  if (package.tet_mesh) sections.push_back({SectionKind::tet_mesh, true, encode_section(*package.tet_mesh)});
  if (package.material) sections.push_back({SectionKind::material, true, encode_section(*package.material)});
  // Drawing only: an old reader may skip it.
  if (package.visual_surface) sections.push_back({SectionKind::visual_surface, false, encode_section(*package.visual_surface)});

  const uint64_t table_offset = kHeaderBytes;
  uint64_t at = table_offset + sections.size() * kTableEntryBytes;
  std::string table;
  std::string body;
  for (const auto& s : sections) {
    put<uint32_t>(table, uint32_t(s.kind));
    put<uint32_t>(table, s.required ? kFlagRequired : 0);
    put<uint64_t>(table, at + body.size());
    put<uint64_t>(table, s.bytes.size());
    put<uint32_t>(table, crc32_of(s.bytes.data(), s.bytes.size()));
    put<uint32_t>(table, 0);
    body += s.bytes;
    pad8(body);
  }
  std::string header(kMagic, 8);
  put<uint32_t>(header, kPackageFormatVersion);
  put<uint32_t>(header, uint32_t(sections.size()));
  put<uint64_t>(header, table_offset);
  put<uint64_t>(header, at + body.size());
  put<uint32_t>(header, crc32_of(table.data(), table.size()));
  put<uint32_t>(header, crc32_of(header.data(), header.size()));
  write_file_atomically(path, header + table + body);
}

PackageTable read_package_table(const std::string& path) { return open_package(path).table; }

std::vector<ArrayInfo> read_section_arrays(const std::string& path, const SectionInfo& section) {
  OpenedPackage p = open_package(path);
  const std::string name = section_name(SectionKind(section.kind));
  if (section.kind == uint32_t(SectionKind::metadata) || !known_kind(section.kind)) return {};
  const std::string bytes = read_exact(p.in, path, section.offset, section.size, "section '" + name + "'");
  if (crc32_of(bytes.data(), bytes.size()) != section.crc32)
    throw InputError(path, "section '" + name + "'", "CRC mismatch: the section is corrupted");
  return SectionReader(path, name, bytes).infos();
}

Package read_package(const std::string& path, SectionMask wanted) {
  OpenedPackage opened = open_package(path);
  Package p;
  bool have_metadata = false;
  for (const SectionInfo& s : opened.table.sections) {
    const SectionKind kind = SectionKind(s.kind);
    const std::string name = section_name(kind);
    const std::string where = "section '" + name + "'";
    if (!known_kind(s.kind)) {
      if (s.required)
        throw InputError(path, "section kind " + std::to_string(s.kind),
                         "is required but unknown to this reader: update vessel-sim");
      continue;  // unknown optional kind: skipped
    }
    const bool is_metadata = kind == SectionKind::metadata;
    if (!is_metadata && (wanted & section_bit(kind)) == 0) continue;  // never read
    const std::string bytes = read_exact(opened.in, path, s.offset, s.size, where);
    if (crc32_of(bytes.data(), bytes.size()) != s.crc32)
      throw InputError(path, where, "CRC mismatch: the section is corrupted");
    if (is_metadata) {
      p.metadata = nlohmann::json::parse(bytes, nullptr, /*allow_exceptions=*/false);
      if (p.metadata.is_discarded() || !p.metadata.is_object())
        throw InputError(path, where, "is not a JSON object");
      have_metadata = true;
      continue;
    }
    const SectionReader r(path, name, bytes);
    switch (kind) {
      case SectionKind::surface: p.surface = decode_surface(r); break;
      case SectionKind::centerline: p.centerline = decode_centerline(r); break;
      case SectionKind::medial_atoms: p.medial_atoms = decode_atoms(r); break;
      case SectionKind::spokes: p.spokes = decode_spokes(r); break;
      case SectionKind::tet_mesh: p.tet_mesh = decode_tets(r); break;
      case SectionKind::material: p.material = decode_material(r); break;
      case SectionKind::visual_surface: p.visual_surface = decode_visual(r); break;
      case SectionKind::metadata: break;
    }
  }
  if (!have_metadata) throw InputError(path, "section 'metadata'", "is missing");
  validate_package(p, path);
  return p;
}

}  // namespace vessel
