#include "tools/bench_aorta.h"

#include <cstdio>
#include <filesystem>

#include "runtime/scenes.h"
#ifdef VESSEL_BENCH_HAVE_PREP
#include "prep/run_prep.h"
#endif

namespace vessel::bench {

AortaSource load_aorta(const std::string& package_path, const std::string& data_dir, const char* who) {
  AortaSource out;
  if (!package_path.empty()) {
    out.package = read_package(package_path);
  } else {
    const std::string stl = data_dir + "/vmtk/aorta-surface.stl";
    if (!std::filesystem::exists(stl)) {
      out.skipped = stl + " not found";
    } else {
#ifdef VESSEL_BENCH_HAVE_PREP
      std::fprintf(stderr, "%s: prepping %s with the default prep options...\n", who, stl.c_str());
      out.package = prep::run_prep(stl, prep::PrepOptions{}).package;
#else
      (void)who;
      out.skipped = "built without prep (VESSEL_BUILD_PREP=OFF); pass --aorta PACKAGE";
#endif
    }
  }
  if (out.package) out.package->material = runtime::scenes::scene_material();
  return out;
}

}  // namespace vessel::bench
