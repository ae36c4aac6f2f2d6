// Shared by the fuzz targets: the readers take a path, so each input is written to a file in
// /dev/shm (memory, no disk wear) named per process, with the extension the reader dispatches on.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace vessel::fuzz {

// Writes `size` bytes to /dev/shm/vessel_fuzz_<pid>.<extension> and returns the path.
inline std::string write_input_file(const uint8_t* data, size_t size, const std::string& extension) {
  const std::string path = "/dev/shm/vessel_fuzz_" + std::to_string(::getpid()) + "." + extension;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace vessel::fuzz
