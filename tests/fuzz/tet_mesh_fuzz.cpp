// libFuzzer target: vessel::prep::read_tet_mesh. The first byte picks the format (byte % 2:
// vtu, msh), the rest is the file. Any vessel::InputError is fine; a crash, hang, sanitizer
// report or other exception type is a finding.
#include <cstdint>
#include <cstdio>

#include "common/error.h"
#include "prep/read_tet_mesh.h"
#include "tests/fuzz/fuzz_input_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string path = vessel::fuzz::write_input_file(data + 1, size - 1, data[0] % 2 == 0 ? "vtu" : "msh");
  try {
    vessel::prep::ReadTetMeshReport report;
    vessel::prep::read_tet_mesh(path, &report);
  } catch (const vessel::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
