#include "prep/refine_centerline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>
#include <Eigen/Geometry>

namespace vessel::prep {

namespace {

using Polyline = std::vector<Vector3d>;

std::vector<double> arc_lengths(const Polyline& p) {
  std::vector<double> s(p.size(), 0.0);
  for (size_t i = 1; i < p.size(); ++i) s[i] = s[i - 1] + (p[i] - p[i - 1]).norm();
  return s;
}

Vector3d point_at(const Polyline& p, const std::vector<double>& s, double t) {
  if (t <= 0.0) return p.front();
  if (t >= s.back()) return p.back();
  const size_t i = static_cast<size_t>(std::upper_bound(s.begin(), s.end(), t) - s.begin());
  const double seg = s[i] - s[i - 1];
  const double w = seg > 0.0 ? (t - s[i - 1]) / seg : 0.0;
  return (1.0 - w) * p[i - 1] + w * p[i];
}

// Uniform by arc length, max(1, round(L / spacing)) segments, both ends kept.
Polyline resample(const Polyline& p, double spacing) {
  if (p.size() < 2) return p;
  const std::vector<double> s = arc_lengths(p);
  if (!(s.back() > 0.0)) return {p.front(), p.back()};
  const int n = std::max(1, static_cast<int>(std::lround(s.back() / spacing)));
  Polyline out(static_cast<size_t>(n) + 1);
  for (int i = 0; i <= n; ++i) out[static_cast<size_t>(i)] = point_at(p, s, s.back() * i / n);
  out.front() = p.front();
  out.back() = p.back();
  return out;
}

// Gaussian smoothing by arc length (sigma, mm), end points fixed.
Polyline gaussian_smooth(const Polyline& p, double sigma) {
  if (p.size() < 3 || !(sigma > 0.0)) return p;
  const std::vector<double> s = arc_lengths(p);
  Polyline out = p;
  for (size_t i = 1; i + 1 < p.size(); ++i) {
    // Window shrunk near the ends so that the ends do not pull the curve.
    const double w = std::min({3.0 * sigma, s[i], s.back() - s[i]});
    Vector3d sum = Vector3d::Zero();
    double wsum = 0.0;
    for (size_t j = i; j-- > 0 && s[i] - s[j] <= w;) {
      const double g = std::exp(-0.5 * std::pow((s[i] - s[j]) / sigma, 2));
      sum += g * p[j];
      wsum += g;
    }
    for (size_t j = i; j < p.size() && s[j] - s[i] <= w; ++j) {
      const double g = std::exp(-0.5 * std::pow((s[j] - s[i]) / sigma, 2));
      sum += g * p[j];
      wsum += g;
    }
    out[i] = sum / wsum;
  }
  return out;
}

// Unit tangent at i: the chord between the points about `half` mm before and after.
Vector3d tangent_at(const Polyline& p, const std::vector<double>& s, size_t i, double half) {
  const Vector3d a = point_at(p, s, s[i] - half), b = point_at(p, s, s[i] + half);
  Vector3d t = b - a;
  if (!(t.norm() > 0.0)) t = p.back() - p.front();
  return t.normalized();
}

// Where the search may stay close to: the objective becomes distance − weight |y − anchor|².
// The distance falls with slope 1 away from the medial axis of a round section, so a weight
// below 1 / (2 |axis − anchor|) leaves that maximum exactly where it is; along a flat ridge (a
// flattened section, where the distance barely changes) it picks the ridge point nearest the
// anchor instead of wherever the search happened to stop.
// Weight of the anchor, x 1/radius: leaves a round section's axis alone while the anchor is
// within 2 radii of it (1 / (2 * 0.25 * 2 r) = 1/r).
constexpr double kRidgeAnchorWeight = 1.0;

struct SearchAnchor {
  Vector3d point = Vector3d::Zero();
  double weight = 0.0;  // 1/mm
};

// Pattern search for the maximum of the exact distance over p0 + span(dirs).
template <size_t N>
Vector3d pattern_search(const DistanceField& field, const Vector3d& p0,
                        const std::array<Vector3d, N>& dirs, double max_move, const SearchAnchor& anchor = {}) {
  const double h = field.voxel_size();
  auto objective = [&](const Vector3d& y) {
    return field.surface_distance(y) - anchor.weight * (y - anchor.point).squaredNorm();
  };
  Vector3d x = p0;
  double fx = objective(x);
  double step = h;
  for (int it = 0; it < 200 && step > h / 256.0; ++it) {
    Vector3d best = x;
    double fbest = fx;
    for (const Vector3d& d : dirs) {
      const Vector3d y = x + step * d;
      if ((y - p0).norm() > max_move) continue;
      const double fy = objective(y);
      if (fy > fbest + 1e-12 * h) {
        fbest = fy;
        best = y;
      }
    }
    if (fbest > fx) {
      x = best;
      fx = fbest;
    } else {
      step *= 0.5;
    }
  }
  return x;
}

// How far back from a free end to trim: the tip voxel lies on the end's rim, where the
// distance field is that of the end, not of the tube. Walking in from the tip, trim until
// the arc length reaches 2.5 x the largest DBF met so far (+ 2 voxels): for a flat end of
// radius r that is ~1.5 r deep on the axis, past the end's influence (r).
double free_end_trim(const std::vector<Vector3d>& pts, const std::vector<double>& dbf, bool from_front,
                     double h) {
  const size_t n = pts.size();
  double arc = 0.0, running = 0.0;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = from_front ? k : n - 1 - k;
    if (k > 0) {
      const size_t j = from_front ? i - 1 : i + 1;
      arc += (pts[i] - pts[j]).norm();
    }
    running = std::max(running, dbf[i]);
    if (arc >= 2.5 * running + 2.0 * h) return arc;
  }
  return std::numeric_limits<double>::infinity();
}

// Radius of a cap: the exact distance along the cap's axis line stops growing like the depth
// (min(depth, r) for a flat cap on a tube) once the depth passes the radius.
double cap_radius(const DistanceField& field, const Vector3d& centre, const Vector3d& normal) {
  const double h = field.voxel_size();
  double best = 0.0;
  for (double t = h; t < 4.0 * field.max_interior_distance() + 4.0 * h; t += 0.5 * h) {
    const Vector3d q = centre - t * normal;
    if (!field.inside(q)) break;
    const double d = field.surface_distance(q);
    best = std::max(best, d);
    if (d < 0.8 * t) return d;
  }
  return std::max(best, h);
}

// The end of a polyline as a quadratic in arc length t from its last point (t > 0 beyond it):
// p(t) = a + b t + c t^2, fitted by least squares to the points within `length` of the end.
struct EndCurve {
  Vector3d a = Vector3d::Zero(), b = Vector3d::UnitX(), c = Vector3d::Zero();
  Vector3d at(double t) const { return a + t * b + t * t * c; }
  Vector3d tangent(double t) const { return (b + 2.0 * t * c).normalized(); }
};

EndCurve fit_end_curve(const Polyline& p, double length, const Vector3d& fallback) {
  EndCurve e;
  e.a = p.back();
  e.b = fallback.normalized();
  if (p.size() < 2) return e;
  const std::vector<double> s = arc_lengths(p);
  std::vector<double> t;
  std::vector<Vector3d> q;
  for (size_t i = p.size(); i-- > 0 && s.back() - s[i] <= length;) {
    t.push_back(s[i] - s.back());
    q.push_back(p[i]);
  }
  if (t.size() < 2) {  // the last segment alone: a line
    e.b = (p.back() - p[p.size() - 2]).normalized();
    return e;
  }
  // Normal equations of [1 t t^2] (a line if too few points or too short a stretch).
  const bool quadratic = t.size() >= 4 && -t.back() > 1e-9;
  const int m = quadratic ? 3 : 2;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();  // rows: coefficient, columns: xyz
  for (size_t i = 0; i < t.size(); ++i) {
    const double basis[3] = {1.0, t[i], t[i] * t[i]};
    for (int r = 0; r < m; ++r) {
      for (int c = 0; c < m; ++c) A(r, c) += basis[r] * basis[c];
      B.row(r) += basis[r] * q[i].transpose();
    }
  }
  Eigen::Matrix3d X = Eigen::Matrix3d::Zero();
  X.topRows(m) = A.topLeftCorner(m, m).ldlt().solve(B.topRows(m));
  if (!X.allFinite() || !(X.row(1).norm() > 0.0)) {
    e.b = (p.back() - p[p.size() - 2]).normalized();
    return e;
  }
  // Re-anchor at the last point, with a unit tangent (t stays ~arc length).
  const double speed = X.row(1).norm();
  e.a = p.back();
  e.b = X.row(1).transpose() / speed;
  e.c = X.row(2).transpose() / (speed * speed);
  return e;
}

// Parameter where the curve leaves the surface (bisection on the trilinear field).
double curve_exit(const DistanceField& field, const EndCurve& curve, double limit) {
  const double h = field.voxel_size();
  double a = 0.0, b = -1.0;
  for (double t = 0.25 * h; t <= limit; t += 0.25 * h) {
    if (field.signed_distance(curve.at(t)) >= 0.0) {
      b = t;
      break;
    }
    a = t;
  }
  if (b < 0.0) return a;
  for (int it = 0; it < 40; ++it) {
    const double m = 0.5 * (a + b);
    (field.signed_distance(curve.at(m)) >= 0.0 ? b : a) = m;
  }
  return 0.5 * (a + b);
}

enum class EndType { junction, cap, free };

struct EndInfo {
  EndType type = EndType::junction;
  Vector3d position = Vector3d::Zero();  // junction centre or cap centre, mm
  Vector3d normal = Vector3d::Zero();    // cap normal
  double radius = 0.0;                   // junction or cap radius, mm
};

}  // namespace

namespace {

Vector3d maximize_in_normal_plane_near(const DistanceField& field, const Vector3d& p, const Vector3d& tangent,
                                       double max_move, const SearchAnchor& anchor) {
  const Vector3d t = tangent.normalized();
  const Vector3d u = t.unitOrthogonal(), v = t.cross(u);
  std::array<Vector3d, 8> dirs;
  for (int k = 0; k < 8; ++k) {
    const double phi = M_PI * k / 4.0;
    dirs[static_cast<size_t>(k)] = std::cos(phi) * u + std::sin(phi) * v;
  }
  return pattern_search(field, p, dirs, max_move, anchor);
}

}  // namespace

Vector3d maximize_in_normal_plane(const DistanceField& field, const Vector3d& p,
                                  const Vector3d& tangent, double max_move) {
  return maximize_in_normal_plane_near(field, p, tangent, max_move, {});
}

Vector3d maximize_in_space(const DistanceField& field, const Vector3d& p, double max_move) {
  std::array<Vector3d, 26> dirs;
  int k = 0;
  for (int dx = -1; dx <= 1; ++dx)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dz = -1; dz <= 1; ++dz)
        if (dx || dy || dz) dirs[static_cast<size_t>(k++)] = Vector3d(dx, dy, dz).normalized();
  return pattern_search(field, p, dirs, max_move);
}

double in_plane_radius(const DistanceField& field, const Vector3d& p, const Vector3d& tangent) {
  const double h = field.voxel_size();
  const Vector3d t = tangent.normalized();
  const Vector3d u = t.unitOrthogonal(), v = t.cross(u);
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 16; ++k) {
    const double phi = M_PI * k / 8.0;
    const Vector3d d = std::cos(phi) * u + std::sin(phi) * v;
    double s = 0.0;
    for (int it = 0; it < 400 && s < best; ++it) {
      const double dist = field.surface_distance(p + s * d);
      if (dist < 1e-3 * h) break;
      s += dist;
    }
    best = std::min(best, s);
  }
  return best;
}

CenterlineSection refine_centerline(const DistanceField& field,
                                    const skeleton::VoxelSkeleton& sk, double spacing) {
  const double h = field.voxel_size();
  const size_t nnode = sk.nodes.size();

  // Node geometry: junctions moved to the centre of their largest inscribed sphere, caps at
  // their centres (with their radius), free ends found per branch below.
  std::vector<EndInfo> node_info(nnode);
  for (size_t n = 0; n < nnode; ++n) {
    const skeleton::SkeletonNode& node = sk.nodes[n];
    EndInfo& e = node_info[n];
    if (node.end < 0) {
      e.type = EndType::junction;
      e.position = maximize_in_space(field, node.position, 0.5 * node.dbf + h);
      e.radius = field.surface_distance(e.position);
    } else {
      const skeleton::SkeletonEnd& end = sk.ends[static_cast<size_t>(node.end)];
      if (end.cap >= 0) {
        e.type = EndType::cap;
        e.position = end.position;
        e.normal = end.normal;
        e.radius = cap_radius(field, end.position, end.normal);
      } else {
        e.type = EndType::free;
      }
    }
  }

  std::vector<int32_t> node_point(nnode, -1);
  std::vector<Vector3d> points;
  std::vector<double> radius;
  std::vector<std::vector<int32_t>> branch_lists;

  for (const skeleton::SkeletonBranch& b : sk.branches) {
    const EndInfo* side[2] = {&node_info[static_cast<size_t>(b.node_a)],
                              &node_info[static_cast<size_t>(b.node_b)]};
    // (a) The raw polyline, with its ends replaced: junction centre (dropping the voxels
    //     within its radius: a path is attached to the skeleton where it enters an inscribed
    //     sphere, so its last voxels may approach the junction from any side), cap centre, or
    //     a free end trimmed back.
    std::vector<Vector3d> pts = b.points;
    std::vector<double> dbf = b.dbf;
    size_t first = 0, last = pts.size();  // kept range [first, last)
    double trim[2] = {0.0, 0.0};
    const Vector3d raw_chord = (pts.back() - pts.front()).normalized();
    for (int k = 0; k < 2; ++k) {
      const EndInfo& e = *side[k];
      if (e.type == EndType::junction) {
        if (k == 0) {
          while (first + 1 < last && (pts[first] - e.position).norm() < e.radius) ++first;
        } else {
          while (last - 1 > first + 1 && (pts[last - 1] - e.position).norm() < e.radius) --last;
        }
      } else if (e.type == EndType::free) {
        trim[k] = free_end_trim(pts, dbf, k == 0, h);
      }
    }
    Polyline poly;
    {
      const std::vector<double> s = arc_lengths(pts);
      const double lo = s[first] + trim[0], hi = s[last - 1] - trim[1];
      if (lo < hi) {
        for (size_t i = first; i < last; ++i)
          if (s[i] >= lo && s[i] <= hi) poly.push_back(pts[i]);
      }
      if (poly.empty()) poly.push_back(point_at(pts, s, 0.5 * (s[first] + s[last - 1])));
    }
    if (side[0]->type != EndType::free) {
      if (side[0]->type == EndType::cap && poly.size() > 1) poly.front() = side[0]->position;
      else poly.insert(poly.begin(), side[0]->position);
    }
    if (side[1]->type != EndType::free) {
      if (side[1]->type == EndType::cap && poly.size() > 1) poly.back() = side[1]->position;
      else poly.push_back(side[1]->position);
    }

    // (b) Smooth the voxel staircase and resample.
    if (poly.size() >= 2) poly = resample(gaussian_smooth(poly, 1.5 * h), spacing);

    // Cap zones: within 1.2 cap radii of a cap, the centerline is the cap's axis line.
    auto cap_depth = [&](int k, const Vector3d& p) {
      return (side[k]->position - p).dot(side[k]->normal);
    };
    // (`arc` and `length`: the point's arc length along the polyline and the polyline's; only
    // the stretch next to the cap counts: a curved vessel can come back across the cap's plane.)
    auto in_cap_zone = [&](const Vector3d& p, double arc, double length, int* which) {
      for (int k = 0; k < 2; ++k)
        if (side[k]->type == EndType::cap && (k == 0 ? arc : length - arc) < 2.0 * side[k]->radius &&
            cap_depth(k, p) < 1.2 * side[k]->radius) {
          if (which) *which = k;
          return true;
        }
      return false;
    };
    auto in_junction_zone = [&](const Vector3d& p) {
      for (int k = 0; k < 2; ++k)
        if (side[k]->type == EndType::junction &&
            (p - side[k]->position).norm() < 0.75 * side[k]->radius)
          return true;
      return false;
    };

    // (c) Sub-voxel refinement: each point to the maximum of the exact distance in its normal
    //     plane, twice, with the tangents re-estimated from the refined points.
    //     A free end's last point is refined too (it is still a voxel point; the extension
    //     starts from it).
    //     The anchor of each point (SearchAnchor) is the branch smoothed over about a radius:
    //     on a flattened section the maximum is a ridge, and the point stays on the ridge next to
    //     the smooth curve rather than wandering along it (the VMTK aorta's trunk, prep/README.md).
    double median_radius = 0.0;
    {
      std::vector<double> r;
      for (const Vector3d& q : poly) r.push_back(field.surface_distance(q));
      if (!r.empty()) {
        std::nth_element(r.begin(), r.begin() + static_cast<long>(r.size() / 2), r.end());
        median_radius = r[r.size() / 2];
      }
    }
    const Polyline anchors = poly.size() >= 3 ? gaussian_smooth(poly, std::max(1.5 * h, 0.5 * median_radius)) : poly;
    for (int pass = 0; pass < 2 && poly.size() >= 2; ++pass) {
      const std::vector<double> s = arc_lengths(poly);
      Polyline next = poly;
      const size_t lo = side[0]->type == EndType::free ? 0 : 1;
      const size_t hi = side[1]->type == EndType::free ? poly.size() : poly.size() - 1;
      for (size_t i = lo; i < hi; ++i) {
        int k = -1;
        if (in_cap_zone(poly[i], s[i], s.back(), &k)) {
          next[i] = side[k]->position - std::max(0.0, cap_depth(k, poly[i])) * side[k]->normal;
          continue;
        }
        if (in_junction_zone(poly[i])) continue;
        const double r = field.surface_distance(poly[i]);
        const Vector3d t = tangent_at(poly, s, i, std::max({spacing, 0.5 * r, 2.0 * h}));
        SearchAnchor anchor;
        if (median_radius > 0) anchor = {anchors[i], kRidgeAnchorWeight / median_radius};
        next[i] = maximize_in_normal_plane_near(field, poly[i], t, 0.5 * r + h, anchor);
      }
      poly.swap(next);
    }

    // (d) Free ends: march outward from the trimmed end, a quarter radius per step along the
    //     end's quadratic extrapolation, each new point refined in its normal plane (moving at
    //     most a quarter step), until the point's nearest wall point lies ahead of it: there
    //     the end itself limits the inscribed sphere (within ~one radius of a flat end). From
    //     there, along the quadratic to the surface (a straight tangent would miss the end of
    //     a curved vessel by ~kappa r^2).
    double zone[2] = {0.0, 0.0};  // arc length of each free end's last, extrapolated stretch, mm
    for (int k = 0; k < 2; ++k) {
      if (side[k]->type != EndType::free) continue;
      // Work on the polyline oriented so that the free end is at the back.
      if (k == 0) std::reverse(poly.begin(), poly.end());
      const Vector3d fallback = k == 0 ? Vector3d(-raw_chord) : raw_chord;
      std::vector<double> march_radius{field.surface_distance(poly.back())};
      EndCurve curve = fit_end_curve(poly, std::max(2.0 * march_radius[0], 6.0 * h), fallback);
      for (int it = 0; it < 10000; ++it) {
        const double r_now = march_radius.back();
        const double step = std::max(0.25 * r_now, h);
        const Vector3d q = curve.at(step);
        if (!field.inside(q)) break;
        const Vector3d t = curve.tangent(step);
        const Vector3d q2 = maximize_in_normal_plane(field, q, t, 0.25 * step);
        Vector3d closest;
        const double d2 = field.surface_distance(q2, &closest);
        // The end limits the inscribed sphere once the nearest wall point lies ahead (more than
        // 30 degrees out of the normal plane); a tapering wall tilts it only by its slope.
        if (!(d2 > 0.0) || (closest - q2).dot(t) > 0.5 * d2) break;
        march_radius.push_back(d2);
        poly.push_back(q2);
        curve = fit_end_curve(poly, std::max(2.0 * d2, 6.0 * h), fallback);
      }
      const double limit = 2.0 * march_radius.back() + 4.0 * h;
      // Trust the fitted curvature only while it bends the extrapolation by <= 0.3 r: a wiggle
      // of a scanned vessel, fitted over 2 r, is no curvature to carry one or two radii ahead
      // (an oblique end stops the march ~1.4 r early).
      {
        EndCurve line = curve;
        line.c = Vector3d::Zero();
        const double L = curve_exit(field, line, limit);
        const double bend = (curve.c - curve.c.dot(curve.b) * curve.b).norm() * L * L;
        const double allowed = 0.3 * march_radius.back();
        if (bend > allowed) curve.c *= allowed / bend;
      }
      const double t_exit = curve_exit(field, curve, limit);
      const int n = std::max(1, static_cast<int>(std::ceil(t_exit / (0.5 * spacing))));
      for (int i = 1; i <= n; ++i) poly.push_back(curve.at(t_exit * i / n));
      zone[k] = 0.0;
      for (int i = 1; i <= n; ++i)
        zone[k] += (curve.at(t_exit * i / n) - curve.at(t_exit * (i - 1) / n)).norm();
      if (k == 0) std::reverse(poly.begin(), poly.end());
    }

    // (e) Light smoothing ([1 2 1] / 4, ends fixed) and the final uniform resampling.
    if (poly.size() >= 3) {
      Polyline sm = poly;
      for (size_t i = 1; i + 1 < poly.size(); ++i) sm[i] = 0.25 * (poly[i - 1] + 2.0 * poly[i] + poly[i + 1]);
      poly.swap(sm);
    }
    if (poly.size() >= 2) poly = resample(poly, spacing);
    if (poly.size() < 2) poly.push_back(poly.front());  // cannot happen; keeps indices valid

    // (f) Radii: the exact distance to the surface (the maximal inscribed sphere). In an end
    //     zone the end itself limits that sphere, so the zone gets the radius of the nearest
    //     point outside it (the vessel's, as a distance field of the uncut vessel would give).
    const std::vector<double> s = arc_lengths(poly);
    std::vector<double> rad(poly.size(), 0.0);
    std::vector<char> zoned(poly.size(), 0);
    for (size_t i = 0; i < poly.size(); ++i) {
      const bool free_zone = (side[0]->type == EndType::free && s[i] <= zone[0] + 1e-9) ||
                             (side[1]->type == EndType::free && s.back() - s[i] <= zone[1] + 1e-9);
      zoned[i] = in_cap_zone(poly[i], s[i], s.back(), nullptr) || free_zone ||
                 (i == 0 && side[0]->type != EndType::junction) ||
                 (i + 1 == poly.size() && side[1]->type != EndType::junction);
      rad[i] = field.surface_distance(poly[i]);
    }
    {
      size_t a = 0, z = poly.size();
      while (a < poly.size() && zoned[a]) ++a;  // first point outside the start zone
      while (z > a && zoned[z - 1]) --z;        // one past the last point outside the end zone
      if (a >= z) {  // all in end zones: a stub; the in-plane radius at its middle
        const size_t m = poly.size() / 2;
        const double r = in_plane_radius(field, poly[m], tangent_at(poly, s, m, std::max(spacing, 2.0 * h)));
        std::fill(rad.begin(), rad.end(), r);
      } else {
        for (size_t i = 0; i < a; ++i) rad[i] = rad[a];
        for (size_t i = z; i < poly.size(); ++i) rad[i] = rad[z - 1];
      }
    }
    if (side[0]->type == EndType::junction) rad.front() = side[0]->radius;
    if (side[1]->type == EndType::junction) rad.back() = side[1]->radius;

    std::vector<int32_t> list;
    for (size_t i = 0; i < poly.size(); ++i) {
      const bool is_node = i == 0 || i + 1 == poly.size();
      const int32_t node = i == 0 ? b.node_a : b.node_b;
      if (is_node && node_point[static_cast<size_t>(node)] >= 0) {
        list.push_back(node_point[static_cast<size_t>(node)]);
        continue;
      }
      points.push_back(poly[i]);
      radius.push_back(rad[i]);
      const int32_t id = static_cast<int32_t>(points.size() - 1);
      if (is_node) node_point[static_cast<size_t>(node)] = id;
      list.push_back(id);
    }
    branch_lists.push_back(std::move(list));
  }

  CenterlineSection out;
  out.points.resize(static_cast<Eigen::Index>(points.size()), 3);
  out.radius.resize(static_cast<Eigen::Index>(points.size()));
  for (size_t i = 0; i < points.size(); ++i) {
    out.points.row(static_cast<Eigen::Index>(i)) = points[i];
    out.radius[static_cast<Eigen::Index>(i)] = radius[i];
  }
  size_t total = 0, nedge = 0;
  for (const auto& l : branch_lists) {
    total += l.size();
    nedge += l.size() - 1;
  }
  out.branch_offsets.resize(static_cast<Eigen::Index>(branch_lists.size()) + 1);
  out.branch_points.resize(static_cast<Eigen::Index>(total));
  out.edges.resize(static_cast<Eigen::Index>(nedge), 2);
  Eigen::Index o = 0, e = 0;
  for (size_t bi = 0; bi < branch_lists.size(); ++bi) {
    out.branch_offsets[static_cast<Eigen::Index>(bi)] = static_cast<int32_t>(o);
    const auto& l = branch_lists[bi];
    for (size_t i = 0; i < l.size(); ++i) {
      out.branch_points[o++] = l[i];
      if (i > 0) {
        out.edges(e, 0) = l[i - 1];
        out.edges(e, 1) = l[i];
        ++e;
      }
    }
  }
  out.branch_offsets[static_cast<Eigen::Index>(branch_lists.size())] = static_cast<int32_t>(o);

  std::vector<int32_t> junctions;
  for (size_t n = 0; n < nnode; ++n)
    if (sk.nodes[n].end < 0 && node_point[n] >= 0) junctions.push_back(node_point[n]);
  out.junctions = Eigen::Map<const VectorXi>(junctions.data(), static_cast<Eigen::Index>(junctions.size()));
  const Eigen::Index nend = static_cast<Eigen::Index>(sk.ends.size());
  out.end_points.resize(nend);
  out.end_kind.resize(nend);
  out.end_normals = MatrixX3d::Zero(nend, 3);
  for (Eigen::Index i = 0; i < nend; ++i) {
    const skeleton::SkeletonEnd& end = sk.ends[static_cast<size_t>(i)];
    out.end_points[i] = node_point[static_cast<size_t>(end.node)];
    out.end_kind[i] = end.kind;
    if (end.cap >= 0) out.end_normals.row(i) = end.normal;
  }
  return out;
}

}  // namespace vessel::prep
