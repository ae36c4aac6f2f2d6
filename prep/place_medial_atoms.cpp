// Medial atoms along the centerline graph; see place_medial_atoms.h.
#include "prep/place_medial_atoms.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "common/error.h"
#include "common/spoke_geometry.h"

namespace vessel::prep {
namespace {

using Vec3 = Eigen::Vector3d;

void check_centerline(const CenterlineSection& c, const std::string& file) {
  const char* where = "centerline";
  const Eigen::Index npoint = c.points.rows();
  if (npoint == 0) throw InputError(file, where, "the centerline has no points");
  if (c.radius.size() != npoint)
    throw InputError(file, where,
                     "radius has " + std::to_string(c.radius.size()) + " entries but there are " +
                         std::to_string(npoint) + " points");
  if (!c.points.allFinite()) throw InputError(file, where, "a centerline point is not finite");
  for (Eigen::Index i = 0; i < npoint; ++i)
    if (!std::isfinite(c.radius[i]) || c.radius[i] <= 0.0)
      throw InputError(file, where,
                       "point " + std::to_string(i) + " has radius " + std::to_string(c.radius[i]) +
                           " (must be finite and > 0)");
  if (c.branch_offsets.size() < 2)
    throw InputError(file, where, "the centerline has no branches");
  if (c.branch_offsets[0] != 0 ||
      c.branch_offsets[c.branch_offsets.size() - 1] != c.branch_points.size())
    throw InputError(file, where, "branch_offsets do not span branch_points");
  for (int32_t b = 0; b < c.branch_count(); ++b)
    if (c.branch_offsets[b + 1] - c.branch_offsets[b] < 2)
      throw InputError(file, where, "branch " + std::to_string(b) + " has fewer than 2 points");
  for (Eigen::Index i = 0; i < c.branch_points.size(); ++i)
    if (c.branch_points[i] < 0 || c.branch_points[i] >= npoint)
      throw InputError(file, where,
                       "branch_points names point " + std::to_string(c.branch_points[i]) +
                           " but there are " + std::to_string(npoint));
  for (Eigen::Index i = 0; i < c.junctions.size(); ++i)
    if (c.junctions[i] < 0 || c.junctions[i] >= npoint)
      throw InputError(file, where,
                       "junctions names point " + std::to_string(c.junctions[i]) +
                           " but there are " + std::to_string(npoint));
}

// A unit normal to t, from the world axis least aligned with it: deterministic, and the same for
// every branch with the same direction.
Vec3 start_normal(const Vec3& t) {
  const Vec3 a = t.cwiseAbs();
  Vec3 e = Vec3::UnitX();
  if (a.y() < a.x() && a.y() <= a.z()) e = Vec3::UnitY();
  else if (a.z() < a.x() && a.z() < a.y()) e = Vec3::UnitZ();
  return (e - e.dot(t) * t).normalized();
}

// n made exactly orthogonal to unit t and unit length; falls back to start_normal if degenerate.
Vec3 orthonormalize(const Vec3& n, const Vec3& t) {
  const Vec3 m = n - n.dot(t) * t;
  return m.norm() < 1e-9 ? start_normal(t) : m.normalized();
}

}  // namespace

double default_atom_spacing(const CenterlineSection& centerline, double factor) {
  double length = 0.0, weighted = 0.0;
  for (int32_t b = 0; b < centerline.branch_count(); ++b) {
    for (int32_t i = centerline.branch_offsets[b] + 1; i < centerline.branch_offsets[b + 1]; ++i) {
      const int32_t p = centerline.branch_points[i - 1], q = centerline.branch_points[i];
      const double l = (centerline.points.row(q) - centerline.points.row(p)).norm();
      length += l;
      weighted += l * 0.5 * (centerline.radius[p] + centerline.radius[q]);
    }
  }
  if (length > 0.0) return factor * weighted / length;
  return centerline.radius.size() > 0 ? factor * centerline.radius.mean() : 0.0;
}

PlacedMedialAtoms place_medial_atoms(const CenterlineSection& centerline,
                                     const PlaceMedialAtomsOptions& options,
                                     const std::string& source_name) {
  check_centerline(centerline, source_name);
  const int32_t nbranch = centerline.branch_count();

  PlacedMedialAtoms out;
  out.spacing_mm = options.atom_spacing_mm > 0.0
                       ? options.atom_spacing_mm
                       : default_atom_spacing(centerline, options.auto_spacing_factor);
  if (!std::isfinite(out.spacing_mm) || out.spacing_mm <= 0.0 || options.atom_spacing_mm < 0.0)
    throw InputError(source_name, "atom spacing",
                     "spacing " + std::to_string(out.spacing_mm) +
                         " mm is not a positive finite length (set --atom-spacing)");

  // Points that must be atoms besides branch ends: junctions, and any point used by more than one
  // branch (so a shared point becomes one shared atom).
  std::vector<int> uses(size_t(centerline.points.rows()), 0);
  for (int32_t b = 0; b < nbranch; ++b) {
    std::set<int32_t> seen;
    for (int32_t i = centerline.branch_offsets[b]; i < centerline.branch_offsets[b + 1]; ++i)
      if (seen.insert(centerline.branch_points[i]).second) ++uses[size_t(centerline.branch_points[i])];
  }
  std::vector<char> is_junction(size_t(centerline.points.rows()), 0);
  for (Eigen::Index j = 0; j < centerline.junctions.size(); ++j) is_junction[size_t(centerline.junctions[j])] = 1;

  std::vector<Vec3> position;                 // (natom)
  std::vector<double> radius;                 // (natom)
  std::vector<int32_t> atom_branch, atom_junction;  // (natom)
  std::map<int32_t, int32_t> atom_of_point;   // centerline point -> atom, for anchor points
  std::vector<int32_t> branch_offsets{0}, branch_atoms;

  auto anchor_atom = [&](int32_t point, int32_t branch) {
    auto it = atom_of_point.find(point);
    if (it != atom_of_point.end()) return it->second;
    const int32_t id = int32_t(position.size());
    position.push_back(centerline.points.row(point).transpose());
    radius.push_back(centerline.radius[point]);
    atom_branch.push_back(branch);
    atom_junction.push_back(is_junction[size_t(point)]);
    atom_of_point.emplace(point, id);
    return id;
  };

  for (int32_t b = 0; b < nbranch; ++b) {
    const int32_t first = centerline.branch_offsets[b], last = centerline.branch_offsets[b + 1] - 1;
    const int32_t m = last - first + 1;
    std::vector<double> s(size_t(m), 0.0);  // arc length at each branch point, mm
    for (int32_t i = 1; i < m; ++i)
      s[size_t(i)] = s[size_t(i - 1)] + (centerline.points.row(centerline.branch_points[first + i]) -
                                         centerline.points.row(centerline.branch_points[first + i - 1]))
                                            .norm();
    std::vector<int32_t> anchors{0};
    for (int32_t i = 1; i < m - 1; ++i) {
      const int32_t p = centerline.branch_points[first + i];
      if (is_junction[size_t(p)] || uses[size_t(p)] > 1) anchors.push_back(i);
    }
    anchors.push_back(m - 1);

    branch_atoms.push_back(anchor_atom(centerline.branch_points[first], b));
    for (size_t k = 0; k + 1 < anchors.size(); ++k) {
      const int32_t ia = anchors[k], ib = anchors[k + 1];
      const double length = s[size_t(ib)] - s[size_t(ia)];
      if (!(length > 0.0))
        throw InputError(source_name, "centerline",
                         "branch " + std::to_string(b) + " has a stretch of zero length between points " +
                             std::to_string(centerline.branch_points[first + ia]) + " and " +
                             std::to_string(centerline.branch_points[first + ib]));
      const int pieces = std::max(1, int(std::lround(length / out.spacing_mm)));
      int32_t seg = ia;  // current polyline segment [seg, seg + 1]
      for (int piece = 1; piece < pieces; ++piece) {
        const double target = s[size_t(ia)] + length * double(piece) / double(pieces);
        while (seg + 1 < ib && s[size_t(seg + 1)] < target) ++seg;
        const int32_t p = centerline.branch_points[first + seg], q = centerline.branch_points[first + seg + 1];
        const double ls = s[size_t(seg + 1)] - s[size_t(seg)];
        const double w = ls > 0.0 ? std::clamp((target - s[size_t(seg)]) / ls, 0.0, 1.0) : 0.0;
        position.push_back((1.0 - w) * centerline.points.row(p).transpose() + w * centerline.points.row(q).transpose());
        radius.push_back((1.0 - w) * centerline.radius[p] + w * centerline.radius[q]);
        atom_branch.push_back(b);
        atom_junction.push_back(0);
        branch_atoms.push_back(int32_t(position.size() - 1));
      }
      branch_atoms.push_back(anchor_atom(centerline.branch_points[first + ib], b));
    }
    branch_offsets.push_back(int32_t(branch_atoms.size()));
  }

  // Frames by parallel transport along each branch, in branch order (see the header).
  const size_t natom = position.size();
  std::vector<Vec3> tangent(natom), normal(natom);
  std::vector<char> framed(natom, 0);
  for (int32_t b = 0; b < nbranch; ++b) {
    const std::vector<int32_t> chain(branch_atoms.begin() + branch_offsets[size_t(b)],
                                     branch_atoms.begin() + branch_offsets[size_t(b) + 1]);
    const int n = int(chain.size());
    std::vector<Vec3> t(static_cast<size_t>(n));  // tangents in branch order (first point to last)
    for (int j = 0; j < n; ++j) {
      const Vec3& prev = position[size_t(chain[size_t(std::max(j - 1, 0))])];
      const Vec3& next = position[size_t(chain[size_t(std::min(j + 1, n - 1))])];
      t[size_t(j)] = (next - prev).normalized();
    }
    // Walk from an end that already has a frame, so the frame continues through junctions.
    // Transport backwards is the inverse rotation, so either direction is rotation-minimizing.
    const bool backwards = !framed[size_t(chain.front())] && framed[size_t(chain.back())];
    const int j0 = backwards ? n - 1 : 0, step = backwards ? -1 : 1;
    const size_t a0 = size_t(chain[size_t(j0)]);
    Vec3 nrm = framed[a0] ? orthonormalize(spoke::transport(tangent[a0], t[size_t(j0)], normal[a0]), t[size_t(j0)])
                          : start_normal(t[size_t(j0)]);
    for (int k = 0, j = j0; k < n; ++k, j += step) {
      if (k > 0) nrm = orthonormalize(spoke::transport(t[size_t(j - step)], t[size_t(j)], nrm), t[size_t(j)]);
      const size_t a = size_t(chain[size_t(j)]);
      if (!framed[a]) {
        tangent[a] = t[size_t(j)];
        normal[a] = nrm;
        framed[a] = 1;
      }
    }
  }

  // Springs: consecutive atoms of each branch, each pair once.
  std::set<std::pair<int32_t, int32_t>> spring_set;
  std::vector<std::pair<int32_t, int32_t>> springs;
  for (int32_t b = 0; b < nbranch; ++b)
    for (int32_t i = branch_offsets[size_t(b)] + 1; i < branch_offsets[size_t(b) + 1]; ++i) {
      const int32_t p = branch_atoms[size_t(i - 1)], q = branch_atoms[size_t(i)];
      if (p == q) continue;
      if (spring_set.insert({std::min(p, q), std::max(p, q)}).second) springs.emplace_back(p, q);
    }

  MedialAtomsSection& atoms = out.atoms;
  atoms.position.resize(Eigen::Index(natom), 3);
  atoms.radius.resize(Eigen::Index(natom));
  atoms.frame.resize(Eigen::Index(natom), 9);
  atoms.branch.resize(Eigen::Index(natom));
  atoms.junction.resize(Eigen::Index(natom));
  for (size_t a = 0; a < natom; ++a) {
    const Eigen::Index i = Eigen::Index(a);
    atoms.position.row(i) = position[a].transpose();
    atoms.radius[i] = radius[a];
    const Vec3 bnorm = tangent[a].cross(normal[a]);
    atoms.frame.row(i) << tangent[a].transpose(), normal[a].transpose(), bnorm.transpose();
    atoms.branch[i] = atom_branch[a];
    atoms.junction[i] = atom_junction[a];
  }
  atoms.springs.resize(Eigen::Index(springs.size()), 2);
  for (size_t k = 0; k < springs.size(); ++k) atoms.springs.row(Eigen::Index(k)) << springs[k].first, springs[k].second;
  out.branch_offsets = Eigen::Map<const VectorXi>(branch_offsets.data(), Eigen::Index(branch_offsets.size()));
  out.branch_atoms = Eigen::Map<const VectorXi>(branch_atoms.data(), Eigen::Index(branch_atoms.size()));
  return out;
}

}  // namespace vessel::prep
