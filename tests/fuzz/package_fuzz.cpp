// libFuzzer target: vessel::read_package on arbitrary bytes. Any vessel::InputError is the
// expected answer to bad input; a crash, hang, sanitizer report or other exception is a finding.
#include <cstdint>
#include <cstdio>

#include "common/error.h"
#include "common/package.h"
#include "tests/fuzz/fuzz_input_file.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = vessel::fuzz::write_input_file(data, size, "vpkg");
  try {
    const vessel::Package package = vessel::read_package(path);
    // A package that reads must also pass the in-memory validation the writer applies.
    vessel::validate_package(package, path);
    vessel::read_package_table(path);
  } catch (const vessel::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
