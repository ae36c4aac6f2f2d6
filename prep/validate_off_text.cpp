#include "prep/validate_off_text.h"

#include <charconv>
#include <fstream>
#include <string_view>
#include <vector>

#include "common/error.h"

namespace vessel::prep {
namespace {

// assimp's OFF reader ends a line at '\n', '\r' or '\f' and separates values by ' ' or '\t' only.
bool is_line_end(char c) { return c == '\n' || c == '\r' || c == '\f'; }
bool is_separator(char c) { return c == ' ' || c == '\t'; }

constexpr size_t kMaxDataLine = 4000;  // assimp copies a line into a 4096-byte buffer and splits longer ones
constexpr uint64_t kMaxCorners = 9;    // assimp drops a face of more corners without a word

// A token as shown in a message: at most 24 characters, unprintable bytes as '?'.
std::string shown(std::string_view token) {
  std::string out(token.substr(0, 24));
  for (char& c : out)
    if (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) c = '?';
  return token.size() > 24 ? out + "..." : out;
}

// The values of a line up to a '#' comment.
void split_values(std::string_view line, std::vector<std::string_view>& values) {
  values.clear();
  size_t at = 0;
  while (at < line.size()) {
    while (at < line.size() && is_separator(line[at])) ++at;
    if (at == line.size() || line[at] == '#') return;
    const size_t begin = at;
    while (at < line.size() && !is_separator(line[at])) ++at;
    values.push_back(line.substr(begin, at - begin));
  }
}

bool whole_number(std::string_view token, uint64_t* value) {
  if (token.empty() || token.size() > 18) return false;
  for (char c : token)
    if (c < '0' || c > '9') return false;
  std::from_chars(token.data(), token.data() + token.size(), *value);
  return true;
}

bool real_number(std::string_view token) {
  if (!token.empty() && token[0] == '+') token.remove_prefix(1);
  double value = 0;
  const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), value);
  return !token.empty() && end == token.data() + token.size() && error != std::errc::invalid_argument;
}

}  // namespace

void validate_off_text(const std::string& path, uint64_t size) {
  std::string text(size, '\0');
  {
    std::ifstream in(path, std::ios::binary);
    in.read(text.data(), static_cast<std::streamsize>(size));
    text.resize(static_cast<size_t>(in.gcount()));
  }

  enum class Stage { kKeyword, kCounts, kVertices, kFaces };
  Stage stage = Stage::kKeyword;
  bool normals = false, colours = false;
  uint64_t nvertex = 0, nface = 0, vertices_seen = 0, faces_seen = 0;
  uint64_t line_number = 1;
  std::vector<std::string_view> values;

  auto fail = [&](const std::string& problem) { throw InputError(path, "line " + std::to_string(line_number), problem); };
  auto read_counts = [&]() {
    uint64_t counts[3] = {0, 0, 0};
    if (values.size() != 3 || !whole_number(values[0], &counts[0]) || !whole_number(values[1], &counts[1]) ||
        !whole_number(values[2], &counts[2])) {
      std::string found;
      for (size_t k = 0; k < values.size() && k < 4; ++k) found += (k ? " " : "") + shown(values[k]);
      fail("the counts line must be three whole numbers 'nvertex nface nedge', found '" + found + "'");
    }
    nvertex = counts[0];
    nface = counts[1];
    if (nvertex == 0) fail("the header claims no vertices");
    if (nface == 0) fail("the header claims no faces");
    // Each vertex takes at least "0 0 0\n" (6 bytes), each face at least "3 0 1 2\n" (8 bytes).
    const uint64_t need = nvertex * 6 + nface * 8;
    if (need > size)
      throw InputError(path, "header",
                       "claims " + std::to_string(nvertex) + " vertices and " + std::to_string(nface) +
                           " faces, which need at least " + std::to_string(need) + " bytes, but the file has only " +
                           std::to_string(size) + " bytes (truncated or corrupt file)");
    stage = Stage::kVertices;
  };

  size_t at = 0;
  while (at < text.size()) {
    size_t end = at;
    while (end < text.size() && !is_line_end(text[end]) && text[end] != '\0') ++end;
    if (end < text.size() && text[end] == '\0') fail("holds a NUL byte (an OFF file is text; binary OFF is not supported)");
    const std::string_view line(text.data() + at, end - at);
    split_values(line, values);

    // Before the first vertex, blank and comment lines are skipped (as assimp does).
    bool header_line = values.empty() && (stage != Stage::kVertices || vertices_seen == 0) && stage != Stage::kFaces;
    if (stage == Stage::kKeyword || stage == Stage::kCounts) {
      if (!values.empty()) {
        header_line = true;
        if (stage == Stage::kKeyword) {
          const std::string_view keyword = values[0];
          if (keyword != "OFF" && keyword != "COFF" && keyword != "NOFF" && keyword != "CNOFF")
            fail("expected the keyword OFF (or COFF, NOFF, CNOFF), found '" + shown(keyword) + "'");
          colours = keyword[0] == 'C';
          normals = keyword.find('N') != std::string_view::npos;
          values.erase(values.begin());
          stage = Stage::kCounts;
          if (!values.empty()) read_counts();
        } else {
          read_counts();
        }
      }
    }
    const bool data_line = !header_line;
    if (data_line && line.size() > kMaxDataLine)
      fail("line is longer than " + std::to_string(kMaxDataLine) + " characters");
    if (data_line && stage == Stage::kVertices) {
      const size_t need = 3 + (normals ? 3 : 0) + (colours ? 1 : 0);
      if (values.empty() && line.find('#') != std::string_view::npos)
        fail("a comment line inside the vertex list (vertex " + std::to_string(vertices_seen) +
             "): the reader would take it for a vertex");
      size_t numbers = 0;
      while (numbers < values.size() && real_number(values[numbers])) ++numbers;
      if (numbers < need)
        fail("vertex " + std::to_string(vertices_seen) + " needs " + std::to_string(need) + " numbers, found " +
             std::to_string(numbers) + (numbers < values.size() ? " before '" + shown(values[numbers]) + "'" : ""));
      if (++vertices_seen == nvertex) stage = Stage::kFaces;
    } else if (data_line) {  // a face line
      const std::string face = "face " + std::to_string(faces_seen);
      if (values.empty())
        fail(line.find('#') != std::string_view::npos
                 ? "a comment line inside the face list (" + face + "): the reader would take it for a face"
                 : "a blank line inside the face list (" + face + "): the reader would take it for a face");
      uint64_t corners = 0;
      if (!whole_number(values[0], &corners))
        fail(face + ": corner count '" + shown(values[0]) + "' is not a whole number");
      if (corners < 3) fail(face + ": a face needs at least 3 corners, this one has " + std::to_string(corners));
      if (corners > kMaxCorners)
        fail(face + ": " + std::to_string(corners) + " corners; faces of more than " + std::to_string(kMaxCorners) +
             " corners are not supported");
      if (corners > values.size() - 1)
        fail(face + ": claims " + std::to_string(corners) + " corners but the line has " +
             std::to_string(values.size() - 1) + " values");
      for (uint64_t k = 1; k <= corners; ++k) {
        uint64_t index = 0;
        if (!whole_number(values[k], &index))
          fail(face + ": vertex index '" + shown(values[k]) + "' is not a whole number");
        if (index >= nvertex)
          fail(face + ": vertex index " + std::to_string(index) + " is out of range (" + std::to_string(nvertex) +
               " vertices)");
      }
      if (++faces_seen == nface) return;  // what follows the last face is never read
    }
    // Past the line end(s); a run of them is one break for the reader, but each '\n' (or a lone
    // '\r') is a line for the messages.
    at = end;
    while (at < text.size() && is_line_end(text[at])) {
      if (text[at] == '\n' || (text[at] == '\r' && (at + 1 == text.size() || text[at + 1] != '\n'))) ++line_number;
      ++at;
    }
  }
  switch (stage) {
    case Stage::kKeyword: throw InputError(path, "", "no OFF keyword: the file holds only blank or comment lines");
    case Stage::kCounts: throw InputError(path, "header", "no counts line 'nvertex nface nedge' after the keyword");
    case Stage::kVertices:
      throw InputError(path, "", "truncated: the header claims " + std::to_string(nvertex) + " vertices, the file has " +
                                     std::to_string(vertices_seen));
    case Stage::kFaces:
      throw InputError(path, "", "truncated: the header claims " + std::to_string(nface) + " faces, the file has " +
                                     std::to_string(faces_seen));
  }
}

}  // namespace vessel::prep
