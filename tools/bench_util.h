// Small helpers shared by the vessel-bench commands: the machine's load, thread CPU time and
// percentiles of per-update times.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <stdexcept>
#include <string>
#include <vector>

#include "runtime/model.h"

namespace vessel::bench {

// The 1-minute load average (other processes share the cores), or -1 when unknown.
inline double load_average() {
  double load = -1;
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &load) != 1) load = -1;
    std::fclose(f);
  }
  return load;
}

// CPU time of the calling thread, µs: unlike wall time, not charged for other processes' slices.
inline double thread_cpu_us() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) * 1e6 + double(t.tv_nsec) * 1e-3;
}

// The p-quantile (0..1) of v by the nearest rank; 0 for an empty v.
inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, size_t(std::floor(p * double(v.size() - 1) + 0.5)));
  return v[k];
}

// --cg-product NAME (ModelOptions::cg_product).
inline runtime::CgProduct parse_cg_product(const std::string& name) {
  if (name == "automatic") return runtime::CgProduct::automatic;
  if (name == "matrix-free") return runtime::CgProduct::matrix_free;
  if (name == "assembled") return runtime::CgProduct::assembled;
  throw std::runtime_error("--cg-product: unknown '" + name + "' (automatic, matrix-free, assembled)");
}

}  // namespace vessel::bench
