// Subcommands of vessel-bench. Each bench file defines one function and registers it with
// VESSEL_BENCH_COMMAND at namespace scope, e.g. in tools/bench_table1.cpp:
//
//   int run_table1(int argc, char** argv);  // argv[0] is the subcommand name
//   VESSEL_BENCH_COMMAND(table1, "Table 1 of the paper: time per update of each model", run_table1);
//
// vessel_bench_main.cpp dispatches `vessel-bench <name> [args...]` to the command of that name.
// The bench files are compiled into the executable itself (not a static library), so their
// registrars always run before main().
#pragma once

namespace vessel::bench {

struct BenchCommand {
  const char* name;  // subcommand, e.g. "table1"
  const char* help;  // one line for `vessel-bench --help`
  int (*run)(int argc, char** argv);  // argv[0] = name; returns the process exit code
};

// The registry: a fixed-capacity table filled before main() runs.
constexpr int kMaxBenchCommands = 32;
int bench_command_count();
const BenchCommand& bench_command(int index);
const BenchCommand* find_bench_command(const char* name);  // nullptr when unknown

// Adds a command; returns true (so it can initialise a namespace-scope constant).
bool register_bench_command(const BenchCommand& command);

}  // namespace vessel::bench

#define VESSEL_BENCH_CONCAT_INNER(a, b) a##b
#define VESSEL_BENCH_CONCAT(a, b) VESSEL_BENCH_CONCAT_INNER(a, b)
#define VESSEL_BENCH_COMMAND(name, help, function) VESSEL_BENCH_COMMAND_NAMED(name, #name, help, function)
// For a command name that is not an identifier, e.g. VESSEL_BENCH_COMMAND_NAMED(stable_dt, "stable-dt", ...).
#define VESSEL_BENCH_COMMAND_NAMED(id, name, help, function)                      \
  namespace {                                                                     \
  [[maybe_unused]] const bool VESSEL_BENCH_CONCAT(vessel_bench_registered_, id) = \
      ::vessel::bench::register_bench_command({name, help, &function});           \
  }
