// Strict check of an ASCII OFF file before assimp reads it.
#pragma once

#include <cstdint>
#include <string>

namespace vessel::prep {

// Throws vessel::InputError naming `path`, the line and the problem unless the file is an
// OFF file in the canonical layout that assimp 5.2's reader parses the way it is meant:
//   keyword (OFF, COFF, NOFF or CNOFF), alone or followed by the counts on its line;
//   "nvertex nface nedge": exactly three whole numbers on one line, nvertex and nface > 0;
//   nvertex vertex lines of at least 3 numbers (+3 normal components for N, +1 colour for C);
//   nface face lines "k i1 .. ik" with 3 <= k <= 9 and every index < nvertex (colours may follow).
// Blank and '#' lines are allowed before the first vertex, and no data line may hold a NUL byte
// or exceed 4000 characters. `size` is the file's size in bytes (counts it cannot hold are
// refused before anything is read). Why so strict: assimp's reader takes the counts as the
// next three tokens wherever they are, takes every later non-empty line ('#' lines included)
// as data, and trusts what it reads; fuzzing found two SEGVs inside it (a corrupt face line,
// and a counts line of one number).
void validate_off_text(const std::string& path, uint64_t size);

}  // namespace vessel::prep
