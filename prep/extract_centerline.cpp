#include "prep/extract_centerline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>
#include <Eigen/Geometry>

#include "common/error.h"
#include "prep/refine_centerline.h"
#include "prep/trace_skeleton.h"

namespace vessel::prep {

namespace {

std::string fmt(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

CenterlineSection extract_centerline(const DistanceField& field, const CenterlineCaps& caps,
                                     const CenterlineOptions& options, CenterlineReport* report) {
  const std::string& file = options.source_name;
  CenterlineReport rep;
  auto t0 = std::chrono::steady_clock::now();
  const skeleton::VoxelSkeleton sk = skeleton::trace_skeleton(field, caps, options);
  rep.skeleton_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double h = field.voxel_size();
  rep.voxel_size_mm = h;
  rep.interior_voxels = sk.interior_voxels;
  rep.rejected_spurs = sk.rejected_spurs;
  rep.median_elongation = sk.median_elongation;

  // Output spacing: 0.5 mm, or a quarter of the thinnest branch's radius if smaller.
  double thinnest = field.max_interior_distance();
  for (const skeleton::SkeletonBranch& b : sk.branches) thinnest = std::min(thinnest, median(b.dbf));
  double spacing = options.spacing_mm;
  if (!(spacing > 0.0)) spacing = std::min(0.5, 0.25 * std::max(thinnest, h));
  rep.spacing_mm = spacing;

  t0 = std::chrono::steady_clock::now();
  CenterlineSection cl = refine_centerline(field, sk, spacing);
  rep.refine_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Checks on the result.
  double total = 0.0, rmax = 0.0, rmin = std::numeric_limits<double>::infinity();
  for (int32_t b = 0; b < cl.branch_count(); ++b) {
    std::vector<double> r;
    for (int32_t k = cl.branch_offsets[b]; k < cl.branch_offsets[b + 1]; ++k) {
      const int32_t p = cl.branch_points[k];
      r.push_back(cl.radius[p]);
      if (k > cl.branch_offsets[b])
        total += (cl.points.row(p) - cl.points.row(cl.branch_points[k - 1])).norm();
    }
    const double rb = median(r);
    if (rb < h)
      throw InputError(file, "centerline",
                       "branch " + std::to_string(b) + " (radius ~" + fmt(rb) +
                           " mm) is thinner than two voxels of " + fmt(h) + " mm: use --voxel-size " +
                           fmt(rb / 8.0));
  }
  Eigen::Index thinnest_point = 0;
  for (Eigen::Index i = 0; i < cl.radius.size(); ++i) {
    rmax = std::max(rmax, cl.radius[i]);
    if (cl.radius[i] < rmin) {
      rmin = cl.radius[i];
      thinnest_point = i;
    }
  }
  // Anywhere thinner than two voxels (a neck the voxels resolve by luck, one voxel wide).
  if (rmin < h) {
    const Vector3d p = cl.points.row(thinnest_point);
    throw InputError(file, "centerline",
                     "the vessel is thinner than two voxels of " + fmt(h) + " mm at (" + fmt(p.x()) +
                         ", " + fmt(p.y()) + ", " + fmt(p.z()) + ") (radius " + fmt(rmin) +
                         " mm): use --voxel-size " + fmt(rmin / 2.0) + " or smaller");
  }
  if (total < options.min_length_over_radius * rmax)
    throw InputError(file, "centerline",
                     "no tube-like structure: the centerline is " + fmt(total) + " mm long, only " +
                         fmt(total / rmax) + " times its largest radius (" + fmt(rmax) + " mm)");

  rep.end_points = static_cast<int32_t>(cl.end_points.size());
  rep.junctions = static_cast<int32_t>(cl.junctions.size());
  rep.branches = cl.branch_count();
  rep.points = static_cast<int32_t>(cl.points.rows());
  for (Eigen::Index i = 0; i < cl.end_kind.size(); ++i) rep.free_ends += cl.end_kind[i] == 2;
  rep.total_length_mm = total;
  rep.min_radius_mm = rmin;
  rep.max_radius_mm = rmax;
  if (report) *report = rep;
  return cl;
}

}  // namespace vessel::prep
