// Runs one of the project's command-line tools as a user does (a subprocess with a time limit)
// and collects what it printed. For the tool tests; VESSEL_BINARY_DIR is the build folder.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace vessel::test {

inline std::string read_all(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

struct ToolRun {
  int exit_code = -1;  // 124 = killed by `timeout`
  std::string out, err;
};

// `tool` is the program's name under tools/ (e.g. "vessel-run"); `dir` holds out.txt and err.txt.
inline ToolRun run_tool(const std::string& tool, const std::string& args, const std::filesystem::path& dir,
                        int timeout_s = 300) {
  const std::string cmd = "timeout " + std::to_string(timeout_s) + " " + std::string(VESSEL_BINARY_DIR) + "/tools/" +
                          tool + " " + args + " > " + (dir / "out.txt").string() + " 2> " + (dir / "err.txt").string();
  const int rc = std::system(cmd.c_str());
  ToolRun r;
  EXPECT_TRUE(WIFEXITED(rc)) << tool << " " << args << ": killed by a signal";
  r.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  r.out = read_all(dir / "out.txt");
  r.err = read_all(dir / "err.txt");
  return r;
}

}  // namespace vessel::test
