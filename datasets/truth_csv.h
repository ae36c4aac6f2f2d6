// The true centerline as CSV, in the format of `vessel-inspect --centerline-csv`: a header line
// `branch,x,y,z,radius`, then one row per sample in order along each branch (branch index from
// 0, coordinates and radius in mm), so the truth and prep's result can be compared directly.
#pragma once

#include <string>

#include "datasets/synthetic_vessels.h"

namespace vessel::datasets {

std::string format_centerline_csv(const TrueCenterline& truth);

// Written atomically; throws InputError naming `path` on failure.
void write_centerline_csv(const std::string& path, const TrueCenterline& truth);

}  // namespace vessel::datasets
