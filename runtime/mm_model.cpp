#include "runtime/mm_model.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <climits>
#include <string>
#include <tuple>

#include "common/error.h"
#include "common/spoke_geometry.h"
#include "runtime/deformable_centerline.h"
#include "runtime/kernels/angular_spring.h"
#include "runtime/kernels/spoke_reconstruction.h"
#include "runtime/surface_reconstruction.h"

namespace vessel::runtime {

namespace {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = kernels::kSpokePi;

template <typename M>
inline Vec3 row3(const M& m, Eigen::Index i) { return Vec3(m(i, 0), m(i, 1), m(i, 2)); }
inline void set_row(MatrixX3d& m, Eigen::Index i, const Vec3& v) { m.row(i) = v.transpose(); }

bool finite3(const Vec3& v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

double wrap_angle(double a) {
  a = std::fmod(a + kPi, 2 * kPi);
  if (a < 0) a += 2 * kPi;
  return a - kPi;
}

struct Checker {
  const std::string& file;
  [[noreturn]] void fail(const char* section, const std::string& problem) const {
    throw InputError(file, std::string("section '") + section + "'", problem);
  }
};

}  // namespace

CenterlineModel build_centerline_model(const Package& package, const MMOptions& options,
                                       const std::string& file) {
  const Checker check{file};
  if (!package.medial_atoms) check.fail("medial_atoms", "missing: the MM-Model needs the medial atoms");
  if (!package.spokes) check.fail("spokes", "missing: the MM-Model needs the spokes");
  if (!package.surface) check.fail("surface", "missing: the MM-Model rebuilds the simulation surface");
  const MedialAtomsSection& atoms = *package.medial_atoms;
  const SpokesSection& spokes = *package.spokes;
  const SurfaceSection& surface = *package.surface;

  CenterlineModel m;
  m.options = options;
  m.material = package.material ? *package.material : MaterialSection{};
  m.switch_force_mN = m.material.switch_force_mN;

  // ---- atoms ----
  const int32_t natom = int32_t(atoms.position.rows());
  if (natom < 2) check.fail("medial_atoms", "needs at least 2 atoms, has " + std::to_string(natom));
  if (atoms.radius.size() != natom || atoms.frame.rows() != natom || atoms.branch.size() != natom ||
      atoms.junction.size() != natom)
    check.fail("medial_atoms", "arrays 'radius', 'frame', 'branch', 'junction' must have one row per atom (" +
                                   std::to_string(natom) + ")");
  for (int32_t a = 0; a < natom; ++a) {
    if (!finite3(row3(atoms.position, a)) || !std::isfinite(atoms.radius[a]) || !(atoms.radius[a] > 0))
      check.fail("medial_atoms", "atom " + std::to_string(a) + " has a non-finite position or a radius <= 0");
    for (int c = 0; c < 9; ++c)
      if (!std::isfinite(atoms.frame(a, c))) check.fail("medial_atoms", "atom " + std::to_string(a) + " has a non-finite frame");
  }
  m.natom = natom;
  m.rest_position = atoms.position;
  m.radius = atoms.radius;
  m.rest_frame = atoms.frame;
  m.junction = atoms.junction;
  m.atom_branch = atoms.branch;

  // ---- centerline springs ----
  const int32_t nspring = int32_t(atoms.springs.rows());
  if (nspring < 1) check.fail("medial_atoms", "has no centerline springs");
  m.nspring = nspring;
  m.spring_atoms = atoms.springs;
  m.spring_rest_length.resize(nspring);
  m.spring_stiffness.setConstant(nspring, m.material.centerline_stiffness_mN_per_mm);
  std::vector<std::vector<int32_t>> adj(natom);
  for (int32_t s = 0; s < nspring; ++s) {
    const int32_t i = atoms.springs(s, 0), j = atoms.springs(s, 1);
    if (i < 0 || i >= natom || j < 0 || j >= natom)
      check.fail("medial_atoms", "spring " + std::to_string(s) + " names atom " + std::to_string(i < 0 || i >= natom ? i : j) +
                                     " but there are " + std::to_string(natom));
    if (i == j) check.fail("medial_atoms", "spring " + std::to_string(s) + " joins atom " + std::to_string(i) + " to itself");
    const double l = (row3(atoms.position, i) - row3(atoms.position, j)).norm();
    if (!(l > 1e-9)) check.fail("medial_atoms", "spring " + std::to_string(s) + " joins coincident atoms " +
                                                    std::to_string(i) + " and " + std::to_string(j));
    m.spring_rest_length[s] = l;
    adj[i].push_back(j);
    adj[j].push_back(i);
  }
  m.neighbour_offsets.resize(natom + 1);
  m.neighbours.resize(2 * nspring);
  {
    int32_t o = 0;
    for (int32_t a = 0; a < natom; ++a) {
      m.neighbour_offsets[a] = o;
      for (int32_t b : adj[a]) m.neighbours[o++] = b;
    }
    m.neighbour_offsets[natom] = o;
  }

  // ---- angular springs: every pair of neighbours at every atom (junctions give three) ----
  {
    std::vector<std::array<int32_t, 3>> triplets;
    std::vector<double> rest;
    if (options.use_angular_springs) {
      for (int32_t b = 0; b < natom; ++b)
        for (size_t p = 0; p < adj[b].size(); ++p)
          for (size_t q = p + 1; q < adj[b].size(); ++q) {
            triplets.push_back({adj[b][p], b, adj[b][q]});
            rest.push_back(kernels::included_angle(row3(atoms.position, adj[b][p]), row3(atoms.position, b),
                                                   row3(atoms.position, adj[b][q])));
          }
    }
    m.nangular = int32_t(triplets.size());
    m.angular_atoms.resize(m.nangular, 3);
    m.angular_rest_angle.resize(m.nangular);
    m.angular_stiffness.setConstant(m.nangular, m.material.angular_stiffness_mN_mm_per_rad);
    m.angular_count.setZero(natom);
    for (const auto& tr : triplets) for (int32_t x : tr) ++m.angular_count[x];
    m.angular_rest_binormal.resize(m.nangular, 3);
    m.angular_directional.resize(m.nangular);
    for (int32_t g = 0; g < m.nangular; ++g) {
      m.angular_directional[g] = adj[triplets[g][1]].size() == 2 ? 1 : 0;
      for (int c = 0; c < 3; ++c) m.angular_atoms(g, c) = triplets[g][c];
      m.angular_rest_angle[g] = rest[g];
      const kernels::CurvatureBinormal kb = kernels::curvature_binormal(
          row3(atoms.position, triplets[g][0]), row3(atoms.position, triplets[g][1]), row3(atoms.position, triplets[g][2]));
      if (m.angular_directional[g] && !(kb.denominator > 0))
        check.fail("medial_atoms", "atom " + std::to_string(triplets[g][1]) + ": its neighbours " + std::to_string(triplets[g][0]) +
                                       " and " + std::to_string(triplets[g][2]) + " fold back on each other");
      set_row(m.angular_rest_binormal, g, kb.kb);
    }
  }
  m.return_stiffness.setConstant(natom, options.use_return_springs ? m.material.return_stiffness_mN_per_mm : 0.0);
  m.damping_per_s = m.material.damping_per_s;

  // ---- load candidates: atoms within three springs ----
  {
    std::vector<int32_t> offsets(natom + 1, 0), list;
    std::vector<int32_t> depth(natom, -1);
    for (int32_t a = 0; a < natom; ++a) {
      offsets[a] = int32_t(list.size());
      std::vector<int32_t> frontier{a}, seen{a};
      depth[a] = 0;
      for (int hop = 0; hop < 3; ++hop) {
        std::vector<int32_t> next;
        for (int32_t x : frontier)
          for (int32_t y : adj[x])
            if (depth[y] < 0) { depth[y] = hop + 1; next.push_back(y); seen.push_back(y); }
        frontier.swap(next);
      }
      for (int32_t x : seen) { list.push_back(x); depth[x] = -1; }
    }
    offsets[natom] = int32_t(list.size());
    m.load_candidate_offsets = Eigen::Map<VectorXi>(offsets.data(), natom + 1);
    m.load_candidates = Eigen::Map<VectorXi>(list.data(), Eigen::Index(list.size()));
  }

  // ---- canonical axis (prev, next) of each atom, oriented with its frame tangent ----
  m.atom_axis.setConstant(natom, 2, -1);
  for (int32_t a = 0; a < natom; ++a) {
    const Vec3 t(atoms.frame(a, 0), atoms.frame(a, 1), atoms.frame(a, 2));
    const Vec3 x = row3(atoms.position, a);
    if (adj[a].size() == 1) {
      const int32_t n = adj[a][0];
      if ((row3(atoms.position, n) - x).dot(t) >= 0) m.atom_axis(a, 1) = n; else m.atom_axis(a, 0) = n;
    } else if (adj[a].size() >= 2) {
      double best = -2;
      for (size_t p = 0; p < adj[a].size(); ++p)
        for (size_t q = 0; q < adj[a].size(); ++q) {
          if (p == q) continue;
          const Vec3 d = row3(atoms.position, adj[a][q]) - row3(atoms.position, adj[a][p]);
          const double score = d.normalized().dot(t);
          if (score > best) { best = score; m.atom_axis(a, 0) = adj[a][p]; m.atom_axis(a, 1) = adj[a][q]; }
        }
    }
  }

  // ---- frame propagation tree: a root per component (the atom of least eccentricity, so the
  // transport paths are short), then breadth-first ----
  m.atom_rest_tangent.resize(natom, 3);
  for (int32_t a = 0; a < natom; ++a) set_row(m.atom_rest_tangent, a, atom_tangent(m, m.rest_position, a));
  m.frame_order.resize(natom);
  m.frame_parent.setConstant(natom, -1);
  m.frame_rest_step.resize(natom, 4);
  {
    std::vector<int32_t> component(natom, -1);
    int32_t ncomp = 0;
    for (int32_t a = 0; a < natom; ++a) {
      if (component[a] >= 0) continue;
      std::vector<int32_t> stack{a};
      component[a] = ncomp;
      while (!stack.empty()) {
        const int32_t x = stack.back();
        stack.pop_back();
        for (int32_t y : adj[x]) if (component[y] < 0) { component[y] = ncomp; stack.push_back(y); }
      }
      ++ncomp;
    }
    auto bfs = [&](int32_t root, std::vector<int32_t>& order, std::vector<int32_t>& parent, std::vector<int32_t>& depth) {
      order.clear();
      order.push_back(root);
      depth[root] = 0;
      parent[root] = -1;
      for (size_t i = 0; i < order.size(); ++i)
        for (int32_t y : adj[order[i]])
          if (depth[y] < 0) { depth[y] = depth[order[i]] + 1; parent[y] = order[i]; order.push_back(y); }
    };
    std::vector<int32_t> order, parent(natom, -1), depth(natom, -1);
    std::vector<int32_t> best_root(ncomp, -1), best_ecc(ncomp, INT32_MAX);
    for (int32_t a = 0; a < natom; ++a) {
      std::fill(depth.begin(), depth.end(), -1);
      bfs(a, order, parent, depth);
      int32_t ecc = 0;
      for (int32_t x : order) ecc = std::max(ecc, depth[x]);
      const int32_t c = component[a];
      if (ecc < best_ecc[c] || (ecc == best_ecc[c] && adj[a].size() > adj[best_root[c]].size())) {
        best_ecc[c] = ecc;
        best_root[c] = a;
      }
    }
    int32_t o = 0;
    std::fill(depth.begin(), depth.end(), -1);
    for (int32_t c = 0; c < ncomp; ++c) {
      bfs(best_root[c], order, parent, depth);
      for (int32_t x : order) {
        m.frame_order[o++] = x;
        m.frame_parent[x] = parent[x];
        Eigen::Quaterniond step = Eigen::Quaterniond::Identity();
        if (parent[x] >= 0)
          step = kernels::smallest_rotation(row3(m.atom_rest_tangent, parent[x]), row3(m.atom_rest_tangent, x)).conjugate();
        m.frame_rest_step.row(x) << step.x(), step.y(), step.z(), step.w();
      }
    }
  }

  // ---- spokes ----
  const int32_t nvert = int32_t(surface.vertices.rows());
  const int32_t nspoke = int32_t(spokes.atom.size());
  if (spokes.atom_prev.size() != nspoke || spokes.atom_next.size() != nspoke || spokes.vertex.size() != nspoke ||
      spokes.rest_length.size() != nspoke || spokes.theta.size() != nspoke || spokes.azimuth.size() != nspoke)
    check.fail("spokes", "arrays 'atom', 'atom_prev', 'atom_next', 'vertex', 'rest_length', 'theta', 'azimuth' differ in length");
  if (nspoke != nvert)
    check.fail("spokes", "has " + std::to_string(nspoke) + " spokes but the surface has " + std::to_string(nvert) +
                             " nodes (one spoke per node is needed)");
  m.nvert = nvert;
  m.surface_rest = surface.vertices;
  std::vector<int32_t> vertex_spoke(nvert, -1);
  std::map<std::tuple<int32_t, int32_t, int32_t>, int32_t> axis_index;
  std::vector<std::array<int32_t, 3>> axis_list;
  std::vector<int32_t> spoke_axis_pkg(nspoke);
  for (int32_t s = 0; s < nspoke; ++s) {
    const int32_t b = spokes.atom[s], a = spokes.atom_prev[s], d = spokes.atom_next[s], v = spokes.vertex[s];
    const std::string id = "spoke " + std::to_string(s);
    if (b < 0 || b >= natom) check.fail("spokes", id + " names hub atom " + std::to_string(b) + " but there are " + std::to_string(natom));
    if (a < -1 || a >= natom || d < -1 || d >= natom)
      check.fail("spokes", id + " names a neighbour atom out of range (" + std::to_string(a) + ", " + std::to_string(d) + ")");
    if (a < 0 && d < 0) check.fail("spokes", id + " has neither a previous nor a next atom");
    if (a == b || d == b) check.fail("spokes", id + " names its hub as its own neighbour");
    if (v < 0 || v >= nvert) check.fail("spokes", id + " names vertex " + std::to_string(v) + " but the surface has " + std::to_string(nvert));
    if (vertex_spoke[v] >= 0)
      check.fail("spokes", "vertex " + std::to_string(v) + " has two spokes (" + std::to_string(vertex_spoke[v]) + " and " + std::to_string(s) + ")");
    vertex_spoke[v] = s;
    if (!std::isfinite(spokes.rest_length[s]) || spokes.rest_length[s] < 0 || !std::isfinite(spokes.theta[s]) ||
        !std::isfinite(spokes.azimuth[s]))
      check.fail("spokes", id + " has a non-finite or negative r, theta or azimuth");
    for (int32_t n : {a, d})
      if (n >= 0 && !((row3(atoms.position, n) - row3(atoms.position, b)).norm() > 1e-9))
        check.fail("spokes", id + ": atoms " + std::to_string(b) + " and " + std::to_string(n) + " coincide");
    const auto key = std::make_tuple(b, a, d);
    auto it = axis_index.find(key);
    if (it == axis_index.end()) {
      it = axis_index.emplace(key, int32_t(axis_list.size())).first;
      axis_list.push_back({b, a, d});
    }
    spoke_axis_pkg[s] = it->second;
  }

  // ---- axes at rest ----
  m.naxis = int32_t(axis_list.size());
  m.axis_atoms.resize(m.naxis, 3);
  m.axis_rest_u.resize(m.naxis, 3);
  m.axis_rest_n.resize(m.naxis, 3);
  m.axis_rest_t.resize(m.naxis, 3);
  m.axis_rest_tn.resize(m.naxis, 3);
  m.axis_rest_tb.resize(m.naxis, 3);
  m.axis_rest_theta_i.resize(m.naxis);
  std::vector<Vec3> axis_k0(m.naxis, Vec3::Zero());  // (kn, kb, bend) at rest
  for (int32_t g = 0; g < m.naxis; ++g) {
    const int32_t hb = axis_list[g][0], ha = axis_list[g][1], hd = axis_list[g][2];
    for (int c = 0; c < 3; ++c) m.axis_atoms(g, c) = axis_list[g][c];
    const Vec3 b = row3(atoms.position, hb);
    const Vec3 a = ha >= 0 ? row3(atoms.position, ha) : spoke::mirrored_neighbour(b, row3(atoms.position, hd));
    const Vec3 d = hd >= 0 ? row3(atoms.position, hd) : spoke::mirrored_neighbour(b, a);
    const Vec3 fn(atoms.frame(hb, 3), atoms.frame(hb, 4), atoms.frame(hb, 5));
    const Vec3 fb(atoms.frame(hb, 6), atoms.frame(hb, 7), atoms.frame(hb, 8));
    const Vec3 u = (a - b).normalized();
    const Vec3 v = (d - b).normalized();
    set_row(m.axis_rest_u, g, u);
    set_row(m.axis_rest_n, g, spoke::reference_normal(u, fn, fb));
    Vec3 t = v - u;
    if (!(t.norm() > 1e-12)) t = u.unitOrthogonal();  // folded back on itself at rest
    t.normalize();
    set_row(m.axis_rest_t, g, t);
    const Vec3 tn = spoke::reference_normal(t, fn, fb);
    set_row(m.axis_rest_tn, g, tn);
    set_row(m.axis_rest_tb, g, t.cross(tn));
    const double theta_i = spoke::angle_between(u, v);
    m.axis_rest_theta_i[g] = theta_i;
    const Vec3 k = u + v;
    const double kl = k.norm();
    if (kl > 1e-12) axis_k0[g] = Vec3(k.dot(tn) / kl, k.dot(t.cross(tn)) / kl, kPi - theta_i);
  }

  // ---- spokes sorted by axis, with both encodings ----
  std::vector<int32_t> order(nspoke);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int32_t x, int32_t y) { return spoke_axis_pkg[x] < spoke_axis_pkg[y]; });
  m.nspoke = nspoke;
  m.spoke_vertex.resize(nspoke);
  m.spoke_axis.resize(nspoke);
  m.spoke_basic.resize(nspoke, 3);
  m.spoke_r.resize(nspoke);
  m.spoke_cos_phi.resize(nspoke);
  m.spoke_sin_phi.resize(nspoke);
  m.spoke_beta0.resize(nspoke);
  m.spoke_r_cos_beta0.resize(nspoke);
  m.spoke_r_sin_beta0.resize(nspoke);
  m.spoke_inv_room0.resize(nspoke);
  m.spoke_delta_gain.resize(nspoke);
  m.vertex_spoke.resize(nvert);
  // Axis g's spokes are [axis_spoke_offsets[g], axis_spoke_offsets[g + 1]) (sorted by axis above).
  m.axis_spoke_offsets = VectorXi::Zero(m.naxis + 1);
  for (int32_t s = 0; s < nspoke; ++s) ++m.axis_spoke_offsets[spoke_axis_pkg[s] + 1];
  for (int32_t g = 0; g < m.naxis; ++g) m.axis_spoke_offsets[g + 1] += m.axis_spoke_offsets[g];
  MatrixX3d rest_rebuilt(nvert, 3);
  std::vector<double> spoke_phi(nspoke);
  double mean_radius = m.radius.mean();
  for (int32_t s = 0; s < nspoke; ++s) {
    const int32_t p = order[s];
    const int32_t g = spoke_axis_pkg[p];
    const int32_t v = spokes.vertex[p];
    m.spoke_vertex[s] = v;
    m.spoke_axis[s] = g;
    m.vertex_spoke[v] = s;
    const double r = spokes.rest_length[p], th = spokes.theta[p], az = spokes.azimuth[p];
    const Vec3 coef(r * std::cos(th), r * std::sin(th) * std::cos(az), r * std::sin(th) * std::sin(az));
    m.spoke_basic.row(s) = coef.transpose();
    const Vec3 b = row3(atoms.position, m.axis_atoms(g, 0));
    const Vec3 c0 = kernels::spoke_basic(b, row3(m.axis_rest_u, g), row3(m.axis_rest_n, g), coef);
    const double off = (c0 - row3(surface.vertices, v)).norm();
    if (!(off <= 1e-3 * std::max(1.0, m.radius[m.axis_atoms(g, 0)])))
      check.fail("spokes", "spoke " + std::to_string(p) + " does not rebuild vertex " + std::to_string(v) +
                               " at rest (off by " + std::to_string(off) + " mm): the encoding does not match the atoms");
    set_row(rest_rebuilt, v, c0);
    // Advanced encoding in the rest tangent frame.
    const Vec3 t0 = row3(m.axis_rest_t, g), tn0 = row3(m.axis_rest_tn, g), tb0 = t0.cross(tn0);
    const Vec3 w = c0 - b;
    const double rr = w.norm();
    double phi = 0, beta0 = 0;
    if (rr > 1e-12) {
      const Vec3 sh = w / rr;
      beta0 = std::asin(std::clamp(sh.dot(t0), -1.0, 1.0));
      const Vec3 radial = sh - sh.dot(t0) * t0;
      if (radial.norm() > 1e-12) phi = std::atan2(radial.dot(tb0), radial.dot(tn0));
    }
    spoke_phi[s] = phi;
    m.spoke_r[s] = rr;
    m.spoke_cos_phi[s] = std::cos(phi);
    m.spoke_sin_phi[s] = std::sin(phi);
    m.spoke_beta0[s] = beta0;
    m.spoke_r_cos_beta0[s] = rr * std::cos(beta0);
    m.spoke_r_sin_beta0[s] = rr * std::sin(beta0);
    const Vec3& k0 = axis_k0[g];
    m.spoke_inv_room0[s] = 1.0 / kernels::angular_room(m.spoke_cos_phi[s], m.spoke_sin_phi[s], k0[0], k0[1], k0[2]);
    m.spoke_delta_gain[s] = -(m.spoke_beta0[s] * m.spoke_inv_room0[s]);  // the spoke runs' first product, once
  }

  // ---- masses: each atom carries the wall mass of its spokes' nodes ----
  {
    VectorXd node_area = VectorXd::Zero(nvert);
    for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f) {
      const int32_t i = surface.triangles(f, 0), j = surface.triangles(f, 1), k = surface.triangles(f, 2);
      if (i < 0 || i >= nvert || j < 0 || j >= nvert || k < 0 || k >= nvert)
        check.fail("surface", "triangle " + std::to_string(f) + " names a vertex out of range");
      const double area = 0.5 * (row3(surface.vertices, j) - row3(surface.vertices, i))
                                    .cross(row3(surface.vertices, k) - row3(surface.vertices, i)).norm();
      node_area[i] += area / 3; node_area[j] += area / 3; node_area[k] += area / 3;
    }
    // Axes whose spokes' nodes are consecutive (the reconstruction then writes them as one block).
    m.axis_vertex_start = VectorXi::Constant(m.naxis, -1);
    for (int32_t g = 0; g < m.naxis; ++g) {
      const int32_t first = m.axis_spoke_offsets[g], last = m.axis_spoke_offsets[g + 1];
      bool consecutive = last > first;
      for (int32_t s = first; s < last && consecutive; ++s) consecutive = m.spoke_vertex[s] == m.spoke_vertex[first] + (s - first);
      if (consecutive) m.axis_vertex_start[g] = m.spoke_vertex[first];
    }
    const double areal_density = m.material.density_kg_per_mm3 * m.material.wall_thickness_mm;  // kg/mm²
    m.mass = VectorXd::Zero(natom);
    for (int32_t s = 0; s < nspoke; ++s) m.mass[m.axis_atoms(m.spoke_axis[s], 0)] += areal_density * node_area[m.spoke_vertex[s]];
    // An atom with few or no spokes still needs inertia: at least half the wall ring it spans.
    for (int32_t a = 0; a < natom; ++a) {
      double span = 0;
      for (int32_t b : adj[a]) span += 0.5 * (row3(atoms.position, a) - row3(atoms.position, b)).norm();
      const double ring = areal_density * 2 * kPi * m.radius[a] * span;
      m.mass[a] = std::max(m.mass[a], 0.5 * ring);
      if (!(m.mass[a] > 0)) m.mass[a] = 1e-9;
    }
    m.inv_mass = m.mass.cwiseInverse();
    for (int32_t a = 0; a < natom; ++a)
      if (options.pin_end_atoms && adj[a].size() == 1) m.inv_mass[a] = 0.0;
    for (int32_t a : options.pinned_atoms) {
      if (a < 0 || a >= natom)
        check.fail("medial_atoms", "pinned atom " + std::to_string(a) + " does not exist (there are " + std::to_string(natom) + ")");
      m.inv_mass[a] = 0.0;
    }
  }

  // ---- surface lines ----
  {
    // Arc-length coordinate of each atom along its branch (walk of the branch's atom chain).
    std::map<int32_t, std::vector<int32_t>> branch_members;
    for (int32_t a = 0; a < natom; ++a) branch_members[atoms.branch[a]].push_back(a);
    std::vector<double> arc(natom, 0.0);
    std::vector<Vec3> arc_dir(natom, Vec3::Zero());
    for (auto& [branch, members] : branch_members) {
      std::vector<char> in(natom, 0);
      for (int32_t a : members) in[a] = 1;
      auto degree = [&](int32_t a) { int c = 0; for (int32_t b : adj[a]) c += in[b]; return c; };
      int32_t start = members.front();
      for (int32_t a : members) if (degree(a) <= 1) { start = a; break; }
      std::vector<int32_t> chain{start};
      std::vector<char> seen(natom, 0);
      seen[start] = 1;
      for (bool grown = true; grown;) {
        grown = false;
        for (int32_t b : adj[chain.back()])
          if (in[b] && !seen[b]) { seen[b] = 1; chain.push_back(b); grown = true; break; }
      }
      for (size_t i = 0; i < chain.size(); ++i) {
        if (i > 0) arc[chain[i]] = arc[chain[i - 1]] + (row3(atoms.position, chain[i]) - row3(atoms.position, chain[i - 1])).norm();
        const Vec3 p = row3(atoms.position, chain[i > 0 ? i - 1 : i]);
        const Vec3 q = row3(atoms.position, chain[i + 1 < chain.size() ? i + 1 : i]);
        arc_dir[chain[i]] = (q - p).norm() > 1e-12 ? Vec3((q - p).normalized())
                                                  : Vec3(atoms.frame(chain[i], 0), atoms.frame(chain[i], 1), atoms.frame(chain[i], 2));
      }
      // Atoms of the branch not reached by the walk (a branch that is not a chain) keep arc 0.
    }
    // Line membership: branch key, azimuth sector, coordinate along the branch.
    std::vector<int32_t> key_branch(nspoke, 0);
    std::vector<double> coord(nspoke, 0.0);
    std::vector<char> eligible(nspoke, 0);
    for (int32_t s = 0; s < nspoke; ++s) {
      const int32_t g = m.spoke_axis[s];
      const int32_t hb = m.axis_atoms(g, 0);
      int32_t ref = hb;
      const Vec3 c0 = row3(rest_rebuilt, m.spoke_vertex[s]);
      if (atoms.junction[hb]) {
        // A junction spoke belongs to the branch of the neighbour it leans towards.
        double best = -2;
        for (int c = 1; c < 3; ++c) {
          const int32_t nb = m.axis_atoms(g, c);
          if (nb < 0 || atoms.junction[nb]) continue;
          const double score = (c0 - row3(atoms.position, hb)).normalized().dot(
              (row3(atoms.position, nb) - row3(atoms.position, hb)).normalized());
          if (score > best) { best = score; ref = nb; }
        }
      }
      key_branch[s] = atoms.branch[ref];
      coord[s] = arc[ref] + (c0 - row3(atoms.position, ref)).dot(arc_dir[ref]);
      eligible[s] = std::abs(m.spoke_beta0[s]) < 1.2 && m.spoke_r[s] > 1e-9 * mean_radius;
    }
    int32_t nsector = options.surface_lines;
    if (nsector <= 0) {
      std::vector<double> dphi;
      for (Eigen::Index f = 0; f < surface.triangles.rows(); ++f)
        for (int e = 0; e < 3; ++e) {
          const int32_t si = m.vertex_spoke[surface.triangles(f, e)], sj = m.vertex_spoke[surface.triangles(f, (e + 1) % 3)];
          if (!eligible[si] || !eligible[sj] || key_branch[si] != key_branch[sj]) continue;
          const double d = std::abs(wrap_angle(spoke_phi[si] - spoke_phi[sj]));
          if (d > 0.01) dphi.push_back(d);
        }
      if (dphi.empty()) {
        nsector = 16;
      } else {
        std::nth_element(dphi.begin(), dphi.begin() + dphi.size() / 2, dphi.end());
        nsector = std::clamp(int32_t(std::lround(2 * kPi / dphi[dphi.size() / 2])), 3, 1024);
      }
    }
    double phi_ref = 0;
    for (int32_t s = 0; s < nspoke; ++s) if (eligible[s]) { phi_ref = spoke_phi[s]; break; }
    std::map<std::pair<int32_t, int32_t>, std::vector<int32_t>> lines;
    for (int32_t s = 0; s < nspoke; ++s) {
      if (!eligible[s]) continue;
      const double rel = wrap_angle(spoke_phi[s] - phi_ref) + kPi;  // [0, 2 pi)
      const int32_t sector = int32_t(std::floor(rel / (2 * kPi / nsector) + 0.5)) % nsector;
      lines[{key_branch[s], sector}].push_back(s);
    }
    std::vector<int32_t> offsets{0}, flat;
    for (auto& [key, list] : lines) {
      if (list.size() < 2) continue;
      std::stable_sort(list.begin(), list.end(), [&](int32_t x, int32_t y) { return coord[x] < coord[y]; });
      flat.insert(flat.end(), list.begin(), list.end());
      offsets.push_back(int32_t(flat.size()));
    }
    m.nline = int32_t(offsets.size()) - 1;
    m.line_offsets = Eigen::Map<VectorXi>(offsets.data(), Eigen::Index(offsets.size()));
    m.line_spokes = Eigen::Map<VectorXi>(flat.data(), Eigen::Index(flat.size()));
    m.line_hub.resize(m.line_spokes.size());
    m.line_vertex.resize(m.line_spokes.size());
    m.spoke_line_entry.setConstant(nspoke, -1);
    for (Eigen::Index i = 0; i < m.line_spokes.size(); ++i) {
      m.line_hub[i] = m.axis_atoms(m.spoke_axis[m.line_spokes[i]], 0);
      m.line_vertex[i] = m.spoke_vertex[m.line_spokes[i]];
      m.spoke_line_entry[m.line_spokes[i]] = int32_t(i);
    }
  }
  // ---- crossing guard (surface_reconstruction.cpp, no_crossing_possible): the distinct axis
  // pairs of consecutive line entries with different hubs, and per axis the bounds of its
  // spokes' rest geometry ----
  {
    std::vector<std::pair<int32_t, int32_t>> pairs;
    for (int32_t l = 0; l < m.nline; ++l)
      for (int32_t j = m.line_offsets[l]; j + 1 < m.line_offsets[l + 1]; ++j)
        if (m.line_hub[j] != m.line_hub[j + 1])
          pairs.emplace_back(m.spoke_axis[m.line_spokes[j]], m.spoke_axis[m.line_spokes[j + 1]]);
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    m.nline_axis_pair = int32_t(pairs.size());
    m.line_axis_pairs.resize(m.nline_axis_pair, 2);
    for (int32_t q = 0; q < m.nline_axis_pair; ++q) m.line_axis_pairs(q, 0) = pairs[q].first, m.line_axis_pairs(q, 1) = pairs[q].second;
    m.axis_crossing_bound.resize(m.naxis, 6);
    for (int32_t g = 0; g < m.naxis; ++g) {
      double rs_min = 0, rs_max = 0, r_max = 0, beta_max = 0, room_min = kPi;  // an axis without spokes: zeros
      for (int32_t s = m.axis_spoke_offsets[g]; s < m.axis_spoke_offsets[g + 1]; ++s) {
        const bool first = s == m.axis_spoke_offsets[g];
        rs_min = first ? m.spoke_r_sin_beta0[s] : std::min(rs_min, m.spoke_r_sin_beta0[s]);
        rs_max = first ? m.spoke_r_sin_beta0[s] : std::max(rs_max, m.spoke_r_sin_beta0[s]);
        r_max = std::max(r_max, m.spoke_r[s]);
        beta_max = std::max(beta_max, std::abs(m.spoke_beta0[s]));
        room_min = std::min(room_min, 1.0 / m.spoke_inv_room0[s]);
      }
      const Vec3& k0 = axis_k0[g];
      const double bound[6] = {rs_min, rs_max, r_max, room_min > 0 ? beta_max / room_min : HUGE_VAL, k0[2] * k0[0],
                               k0[2] * k0[1]};
      for (int c = 0; c < 6; ++c) m.axis_crossing_bound(g, c) = bound[c];
    }
  }

  // ---- DAL capacity ----
  m.nvirtual_capacity = 2 * natom;
  m.ndal_spring_capacity = 2 * (natom + 3 * nspring);
  m.dal_spring_stiffness = options.dal_stiffness_factor * m.material.centerline_stiffness_mN_per_mm;
  m.dal_rebuild_cos = std::cos(options.dal_rebuild_angle_rad);

  // ---- implicit step: solve order and profile capacity (runtime/centerline_implicit.cpp) ----
  {
    const std::vector<int32_t> order = centerline_solve_order(m);
    m.solve_order = Eigen::Map<const VectorXi>(order.data(), Eigen::Index(order.size()));
    m.envelope_capacity = centerline_envelope_capacity(m);
  }

  // ---- blow-up guard ----
  if (options.blowup_distance_mm > 0) {
    m.blowup_distance_mm = options.blowup_distance_mm;
  } else {
    Vec3 lo = row3(surface.vertices, 0), hi = lo;
    for (int32_t v = 0; v < nvert; ++v) { lo = lo.cwiseMin(row3(surface.vertices, v)); hi = hi.cwiseMax(row3(surface.vertices, v)); }
    m.blowup_distance_mm = 100.0 * std::max(1.0, (hi - lo).norm());
  }
  return m;
}

CenterlineState make_centerline_state(const CenterlineModel& model) {
  CenterlineState s;
  const int32_t nnode = model.natom + model.nvirtual_capacity;
  s.position.setZero(nnode, 3);
  s.velocity.setZero(nnode, 3);
  s.force.setZero(nnode, 3);
  s.node_inv_mass.setZero(nnode);
  s.external.setZero(model.natom, 3);
  s.angular_target = model.angular_rest_binormal;
  s.dal_spring_nodes.setZero(model.ndal_spring_capacity, 2);
  s.dal_rest_length.setZero(model.ndal_spring_capacity);
  s.dal_hops.setZero(model.natom);
  s.dal_queue.setZero(model.natom);
  s.tangent.setZero(model.natom, 3);
  s.atom_rotation.setZero(model.natom, 4);
  s.axis_u.setZero(model.naxis, 3);
  s.axis_n.setZero(model.naxis, 3);
  s.axis_t.setZero(model.naxis, 3);
  s.axis_tn.setZero(model.naxis, 3);
  s.axis_k.setZero(model.naxis, 3);
  s.axis_rotation.setZero(model.naxis, 9);
  s.axis_scratch.setZero(model.naxis, 8);
  s.surface_base.setZero(model.nvert, 3);
  s.spoke_end_x.setZero(model.nspoke);
  s.spoke_end_y.setZero(model.nspoke);
  s.spoke_end_z.setZero(model.nspoke);
  s.spoke_small_change.setZero(model.nspoke);
  s.spoke_respaced.assign(model.nspoke, 0);
  s.line_scan.setZero(7, model.nline > 0 ? model.line_offsets[model.nline] : 0);
  s.node_slot.setConstant(nnode, -1);
  s.slot_first.setZero(nnode);
  s.slot_start.setZero(nnode + 1);
  s.solver_envelope.setZero(std::max(model.envelope_capacity, 1) + 4);
  s.solver_factor_columns.setZero(s.solver_envelope.size());
  s.solver_lanes.setZero(4 * (model.natom + model.nvirtual_capacity));
  s.solver_rhs.setZero(3 * nnode);
  s.solver_stiffness.setZero(std::max(model.envelope_capacity, 1));
  s.node_mass.setZero(nnode);
  s.refresh_tolerance2.setZero(model.nspring + model.ndal_spring_capacity);
  s.bdf2_shift.setZero(nnode, 3);
  s.factor_spring_vector.setZero(model.nspring + model.ndal_spring_capacity, 3);
  s.previous_position.setZero(nnode, 3);
  s.previous_velocity.setZero(nnode, 3);
  s.stepped_position.setZero(nnode, 3);
  s.element_block.setConstant(3 * model.nspring + 6 * model.nangular + 3 * model.ndal_spring_capacity + nnode, -1);
  reset_centerline_state(model, s);
  return s;
}

void reset_centerline_state(const CenterlineModel& model, CenterlineState& state) {
  release_dal(model, state);
  for (int32_t a = 0; a < model.natom; ++a) {
    state.position.row(a) = model.rest_position.row(a);
    state.velocity.row(a).setZero();
    state.force.row(a).setZero();
    state.external.row(a).setZero();
    state.node_inv_mass[a] = model.inv_mass[a];
  }
  for (int32_t g = 0; g < model.nangular; ++g) {
    state.angular_target.row(g) = model.angular_rest_binormal.row(g);
  }
  state.global_mode = false;
  state.asleep = true;
  state.solver_pattern_dirty = true;
  state.factor_valid = false;
  state.history_valid = false;
  // Both mechanisms' axes at rest, then the configured reconstruction.
  update_spoke_axes(model, state, Reconstruction::basic);
  reconstruct_surface(model, state);
}

namespace {
// Every atom within the sleep distance of rest and slower than the sleep speed (no DAL).
bool centerline_at_rest(const CenterlineModel& model, const CenterlineState& state) {
  if (state.dal_active) return false;
  const double d2 = model.options.sleep_distance_mm * model.options.sleep_distance_mm;
  const double v2 = model.options.sleep_speed_mm_per_s * model.options.sleep_speed_mm_per_s;
  for (int32_t a = 0; a < model.natom; ++a)
    if ((row3(state.position, a) - row3(model.rest_position, a)).squaredNorm() > d2 ||
        row3(state.velocity, a).squaredNorm() > v2)
      return false;
  return true;
}
}  // namespace

bool mm_is_global(const CenterlineModel& model, const MMForces& forces) {
  Vec3 total = Vec3::Zero();
  for (int32_t f = 0; f < forces.count; ++f)
    if (finite3(forces.forces[f].force_mN)) total += forces.forces[f].force_mN;
  return total.norm() > model.switch_force_mN;
}

void mm_compose_surface(const CenterlineModel& model, const CenterlineState& state,
                        const Eigen::Ref<const MatrixX3d>& local_rest_positions, Eigen::Ref<MatrixX3d> surface_positions) {
  if (surface_positions.rows() != model.nvert) return;
  const bool has_local = local_rest_positions.rows() == model.nvert;
  if (!has_local) {
    if (surface_positions.outerStride() == 3)  // contiguous rows, like surface_base: one flat copy
      Eigen::Map<Eigen::VectorXd>(surface_positions.data(), 3 * model.nvert) =
          Eigen::Map<const Eigen::VectorXd>(state.surface_base.data(), 3 * model.nvert);
    else
      surface_positions = state.surface_base;
    return;
  }
  for (int32_t s = 0; s < model.nspoke; ++s) {
    const int32_t v = model.spoke_vertex[s];
    const int32_t g = model.spoke_axis[s];
    const Vec3 d = row3(local_rest_positions, v) - row3(model.surface_rest, v);
    const auto q = state.axis_rotation.row(g);
    for (int i = 0; i < 3; ++i)
      surface_positions(v, i) = state.surface_base(v, i) + q[3 * i] * d[0] + q[3 * i + 1] * d[1] + q[3 * i + 2] * d[2];
  }
}

Vec3 mm_force_to_rest_space(const CenterlineModel& model, const CenterlineState& state, int32_t vertex,
                            const Vec3& force_mN) {
  if (vertex < 0 || vertex >= model.nvert) return Vec3::Zero();
  const auto q = state.axis_rotation.row(model.spoke_axis[model.vertex_spoke[vertex]]);
  Vec3 out;
  for (int j = 0; j < 3; ++j) out[j] = q[j] * force_mN[0] + q[3 + j] * force_mN[1] + q[6 + j] * force_mN[2];
  return out;
}

void mm_step(const CenterlineModel& model, CenterlineState& state, const MMForces& forces, double dt,
             const Eigen::Ref<const MatrixX3d>& local_rest_positions, Eigen::Ref<MatrixX3d> surface_positions) {
  // Without a local displacement the surface is the reconstruction itself: a reconstruction
  // this step writes it straight into contiguous output rows (no copy of surface_base after).
  const bool direct = local_rest_positions.rows() != model.nvert && surface_positions.rows() == model.nvert &&
                      surface_positions.outerStride() == 3;
  bool reconstructed = false;
  if (dt > 0 && std::isfinite(dt)) {
    const bool global = mm_is_global(model, forces);
    if (global) {
      distribute_global_forces(model, state, forces);
      Vec3 total = Vec3::Zero();
      for (int32_t a = 0; a < model.natom; ++a) total += row3(state.external, a);
      if (model.options.use_dal && total.norm() > 0) {
        const Vec3 dir = total.normalized();
        if (!state.dal_active || dir.dot(state.dal_direction) < model.dal_rebuild_cos)
          build_dal(model, state, dir);
      }
    } else {
      for (int32_t a = 0; a < model.natom; ++a) state.external.row(a).setZero();
      if (state.dal_active) release_dal(model, state);
    }
    state.global_mode = global;
    if (global) state.asleep = false;
    if (!state.asleep) {
      advance_centerline(model, state, dt, /*refresh_frames=*/false);  // frames are those of the last reconstruction
      if (!global && centerline_at_rest(model, state)) {
        // Snap to rest and rebuild once; later local steps skip both (MMOptions::sleep_*).
        for (int32_t a = 0; a < model.natom; ++a) {
          state.position.row(a) = model.rest_position.row(a);
          state.velocity.row(a).setZero();
        }
        state.asleep = true;
      }
      reconstruct_surface(model, state, direct ? surface_positions.data() : nullptr);
      reconstructed = true;
    }
    ++state.steps;
  }
  if (!(direct && reconstructed)) mm_compose_surface(model, state, local_rest_positions, surface_positions);
}

void mm_step(const CenterlineModel& model, CenterlineState& state, const MMForces& forces, double dt,
             Eigen::Ref<MatrixX3d> surface_positions) {
  mm_step(model, state, forces, dt, Eigen::Ref<const MatrixX3d>(MatrixX3d()), surface_positions);
}

}  // namespace vessel::runtime
