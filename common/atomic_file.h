// Atomic file output: write everything to a temporary file in the target's folder, flush and
// fsync it, then rename it over the target. An interrupted write never leaves a half-written
// file at the target path, and a previous file there survives intact.
#pragma once

#include <string>
#include <string_view>

namespace vessel {

// Writes `bytes` to `path` atomically. Throws InputError naming `path` on any failure, after
// removing the temporary file.
void write_file_atomically(const std::string& path, std::string_view bytes);

}  // namespace vessel
