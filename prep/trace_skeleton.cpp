#include "prep/trace_skeleton.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <queue>
#include <string>
#include <unordered_map>
#include <utility>
#include <Eigen/Geometry>

#include "common/error.h"
#include "prep/distance_field_impl.h"

namespace vessel::prep::skeleton {

namespace {

using openvdb::Coord;
using ReadIndexAccessor = openvdb::tree::ValueAccessor<const openvdb::Int32Tree, false>;
constexpr double kInf = std::numeric_limits<double>::infinity();

std::string fmt(double x) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

std::string point_str(const Vector3d& p) {
  return "(" + fmt(p.x()) + ", " + fmt(p.y()) + ", " + fmt(p.z()) + ")";
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// The 26 neighbours of a voxel and their distances in voxels.
struct Neighbours {
  std::array<Coord, 26> offset;
  std::array<double, 26> length;
  Neighbours() {
    int k = 0;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          if (dx == 0 && dy == 0 && dz == 0) continue;
          offset[k] = Coord(dx, dy, dz);
          length[k] = std::sqrt(double(dx * dx + dy * dy + dz * dz));
          ++k;
        }
  }
};
const Neighbours kNeighbours;

// The interior voxels (centre inside the surface), numbered 0..n-1.
struct Interior {
  std::vector<Coord> coord;   // index-space coordinate of each voxel (n)
  std::vector<float> dbf;     // distance from the boundary = -SDF, mm (n)
  openvdb::Int32Grid::Ptr index;  // voxel number at each coordinate, -1 elsewhere
  double h = 0.0;             // voxel size, mm
  double max_dbf = 0.0;       // mm
  int32_t deepest = -1;       // voxel of max_dbf

  int32_t size() const { return static_cast<int32_t>(coord.size()); }
  Vector3d position(int32_t i) const {
    return Vector3d(coord[i].x(), coord[i].y(), coord[i].z()) * h;
  }
};

Interior collect_interior(const DistanceField::Impl& f) {
  Interior in;
  in.h = f.voxel_size;
  in.coord.reserve(static_cast<size_t>(f.interior_voxels));
  in.dbf.reserve(static_cast<size_t>(f.interior_voxels));
  for (auto it = f.sdf->tree().cbeginValueOn(); it; ++it) {
    if (!it.isVoxelValue()) continue;
    const float v = *it;
    if (!(v < 0.0f)) continue;
    in.coord.push_back(it.getCoord());
    in.dbf.push_back(-v);
  }
  in.index = openvdb::Int32Grid::create(-1);
  openvdb::Int32Grid::Accessor acc = in.index->getAccessor();
  for (int32_t i = 0; i < in.size(); ++i) {
    acc.setValue(in.coord[i], i);
    if (in.dbf[i] > in.max_dbf) {
      in.max_dbf = in.dbf[i];
      in.deepest = i;
    }
  }
  return in;
}

// Dijkstra over the 26-connected interior voxels. `origin` carries the seed each voxel's
// distance comes from (for the multi-source distance from the skeleton).
class Dijkstra {
 public:
  explicit Dijkstra(const Interior& in)
      : in_(in), dist(in.coord.size(), kInf), pred(in.coord.size(), -1),
        origin(in.coord.size(), -1) {}

  void reset() {
    std::fill(dist.begin(), dist.end(), kInf);
    std::fill(pred.begin(), pred.end(), -1);
    std::fill(origin.begin(), origin.end(), -1);
    heap_ = {};
  }

  void seed(int32_t v, double d) {
    if (d < dist[v]) {
      dist[v] = d;
      pred[v] = -1;
      origin[v] = v;
      heap_.push({d, v});
    }
  }

  // cost(u, v, length_mm): cost of the step u -> v.
  template <class Cost>
  void run(Cost&& cost) {
    ReadIndexAccessor acc(in_.index->tree());
    while (!heap_.empty()) {
      const auto [d, u] = heap_.top();
      heap_.pop();
      if (d > dist[u]) continue;
      const Coord& cu = in_.coord[u];
      for (int k = 0; k < 26; ++k) {
        const int32_t v = acc.getValue(cu + kNeighbours.offset[k]);
        if (v < 0) continue;
        const double nd = d + cost(u, v, kNeighbours.length[k] * in_.h);
        if (nd < dist[v]) {
          dist[v] = nd;
          pred[v] = u;
          origin[v] = origin[u];
          heap_.push({nd, v});
        }
      }
    }
  }

 private:
  const Interior& in_;
  using Item = std::pair<double, int32_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap_;

 public:
  std::vector<double> dist;     // (n)
  std::vector<int32_t> pred;    // predecessor on the shortest path, -1 at a seed (n)
  std::vector<int32_t> origin;  // seed the path comes from (n)
};

// The interior voxel nearest to q within `radius` voxels, or -1.
int32_t nearest_interior_voxel(const Interior& in, const Vector3d& q, int radius) {
  ReadIndexAccessor acc(in.index->tree());
  const Coord c(static_cast<int>(std::lround(q.x() / in.h)), static_cast<int>(std::lround(q.y() / in.h)),
                static_cast<int>(std::lround(q.z() / in.h)));
  int32_t best = -1;
  double best_d = kInf;
  for (int dx = -radius; dx <= radius; ++dx)
    for (int dy = -radius; dy <= radius; ++dy)
      for (int dz = -radius; dz <= radius; ++dz) {
        const int32_t v = acc.getValue(c.offsetBy(dx, dy, dz));
        if (v < 0) continue;
        const double d = (in.position(v) - q).squaredNorm();
        if (d < best_d) {
          best_d = d;
          best = v;
        }
      }
  return best;
}

// Length of the ray p + t u inside the surface, by sphere tracing the trilinear field.
double ray_length(const DistanceField& field, const Vector3d& p, const Vector3d& u, double limit) {
  const double h = field.voxel_size();
  double t = 0.0;
  for (int it = 0; it < 400 && t < limit; ++it) {
    const double d = -field.signed_distance(p + t * u);
    if (d <= 0.02 * h) return t;
    t += std::max(0.9 * d, 0.05 * h);
  }
  return std::min(t, limit);
}

// Median over samples along the paths of (widest / narrowest chord) of the cross-section in
// the normal plane: ~1 for a tube, width/thickness for a plate. 0 when no path is long
// enough to sample away from its ends.
double median_elongation(const DistanceField& field, const Interior& in,
                         const std::vector<std::vector<int32_t>>& paths) {
  std::vector<double> samples;
  const double h = in.h;
  for (const auto& path : paths) {
    if (path.size() < 3) continue;
    std::vector<double> arc(path.size(), 0.0);
    for (size_t i = 1; i < path.size(); ++i)
      arc[i] = arc[i - 1] + (in.position(path[i]) - in.position(path[i - 1])).norm();
    double next = 0.0;
    for (size_t i = 0; i < path.size(); ++i) {
      if (arc[i] < next) continue;
      const double r = in.dbf[path[i]];
      next = arc[i] + std::max(2.0 * h, 0.5 * r);
      const double w = std::max(2.0 * h, r);
      if (arc[i] - w < 0.0 || arc[i] + w > arc.back()) continue;
      size_t a = i, b = i;
      while (a > 0 && arc[i] - arc[a] < w) --a;
      while (b + 1 < path.size() && arc[b] - arc[i] < w) ++b;
      const Vector3d t = (in.position(path[b]) - in.position(path[a])).normalized();
      const Vector3d u = t.unitOrthogonal(), v = t.cross(u);
      const Vector3d p = in.position(path[i]);
      const double limit = 30.0 * r + 10.0 * h;
      double lo = kInf, hi = 0.0;
      for (int k = 0; k < 4; ++k) {
        const double phi = M_PI * k / 4.0;
        const Vector3d d = std::cos(phi) * u + std::sin(phi) * v;
        const double chord = ray_length(field, p, d, limit) + ray_length(field, p, -d, limit);
        lo = std::min(lo, chord);
        hi = std::max(hi, chord);
      }
      if (lo > 0.0) samples.push_back(hi / lo);
    }
  }
  if (samples.empty()) return 0.0;
  std::nth_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(samples.size() / 2),
                   samples.end());
  return samples[samples.size() / 2];
}

}  // namespace

VoxelSkeleton trace_skeleton(const DistanceField& field, const CenterlineCaps& caps,
                             const CenterlineOptions& options) {
  const std::string& file = options.source_name;
  if (field.empty()) throw InputError(file, "centerline", "the distance field is empty");
  const DistanceField::Impl& f = field.impl();
  const double h = f.voxel_size;

  // Caps: shapes and values.
  const Eigen::Index ncap = caps.centre.rows();
  if (caps.normal.rows() != ncap || caps.kind.size() != ncap)
    throw InputError(file, "centerline", "caps: centre, normal and kind must have one row per cap");
  for (Eigen::Index c = 0; c < ncap; ++c) {
    if (!caps.centre.row(c).allFinite() || !caps.normal.row(c).allFinite() ||
        !(caps.normal.row(c).norm() > 0.0))
      throw InputError(file, "centerline", "cap " + std::to_string(c) + " has a non-finite centre or a zero normal");
    if (caps.kind[c] != 0 && caps.kind[c] != 1)
      throw InputError(file, "centerline", "cap " + std::to_string(c) + " has kind " +
                                               std::to_string(caps.kind[c]) + " (0 = inlet, 1 = outlet)");
  }

  Interior in = collect_interior(f);
  VoxelSkeleton out;
  out.interior_voxels = in.size();
  if (in.size() == 0 || in.max_dbf < h)
    throw InputError(file, "centerline",
                     "the vessel is thinner than two voxels of " + fmt(h) + " mm (deepest point " +
                         fmt(in.max_dbf) + " mm from the wall): use --voxel-size " +
                         fmt(std::max(in.max_dbf, 0.5 * h) / 8.0));

  // Cap voxels: the interior voxel nearest to a point 1.5 voxels inside the cap centre.
  std::vector<int32_t> cap_voxel(static_cast<size_t>(ncap), -1);
  for (Eigen::Index c = 0; c < ncap; ++c) {
    const Vector3d n = caps.normal.row(c).normalized();
    const Vector3d q = Vector3d(caps.centre.row(c)) - 1.5 * h * n;
    int32_t v = nearest_interior_voxel(in, q, 3);
    if (v < 0) v = nearest_interior_voxel(in, q, 8);
    if (v < 0)
      throw InputError(file, "centerline",
                       "cap " + std::to_string(c) + "'s centre " + point_str(caps.centre.row(c)) +
                           " is not on the vessel (no interior voxel within 8 voxels)");
    for (Eigen::Index o = 0; o < c; ++o)
      if (cap_voxel[static_cast<size_t>(o)] == v)
        throw InputError(file, "centerline",
                         "caps " + std::to_string(o) + " and " + std::to_string(c) +
                             " fall in the same voxel: use a smaller --voxel-size");
    cap_voxel[static_cast<size_t>(c)] = v;
  }

  // Source: the first inlet, else the first cap, else TEASAR's root.
  int32_t source = -1, source_cap = -1;
  for (Eigen::Index c = 0; c < ncap && source_cap < 0; ++c)
    if (caps.kind[c] == 0) source_cap = static_cast<int32_t>(c);
  if (source_cap < 0 && ncap > 0) source_cap = 0;
  if (source_cap >= 0) {
    source = cap_voxel[static_cast<size_t>(source_cap)];
  } else {
    Dijkstra geo(in);
    geo.seed(in.deepest, 0.0);
    geo.run([](int32_t, int32_t, double len) { return len; });
    double far = -1.0;
    for (int32_t v = 0; v < in.size(); ++v)
      if (geo.dist[v] < kInf && geo.dist[v] > far) {
        far = geo.dist[v];
        source = v;
      }
  }

  // Penalized distance from the source (TEASAR's PDRF as a per-length cost).
  std::vector<int32_t> parent;  // shortest-path tree of the penalized cost (n)
  std::vector<double> cost_to_source;
  std::vector<float> weight(in.coord.size());  // cost per mm through each voxel (n)
  {
    const double M = 1.01 * in.max_dbf;
    for (int32_t v = 0; v < in.size(); ++v)
      weight[v] = static_cast<float>(
          1.0 + options.penalty_scale * std::pow(std::max(0.0, 1.0 - in.dbf[v] / M), options.penalty_power) +
          options.ridge_weight * std::pow(M / std::max(static_cast<double>(in.dbf[v]), 1e-3 * h), 2.0));
  }
  auto penalized_tree = [&](int32_t from) {
    Dijkstra pdrf(in);
    pdrf.seed(from, 0.0);
    pdrf.run([&](int32_t u, int32_t v, double len) { return len * 0.5 * (weight[u] + weight[v]); });
    parent = std::move(pdrf.pred);
    cost_to_source = std::move(pdrf.dist);
  };
  penalized_tree(source);

  // A vessel thinner than two voxels leaves no voxel centre inside it and cuts the interior in
  // pieces; refuse rather than lose what lies beyond (crumbs shallower than two voxels, the
  // voxelized noise of a sliver, are ignored).
  {
    int64_t cut_off = 0;
    double deepest_cut_off = 0.0;
    for (int32_t v = 0; v < in.size(); ++v)
      if (!(cost_to_source[v] < kInf)) {
        ++cut_off;
        deepest_cut_off = std::max(deepest_cut_off, static_cast<double>(in.dbf[v]));
      }
    if (deepest_cut_off >= 2.0 * h)
      throw InputError(file, "centerline",
                       "the interior falls apart at voxel size " + fmt(h) + " mm (" +
                           std::to_string(cut_off) + " voxels, up to " + fmt(deepest_cut_off) +
                           " mm deep, are cut off): a vessel is thinner than two voxels; use "
                           "--voxel-size " + fmt(h / 4.0) + " or smaller");
  }

  // The skeleton tree. Like TEASAR, a new path is traced along the penalized tree only until it
  // enters the inscribed sphere of a skeleton voxel, and is then attached to that voxel (the
  // one whose sphere it is deepest in). Following the penalized tree all the way instead would
  // let two paths run side by side through a wide trunk, where the penalty is flat, and merge
  // far from the bifurcation. excess(v) = min over skeleton voxels s of (geodesic(v, s) -
  // DBF(s)) is <= 0 inside the spheres; `origin` names that s.
  std::vector<char> in_tree(in.coord.size(), 0);
  std::vector<int32_t> tree_parent(in.coord.size(), -1);  // next voxel towards the root (n)
  std::vector<std::vector<int32_t>> paths;  // each traced path, from its end to the tree
  std::vector<int32_t> end_voxel;           // voxel of each end (order of out.ends)
  Dijkstra excess(in);
  auto euclid = [](int32_t, int32_t, double len) { return len; };
  auto reset_tree = [&](int32_t root) {
    std::fill(in_tree.begin(), in_tree.end(), 0);
    std::fill(tree_parent.begin(), tree_parent.end(), -1);
    paths.clear();
    in_tree[root] = 1;
    excess.reset();
    excess.seed(root, -static_cast<double>(in.dbf[root]));
    excess.run(euclid);
  };
  // From v along the penalized tree to the skeleton: ends with the skeleton voxel it attaches to.
  auto trace = [&](int32_t v) {
    std::vector<int32_t> path;
    while (v >= 0 && !in_tree[v] && excess.dist[v] > 0.0) {
      path.push_back(v);
      v = parent[v];
    }
    if (v >= 0 && !in_tree[v]) {  // entered a sphere: attach to its centre
      path.push_back(v);
      v = excess.origin[v];
    }
    if (v >= 0) path.push_back(v);
    return path;
  };
  auto add_path = [&](const std::vector<int32_t>& path) {
    for (size_t i = 0; i + 1 < path.size(); ++i) {
      tree_parent[path[i]] = path[i + 1];
      in_tree[path[i]] = 1;
      excess.seed(path[i], -static_cast<double>(in.dbf[path[i]]));
    }
    excess.run(euclid);
    paths.push_back(path);
  };
  reset_tree(source);

  // Ends: the caps in input order, then free ends.
  for (Eigen::Index c = 0; c < ncap; ++c) {
    SkeletonEnd e;
    e.cap = static_cast<int32_t>(c);
    e.kind = caps.kind[c];
    e.position = caps.centre.row(c);
    e.normal = caps.normal.row(c).normalized();
    out.ends.push_back(e);
    end_voxel.push_back(cap_voxel[static_cast<size_t>(c)]);
  }
  if (source_cap < 0) {
    SkeletonEnd e;
    e.position = in.position(source);
    out.ends.push_back(e);
    end_voxel.push_back(source);
  }
  for (Eigen::Index c = 0; c < ncap; ++c) {
    const int32_t v = cap_voxel[static_cast<size_t>(c)];
    if (v == source) continue;
    if (!(cost_to_source[v] < kInf))
      throw InputError(file, "centerline",
                       "cap " + std::to_string(c) + " at " + point_str(caps.centre.row(c)) +
                           " cannot be reached from cap " + std::to_string(source_cap) +
                           ": the interior is split at voxel size " + fmt(h) +
                           " mm (a vessel thinner than two voxels); use --voxel-size " +
                           fmt(h / 4.0) + " or smaller");
    add_path(trace(v));
  }

  auto check_elongation = [&]() {
    out.median_elongation = median_elongation(field, in, paths);
    if (out.median_elongation > options.max_elongation)
      throw InputError(file, "centerline",
                       "no tube-like structure: the cross-sections are flat (median width / "
                       "thickness " + fmt(out.median_elongation) + ", a tube has ~1)");
  };
  bool elongation_checked = false;
  if (!paths.empty()) {
    check_elongation();
    elongation_checked = true;
  }

  // Free ends: the voxel farthest outside the skeleton's inscribed spheres, while it is no spur.
  for (;;) {
    int32_t cand = -1;
    double best = 0.0;
    for (int32_t v = 0; v < in.size(); ++v)
      if (excess.dist[v] < kInf && excess.dist[v] > best) {
        best = excess.dist[v];
        cand = v;
      }
    if (cand < 0) break;
    const std::vector<int32_t> path = trace(cand);
    const int32_t hit = path.back();
    const double parent_radius = in.dbf[excess.origin[cand]];
    double own_radius = 0.0;
    for (size_t i = 0; i + 1 < path.size(); ++i)
      if ((in.position(path[i]) - in.position(hit)).norm() > in.dbf[hit])
        own_radius = std::max(own_radius, static_cast<double>(in.dbf[path[i]]));
    const bool spur = best < options.min_branch_over_parent_radius * parent_radius ||
                      best < options.min_branch_over_radius * own_radius || best < 2.0 * h;
    if (spur) {
      out.rejected_spurs = 1;
      break;
    }
    if (static_cast<int>(out.ends.size()) >= options.max_branches)
      throw InputError(file, "centerline",
                       "no tube-like structure: more than " + std::to_string(options.max_branches) +
                           " branches");
    add_path(path);
    SkeletonEnd e;
    e.position = in.position(cand);
    out.ends.push_back(e);
    end_voxel.push_back(cand);
    if (!elongation_checked) {
      check_elongation();
      elongation_checked = true;
    }
  }
  if (out.ends.size() < 2)
    throw InputError(file, "centerline",
                     "no tube-like structure: no end is farther than two radii from another (a "
                     "blob, deepest point " + fmt(in.max_dbf) + " mm from the wall)");

  // Graph: nodes are the ends and the voxels where paths merge; branches run between them.
  std::vector<SkeletonBranch> branches;
  auto build_graph = [&]() {
    out.nodes.clear();
    branches.clear();
    std::vector<int32_t> children(in.coord.size(), 0);
    for (int32_t v = 0; v < in.size(); ++v)
      if (in_tree[v] && v != source) ++children[tree_parent[v]];
    std::unordered_map<int32_t, int32_t> node_of;  // voxel -> node
    auto add_node = [&](int32_t v, int32_t end) {
      auto it = node_of.find(v);
      if (it != node_of.end()) {
        if (end >= 0) out.nodes[it->second].end = end;
        return it->second;
      }
      SkeletonNode n;
      n.position = in.position(v);
      n.dbf = in.dbf[v];
      n.end = end;
      out.nodes.push_back(n);
      const int32_t id = static_cast<int32_t>(out.nodes.size() - 1);
      node_of[v] = id;
      return id;
    };
    for (size_t e = 0; e < out.ends.size(); ++e) {
      out.ends[e].node = add_node(end_voxel[e], static_cast<int32_t>(e));
    }
    out.root_node = node_of.at(source);
    for (int32_t v = 0; v < in.size(); ++v)
      if (in_tree[v] && children[v] >= 2) add_node(v, -1);
    // Branches: from each node but the root up to the next node.
    std::vector<std::pair<int32_t, int32_t>> node_voxels(node_of.begin(), node_of.end());
    std::sort(node_voxels.begin(), node_voxels.end(),
              [](const auto& a, const auto& b) { return a.second < b.second; });
    for (const auto& [voxel, node] : node_voxels) {
      if (voxel == source) continue;
      std::vector<int32_t> chain{voxel};
      int32_t v = tree_parent[voxel];
      while (v >= 0 && !node_of.count(v)) {
        chain.push_back(v);
        v = tree_parent[v];
      }
      if (v < 0) continue;  // cannot happen: every tree path reaches the source
      chain.push_back(v);
      std::reverse(chain.begin(), chain.end());
      SkeletonBranch b;
      b.node_a = node_of.at(v);
      b.node_b = node;
      for (int32_t c : chain) {
        b.points.push_back(in.position(c));
        b.dbf.push_back(in.dbf[c]);
      }
      branches.push_back(std::move(b));
    }
  };
  build_graph();

  // Free ends only: re-root at the widest end. TEASAR's root is an arbitrary extremity, and the
  // voxels where traced paths merge (the junctions) sit on the root's side of a bifurcation;
  // rooted at the trunk, the daughters' paths merge where they separate. Width = median DBF
  // of the end's branch; a change of root needs a 5% wider end.
  if (source_cap < 0) {
    std::vector<double> width(out.ends.size(), 0.0);
    for (const SkeletonBranch& b : branches)
      for (int32_t n : {b.node_a, b.node_b})
        if (out.nodes[static_cast<size_t>(n)].end >= 0) {
          const size_t e = static_cast<size_t>(out.nodes[static_cast<size_t>(n)].end);
          width[e] = std::max(width[e], median(b.dbf));
        }
    size_t best = 0;  // the root is end 0
    for (size_t e = 1; e < width.size(); ++e)
      if (width[e] > width[best]) best = e;
    if (best != 0 && width[best] > 1.05 * width[0]) {
      std::swap(out.ends[0], out.ends[best]);
      std::swap(end_voxel[0], end_voxel[best]);
      source = end_voxel[0];
      penalized_tree(source);
      reset_tree(source);
      for (size_t e = 1; e < end_voxel.size(); ++e) add_path(trace(end_voxel[e]));
      build_graph();
    }
  }

  // Merge junctions joined by a branch shorter than their radius (one bifurcation resolved as
  // two merges a voxel or two apart).
  auto length_of = [](const SkeletonBranch& b) {
    double L = 0.0;
    for (size_t i = 1; i < b.points.size(); ++i) L += (b.points[i] - b.points[i - 1]).norm();
    return L;
  };
  for (bool merged = true; merged;) {
    merged = false;
    for (size_t i = 0; i < branches.size(); ++i) {
      const SkeletonBranch& b = branches[i];
      const SkeletonNode& na = out.nodes[b.node_a];
      const SkeletonNode& nb = out.nodes[b.node_b];
      if (na.end >= 0 || nb.end >= 0) continue;
      if (length_of(b) >= std::max(na.dbf, nb.dbf)) continue;
      const SkeletonBranch removed = b;
      branches.erase(branches.begin() + static_cast<std::ptrdiff_t>(i));
      for (SkeletonBranch& c : branches) {
        if (c.node_a != removed.node_b) continue;
        c.node_a = removed.node_a;
        std::vector<Vector3d> pts(removed.points.begin(), removed.points.end() - 1);
        std::vector<double> d(removed.dbf.begin(), removed.dbf.end() - 1);
        pts.insert(pts.end(), c.points.begin(), c.points.end());
        d.insert(d.end(), c.dbf.begin(), c.dbf.end());
        c.points.swap(pts);
        c.dbf.swap(d);
      }
      if (nb.dbf > na.dbf) out.nodes[removed.node_a] = out.nodes[removed.node_b];
      merged = true;
      break;
    }
  }

  // Junction position: the deepest voxel within half a radius of the merge voxel.
  for (SkeletonNode& n : out.nodes) {
    if (n.end >= 0) continue;
    const int rad = std::max(1, static_cast<int>(std::ceil(0.5 * n.dbf / h)));
    ReadIndexAccessor acc(in.index->tree());
    const Coord c(static_cast<int>(std::lround(n.position.x() / h)),
                  static_cast<int>(std::lround(n.position.y() / h)),
                  static_cast<int>(std::lround(n.position.z() / h)));
    const Vector3d centre = n.position;
    for (int dx = -rad; dx <= rad; ++dx)
      for (int dy = -rad; dy <= rad; ++dy)
        for (int dz = -rad; dz <= rad; ++dz) {
          const int32_t v = acc.getValue(c.offsetBy(dx, dy, dz));
          if (v < 0 || (in.position(v) - centre).norm() > 0.5 * n.dbf + 1e-9) continue;
          if (in.dbf[v] > n.dbf) {
            n.dbf = in.dbf[v];
            n.position = in.position(v);
          }
        }
  }

  // Depth-first order from the root.
  std::vector<std::vector<size_t>> out_of(out.nodes.size());
  for (size_t i = 0; i < branches.size(); ++i) out_of[static_cast<size_t>(branches[i].node_a)].push_back(i);
  std::vector<int32_t> stack{out.root_node};
  while (!stack.empty()) {
    const int32_t n = stack.back();
    stack.pop_back();
    const auto& list = out_of[static_cast<size_t>(n)];
    for (auto it = list.rbegin(); it != list.rend(); ++it) stack.push_back(branches[*it].node_b);
    for (size_t i : list) out.branches.push_back(branches[i]);
  }
  return out;
}

}  // namespace vessel::prep::skeleton
