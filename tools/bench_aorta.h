// The real aorta for the benchmarks (table1, soak, haptic): a package named on the command line,
// or ../shared/data/vmtk/aorta-surface.stl prepped with the default prep options when the build
// has prep (VESSEL_BENCH_HAVE_PREP). Its material is replaced by the scenes' constants, so it is
// compared with the artificial vessel under the same material.
#pragma once

#include <optional>
#include <string>

#include "common/package.h"

namespace vessel::bench {

struct AortaSource {
  std::optional<Package> package;  // empty when skipped
  std::string skipped;             // why it was skipped, or "" when loaded
};

// `package_path` non-empty: read it (throws InputError on a bad file). Otherwise prep
// `data_dir`/vmtk/aorta-surface.stl if it exists and prep is built in. `who` prefixes the
// progress line on stderr ("aorta", "soak").
AortaSource load_aorta(const std::string& package_path, const std::string& data_dir, const char* who);

}  // namespace vessel::bench
