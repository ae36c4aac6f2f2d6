#include "prep/import_mesh.h"

#include <assimp/BaseImporter.h>
#include <assimp/Importer.hpp>
#include <assimp/importerdesc.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <stdexcept>
#include <sstream>
#include <vector>

#include "common/error.h"
#include "prep/mesh_format.h"
#include "prep/validate_off_text.h"
#include "prep/weld_vertices.h"

namespace vessel::prep {
namespace {

namespace fs = std::filesystem;

std::string lowercase(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// The first bytes of the file, enough for any header we check.
std::string read_head(const std::string& path, size_t max_bytes) {
  std::ifstream in(path, std::ios::binary);
  std::string head(max_bytes, '\0');
  in.read(head.data(), static_cast<std::streamsize>(max_bytes));
  head.resize(static_cast<size_t>(in.gcount()));
  return head;
}

// `text` with every byte outside printable ASCII shown as '?', for messages.
std::string printable(std::string text) {
  for (char& c : text)
    if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
  return text;
}

// Text has no NUL byte; binary STL nearly always has some in its first 512 bytes (header
// padding, the 2-byte attribute count of each triangle, zero coordinates). Bytes above 127 are
// allowed (a UTF-8 solid name).
bool looks_like_text(const std::string& head) {
  const size_t n = std::min<size_t>(head.size(), 512);
  return std::find(head.begin(), head.begin() + static_cast<std::ptrdiff_t>(n), '\0') == head.begin() + static_cast<std::ptrdiff_t>(n);
}

// A header claiming more elements than the file has bytes for is refused here, before
// assimp sizes its arrays from the header (a 100-byte file claiming 10^9 vertices would
// otherwise make it allocate gigabytes or walk for a long time).
void check_claimed_counts(const std::string& path, const std::string& extension, uint64_t size) {
  const std::string head = read_head(path, 65536);
  // `claim` reads e.g. "1000000000 vertex elements"
  auto refuse = [&](const std::string& claim, uint64_t min_bytes) {
    throw InputError(path, "header",
                     "claims " + claim + ", which need at least " +
                         std::to_string(min_bytes) + " bytes, but the file has only " +
                         std::to_string(size) + " bytes (truncated or corrupt file)");
  };

  if (extension == ".stl") {
    // Binary STL: 80-byte header, uint32 triangle count, 50 bytes per triangle. assimp takes
    // a file as binary only when the size matches exactly; otherwise it tries ASCII, which
    // would read a binary file whose header starts with "solid" as an empty text file.
    const bool ascii = head.compare(0, 5, "solid") == 0 && looks_like_text(head);
    if (!ascii && size >= 84) {
      uint32_t count = 0;
      std::memcpy(&count, head.data() + 80, 4);
      const uint64_t expected = 84 + 50ull * count;
      if (expected > size) refuse(std::to_string(count) + " triangles (binary STL)", expected);
      if (expected != size)
        throw InputError(path, "header",
                         "binary STL claims " + std::to_string(count) + " triangles (" +
                             std::to_string(expected) + " bytes) but the file has " +
                             std::to_string(size) + " bytes");
    }
    return;
  }

  if (extension == ".off") {
    validate_off_text(path, size);  // counts against the size, and the whole layout
    return;
  }

  if (extension == ".gltf") {
    // glTF (text, or the JSON chunk of a .glb): a primitive "mode" other than triangles (4),
    // strips (5) or fans (6) is points or lines, not a surface, and assimp 5.2's line-loop path
    // dereferenced null on a corrupt buffer (found by fuzzing), so such a file is refused before
    // it reads it. Any "mode" key counts (glTF has no other; "alphaMode" does not match).
    std::ifstream in(path, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (size_t at = text.find("\"mode\""); at != std::string::npos; at = text.find("\"mode\"", at + 6)) {
      size_t k = at + 6;
      while (k < text.size() && (text[k] == ' ' || text[k] == '\t' || text[k] == '\n' || text[k] == '\r')) ++k;
      if (k >= text.size() || text[k] != ':') continue;
      ++k;
      while (k < text.size() && (text[k] == ' ' || text[k] == '\t' || text[k] == '\n' || text[k] == '\r')) ++k;
      std::string value;
      while (k < text.size() && value.size() < 12 && (std::isalnum(static_cast<unsigned char>(text[k])) || text[k] == '-' ||
                                                       text[k] == '.' || text[k] == '"'))
        value += text[k++];
      if (value != "4" && value != "5" && value != "6")
        throw InputError(path, "byte " + std::to_string(at),
                         "a glTF primitive of mode " + printable(value) +
                             ": only triangles (4), triangle strips (5) and fans (6) make a surface");
    }
    return;
  }

  if (extension == ".ply") {
    // element <name> <count>, then its properties; binary scalars have known sizes and an
    // ASCII value takes at least 2 bytes ("0 ").
    std::istringstream in(head);
    std::string line;
    bool binary = false, big_endian = false;
    uint64_t need = 0;
    struct Property { bool list; uint64_t count_bytes; uint64_t item_bytes; };
    struct Element { std::string name; uint64_t count; uint64_t bytes; std::vector<Property> properties; };
    std::vector<Element> elements;
    auto scalar_size = [](const std::string& t) -> uint64_t {
      if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
      if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
      if (t == "double" || t == "float64") return 8;
      return 4;
    };
    // Every header line must be one the PLY format defines, with its exact word count and known
    // types: assimp 5.2 reads corrupt headers (fuzzing found property lines followed by data
    // lines, a second "ply" inside the header) and then took over 2 GB.
    static const std::set<std::string> kTypes = {"char", "uchar", "short", "ushort", "int", "uint", "float",
                                                 "double", "int8", "uint8", "int16", "uint16", "int32",
                                                 "uint32", "float32", "float64"};
    int line_number = 0;
    while (std::getline(in, line)) {
      ++line_number;
      if (!line.empty() && line.back() == '\r') line.pop_back();
      std::istringstream words(line);
      std::vector<std::string> all;
      for (std::string w; words >> w;) all.push_back(w);
      words.clear();
      words.str(line);
      std::string keyword;
      words >> keyword;
      const bool valid =
          (line_number == 1 && keyword == "ply" && all.size() == 1) || keyword == "comment" || keyword == "obj_info" ||
          (keyword == "format" && all.size() == 3 &&
           (all[1] == "ascii" || all[1] == "binary_little_endian" || all[1] == "binary_big_endian")) ||
          (keyword == "element" && all.size() == 3) ||
          (keyword == "property" && all.size() == 3 && kTypes.count(all[1])) ||
          (keyword == "property" && all.size() == 5 && all[1] == "list" && kTypes.count(all[2]) && kTypes.count(all[3])) ||
          (keyword == "end_header" && all.size() == 1);
      // The reader is assimp's PLY reader (by the name or by its content), which also takes a
      // first line other than "ply" ("Ply" with no end_header hung it, found by fuzzing).
      if (!valid && line_number == 1)
        throw InputError(path, "header line 1", "a PLY file starts with the line 'ply', this one with '" +
                                                    printable(line.substr(0, 40)) + "' (not a PLY file)");
      if (!valid)
        throw InputError(path, "header line " + std::to_string(line_number),
                         "'" + printable(line.substr(0, 40)) + "' is not a PLY header line (corrupt file)");
      if (keyword == "format") {
        std::string kind;
        words >> kind;
        binary = kind != "ascii";
        big_endian = kind == "binary_big_endian";
      } else if (keyword == "element") {
        Element e{"", 0, 0, {}};
        std::string count;
        words >> e.name >> count;
        // Not a whole number: assimp would misread the header and (fuzzing found) search the
        // file for minutes, so it is refused here.
        if (count.empty() || count.size() > 18 ||
            !std::all_of(count.begin(), count.end(), [](unsigned char c) { return std::isdigit(c); }))
          throw InputError(path, "header",
                           "element '" + e.name + "' count '" + count.substr(0, 24) + "' is not a whole number (corrupt file)");
        e.count = std::stoull(count);
        elements.push_back(e);
      } else if (keyword == "property" && !elements.empty()) {
        std::string type;
        words >> type;
        Property property{false, 0, 0};
        if (type == "list") {
          std::string item;
          words >> type >> item;
          property = {true, scalar_size(type), scalar_size(item)};
        } else {
          property = {false, 0, scalar_size(type)};
        }
        elements.back().properties.push_back(property);
        // a list costs at least its count field (an empty list)
        elements.back().bytes += binary ? scalar_size(type) : 2;
      } else if (keyword == "end_header") {
        for (const Element& e : elements) {
          need += e.count * std::max<uint64_t>(e.bytes, 1);
          if (need > size) refuse(std::to_string(e.count) + " " + e.name + " elements", need);
        }
        // The body: every list's count must fit in the bytes left. assimp sizes each list from
        // its count before reading it, so one corrupt count (an 18 KB file whose face line
        // starts with 34137931030072, found by fuzzing) made it allocate ~18 GB and run for
        // minutes. A body we cannot follow is left to assimp.
        // The body starts after the end_header line's '\n' (a header line that ends the head
        // without one leaves no body).
        const std::streampos body = in.tellg();
        if (body < 0) return;
        std::ifstream file(path, std::ios::binary);
        std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
        size_t at = static_cast<size_t>(body);
        auto refuse_list = [&](const Element& e, uint64_t index, uint64_t count, uint64_t left) {
          throw InputError(path, "element '" + e.name + "' " + std::to_string(index),
                           "a list claims " + std::to_string(count) + " entries, but only " + std::to_string(left) +
                               " bytes follow (corrupt file)");
        };
        // The body ends before every declared element is there: truncated. assimp 5.2 does not
        // stop at the end of such an ASCII body (a 6 KB tube PLY cut after half its vertices,
        // found by fuzzing, took it past 2 GB), so it is refused here.
        auto refuse_short = [&](const Element& e, uint64_t index) {
          throw InputError(path, "element '" + e.name + "' " + std::to_string(index),
                           "the file ends before this element, of the " + std::to_string(e.count) +
                               " the header declares (truncated file)");
        };
        if (binary) {
          auto read_uint = [&](uint64_t n) -> uint64_t {
            uint64_t v = 0;
            for (uint64_t k = 0; k < n; ++k) {
              const uint64_t byte = uint8_t(bytes[at + (big_endian ? k : n - 1 - k)]);
              v = (v << 8) | byte;
            }
            at += n;
            return v;
          };
          for (const Element& e : elements)
            for (uint64_t i = 0; i < e.count; ++i)
              for (const Property& p : e.properties) {
                if (!p.list) {
                  if (at + p.item_bytes > bytes.size()) refuse_short(e, i);
                  at += p.item_bytes;
                  continue;
                }
                if (at + p.count_bytes > bytes.size()) refuse_short(e, i);
                const uint64_t count = read_uint(p.count_bytes);
                const uint64_t left = bytes.size() - at;
                if (count > left / std::max<uint64_t>(p.item_bytes, 1)) refuse_list(e, i, count, left);
                at += count * p.item_bytes;
              }
        } else {
          // One element per line, as assimp 5.2's ASCII reader takes them: it reads an element's
          // values from its own line whatever the line holds, so a line with values shifted in
          // from another (a mutated tube, found by fuzzing) gave it a list count of 10^10 and it
          // asked for 32 GB. So each line must hold exactly the values its element declares: a
          // list's count, then that many entries. Blank lines are refused too (the reader would
          // take one for an element).
          std::vector<std::pair<size_t, size_t>> tokens;  // [begin, end) of each value of the line
          // A line ends at "\n" (or "\r\n"); the reader also ends lines at '\r', '\f' and NUL
          // and skips some blank lines but not others, so those are refused: then it and this walk
          // see the same lines.
          auto next_line = [&](const Element& e, uint64_t i) {
            tokens.clear();
            if (at >= bytes.size()) return false;
            size_t end = bytes.find('\n', at);
            if (end == std::string::npos) end = bytes.size();
            size_t content_end = end;
            if (content_end > at && bytes[content_end - 1] == '\r') --content_end;
            for (size_t c = at; c < content_end; ++c)
              if (bytes[c] == '\r' || bytes[c] == '\f' || bytes[c] == '\v' || bytes[c] == '\0')
                throw InputError(path, "element '" + e.name + "' " + std::to_string(i),
                                 "its line holds a control character (byte " + std::to_string(int(uint8_t(bytes[c]))) +
                                     "; corrupt file)");
            for (size_t c = at; c < content_end;) {
              while (c < content_end && (bytes[c] == ' ' || bytes[c] == '\t')) ++c;
              const size_t begin = c;
              while (c < content_end && bytes[c] != ' ' && bytes[c] != '\t') ++c;
              if (c > begin) tokens.emplace_back(begin, c);
            }
            at = end + 1;
            return true;
          };
          auto element_error = [&](const Element& e, uint64_t i, const std::string& problem) {
            throw InputError(path, "element '" + e.name + "' " + std::to_string(i), problem);
          };
          for (const Element& e : elements)
            for (uint64_t i = 0; i < e.count; ++i) {
              if (!next_line(e, i)) refuse_short(e, i);
              size_t k = 0;  // next value of the line
              for (const Property& p : e.properties) {
                if (k == tokens.size())
                  element_error(e, i, "its line has " + std::to_string(tokens.size()) +
                                          " values, fewer than the header declares (corrupt file)");
                if (!p.list) {
                  ++k;
                  continue;
                }
                const std::string token = bytes.substr(tokens[k].first, tokens[k].second - tokens[k].first);
                if (token.size() > 18 || !std::all_of(token.begin(), token.end(), [](unsigned char c) { return std::isdigit(c); }))
                  element_error(e, i, "list count '" + printable(token.substr(0, 24)) + "' is not a whole number (corrupt file)");
                const uint64_t count = std::stoull(token);
                if (count > tokens.size() - k - 1)
                  element_error(e, i, "a list claims " + std::to_string(count) + " entries, but its line has only " +
                                          std::to_string(tokens.size() - k - 1) + " values after the count (corrupt file)");
                k += 1 + count;
              }
              if (k != tokens.size())
                element_error(e, i, "its line has " + std::to_string(tokens.size()) + " values, the header declares " +
                                        std::to_string(k) + " (corrupt file)");
            }
        }
        return;
      }
    }
    // No end_header in the first 64 KB (a real header is a few hundred bytes): assimp would
    // search the whole file for it and, on a corrupt one found by fuzzing (a 400-byte cube
    // whose "end_header" had bytes inserted), ran for minutes.
    throw InputError(path, "header", "no 'end_header' line in the first 64 KB: not a PLY header (corrupt file)");
  }
}

// The importer that assimp 5.2's Importer::ReadFile picks for `path`, by its rule: the one
// importer whose extension list holds the file's extension; if several do (.gltf: glTF 1 and
// glTF 2), the first whose signature check accepts the content; if none does, the first importer
// of all whose signature check accepts the content. That last fallback reads a file named .gltf
// whose content is PLY with the PLY reader, past the checks keyed to the name (a PLY header
// without end_header named .gltf hung assimp, found by fuzzing). So the reader is chosen here
// among the readers of the file's extension only, the content checks follow the reader, and a
// file that none of them recognises is refused. Returns -1 when no reader accepts the file;
// `extension_readers` then names the readers that were asked.
int choose_importer(Assimp::Importer& importer, const std::string& path, std::string* extension_readers) {
  const std::string name = lowercase(path);
  std::vector<int> by_extension;
  for (size_t i = 0; i < importer.GetImporterCount(); ++i) {
    std::set<std::string> extensions;
    importer.GetImporter(i)->GetExtensionList(extensions);
    for (const std::string& ext : extensions) {
      if (ext.size() + 1 > name.size()) continue;
      if (name.compare(name.size() - ext.size(), ext.size(), ext) == 0 && name[name.size() - ext.size() - 1] == '.') {
        by_extension.push_back(static_cast<int>(i));
        break;
      }
    }
  }
  if (by_extension.size() == 1) return by_extension[0];
  Assimp::IOSystem* io = importer.GetIOHandler();
  for (int i : by_extension)
    if (importer.GetImporter(static_cast<size_t>(i))->CanRead(path, io, true)) return i;
  for (int i : by_extension) {
    const aiImporterDesc* desc = importer.GetImporterInfo(static_cast<size_t>(i));
    *extension_readers += (extension_readers->empty() ? "" : ", ") + std::string(desc && desc->mName ? desc->mName : "?");
  }
  return -1;
}

// The extension our content checks know the chosen reader by (".stl", ".ply", ".off"), or "".
std::string checked_format(Assimp::Importer& importer, int index) {
  std::set<std::string> extensions;
  importer.GetImporter(static_cast<size_t>(index))->GetExtensionList(extensions);
  for (const char* known : {"stl", "ply", "off", "gltf"})
    if (extensions.count(known)) return std::string(".") + known;
  return "";
}

std::string importer_name(Assimp::Importer& importer, int index) {
  const aiImporterDesc* desc = importer.GetImporterInfo(static_cast<size_t>(index));
  return desc && desc->mName ? desc->mName : std::string("unknown");
}

struct Soup {
  std::vector<double> corners;  // corner positions, mm (ncorner x 3)
  ImportReport report;
  Eigen::Index first_bad_corner = -1;
  Vector3d bad_value = Vector3d::Zero();
  int64_t bad_corners = 0;
};

void gather(const aiScene& scene, const aiNode& node, const aiMatrix4x4& parent, Soup& soup) {
  const aiMatrix4x4 transform = parent * node.mTransformation;
  const bool moved = !transform.IsIdentity();
  for (unsigned m = 0; m < node.mNumMeshes; ++m) {
    if (node.mMeshes[m] >= scene.mNumMeshes) continue;
    const aiMesh& mesh = *scene.mMeshes[node.mMeshes[m]];
    ++soup.report.meshes;
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      if (face.mNumIndices == 1) { ++soup.report.dropped_points; continue; }
      if (face.mNumIndices == 2) { ++soup.report.dropped_lines; continue; }
      if (face.mNumIndices != 3) continue;  // aiProcess_Triangulate leaves none
      // aiProcess_ValidateDataStructure has refused out-of-range indices already.
      for (int k = 0; k < 3; ++k) {
        const aiVector3D& raw = mesh.mVertices[face.mIndices[k]];
        // Checked before the transform, which would smear one NaN over all three coordinates.
        if (!std::isfinite(raw.x) || !std::isfinite(raw.y) || !std::isfinite(raw.z)) {
          if (soup.bad_corners++ == 0) {
            soup.first_bad_corner = static_cast<Eigen::Index>(soup.corners.size() / 3);
            soup.bad_value = Vector3d(raw.x, raw.y, raw.z);
          }
        }
        const aiVector3D p = moved ? transform * raw : raw;
        soup.corners.insert(soup.corners.end(), {double(p.x), double(p.y), double(p.z)});
      }
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) gather(scene, *node.mChildren[c], transform, soup);
}

}  // namespace

bool is_supported_mesh_extension(const std::string& extension) {
  static const std::set<std::string> kSupported = {".stl", ".obj", ".ply", ".off", ".gltf", ".glb"};
  return kSupported.count(lowercase(extension)) > 0;
}

std::string supported_mesh_formats() { return "STL, OBJ, PLY, OFF and glTF 2 (.stl .obj .ply .off .gltf .glb)"; }

SurfaceMesh import_mesh(const std::string& path, ImportReport* report_out) {
  std::error_code error;
  const fs::file_status status = fs::status(path, error);
  if (error || !fs::exists(status)) throw InputError(path, "", "file not found");
  if (!fs::is_regular_file(status)) throw InputError(path, "", "not a regular file");
  const uint64_t size = fs::file_size(path, error);
  if (error) throw InputError(path, "", "cannot read the file size: " + error.message());
  if (size == 0) throw InputError(path, "", "file is empty");
  {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path, "", "cannot open the file for reading");
  }

  const std::string extension = lowercase(fs::path(path).extension().string());
  if (!is_supported_mesh_extension(extension))
    throw InputError(path, "",
                     (extension.empty() ? std::string("no file extension") : "unsupported format '" + extension + "'") +
                         ": vessel-prep reads " + supported_mesh_formats() +
                         " (the formats its input checks and fuzzing cover; assimp's other readers trust corrupt "
                         "files); convert the mesh to one of them, e.g. with assimp's 'assimp export'");
  Assimp::Importer importer;
  std::string extension_readers;
  const int reader = choose_importer(importer, path, &extension_readers);
  if (reader < 0 && !extension_readers.empty())
    throw InputError(path, "", "the content is not what the " + extension + " extension says: no reader of " +
                                   extension + " recognises it (" + extension_readers + ")");
  if (reader < 0)  // an assimp built without the reader of a supported format
    throw InputError(path, "", "cannot read it as a mesh (this assimp has no reader for " + extension + " files)");
  check_claimed_counts(path, checked_format(importer, reader), size);

  // No post-processing at first: assimp's validation calls a scene without meshes invalid,
  // and we want to say "no triangles" for that. Then validate (it refuses indices out of
  // range), and triangulate only if there are polygons, so that they can be counted.
  const aiScene* scene = importer.ReadFile(path, 0);
  auto assimp_error = [&importer]() {
    std::string message = importer.GetErrorString();
    while (!message.empty() && std::isspace(static_cast<unsigned char>(message.back()))) message.pop_back();
    return message.empty() ? std::string("no reader accepted the file") : message;
  };
  if (!scene) throw InputError(path, "", "cannot read it as a mesh (assimp: " + assimp_error() + ")");
  // The content checks above were for `reader`; assimp must have used it.
  if (importer.GetPropertyInteger("importerIndex", reader) != reader)
    throw std::logic_error("import_mesh: assimp read " + path + " with another reader than the one checked");
  if (scene->mNumMeshes == 0)
    throw InputError(path, "", "no triangles in the file (assimp found no mesh in it: is it a surface mesh?)");
  scene = importer.ApplyPostProcessing(aiProcess_ValidateDataStructure);
  if (!scene) throw InputError(path, "", "invalid mesh data (assimp: " + assimp_error() + ")");

  // Count the polygons before assimp splits them.
  ImportReport report;
  report.format = importer_name(importer, reader);
  for (unsigned m = 0; m < scene->mNumMeshes; ++m)
    for (unsigned f = 0; f < scene->mMeshes[m]->mNumFaces; ++f)
      if (scene->mMeshes[m]->mFaces[f].mNumIndices > 3) ++report.triangulated_polygons;
  if (report.triangulated_polygons > 0) scene = importer.ApplyPostProcessing(aiProcess_Triangulate);
  if (!scene) throw InputError(path, "", "cannot triangulate its polygons (assimp: " + assimp_error() + ")");

  Soup soup;
  soup.report = report;
  if (scene->mRootNode) gather(*scene, *scene->mRootNode, aiMatrix4x4(), soup);
  report = soup.report;
  const Eigen::Index ncorner = static_cast<Eigen::Index>(soup.corners.size() / 3);

  if (soup.bad_corners > 0)
    throw InputError(path, "triangle " + std::to_string(soup.first_bad_corner / 3),
                     "corner has a non-finite coordinate " + format_point(soup.bad_value) + " (" +
                         (soup.bad_corners == 1 ? std::string("the only such corner")
                                                : std::to_string(soup.bad_corners) + " such corners in the file") + ")");
  if (ncorner == 0) {
    std::string what = "no triangles in the file";
    if (report.dropped_points + report.dropped_lines > 0)
      what += " (only " + std::to_string(report.dropped_points) + " points and " +
              std::to_string(report.dropped_lines) + " lines)";
    throw InputError(path, "", what);
  }

  SurfaceMesh soup_mesh;
  soup_mesh.vertices = Eigen::Map<const MatrixX3d>(soup.corners.data(), ncorner, 3);
  soup_mesh.triangles.resize(ncorner / 3, 3);
  for (Eigen::Index i = 0; i < ncorner; ++i) soup_mesh.triangles(i / 3, i % 3) = static_cast<int32_t>(i);
  SurfaceMesh mesh = weld_vertices(soup_mesh);
  // weld_vertices keeps unused vertices; here every corner is used by its triangle.

  report.corners = ncorner;
  report.triangles = mesh.triangles.rows();
  report.vertices = mesh.vertices.rows();
  if (report.triangulated_polygons > 0)
    report.warnings.push_back("triangulated " + std::to_string(report.triangulated_polygons) +
                              " polygons of more than 3 corners");
  if (report.dropped_points > 0)
    report.warnings.push_back("dropped " + std::to_string(report.dropped_points) + " point primitives");
  if (report.dropped_lines > 0)
    report.warnings.push_back("dropped " + std::to_string(report.dropped_lines) + " line primitives");
  if (report.meshes > 1)
    report.warnings.push_back("merged " + std::to_string(report.meshes) + " meshes of the scene into one surface");
  if (report_out) *report_out = std::move(report);
  return mesh;
}

}  // namespace vessel::prep
