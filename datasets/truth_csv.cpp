#include "datasets/truth_csv.h"

#include <cstdio>

#include "common/atomic_file.h"

namespace vessel::datasets {

std::string format_centerline_csv(const TrueCenterline& truth) {
  std::string out = "branch,x,y,z,radius\n";
  char line[160];
  for (size_t b = 0; b < truth.branches.size(); ++b) {
    const TrueBranch& branch = truth.branches[b];
    for (Eigen::Index i = 0; i < branch.points.rows(); ++i) {
      const int n = std::snprintf(line, sizeof(line), "%zu,%.12g,%.12g,%.12g,%.12g\n", b, branch.points(i, 0),
                                  branch.points(i, 1), branch.points(i, 2), branch.radius(i));
      out.append(line, size_t(n));
    }
  }
  return out;
}

void write_centerline_csv(const std::string& path, const TrueCenterline& truth) {
  write_file_atomically(path, format_centerline_csv(truth));
}

}  // namespace vessel::datasets
