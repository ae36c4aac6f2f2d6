// Small formatting helpers shared by the mesh stage's messages (internal to prep/).
#pragma once

#include <cstdio>
#include <string>

#include "common/types.h"

namespace vessel::prep {

// "(12.345, -3.2, 104.7)": a point in mm for one-line messages (%.4g per coordinate).
inline std::string format_point(const Vector3d& p) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "(%.4g, %.4g, %.4g)", p.x(), p.y(), p.z());
  return buffer;
}

// "%.3g" of a number, for message text.
inline std::string format_number(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.3g", x);
  return buffer;
}

}  // namespace vessel::prep
