// libFuzzer target: vessel::prep::import_mesh. The first byte picks the format (byte % 5: stl,
// obj, ply, off, gltf), the rest is the file. Any vessel::InputError is fine; a crash, hang,
// sanitizer report or other exception type is a finding.
#include <cstdint>
#include <cstdio>

#include "common/error.h"
#include "prep/import_mesh.h"
#include "tests/fuzz/fuzz_input_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  static const char* const extensions[] = {"stl", "obj", "ply", "off", "gltf"};
  const std::string path = vessel::fuzz::write_input_file(data + 1, size - 1, extensions[data[0] % 5]);
  try {
    vessel::prep::ImportReport report;
    vessel::prep::import_mesh(path, &report);
  } catch (const vessel::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
