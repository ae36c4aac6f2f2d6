// SHA-256, for recording the source file's identity in package metadata.
#pragma once

#include <string>
#include <string_view>

namespace vessel {

std::string sha256_hex(std::string_view bytes);
// Hashes a file's contents; throws InputError naming the file if it cannot be read.
std::string sha256_file_hex(const std::string& path);

}  // namespace vessel
