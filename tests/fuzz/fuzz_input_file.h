// Shared by the fuzz targets: the readers take a path, so each input is written to a file in
// /dev/shm (memory, no disk wear) named per process, with the extension the reader dispatches on.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace vessel::fuzz {

// Writes `size` bytes to /dev/shm/vessel_fuzz_<pid, 10 digits>.<extension> and returns the
// path. The fixed width keeps the path's length, and so the code paths taken, the same from one
// run to the next: with a fixed -seed the run is then repeatable.
inline std::string write_input_file(const uint8_t* data, size_t size, const std::string& extension) {
  char pid[16];
  std::snprintf(pid, sizeof pid, "%010d", static_cast<int>(::getpid()));
  const std::string path = std::string("/dev/shm/vessel_fuzz_") + pid + "." + extension;
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

}  // namespace vessel::fuzz
