// Replays every committed input of one fuzz target through its LLVMFuzzerTestOneInput (linked
// in from the target's source, built without libFuzzer): the seed corpus and every input that
// ever crashed (tests/fuzz/regressions/<target>/). A reader must answer each with success or a
// vessel::InputError (swallowed inside the target); any other exception fails the test, and a
// crash or sanitizer report (in the sanitizer build) kills it. Files ending in ".crashing" are
// known, still-open findings: they are listed in tests/README.md and skipped here until fixed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace {

namespace fs = std::filesystem;

std::vector<fs::path> inputs_in(const fs::path& folder) {
  std::vector<fs::path> files;
  if (!fs::is_directory(folder)) return files;
  for (const auto& entry : fs::directory_iterator(folder))
    if (entry.is_regular_file() && entry.path().extension() != ".crashing" && entry.path().filename() != ".gitkeep")
      files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

void replay(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  ASSERT_TRUE(in) << file;
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NO_THROW(LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size()))
      << "input " << file << " raised an exception other than vessel::InputError";
}

const fs::path kFuzzDir = fs::path(VESSEL_SOURCE_DIR) / "tests" / "fuzz";

TEST(VESSEL_FUZZ_SUITE, SeedCorpusIsPresentAndReadsCleanly) {
  const std::vector<fs::path> seeds = inputs_in(kFuzzDir / "corpus" / VESSEL_FUZZ_TARGET);
  ASSERT_GE(seeds.size(), 3u) << "seed corpus for " << VESSEL_FUZZ_TARGET << " is missing";
  for (const fs::path& f : seeds) replay(f);
}

TEST(VESSEL_FUZZ_SUITE, EveryInputThatEverCrashedNowGivesInputErrorOrReads) {
  for (const fs::path& f : inputs_in(kFuzzDir / "regressions" / VESSEL_FUZZ_TARGET)) replay(f);
}

}  // namespace
