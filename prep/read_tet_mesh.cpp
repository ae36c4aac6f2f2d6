#include "prep/read_tet_mesh.h"

#include <zlib.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>

#include "common/atomic_file.h"
#include "common/error.h"
#include "prep/extract_boundary_surface.h"
#include "prep/tet_quality.h"

namespace vessel::prep {
namespace {

// The file's tets before validation, with the names the user knows them by.
struct RawTets {
  std::vector<double> xyz;          // node coordinates (3 * nnode)
  std::vector<int64_t> node_label;  // VTK point index or Gmsh node tag of each node (nnode)
  std::vector<int64_t> tets;        // 0-based node indices (4 * ntet)
  std::vector<int64_t> tet_label;   // VTK cell index or Gmsh element tag of each tet (ntet)
  const char* node_word = "point";  // "point" (VTK) or "node tag" (Gmsh)
  const char* tet_word = "cell";    // "cell" (VTK) or "element" (Gmsh)
  std::map<int64_t, int64_t> ignored_by_type;  // skipped cell/element type -> count
  std::string format;
};

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string read_whole_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "", "cannot open the file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw InputError(path, "", "cannot read the file");
  std::string bytes = buffer.str();
  if (bytes.empty()) throw InputError(path, "", "the file is empty");
  return bytes;
}

template <typename T>
T load_le(const char* p, bool swap) {
  T value;
  if (!swap) {
    std::memcpy(&value, p, sizeof(T));
  } else {
    char reversed[sizeof(T)];
    for (size_t i = 0; i < sizeof(T); ++i) reversed[i] = p[sizeof(T) - 1 - i];
    std::memcpy(&value, reversed, sizeof(T));
  }
  return value;
}

// ---------------------------------------------------------------------------------------------
// VTK XML (.vtu)
// ---------------------------------------------------------------------------------------------

struct XmlTag {
  std::string name;
  std::map<std::string, std::string> attributes;
  bool closing = false;       // </name>
  bool self_closing = false;  // <name ... />
  size_t begin = 0;           // offset of '<'
  size_t end = 0;             // offset just past '>'
};

// The next tag at or after `pos`, skipping comments, <?...?> and <!...>. False at the end.
bool next_xml_tag(const std::string& text, size_t pos, XmlTag& tag, const std::string& file) {
  for (;;) {
    const size_t lt = text.find('<', pos);
    if (lt == std::string::npos) return false;
    if (text.compare(lt, 4, "<!--") == 0) {
      const size_t close = text.find("-->", lt + 4);
      if (close == std::string::npos) throw InputError(file, "XML", "unterminated comment");
      pos = close + 3;
      continue;
    }
    if (text.compare(lt, 2, "<?") == 0 || text.compare(lt, 2, "<!") == 0) {
      const size_t close = text.find('>', lt);
      if (close == std::string::npos) throw InputError(file, "XML", "unterminated declaration");
      pos = close + 1;
      continue;
    }
    tag = XmlTag{};
    tag.begin = lt;
    size_t i = lt + 1;
    if (i < text.size() && text[i] == '/') {
      tag.closing = true;
      ++i;
    }
    const size_t name_start = i;
    while (i < text.size() && (std::isalnum(static_cast<unsigned char>(text[i])) || text[i] == '_'))
      ++i;
    tag.name = text.substr(name_start, i - name_start);
    if (tag.name.empty()) throw InputError(file, "XML", "malformed tag at byte " + std::to_string(lt));
    for (;;) {
      while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
      if (i >= text.size()) throw InputError(file, "XML", "unterminated tag <" + tag.name + ">");
      if (text[i] == '>') {
        tag.end = i + 1;
        return true;
      }
      if (text[i] == '/' && i + 1 < text.size() && text[i + 1] == '>') {
        tag.self_closing = true;
        tag.end = i + 2;
        return true;
      }
      const size_t key_start = i;
      while (i < text.size() && text[i] != '=' && text[i] != '>' &&
             !std::isspace(static_cast<unsigned char>(text[i])))
        ++i;
      const std::string key = text.substr(key_start, i - key_start);
      while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
      if (i >= text.size() || text[i] != '=')
        throw InputError(file, "XML", "attribute '" + key + "' of <" + tag.name + "> has no value");
      ++i;
      while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
      if (i >= text.size() || (text[i] != '"' && text[i] != '\''))
        throw InputError(file, "XML", "attribute '" + key + "' of <" + tag.name + "> is not quoted");
      const char quote = text[i++];
      const size_t value_end = text.find(quote, i);
      if (value_end == std::string::npos)
        throw InputError(file, "XML", "unterminated attribute '" + key + "'");
      tag.attributes[key] = text.substr(i, value_end - i);
      i = value_end + 1;
    }
  }
}

std::string attribute(const XmlTag& tag, const std::string& key, const std::string& fallback = "") {
  auto it = tag.attributes.find(key);
  return it == tag.attributes.end() ? fallback : it->second;
}

int base64_value(char c) {
  if (c >= 'A' && c <= 'Z') return c - 'A';
  if (c >= 'a' && c <= 'z') return c - 'a' + 26;
  if (c >= '0' && c <= '9') return c - '0' + 52;
  if (c == '+') return 62;
  if (c == '/') return 63;
  return -1;
}

// Decodes base64, skipping whitespace. Padding may appear mid-stream: VTK encodes the block
// header and the data separately and concatenates them. Stops at the first other character.
std::string decode_base64(std::string_view text) {
  std::string out;
  out.reserve(text.size() * 3 / 4);
  int quartet[4];
  int count = 0;
  for (char c : text) {
    if (std::isspace(static_cast<unsigned char>(c))) continue;
    if (c == '=') {
      // End of one encoded piece: flush the 1 or 2 bytes the partial quartet holds.
      if (count == 2) out.push_back(char((quartet[0] << 2) | (quartet[1] >> 4)));
      if (count == 3) {
        out.push_back(char((quartet[0] << 2) | (quartet[1] >> 4)));
        out.push_back(char(((quartet[1] & 15) << 4) | (quartet[2] >> 2)));
      }
      count = 0;
      continue;
    }
    const int v = base64_value(c);
    if (v < 0) break;
    quartet[count++] = v;
    if (count == 4) {
      out.push_back(char((quartet[0] << 2) | (quartet[1] >> 4)));
      out.push_back(char(((quartet[1] & 15) << 4) | (quartet[2] >> 2)));
      out.push_back(char(((quartet[2] & 3) << 6) | quartet[3]));
      count = 0;
    }
  }
  return out;
}

struct VtuFile {
  std::string path;
  bool swap = false;         // BigEndian data on this little-endian machine
  bool header64 = false;     // header_type="UInt64"
  bool zlib = false;         // compressor="vtkZLibDataCompressor"
  std::string appended_encoding;  // "raw" or "base64" if there is AppendedData
  size_t appended_start = std::string::npos;  // offset of the first byte after '_'
};

struct VtuArray {
  XmlTag tag;
  std::string_view content;  // text between <DataArray ...> and </DataArray>
};

size_t vtk_type_size(const std::string& type) {
  if (type == "Int8" || type == "UInt8") return 1;
  if (type == "Int16" || type == "UInt16") return 2;
  if (type == "Int32" || type == "UInt32" || type == "Float32") return 4;
  if (type == "Int64" || type == "UInt64" || type == "Float64") return 8;
  return 0;
}

double vtk_value(const char* p, const std::string& type, bool swap) {
  if (type == "Float32") return load_le<float>(p, swap);
  if (type == "Float64") return load_le<double>(p, swap);
  if (type == "Int8") return double(int8_t(*p));
  if (type == "UInt8") return double(uint8_t(*p));
  if (type == "Int16") return load_le<int16_t>(p, swap);
  if (type == "UInt16") return load_le<uint16_t>(p, swap);
  if (type == "Int32") return load_le<int32_t>(p, swap);
  if (type == "UInt32") return load_le<uint32_t>(p, swap);
  if (type == "Int64") return double(load_le<int64_t>(p, swap));
  return double(load_le<uint64_t>(p, swap));
}

// The payload of one binary block (header + data, possibly zlib-compressed), starting at
// `bytes[0]`. VTK's layout: uncompressed [size][data]; compressed [nblocks][block size]
// [last block size][compressed size of each block][compressed blocks].
std::string vtk_block_payload(const VtuFile& f, std::string_view bytes, const std::string& where) {
  const size_t h = f.header64 ? 8 : 4;
  size_t pos = 0;
  auto header_value = [&]() -> uint64_t {
    if (pos + h > bytes.size()) throw InputError(f.path, where, "binary data is truncated");
    const uint64_t v = f.header64 ? load_le<uint64_t>(bytes.data() + pos, f.swap)
                                  : load_le<uint32_t>(bytes.data() + pos, f.swap);
    pos += h;
    return v;
  };
  if (!f.zlib) {
    const uint64_t size = header_value();
    if (size > bytes.size() - pos)
      throw InputError(f.path, where,
                       "binary data is truncated: the header says " + std::to_string(size) +
                           " bytes, " + std::to_string(bytes.size() - pos) + " are left");
    return std::string(bytes.substr(pos, size_t(size)));
  }
  const uint64_t blocks = header_value();
  const uint64_t block_size = header_value();
  const uint64_t last_size = header_value();
  if (blocks > bytes.size()) throw InputError(f.path, where, "corrupt compressed-block header");
  std::vector<uint64_t> compressed(static_cast<size_t>(blocks));
  for (auto& c : compressed) c = header_value();
  std::string out;
  for (uint64_t b = 0; b < blocks; ++b) {
    const uint64_t expected = (b + 1 == blocks && last_size != 0) ? last_size : block_size;
    const uint64_t csize = compressed[size_t(b)];
    if (csize > bytes.size() - pos)
      throw InputError(f.path, where, "compressed data is truncated");
    // zlib cannot expand data by more than about 1032:1; a larger claim is corruption, and
    // must not become a huge allocation.
    if (expected > 1032 * csize + 64)
      throw InputError(f.path, where, "corrupt compressed-block header");
    std::string block(size_t(expected), '\0');
    uLongf got = uLongf(expected);
    const int rc = uncompress(reinterpret_cast<Bytef*>(block.data()), &got,
                              reinterpret_cast<const Bytef*>(bytes.data() + pos), uLong(csize));
    if (rc != Z_OK || got != expected)
      throw InputError(f.path, where, "zlib cannot decompress block " + std::to_string(b));
    out += block;
    pos += size_t(csize);
  }
  return out;
}

// Reads a DataArray into doubles (coordinates and integers alike: indices below 2^53 are exact).
std::vector<double> read_vtu_array(const VtuFile& f, const std::string& text, const VtuArray& a,
                                   const std::string& name) {
  const std::string where = "DataArray '" + name + "'";
  const std::string type = attribute(a.tag, "type");
  const size_t size = vtk_type_size(type);
  if (size == 0) throw InputError(f.path, where, "unsupported type '" + type + "'");
  const std::string format = attribute(a.tag, "format", "ascii");
  std::vector<double> values;
  if (format == "ascii") {
    const std::string content(a.content);
    const char* p = content.c_str();
    const char* end = p + content.size();
    const bool is_float = type[0] == 'F';
    while (p < end) {
      while (p < end && std::isspace(static_cast<unsigned char>(*p))) ++p;
      if (p >= end) break;
      char* stop = nullptr;
      const double v = is_float ? std::strtod(p, &stop) : double(std::strtoll(p, &stop, 10));
      if (stop == p || (stop < end && !std::isspace(static_cast<unsigned char>(*stop))))
        throw InputError(f.path, where,
                         "value " + std::to_string(values.size()) + " is not a number");
      values.push_back(v);
      p = stop;
    }
    return values;
  }
  std::string payload;
  if (format == "binary") {
    payload = vtk_block_payload(f, decode_base64(a.content), where);
  } else if (format == "appended") {
    if (f.appended_start == std::string::npos)
      throw InputError(f.path, where, "is appended but the file has no AppendedData");
    const std::string offset_text = attribute(a.tag, "offset");
    char* stop = nullptr;
    const unsigned long long offset = std::strtoull(offset_text.c_str(), &stop, 10);
    if (offset_text.empty() || *stop != '\0')
      throw InputError(f.path, where, "bad offset '" + offset_text + "'");
    if (offset >= text.size() - f.appended_start)
      throw InputError(f.path, where,
                       "binary data is truncated: offset " + offset_text +
                           " is past the end of the file");
    std::string_view rest(text.data() + f.appended_start + offset,
                          text.size() - f.appended_start - size_t(offset));
    if (f.appended_encoding == "raw") {
      payload = vtk_block_payload(f, rest, where);
    } else if (f.appended_encoding == "base64") {
      payload = vtk_block_payload(f, decode_base64(rest), where);
    } else {
      throw InputError(f.path, "AppendedData", "unsupported encoding '" + f.appended_encoding + "'");
    }
  } else {
    throw InputError(f.path, where, "unsupported format '" + format + "'");
  }
  if (payload.size() % size != 0)
    throw InputError(f.path, where, "byte count is not a multiple of the value size");
  values.resize(payload.size() / size);
  for (size_t i = 0; i < values.size(); ++i)
    values[i] = vtk_value(payload.data() + i * size, type, f.swap);
  return values;
}

RawTets read_vtu(const std::string& path, const std::string& text) {
  VtuFile f;
  f.path = path;
  XmlTag tag;
  size_t pos = 0;
  // <VTKFile type="UnstructuredGrid" ...>
  bool found = false;
  while (next_xml_tag(text, pos, tag, path)) {
    pos = tag.end;
    if (tag.name == "VTKFile" && !tag.closing) {
      found = true;
      break;
    }
  }
  if (!found) throw InputError(path, "", "is not a VTK XML file (no <VTKFile> element)");
  const std::string type = attribute(tag, "type");
  if (type != "UnstructuredGrid")
    throw InputError(path, "VTKFile",
                     "is of type '" + type + "'; a tet mesh must be an UnstructuredGrid (.vtu)");
  f.swap = attribute(tag, "byte_order", "LittleEndian") == "BigEndian";
  const std::string header_type = attribute(tag, "header_type", "UInt32");
  if (header_type != "UInt32" && header_type != "UInt64")
    throw InputError(path, "VTKFile", "unsupported header_type '" + header_type + "'");
  f.header64 = header_type == "UInt64";
  const std::string compressor = attribute(tag, "compressor");
  if (!compressor.empty() && compressor != "vtkZLibDataCompressor")
    throw InputError(path, "VTKFile",
                     "unsupported compressor '" + compressor + "' (zlib and none are supported)");
  f.zlib = !compressor.empty();

  int pieces = 0;
  int64_t npoints = -1, ncells = -1;
  std::string section;  // the element enclosing the current DataArray: Points, Cells, ...
  std::vector<std::pair<std::string, VtuArray>> arrays;  // (section, array)
  while (next_xml_tag(text, pos, tag, path)) {
    pos = tag.end;
    if (tag.name == "AppendedData" && !tag.closing) {
      f.appended_encoding = attribute(tag, "encoding", "raw");
      const size_t underscore = text.find('_', tag.end);
      if (underscore == std::string::npos)
        throw InputError(path, "AppendedData", "has no '_' marking the start of the data");
      f.appended_start = underscore + 1;
      break;  // raw bytes follow: no more tags to read
    }
    if (tag.name == "Piece" && !tag.closing) {
      if (++pieces > 1)
        throw InputError(path, "Piece", "the file has more than one Piece; merge them into one");
      char* stop = nullptr;
      const std::string np = attribute(tag, "NumberOfPoints"), nc = attribute(tag, "NumberOfCells");
      npoints = std::strtoll(np.c_str(), &stop, 10);
      if (np.empty() || *stop != '\0' || npoints < 0)
        throw InputError(path, "Piece", "bad NumberOfPoints '" + np + "'");
      ncells = std::strtoll(nc.c_str(), &stop, 10);
      if (nc.empty() || *stop != '\0' || ncells < 0)
        throw InputError(path, "Piece", "bad NumberOfCells '" + nc + "'");
      if (npoints > std::numeric_limits<int32_t>::max() || ncells > std::numeric_limits<int32_t>::max())
        throw InputError(path, "Piece", "more than 2^31 points or cells");
      continue;
    }
    if (tag.name == "Points" || tag.name == "Cells" || tag.name == "PointData" ||
        tag.name == "CellData" || tag.name == "FieldData") {
      section = tag.closing || tag.self_closing ? std::string() : tag.name;
      continue;
    }
    if (tag.name == "DataArray" && !tag.closing) {
      VtuArray a;
      a.tag = tag;
      if (!tag.self_closing) {
        const size_t close = text.find("</DataArray>", tag.end);
        if (close == std::string::npos)
          throw InputError(path, "DataArray '" + attribute(tag, "Name") + "'",
                           "is not closed (truncated file?)");
        a.content = std::string_view(text).substr(tag.end, close - tag.end);
        pos = close + 12;
      }
      arrays.emplace_back(section, a);
    }
  }
  if (pieces == 0) throw InputError(path, "UnstructuredGrid", "has no Piece");

  const VtuArray* points = nullptr;
  const VtuArray* connectivity = nullptr;
  const VtuArray* offsets = nullptr;
  const VtuArray* types = nullptr;
  for (const auto& [sec, a] : arrays) {
    const std::string name = attribute(a.tag, "Name");
    if (sec == "Points" && !points) points = &a;
    if (sec == "Cells" && name == "connectivity") connectivity = &a;
    if (sec == "Cells" && name == "offsets") offsets = &a;
    if (sec == "Cells" && name == "types") types = &a;
  }
  if (!points && npoints > 0) throw InputError(path, "Points", "has no DataArray");
  if (!connectivity || !offsets || !types)
    throw InputError(path, "Cells", "needs the DataArrays 'connectivity', 'offsets' and 'types'");

  RawTets raw;
  raw.format = std::string("vtu (") + attribute(points ? points->tag : connectivity->tag, "format", "ascii") +
               (f.zlib ? ", zlib" : "") + ")";
  if (points) {
    if (attribute(points->tag, "NumberOfComponents", "1") != "3")
      throw InputError(path, "Points", "must have NumberOfComponents=\"3\"");
    raw.xyz = read_vtu_array(f, text, *points, "Points");
  }
  if (int64_t(raw.xyz.size()) != 3 * npoints)
    throw InputError(path, "Points",
                     "has " + std::to_string(raw.xyz.size()) + " values, expected 3 x " +
                         std::to_string(npoints) + " (truncated?)");
  raw.node_label.resize(size_t(npoints));
  for (int64_t i = 0; i < npoints; ++i) raw.node_label[size_t(i)] = i;

  const std::vector<double> conn = read_vtu_array(f, text, *connectivity, "connectivity");
  const std::vector<double> offs = read_vtu_array(f, text, *offsets, "offsets");
  const std::vector<double> typ = read_vtu_array(f, text, *types, "types");
  if (int64_t(offs.size()) != ncells || int64_t(typ.size()) != ncells)
    throw InputError(path, "Cells",
                     "'offsets' has " + std::to_string(offs.size()) + " and 'types' " +
                         std::to_string(typ.size()) + " values, expected NumberOfCells = " +
                         std::to_string(ncells) + " (truncated?)");
  // A value read from the file, for a message: never converted to an integer out of range
  // (undefined behaviour; a huge index found by fuzzing).
  auto number_text = [](double v) {
    if (std::isfinite(v) && std::fabs(v) < 9e15 && v == std::floor(v)) return std::to_string(int64_t(v));
    char text[32];
    std::snprintf(text, sizeof text, "%g", v);
    return std::string(text);
  };
  int64_t start = 0;
  for (int64_t c = 0; c < ncells; ++c) {
    const double end_value = offs[size_t(c)];
    if (!(end_value >= double(start)) || end_value > double(conn.size()))
      throw InputError(path, "cell " + std::to_string(c),
                       "has offset " + number_text(end_value) +
                           " outside the connectivity array (" + std::to_string(conn.size()) +
                           " values)");
    const int64_t end = int64_t(end_value);
    const double type_value = typ[size_t(c)];
    if (!(type_value >= 0.0 && type_value < 256.0 && type_value == std::floor(type_value)))
      throw InputError(path, "cell " + std::to_string(c),
                       "has type " + number_text(type_value) + ", not a VTK cell type");
    const int64_t cell_type = int64_t(type_value);
    if (cell_type == 10) {  // VTK_TETRA
      if (end - start != 4)
        throw InputError(path, "cell " + std::to_string(c),
                         "is a tetra (type 10) with " + std::to_string(end - start) +
                             " points instead of 4");
      for (int64_t k = start; k < end; ++k) {
        const double idx = conn[size_t(k)];
        if (!(idx >= 0.0 && idx < double(npoints)))
          throw InputError(path, "cell " + std::to_string(c),
                           "names point " + number_text(idx) + " but the file has " +
                               std::to_string(npoints) + " points");
        raw.tets.push_back(int64_t(idx));
      }
      raw.tet_label.push_back(c);
    } else {
      ++raw.ignored_by_type[cell_type];
    }
    start = end;
  }
  if (start != int64_t(conn.size()))
    throw InputError(path, "Cells",
                     "'connectivity' has " + std::to_string(conn.size()) +
                         " values but the offsets end at " + std::to_string(start));
  return raw;
}

// ---------------------------------------------------------------------------------------------
// Gmsh (.msh)
// ---------------------------------------------------------------------------------------------

// Nodes per element of the Gmsh element types (needed to skip elements in binary files).
int gmsh_nodes_per_element(int type) {
  static const std::map<int, int> kNodes = {
      {1, 2},   {2, 3},   {3, 4},   {4, 4},   {5, 8},   {6, 6},   {7, 5},   {8, 3},
      {9, 6},   {10, 9},  {11, 10}, {12, 27}, {13, 18}, {14, 14}, {15, 1},  {16, 8},
      {17, 20}, {18, 15}, {19, 13}, {20, 9},  {21, 10}, {22, 12}, {23, 15}, {24, 15},
      {25, 21}, {26, 4},  {27, 5},  {28, 6},  {29, 20}, {30, 35}, {31, 56}, {92, 64},
      {93, 125}};
  auto it = kNodes.find(type);
  return it == kNodes.end() ? -1 : it->second;
}

class MshCursor {
 public:
  MshCursor(const std::string& path, const std::string& text) : path_(path), text_(text) {}

  void set_section(std::string s) { section_ = std::move(s); }
  [[noreturn]] void fail(const std::string& problem) const {
    throw InputError(path_, section_.empty() ? std::string() : "section $" + section_, problem);
  }
  [[noreturn]] void truncated() const { fail("the file is truncated"); }

  bool at_end() {
    skip_space();
    return pos_ >= text_.size();
  }
  void skip_space() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  // One line (without the newline); the cursor moves past it.
  std::string_view line() {
    if (pos_ >= text_.size()) truncated();
    const size_t nl = text_.find('\n', pos_);
    const size_t end = nl == std::string::npos ? text_.size() : nl;
    std::string_view l(text_.data() + pos_, end - pos_);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    pos_ = nl == std::string::npos ? text_.size() : nl + 1;
    return l;
  }
  // The next non-empty line.
  std::string_view content_line() {
    for (;;) {
      skip_space();
      std::string_view l = line();
      if (!l.empty()) return l;
    }
  }
  // Consumes exactly the newline that ends a binary header line (after skip of spaces/'\r').
  void end_of_line() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\r')) ++pos_;
    if (pos_ >= text_.size() || text_[pos_] != '\n') fail("expected a line break");
    ++pos_;
  }
  std::string token() {
    skip_space();
    if (pos_ >= text_.size()) truncated();
    const size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    return text_.substr(start, pos_ - start);
  }
  int64_t integer(const char* what) {
    const std::string t = token();
    char* stop = nullptr;
    const long long v = std::strtoll(t.c_str(), &stop, 10);
    if (t.empty() || *stop != '\0') fail(std::string(what) + " '" + t + "' is not an integer");
    return v;
  }
  double real(const char* what) {
    const std::string t = token();
    char* stop = nullptr;
    const double v = std::strtod(t.c_str(), &stop);
    if (t.empty() || *stop != '\0') fail(std::string(what) + " '" + t + "' is not a number");
    return v;
  }
  template <typename T>
  T binary() {
    if (pos_ + sizeof(T) > text_.size()) truncated();
    T v;
    std::memcpy(&v, text_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  // Expects the line "$EndName" next.
  void expect_end(const std::string& name) {
    const std::string_view l = content_line();
    if (l != "$End" + name) fail("expected $End" + name + ", found '" + std::string(l.substr(0, 40)) + "'");
  }
  // Skips an unknown section up to and including its "$EndName" line.
  void skip_section(const std::string& name) {
    const std::string marker = "$End" + name;
    const size_t at = text_.find(marker, pos_);
    if (at == std::string::npos) fail("has no " + marker + " (truncated?)");
    pos_ = at + marker.size();
  }
  size_t remaining() const { return text_.size() - pos_; }

 private:
  const std::string& path_;
  const std::string& text_;
  size_t pos_ = 0;
  std::string section_;
};

// A count from a header, checked against what the rest of the file could possibly hold, so that
// a corrupt count cannot trigger a huge allocation.
int64_t checked_count(MshCursor& c, int64_t value, size_t min_bytes_each, const char* what) {
  if (value < 0) c.fail(std::string(what) + " is negative");
  if (uint64_t(value) > c.remaining() / std::max<size_t>(min_bytes_each, 1) + 1)
    c.fail(std::string(what) + " " + std::to_string(value) + " exceeds what the file holds (truncated?)");
  return value;
}

struct MshState {
  RawTets raw;
  std::unordered_map<int64_t, int64_t> index_of_tag;  // node tag -> node index
  std::vector<std::pair<int64_t, std::array<int64_t, 4>>> tet_tags;  // element tag, node tags
  bool have_nodes = false, have_elements = false;
};

void add_node(MshCursor& c, MshState& s, int64_t tag, double x, double y, double z) {
  if (!s.index_of_tag.emplace(tag, int64_t(s.raw.node_label.size())).second)
    c.fail("node tag " + std::to_string(tag) + " appears twice");
  s.raw.node_label.push_back(tag);
  s.raw.xyz.insert(s.raw.xyz.end(), {x, y, z});
}

void read_msh2_nodes(MshCursor& c, MshState& s, bool binary) {
  const int64_t n = checked_count(c, c.integer("node count"), binary ? 28 : 8, "node count");
  if (binary) c.end_of_line();
  for (int64_t i = 0; i < n; ++i) {
    if (binary) {
      const int32_t tag = c.binary<int32_t>();
      const double x = c.binary<double>(), y = c.binary<double>(), z = c.binary<double>();
      add_node(c, s, tag, x, y, z);
    } else {
      const int64_t tag = c.integer("node tag");
      const double x = c.real("coordinate"), y = c.real("coordinate"), z = c.real("coordinate");
      add_node(c, s, tag, x, y, z);
    }
  }
}

// The rest of an ASCII element record (after its tag, type and any tags): its node tags. A tet
// (type 4) is kept and must list exactly 4; other types are counted and skipped.
void read_ascii_element_nodes(MshCursor& c, MshState& s, std::istringstream& line, int64_t tag, int64_t type) {
  std::vector<int64_t> nodes;
  int64_t node;
  while (line >> node) nodes.push_back(node);
  if (!line.eof()) c.fail("element " + std::to_string(tag) + " has a node that is not an integer");
  if (type != 4) {
    ++s.raw.ignored_by_type[type];
    return;
  }
  if (nodes.size() != 4)
    c.fail("element " + std::to_string(tag) + " is a tet (type 4) with " + std::to_string(nodes.size()) +
           " nodes instead of 4");
  s.tet_tags.push_back({tag, {nodes[0], nodes[1], nodes[2], nodes[3]}});
}

void read_msh2_elements(MshCursor& c, MshState& s, bool binary) {
  const int64_t n = checked_count(c, c.integer("element count"), binary ? 12 : 6, "element count");
  if (!binary) {
    for (int64_t e = 0; e < n; ++e) {
      std::istringstream line{std::string(c.content_line())};
      int64_t tag = 0, type = 0, ntags = 0;
      if (!(line >> tag >> type >> ntags) || ntags < 0)
        c.fail("element record " + std::to_string(e) + " is malformed");
      for (int64_t k = 0; k < ntags; ++k) {
        int64_t ignored;
        if (!(line >> ignored)) c.fail("element " + std::to_string(tag) + " has missing tags");
      }
      read_ascii_element_nodes(c, s, line, tag, type);
    }
    return;
  }
  c.end_of_line();
  int64_t read = 0;
  while (read < n) {
    const int32_t type = c.binary<int32_t>();
    const int32_t follow = c.binary<int32_t>();
    const int32_t ntags = c.binary<int32_t>();
    const int per = gmsh_nodes_per_element(type);
    if (per < 0) c.fail("element type " + std::to_string(type) + " is unknown; cannot skip it in a binary file");
    if (follow <= 0 || ntags < 0 || follow > n - read) c.fail("corrupt element block header");
    for (int32_t e = 0; e < follow; ++e) {
      const int32_t tag = c.binary<int32_t>();
      for (int32_t k = 0; k < ntags; ++k) c.binary<int32_t>();
      std::array<int64_t, 4> nodes{};
      for (int k = 0; k < per; ++k) {
        const int32_t node = c.binary<int32_t>();
        if (k < 4) nodes[size_t(k)] = node;
      }
      if (type == 4)
        s.tet_tags.push_back({tag, nodes});
      else
        ++s.raw.ignored_by_type[type];
    }
    read += follow;
  }
}

void read_msh4_nodes(MshCursor& c, MshState& s, bool binary, size_t size_t_bytes) {
  auto size_value = [&](const char* what) -> int64_t {
    if (!binary) return c.integer(what);
    return size_t_bytes == 8 ? int64_t(c.binary<uint64_t>()) : int64_t(c.binary<uint32_t>());
  };
  const int64_t blocks = checked_count(c, size_value("entity block count"), 4, "entity block count");
  const int64_t total = checked_count(c, size_value("node count"), binary ? 24 : 6, "node count");
  size_value("min node tag");
  size_value("max node tag");
  int64_t read = 0;
  for (int64_t b = 0; b < blocks; ++b) {
    int64_t dim, parametric, count;
    if (binary) {
      dim = c.binary<int32_t>();
      c.binary<int32_t>();  // entity tag
      parametric = c.binary<int32_t>();
      count = size_value("nodes in block");
    } else {
      dim = c.integer("entity dimension");
      c.integer("entity tag");
      parametric = c.integer("parametric flag");
      count = c.integer("nodes in block");
    }
    if (count < 0 || count > total - read) c.fail("node block " + std::to_string(b) + " claims too many nodes");
    const int extra = parametric ? int(std::clamp<int64_t>(dim, 0, 3)) : 0;
    std::vector<int64_t> tags(static_cast<size_t>(count));
    for (auto& t : tags) t = size_value("node tag");
    for (int64_t i = 0; i < count; ++i) {
      double xyz[3];
      for (double& v : xyz) v = binary ? c.binary<double>() : c.real("coordinate");
      for (int k = 0; k < extra; ++k) {
        if (binary)
          c.binary<double>();
        else
          c.real("parametric coordinate");
      }
      add_node(c, s, tags[size_t(i)], xyz[0], xyz[1], xyz[2]);
    }
    read += count;
  }
  if (read != total) c.fail("the blocks hold " + std::to_string(read) + " nodes, the header says " + std::to_string(total));
}

void read_msh4_elements(MshCursor& c, MshState& s, bool binary, size_t size_t_bytes) {
  auto size_value = [&](const char* what) -> int64_t {
    if (!binary) return c.integer(what);
    return size_t_bytes == 8 ? int64_t(c.binary<uint64_t>()) : int64_t(c.binary<uint32_t>());
  };
  const int64_t blocks = checked_count(c, size_value("entity block count"), 4, "entity block count");
  const int64_t total = checked_count(c, size_value("element count"), binary ? 16 : 4, "element count");
  size_value("min element tag");
  size_value("max element tag");
  int64_t read = 0;
  for (int64_t b = 0; b < blocks; ++b) {
    int64_t type, count;
    if (binary) {
      c.binary<int32_t>();  // entity dimension
      c.binary<int32_t>();  // entity tag
      type = c.binary<int32_t>();
      count = size_value("elements in block");
    } else {
      c.integer("entity dimension");
      c.integer("entity tag");
      type = c.integer("element type");
      count = c.integer("elements in block");
    }
    if (count < 0 || count > total - read) c.fail("element block " + std::to_string(b) + " claims too many elements");
    if (binary) {
      const int per = gmsh_nodes_per_element(int(type));
      if (per < 0) c.fail("element type " + std::to_string(type) + " is unknown; cannot skip it in a binary file");
      for (int64_t e = 0; e < count; ++e) {
        const int64_t tag = size_value("element tag");
        std::array<int64_t, 4> nodes{};
        for (int k = 0; k < per; ++k) {
          const int64_t node = size_value("node tag");
          if (k < 4) nodes[size_t(k)] = node;
        }
        if (type == 4)
          s.tet_tags.push_back({tag, nodes});
        else
          ++s.raw.ignored_by_type[type];
      }
    } else {
      for (int64_t e = 0; e < count; ++e) {
        std::istringstream line{std::string(c.content_line())};
        int64_t tag = 0;
        if (!(line >> tag)) c.fail("element record in block " + std::to_string(b) + " is malformed");
        read_ascii_element_nodes(c, s, line, tag, type);
      }
    }
    read += count;
  }
  if (read != total) c.fail("the blocks hold " + std::to_string(read) + " elements, the header says " + std::to_string(total));
}

RawTets read_msh(const std::string& path, const std::string& text) {
  MshCursor c(path, text);
  if (c.content_line() != "$MeshFormat")
    throw InputError(path, "", "is not a Gmsh 2.2/4.1 file (it does not start with $MeshFormat)");
  c.set_section("MeshFormat");
  const std::string version = c.token();
  const int64_t file_type = c.integer("file type");
  const int64_t data_size = c.integer("data size");
  const bool v2 = version == "2.2" || version == "2.1" || version == "2";
  const bool v4 = version == "4.1";
  if (!v2 && !v4)
    throw InputError(path, "$MeshFormat",
                     "Gmsh format version " + version + " is not supported (use 2.2 or 4.1)");
  if (file_type != 0 && file_type != 1) c.fail("file type must be 0 (ASCII) or 1 (binary)");
  const bool binary = file_type == 1;
  if (v2 && data_size != 8) c.fail("data size must be 8 (double precision)");
  if (v4 && data_size != 8 && data_size != 4) c.fail("data size must be 8 or 4");
  if (binary) {
    c.end_of_line();
    const int32_t one = c.binary<int32_t>();
    if (one != 1) c.fail("binary file has the wrong byte order (big-endian files are not supported)");
  }
  c.expect_end("MeshFormat");

  MshState s;
  while (!c.at_end()) {
    const std::string_view header = c.content_line();
    if (header.empty() || header[0] != '$')
      throw InputError(path, "", "expected a section such as $Nodes, found '" +
                                     std::string(header.substr(0, 40)) + "'");
    const std::string name(header.substr(1));
    c.set_section(name);
    if (name == "Nodes") {
      if (s.have_nodes) c.fail("appears twice");
      if (v2) read_msh2_nodes(c, s, binary);
      else read_msh4_nodes(c, s, binary, size_t(data_size));
      s.have_nodes = true;
      c.expect_end(name);
    } else if (name == "Elements") {
      if (s.have_elements) c.fail("appears twice");
      if (v2) read_msh2_elements(c, s, binary);
      else read_msh4_elements(c, s, binary, size_t(data_size));
      s.have_elements = true;
      c.expect_end(name);
    } else {
      c.skip_section(name);  // $PhysicalNames, $Entities, $NodeData, ...
    }
    c.set_section("");
  }
  if (!s.have_nodes) throw InputError(path, "", "has no $Nodes section");
  if (!s.have_elements) throw InputError(path, "", "has no $Elements section");

  RawTets raw = std::move(s.raw);
  raw.node_word = "node tag";
  raw.tet_word = "element";
  raw.format = std::string("msh ") + (v2 ? "2.2" : "4.1") + (binary ? " binary" : " ascii");
  raw.tets.reserve(s.tet_tags.size() * 4);
  for (const auto& [tag, nodes] : s.tet_tags) {
    for (int64_t node_tag : nodes) {
      auto it = s.index_of_tag.find(node_tag);
      if (it == s.index_of_tag.end())
        throw InputError(path, "element " + std::to_string(tag),
                         "names node tag " + std::to_string(node_tag) + ", which is not in $Nodes");
      raw.tets.push_back(it->second);
    }
    raw.tet_label.push_back(tag);
  }
  return raw;
}

// ---------------------------------------------------------------------------------------------
// Validation shared by both formats
// ---------------------------------------------------------------------------------------------

TetMesh validate(RawTets& raw, const std::string& path, ReadTetMeshReport& report) {
  report.format = raw.format;
  const int64_t nnode = int64_t(raw.node_label.size());
  const int64_t ntet = int64_t(raw.tet_label.size());
  report.file_nodes = nnode;
  for (const auto& [type, count] : raw.ignored_by_type) report.ignored_cells += count;
  auto tet_name = [&](int64_t t) { return std::string(raw.tet_word) + " " + std::to_string(raw.tet_label[size_t(t)]); };
  auto node_name = [&](int64_t n) { return std::string(raw.node_word) + " " + std::to_string(raw.node_label[size_t(n)]); };

  if (ntet == 0) {
    std::string found;
    for (const auto& [type, count] : raw.ignored_by_type)
      found += (found.empty() ? "" : ", ") + std::to_string(count) + " of type " + std::to_string(type);
    throw InputError(path, "", std::string("has no linear tets (") +
                                   (raw.tet_word[0] == 'c' ? "VTK cell type 10" : "Gmsh element type 4") +
                                   ")" + (found.empty() ? "" : "; found " + found));
  }
  if (report.ignored_cells > 0) {
    std::string kinds;
    for (const auto& [type, count] : raw.ignored_by_type)
      kinds += (kinds.empty() ? "" : ", ") + std::to_string(count) + " of type " + std::to_string(type);
    report.warnings.push_back(path + ": skipped " + std::to_string(report.ignored_cells) + " " +
                              raw.tet_word + "s that are not linear tets (" + kinds + ")");
  }
  for (int64_t n = 0; n < nnode; ++n)
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(raw.xyz[size_t(3 * n + k)]))
        throw InputError(path, node_name(n), "has a NaN or infinite coordinate");

  TetMesh mesh;
  mesh.nodes = Eigen::Map<const MatrixX3d>(raw.xyz.data(), nnode, 3);
  mesh.tets.resize(ntet, 4);
  for (int64_t t = 0; t < ntet; ++t)
    for (int k = 0; k < 4; ++k) mesh.tets(t, k) = int32_t(raw.tets[size_t(4 * t + k)]);

  // Degenerate tets are refused; then orientation: all negative is a convention, mixed is not.
  int64_t negative = 0, first_negative = -1, first_positive = -1;
  for (int64_t t = 0; t < ntet; ++t) {
    const Vector3d p0 = mesh.nodes.row(mesh.tets(t, 0)), p1 = mesh.nodes.row(mesh.tets(t, 1)),
                   p2 = mesh.nodes.row(mesh.tets(t, 2)), p3 = mesh.nodes.row(mesh.tets(t, 3));
    const double shape = tet_shape_ratio(p0, p1, p2, p3);
    if (std::abs(shape) <= kDegenerateVolumeRatio) {
      char ratio[32];
      std::snprintf(ratio, sizeof ratio, "%.3g", shape);
      throw InputError(path, tet_name(t),
                       std::string("is degenerate (zero volume: 6V/L^3 = ") + ratio +
                           "); remove or fix it");
    }
    if (shape < 0) {
      ++negative;
      if (first_negative < 0) first_negative = t;
    } else if (first_positive < 0) {
      first_positive = t;
    }
  }
  if (negative == ntet) {
    mesh.tets.col(2).swap(mesh.tets.col(3));
    report.flipped_orientation = true;
    report.warnings.push_back(path + ": every tet had negative orientation; all were flipped");
  } else if (negative > 0) {
    throw InputError(path, tet_name(first_negative),
                     "is inverted: " + std::to_string(negative) + " of " + std::to_string(ntet) +
                         " tets have negative volume while " + tet_name(first_positive) +
                         " and the rest are positive");
  }

  std::vector<char> used(size_t(nnode), 0);
  for (int64_t t = 0; t < ntet; ++t)
    for (int k = 0; k < 4; ++k) used[size_t(mesh.tets(t, k))] = 1;

  // Two used nodes at one position: a crack, or nodes that were never merged.
  {
    std::vector<int64_t> order;
    for (int64_t n = 0; n < nnode; ++n)
      if (used[size_t(n)]) order.push_back(n);
    auto row = [&](int64_t n) {
      return std::array<double, 3>{mesh.nodes(n, 0), mesh.nodes(n, 1), mesh.nodes(n, 2)};
    };
    std::sort(order.begin(), order.end(), [&](int64_t a, int64_t b) {
      return std::make_pair(row(a), a) < std::make_pair(row(b), b);
    });
    for (size_t i = 1; i < order.size(); ++i)
      if (row(order[i]) == row(order[i - 1]))
        throw InputError(path, node_name(order[i - 1]) + " and " + node_name(order[i]),
                         "are at the same position; merge duplicate nodes");
  }

  // Closed manifold boundary, no folds (indices 0-based in file order among nodes and tets).
  try {
    extract_boundary_surface(mesh, path);
  } catch (const InputError& e) {
    throw InputError(path, e.where(),
                     e.problem() + " (tets and nodes counted from 0 in file order)");
  }

  // Drop unused nodes.
  std::vector<int32_t> new_index(size_t(nnode), -1);
  int32_t kept = 0;
  for (int64_t n = 0; n < nnode; ++n)
    if (used[size_t(n)]) new_index[size_t(n)] = kept++;
  report.dropped_nodes = nnode - kept;
  if (report.dropped_nodes > 0) {
    report.warnings.push_back(path + ": removed " + std::to_string(report.dropped_nodes) +
                              " nodes that no tet uses");
    TetMesh compact;
    compact.nodes.resize(kept, 3);
    for (int64_t n = 0; n < nnode; ++n)
      if (new_index[size_t(n)] >= 0) compact.nodes.row(new_index[size_t(n)]) = mesh.nodes.row(n);
    compact.tets.resize(ntet, 4);
    for (int64_t t = 0; t < ntet; ++t)
      for (int k = 0; k < 4; ++k) compact.tets(t, k) = new_index[size_t(mesh.tets(t, k))];
    return compact;
  }
  return mesh;
}

}  // namespace

bool is_tet_mesh_path(const std::string& path) {
  const std::string p = lower(path);
  return ends_with(p, ".vtu") || ends_with(p, ".msh");
}

TetMesh read_tet_mesh(const std::string& path, ReadTetMeshReport* report) {
  const std::string p = lower(path);
  const bool vtu = ends_with(p, ".vtu"), msh = ends_with(p, ".msh");
  if (!vtu && !msh)
    throw InputError(path, "", "unsupported tet-mesh format (expected .vtu or .msh)");
  const std::string text = read_whole_file(path);
  RawTets raw = vtu ? read_vtu(path, text) : read_msh(path, text);
  ReadTetMeshReport local;
  TetMesh mesh = validate(raw, path, local);
  if (report) *report = std::move(local);
  return mesh;
}

void write_tet_mesh_msh(const std::string& path, const TetMesh& mesh) {
  const Eigen::Index nnode = mesh.nodes.rows(), ntet = mesh.tets.rows();
  if (!mesh.nodes.allFinite()) throw InputError(path, "tet mesh", "has NaN or infinite coordinates");
  for (Eigen::Index t = 0; t < ntet; ++t)
    for (int k = 0; k < 4; ++k)
      if (mesh.tets(t, k) < 0 || mesh.tets(t, k) >= nnode)
        throw InputError(path, "tet " + std::to_string(t),
                         "names node " + std::to_string(mesh.tets(t, k)) + " but the mesh has " +
                             std::to_string(nnode));
  Vector3d lo = Vector3d::Zero(), hi = Vector3d::Zero();
  if (nnode > 0) {
    lo = mesh.nodes.colwise().minCoeff();
    hi = mesh.nodes.colwise().maxCoeff();
  }
  std::string out;
  out.reserve(size_t(nnode) * 80 + size_t(ntet) * 48 + 512);
  char line[160];
  out += "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n";
  // One volume entity (tag 1) holding every node and tet, so that Gmsh opens the file as is.
  char entities[320];
  std::snprintf(entities, sizeof entities,
                "$Entities\n0 0 0 1\n1 %.17g %.17g %.17g %.17g %.17g %.17g 0 0\n$EndEntities\n",
                lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
  out += entities;
  std::snprintf(line, sizeof line, "$Nodes\n1 %lld 1 %lld\n3 1 0 %lld\n", (long long)nnode,
                (long long)nnode, (long long)nnode);
  out += line;
  for (Eigen::Index n = 0; n < nnode; ++n) {
    std::snprintf(line, sizeof line, "%lld\n", (long long)(n + 1));
    out += line;
  }
  for (Eigen::Index n = 0; n < nnode; ++n) {
    std::snprintf(line, sizeof line, "%.17g %.17g %.17g\n", mesh.nodes(n, 0), mesh.nodes(n, 1),
                  mesh.nodes(n, 2));
    out += line;
  }
  out += "$EndNodes\n";
  std::snprintf(line, sizeof line, "$Elements\n1 %lld 1 %lld\n3 1 4 %lld\n", (long long)ntet,
                (long long)ntet, (long long)ntet);
  out += line;
  for (Eigen::Index t = 0; t < ntet; ++t) {
    std::snprintf(line, sizeof line, "%lld %d %d %d %d\n", (long long)(t + 1), mesh.tets(t, 0) + 1,
                  mesh.tets(t, 1) + 1, mesh.tets(t, 2) + 1, mesh.tets(t, 3) + 1);
    out += line;
  }
  out += "$EndElements\n";
  write_file_atomically(path, out);
}

}  // namespace vessel::prep
