// vessel-bench: benchmarks of the runtime. `vessel-bench <command> [options]`; the commands
// register themselves (tools/bench_registry.h).
#include <cstdio>
#include <cstring>

#include "tools/bench_registry.h"

namespace vessel::bench {
namespace {

struct Registry {
  BenchCommand commands[kMaxBenchCommands];
  int count = 0;
};

// Function-local static: constructed on first use, so registrars in other translation units
// may run in any order.
Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

int bench_command_count() { return registry().count; }
const BenchCommand& bench_command(int index) { return registry().commands[index]; }

const BenchCommand* find_bench_command(const char* name) {
  for (int i = 0; i < registry().count; ++i)
    if (std::strcmp(registry().commands[i].name, name) == 0) return &registry().commands[i];
  return nullptr;
}

bool register_bench_command(const BenchCommand& command) {
  Registry& r = registry();
  if (r.count >= kMaxBenchCommands) {
    std::fprintf(stderr, "vessel-bench: too many commands, '%s' dropped\n", command.name);
    return false;
  }
  r.commands[r.count++] = command;
  return true;
}

}  // namespace vessel::bench

namespace {

void print_usage(std::FILE* out) {
  std::fprintf(out, "usage: vessel-bench <command> [options]   (vessel-bench <command> --help)\n\ncommands:\n");
  for (int i = 0; i < vessel::bench::bench_command_count(); ++i) {
    const auto& c = vessel::bench::bench_command(i);
    std::fprintf(out, "  %-12s %s\n", c.name, c.help);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    print_usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const vessel::bench::BenchCommand* command = vessel::bench::find_bench_command(argv[1]);
  if (!command) {
    std::fprintf(stderr, "vessel-bench: unknown command '%s'\n\n", argv[1]);
    print_usage(stderr);
    return 2;
  }
  return command->run(argc - 1, argv + 1);
}
