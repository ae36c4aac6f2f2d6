#include "runtime/scenes.h"

#include "common/vessel_material.h"

#include <algorithm>
#include <cmath>
#include <array>
#include <map>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "common/spoke_geometry.h"
#include "datasets/tube_mesh.h"
#include "runtime/kernels/tet_volume.h"
#include "runtime/step.h"

namespace vessel::runtime::scenes {

MaterialSection scene_material() {
  // The constants prep writes into packages (common/vessel_material.h), calibrated on this
  // artificial vessel held at both ends: LF(10) moves the loaded point 0.34 mm (surface) / 0.33 mm
  // (volume), about a tenth of the 4 mm radius; GF(400) moves the loaded cross-section 7.5 / 7.2
  // mm, about one 8 mm diameter, and the MM-Model's centerline about as much.
  return calibrated_vessel_material();
}

ModelOptions scene_model_options() {
  ModelOptions o;
  o.integrator = Integrator::implicit_euler;
  o.hold_ends = true;
  o.tet_volume_stiffness_mN_per_mm = 24.0;
  o.anchor_stiffness_mN_per_mm = 0.1;  // every surface node to its rest position
  return o;
}

namespace {

// Splits the prism with bottom (a, b, c) and top (d, e, f) (vertical edges a-d, b-e, c-f) into
// three tets so that each quad face is cut by the diagonal through its smallest node index,
// which makes neighbouring prisms conform (Dompierre et al. 1999, "How to subdivide pyramids,
// prisms and hexahedra into tetrahedra").
void split_prism(std::array<int32_t, 6> v, std::vector<std::array<int32_t, 4>>& tets) {
  // Move the smallest index to position 0 by a rotation of both triangles or a top/bottom swap
  // (the six symmetries that keep the vertical edges vertical).
  static const int kPerm[6][6] = {{0, 1, 2, 3, 4, 5}, {1, 2, 0, 4, 5, 3}, {2, 0, 1, 5, 3, 4},
                                  {3, 5, 4, 0, 2, 1}, {4, 3, 5, 1, 0, 2}, {5, 4, 3, 2, 1, 0}};
  const int smallest = int(std::min_element(v.begin(), v.end()) - v.begin());
  std::array<int32_t, 6> w;
  for (int k = 0; k < 6; ++k) w[size_t(k)] = v[size_t(kPerm[smallest][k])];
  const int32_t a = w[0], b = w[1], c = w[2], d = w[3], e = w[4], f = w[5];
  if (std::min(b, f) < std::min(c, e)) {
    tets.push_back({a, b, c, f});
    tets.push_back({a, b, f, e});
  } else {
    tets.push_back({a, b, c, e});
    tets.push_back({a, e, c, f});
  }
  tets.push_back({a, e, f, d});
}

}  // namespace

TetMeshSection ring_tube_tets(const SurfaceMesh& surface, int ring_count, int ring_points, int radial_layers) {
  const int32_t nring_vertex = ring_count * ring_points;
  const int32_t nvert = int32_t(surface.vertices.rows());
  if (ring_count < 2 || ring_points < 3 || nvert != nring_vertex + 2 || radial_layers < 1)
    throw std::invalid_argument("ring_tube_tets: expected " + std::to_string(ring_count) + " rings of " +
                                std::to_string(ring_points) + " points plus two cap centres, got " +
                                std::to_string(nvert) + " vertices");
  auto ring_of = [&](int32_t v) { return v < nring_vertex ? v / ring_points : -1; };
  auto ring_centroid = [&](int k) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int i = 0; i < ring_points; ++i) c += surface.vertices.row(k * ring_points + i).transpose();
    return Eigen::Vector3d(c / ring_points);
  };
  // Cap centres: the two non-ring vertices; the one nearer ring 0 is the start centre.
  int32_t start_centre = nring_vertex, end_centre = nring_vertex + 1;
  if ((surface.vertices.row(start_centre).transpose() - ring_centroid(0)).norm() >
      (surface.vertices.row(end_centre).transpose() - ring_centroid(0)).norm())
    std::swap(start_centre, end_centre);

  // Nodes: the surface vertices; then the inner rings, layer l = 1 .. radial_layers - 1 at
  // (1 - l / radial_layers) of the way from the ring's centroid to each surface point; then one
  // axis node per interior ring (the end rings use their cap centres).
  const int32_t ninner = (radial_layers - 1) * nring_vertex;
  const int ninterior_axis = ring_count - 2;
  TetMeshSection mesh;
  mesh.nodes.resize(nvert + ninner + ninterior_axis, 3);
  mesh.nodes.topRows(nvert) = surface.vertices;
  auto node = [&](int layer, int32_t ring_vertex) {
    return layer == 0 ? ring_vertex : nvert + (layer - 1) * nring_vertex + ring_vertex;
  };
  for (int l = 1; l < radial_layers; ++l) {
    const double fraction = 1.0 - double(l) / radial_layers;
    for (int k = 0; k < ring_count; ++k) {
      const Eigen::Vector3d c = ring_centroid(k);
      for (int i = 0; i < ring_points; ++i) {
        const int32_t v = k * ring_points + i;
        mesh.nodes.row(node(l, v)) = (c + fraction * (surface.vertices.row(v).transpose() - c)).transpose();
      }
    }
  }
  std::vector<int32_t> centre(static_cast<size_t>(ring_count));
  centre[0] = start_centre;
  centre[size_t(ring_count - 1)] = end_centre;
  for (int k = 1; k + 1 < ring_count; ++k) {
    centre[size_t(k)] = nvert + ninner + k - 1;
    mesh.nodes.row(centre[size_t(k)]) = ring_centroid(k).transpose();
  }

  std::vector<std::array<int32_t, 4>> tets;
  std::map<std::pair<int32_t, int32_t>, int> rungs;  // ring-k vertex, ring-(k+1) vertex -> k
  const int core = radial_layers - 1;  // the innermost layer, around the axis
  for (Eigen::Index t = 0; t < surface.triangles.rows(); ++t) {
    const int32_t a = surface.triangles(t, 0), b = surface.triangles(t, 1), c = surface.triangles(t, 2);
    if (ring_of(a) < 0 || ring_of(b) < 0 || ring_of(c) < 0) continue;  // a cap fan
    const int lo = std::min({ring_of(a), ring_of(b), ring_of(c)});
    const int count_lo = (ring_of(a) == lo) + (ring_of(b) == lo) + (ring_of(c) == lo);
    if (std::max({ring_of(a), ring_of(b), ring_of(c)}) != lo + 1)
      throw std::invalid_argument("ring_tube_tets: triangle " + std::to_string(t) + " does not join two consecutive rings");
    // Annular layers: a prism between the triangle's copies on layers l + 1 and l.
    for (int l = 0; l < core; ++l)
      split_prism({node(l + 1, a), node(l + 1, b), node(l + 1, c), node(l, a), node(l, b), node(l, c)}, tets);
    // Core: the slab between two rings split around its axis. One tet per side triangle (apex
    // at the centre of the ring holding two of its vertices) and one per edge joining the rings.
    tets.push_back({centre[size_t(count_lo == 2 ? lo : lo + 1)], node(core, a), node(core, b), node(core, c)});
    const int32_t tri[3] = {a, b, c};
    for (int e = 0; e < 3; ++e) {
      int32_t u = tri[e], w = tri[(e + 1) % 3];
      if (ring_of(u) == ring_of(w)) continue;
      if (ring_of(u) > ring_of(w)) std::swap(u, w);
      rungs[{u, w}] = lo;
    }
  }
  for (const auto& [edge, k] : rungs)
    tets.push_back({centre[size_t(k)], centre[size_t(k + 1)], node(core, edge.first), node(core, edge.second)});

  mesh.tets.resize(Eigen::Index(tets.size()), 4);
  for (size_t t = 0; t < tets.size(); ++t) {
    auto& q = tets[t];
    const double volume = kernels::tet_volume(mesh.nodes.row(q[0]).transpose(), mesh.nodes.row(q[1]).transpose(),
                                              mesh.nodes.row(q[2]).transpose(), mesh.nodes.row(q[3]).transpose());
    if (volume < 0) std::swap(q[2], q[3]);
    for (int c = 0; c < 4; ++c) mesh.tets(Eigen::Index(t), c) = q[size_t(c)];
  }
  mesh.surface_node.resize(nvert);
  for (int32_t v = 0; v < nvert; ++v) mesh.surface_node[v] = v;
  return mesh;
}

namespace {

// Medial atoms and spokes for a ring tube, encoded with common/spoke_geometry.h as prep does:
// one atom at the centroid of every ring but the two end rings (so no spoke has zero length),
// frames by parallel transport, a spring between consecutive atoms; each vertex's hub is the
// atom of its ring (end rings and cap centres: the end atoms), A/D the previous/next atom
// (-1 = mirrored through B at the branch ends).
void add_ring_tube_medial_sections(Package& package, int ring_count, int ring_points) {
  const MatrixX3d& x = package.surface->vertices;
  const int32_t nring_vertex = ring_count * ring_points;
  const int32_t natom = ring_count - 2;
  using Vec3 = Eigen::Vector3d;
  std::vector<Vec3> pos(static_cast<size_t>(natom));
  std::vector<double> radius(static_cast<size_t>(natom), 0.0);
  for (int a = 0; a < natom; ++a) {
    Vec3 c = Vec3::Zero();
    for (int i = 0; i < ring_points; ++i) c += x.row((a + 1) * ring_points + i).transpose();
    pos[size_t(a)] = c / ring_points;
    for (int i = 0; i < ring_points; ++i) radius[size_t(a)] += (x.row((a + 1) * ring_points + i).transpose() - pos[size_t(a)]).norm();
    radius[size_t(a)] /= ring_points;
  }
  std::vector<Vec3> tangent(static_cast<size_t>(natom)), normal(static_cast<size_t>(natom));
  for (int a = 0; a < natom; ++a) {
    const Vec3 p = pos[size_t(std::max(0, a - 1))], q = pos[size_t(std::min(natom - 1, a + 1))];
    tangent[size_t(a)] = (q - p).normalized();
    if (a == 0) {
      normal[0] = tangent[0].unitOrthogonal();
    } else {
      Vec3 n = spoke::transport(tangent[size_t(a - 1)], tangent[size_t(a)], normal[size_t(a - 1)]);
      normal[size_t(a)] = (n - n.dot(tangent[size_t(a)]) * tangent[size_t(a)]).normalized();
    }
  }
  MedialAtomsSection atoms;
  atoms.position.resize(natom, 3);
  atoms.radius.resize(natom);
  atoms.frame.resize(natom, 9);
  atoms.branch.setZero(natom);
  atoms.junction.setZero(natom);
  atoms.springs.resize(natom - 1, 2);
  for (int a = 0; a < natom; ++a) {
    atoms.position.row(a) = pos[size_t(a)].transpose();
    atoms.radius[a] = radius[size_t(a)];
    const Vec3 b = tangent[size_t(a)].cross(normal[size_t(a)]);
    for (int c = 0; c < 3; ++c) {
      atoms.frame(a, c) = tangent[size_t(a)][c];
      atoms.frame(a, 3 + c) = normal[size_t(a)][c];
      atoms.frame(a, 6 + c) = b[c];
    }
    if (a + 1 < natom) atoms.springs.row(a) << a, a + 1;
  }

  const int32_t nvert = int32_t(x.rows());
  SpokesSection sp;
  for (VectorXi* v : {&sp.atom, &sp.atom_prev, &sp.atom_next, &sp.vertex}) v->resize(nvert);
  for (VectorXd* v : {&sp.rest_length, &sp.theta, &sp.azimuth, &sp.lambda}) v->resize(nvert);
  sp.plane_normal.resize(nvert, 3);
  // The start cap centre is the non-ring vertex nearer the first atom.
  int32_t start_centre = nring_vertex, end_centre = nring_vertex + 1;
  if ((x.row(start_centre).transpose() - pos.front()).norm() > (x.row(end_centre).transpose() - pos.front()).norm())
    std::swap(start_centre, end_centre);
  for (int32_t v = 0; v < nvert; ++v) {
    int hub;
    if (v < nring_vertex) hub = std::clamp(v / ring_points - 1, 0, natom - 1);
    else hub = v == start_centre ? 0 : natom - 1;
    const int prev = hub > 0 ? hub - 1 : -1, next = hub + 1 < natom ? hub + 1 : -1;
    const Vec3 bpos = pos[size_t(hub)];
    const Vec3 apos = prev >= 0 ? pos[size_t(prev)] : spoke::mirrored_neighbour(bpos, pos[size_t(next)]);
    const Vec3 dpos = next >= 0 ? pos[size_t(next)] : spoke::mirrored_neighbour(bpos, apos);
    const Vec3 u = (apos - bpos).normalized();
    const Vec3 refn = spoke::reference_normal(u, normal[size_t(hub)], tangent[size_t(hub)].cross(normal[size_t(hub)]));
    const Vec3 c = x.row(v).transpose();
    const spoke::Coords coords = spoke::encode(apos, bpos, refn, c);
    sp.atom[v] = hub;
    sp.atom_prev[v] = prev;
    sp.atom_next[v] = next;
    sp.vertex[v] = v;
    sp.rest_length[v] = coords.r;
    sp.theta[v] = coords.theta;
    sp.azimuth[v] = coords.azimuth;
    sp.lambda[v] = coords.theta / spoke::angle_between(apos - bpos, dpos - bpos);
    Vec3 pn = u.cross(c - bpos);
    if (pn.norm() < 1e-12) pn = refn.cross(u);
    sp.plane_normal.row(v) = pn.normalized().transpose();
  }
  package.medial_atoms = atoms;
  package.spokes = sp;
}

}  // namespace

Package ring_tube_package(const datasets::SyntheticVessel& vessel, int ring_count, int ring_points,
                          int radial_layers) {
  if (vessel.truth.branches.size() != 1)
    throw std::invalid_argument("ring_tube_package: expected a single-branch tube, got " +
                                std::to_string(vessel.truth.branches.size()) + " branches");
  Package package;
  package.metadata = default_metadata();
  package.metadata["source"] = vessel.name;
  package.surface = SurfaceSection{vessel.surface.vertices, vessel.surface.triangles};

  const datasets::TrueBranch& branch = vessel.truth.branches[0];
  const int32_t n = int32_t(branch.points.rows());
  CenterlineSection cl;
  cl.points = branch.points;
  cl.radius = branch.radius;
  cl.edges.resize(n - 1, 2);
  for (int32_t i = 0; i + 1 < n; ++i) cl.edges.row(i) << i, i + 1;
  cl.branch_offsets.resize(2);
  cl.branch_offsets << 0, n;
  cl.branch_points.resize(n);
  for (int32_t i = 0; i < n; ++i) cl.branch_points[i] = i;
  cl.junctions.resize(0);
  cl.end_points.resize(2);
  cl.end_points << 0, n - 1;
  cl.end_kind.resize(2);
  cl.end_kind << 0, 1;
  cl.end_normals.resize(2, 3);
  cl.end_normals.row(0) = (branch.points.row(0) - branch.points.row(1)).normalized();
  cl.end_normals.row(1) = (branch.points.row(n - 1) - branch.points.row(n - 2)).normalized();
  package.centerline = cl;

  package.tet_mesh = ring_tube_tets(vessel.surface, ring_count, ring_points, radial_layers);
  add_ring_tube_medial_sections(package, ring_count, ring_points);
  package.material = scene_material();
  return package;
}

Package artificial_vessel_package() {
  return ring_tube_package(datasets::paper_artificial_vessel(), 38, 30, 3);
}

Package small_tube_package(int rings, int ring_points) {
  datasets::TubeCurve curve;
  curve.point = [](double s) { return Eigen::Vector3d(s, 0.0, 0.0); };
  curve.tangent = [](double) { return Eigen::Vector3d(1.0, 0.0, 0.0); };
  curve.length = 40.0;
  datasets::SweepOptions sweep;
  sweep.ring_points = ring_points;
  sweep.ring_count = rings;
  sweep.capped = true;
  sweep.cap_style = datasets::CapStyle::fan;
  const datasets::SyntheticVessel tube =
      datasets::sweep_tube("small-tube", curve, [](double) { return 4.0; }, sweep);
  return ring_tube_package(tube, rings, ring_points, 1);
}

// ---- loads -------------------------------------------------------------------------------

const std::vector<Table1Load>& table1_loads() {
  static const std::vector<Table1Load> loads = {
      {"LF(10)", 10.0, 1}, {"LF(20)", 20.0, 1}, {"GF(100)", 100.0, 10}, {"GF(200)", 200.0, 10}, {"GF(400)", 400.0, 10}};
  return loads;
}

std::vector<int32_t> load_vertices(const Model& model, int points) {
  // The middle of the tube: the unpinned vertices farthest from every pinned one (the middle
  // ring band of a tube held at both ends); among them the one with the largest z.
  const MatrixX3d& x = model.surface_rest;
  std::vector<int32_t> pinned;
  for (int32_t v = 0; v < model.nvert; ++v)
    if (model.vertex_pinned[v]) pinned.push_back(v);
  std::vector<double> clearance(size_t(model.nvert), 0.0);  // distance to the nearest pinned vertex
  double best = 0;
  for (int32_t v = 0; v < model.nvert; ++v) {
    double nearest = pinned.empty() ? 0.0 : 1e300;
    for (const int32_t p : pinned) nearest = std::min(nearest, (x.row(v) - x.row(p)).norm());
    clearance[size_t(v)] = model.vertex_pinned[v] ? -1.0 : nearest;
    best = std::max(best, clearance[size_t(v)]);
  }
  int32_t top = -1;
  for (int32_t v = 0; v < model.nvert; ++v) {
    if (clearance[size_t(v)] < 0.9 * best || model.vertex_pinned[v]) continue;
    if (top < 0 || x(v, 2) > x(top, 2) + 1e-12) top = v;
  }
  if (top < 0) top = 0;
  std::vector<int32_t> out = {top};
  std::vector<std::pair<double, int32_t>> by_distance;
  for (int32_t v = 0; v < model.nvert; ++v)
    if (v != top && !model.vertex_pinned[v]) by_distance.push_back({(x.row(v) - x.row(top)).squaredNorm(), v});
  std::sort(by_distance.begin(), by_distance.end());
  for (size_t k = 0; k < by_distance.size() && int(out.size()) < points; ++k) out.push_back(by_distance[k].second);
  return out;
}

void apply_load(const Model& model, double total_force_mN, int points, const Eigen::Vector3d& direction,
                Inputs& inputs) {
  inputs.clear_forces();
  const std::vector<int32_t> vertices = load_vertices(model, points);
  for (const int32_t v : vertices) inputs.add_force(v, direction.normalized() * (total_force_mN / double(vertices.size())));
}

Eigen::Vector3d inward_normal(const Model& model, int32_t vertex) {
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (Eigen::Index t = 0; t < model.triangles.rows(); ++t) {
    const auto tri = model.triangles.row(t);
    if (tri[0] != vertex && tri[1] != vertex && tri[2] != vertex) continue;
    const Eigen::Vector3d a = model.surface_rest.row(tri[0]), b = model.surface_rest.row(tri[1]),
                          c = model.surface_rest.row(tri[2]);
    n += (b - a).cross(c - a);  // area-weighted outward normal
  }
  return n.norm() > 0 ? Eigen::Vector3d(-n.normalized()) : Eigen::Vector3d(0, 0, -1);
}

void apply_load(const Model& model, const Table1Load& load, Inputs& inputs) {
  const std::vector<int32_t> vertices = load_vertices(model, load.points);
  apply_load(model, load.force_mN, load.points, inward_normal(model, vertices[0]), inputs);
}

const std::vector<ProbePhase>& probe_phases() {
  static const std::vector<ProbePhase> phases = {{"press", 0.0, 0.1},  {"tremor", 0.1, 0.6},  {"slide", 0.6, 1.1},
                                                 {"push", 1.1, 1.4},   {"release", 1.4, 1.5}, {"rest", 1.5, 2.0}};
  return phases;
}

double probe_duration_s() { return probe_phases().back().end_s; }

double probe_force_mN(double t) {
  constexpr double kPoke = 10.0, kPush = 150.0, kPi = 3.14159265358979323846;
  auto smooth = [](double u) {
    u = std::clamp(u, 0.0, 1.0);
    return u * u * (3.0 - 2.0 * u);
  };
  if (!(t >= 0.0) || t >= 1.5) return 0.0;
  if (t < 0.1) return kPoke * smooth(t / 0.1);
  if (t < 0.6) return kPoke * (1.0 + 0.1 * std::sin(2.0 * kPi * 4.0 * (t - 0.1)));
  if (t < 1.1) return kPoke;
  if (t < 1.4) return kPoke + (kPush - kPoke) * smooth((t - 1.1) / 0.1);
  return kPush * (1.0 - smooth((t - 1.4) / 0.1));
}

std::vector<int32_t> probe_path(const Model& model, int length) {
  const MatrixX3d& x = model.surface_rest;
  std::vector<std::vector<int32_t>> neighbours(size_t(model.nvert));
  for (Eigen::Index t = 0; t < model.triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c) {
      const int32_t a = model.triangles(t, c), b = model.triangles(t, (c + 1) % 3);
      neighbours[size_t(a)].push_back(b);
      neighbours[size_t(b)].push_back(a);
    }
  std::vector<int32_t> path = {load_vertices(model, 1)[0]};
  const Eigen::Vector3d n = inward_normal(model, path[0]);
  Eigen::Vector3d d = Eigen::Vector3d::UnitX() - n.x() * n;
  if (d.norm() < 1e-6) d = Eigen::Vector3d::UnitY() - n.y() * n;
  d.normalize();
  while (int(path.size()) < length) {
    const int32_t at = path.back();
    int32_t next = -1;
    double best = 0.0;
    for (const int32_t j : neighbours[size_t(at)]) {
      if (model.vertex_pinned[j] || std::find(path.begin(), path.end(), j) != path.end()) continue;
      const double along = (x.row(j) - x.row(at)).dot(d.transpose());
      if (along > best) best = along, next = j;
    }
    if (next < 0) break;
    path.push_back(next);
  }
  return path;
}

void apply_probe(const Model& model, const std::vector<int32_t>& path, double t, Inputs& inputs) {
  inputs.clear_forces();
  const double force = probe_force_mN(t);
  if (path.empty() || !(force > 0.0)) return;
  // The contact's place along the path: the first vertex until the slide, the last after it.
  const double u = std::clamp((t - 0.6) / 0.5, 0.0, 1.0) * double(path.size() - 1);
  const size_t a = std::min(path.size() - 1, size_t(std::floor(u)));
  const size_t b = std::min(path.size() - 1, a + 1);
  const double w = u - double(a);
  const Eigen::Vector3d normal = ((1.0 - w) * inward_normal(model, path[a]) + w * inward_normal(model, path[b])).normalized();
  if (b == a || w <= 0.0) {
    inputs.add_force(path[a], force * normal);
    return;
  }
  inputs.add_force(path[a], (1.0 - w) * force * normal);
  inputs.add_force(path[b], w * force * normal);
}

LoadResponse load_response(const Model& model, const MatrixX3d& surface, const std::vector<int32_t>& loaded) {
  LoadResponse r;
  if (loaded.empty()) return r;
  const int32_t p = loaded[0];
  const Eigen::Vector3d rest_p = model.surface_rest.row(p);
  r.point_displacement = (surface.row(p) - model.surface_rest.row(p)).norm();
  // The cross-section through p: rest vertices within 0.75 mean edge lengths of the plane
  // through p normal to the local tube axis, the principal direction of the surface around p.
  double mean_edge = 0;
  for (Eigen::Index t = 0; t < model.triangles.rows(); ++t)
    mean_edge += (model.surface_rest.row(model.triangles(t, 0)) - model.surface_rest.row(model.triangles(t, 1))).norm();
  mean_edge /= std::max<Eigen::Index>(1, model.triangles.rows());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  int count = 0;
  double radius_guess = 0;
  for (int32_t v = 0; v < model.nvert; ++v) radius_guess = std::max(radius_guess, (model.surface_rest.row(v).transpose() - rest_p).norm());
  const double ball = std::min(radius_guess, 30.0 * mean_edge);
  for (int32_t v = 0; v < model.nvert; ++v)
    if ((model.surface_rest.row(v).transpose() - rest_p).norm() < ball) mean += model.surface_rest.row(v).transpose(), ++count;
  mean /= std::max(1, count);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int32_t v = 0; v < model.nvert; ++v) {
    const Eigen::Vector3d d = model.surface_rest.row(v).transpose() - mean;
    if ((model.surface_rest.row(v).transpose() - rest_p).norm() < ball) cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  const Eigen::Vector3d axis = eig.eigenvectors().col(2);
  Eigen::Vector3d centroid_rest = Eigen::Vector3d::Zero(), centroid_now = Eigen::Vector3d::Zero();
  int n = 0;
  for (int32_t v = 0; v < model.nvert; ++v) {
    const Eigen::Vector3d d = model.surface_rest.row(v).transpose() - rest_p;
    if (std::abs(d.dot(axis)) > 0.75 * mean_edge || d.norm() > ball) continue;
    centroid_rest += model.surface_rest.row(v).transpose();
    centroid_now += surface.row(v).transpose();
    ++n;
  }
  if (n == 0) return r;
  centroid_rest /= n;
  centroid_now /= n;
  r.ring_displacement = (centroid_now - centroid_rest).norm();
  r.dent = ((surface.row(p).transpose() - centroid_now) - (rest_p - centroid_rest)).norm();
  return r;
}

// ---- registered scenes -------------------------------------------------------------------

namespace {

SceneInstance make_instance(const Package& package, ModelKind kind, double dt) {
  SceneInstance s;
  s.model = build_model(package, scene_model_options(), package.metadata.value("source", "<scene>"));
  s.state = make_state(s.model);
  s.inputs.model = kind;
  s.dt = dt;
  return s;
}

}  // namespace

const std::vector<Scene>& registered_scenes() {
  static const std::vector<Scene> all = [] {
    std::vector<Scene> list;
    // Poke a small tube for 300 steps, then release it for 700: dent and recovery.
    list.push_back({"small-tube-poke", "10 mN on one point of a 146-point tube for 0.3 s, then released",
                    [] { return make_instance(small_tube_package(), ModelKind::surface_ms, 1e-3); },
                    [](SceneInstance& s, int index) {
                      if (index == 0) apply_load(s.model, 10.0, 1, Eigen::Vector3d(0, 0, -1), s.inputs);
                      if (index == 300) s.inputs.clear_forces();
                      step(s.model, s.state, s.inputs, s.dt);
                    },
                    1000});
    list.push_back({"small-tube-bend", "400 mN over 10 points of a 146-point tube, held at both ends",
                    [] { return make_instance(small_tube_package(), ModelKind::surface_ms, 1e-3); },
                    [](SceneInstance& s, int index) {
                      if (index == 0) apply_load(s.model, 400.0, 10, Eigen::Vector3d(0, 0, -1), s.inputs);
                      step(s.model, s.state, s.inputs, s.dt);
                    },
                    1000});
    for (const Table1Load& load : table1_loads()) {
      for (const ModelKind kind : {ModelKind::surface_ms, ModelKind::volume_ms, ModelKind::mm}) {
        const std::string name = std::string("artificial-") + load.name + "-" + model_kind_name(kind);
        list.push_back({name,
                        std::string("Table 1: ") + load.name + " on the paper's artificial vessel, " +
                            model_kind_name(kind),
                        [kind] { return make_instance(artificial_vessel_package(), kind, 1e-3); },
                        [load](SceneInstance& s, int index) {
                          if (index == 0) apply_load(s.model, load, s.inputs);
                          step(s.model, s.state, s.inputs, s.dt);
                        },
                        1000});
      }
    }
    return list;
  }();
  return all;
}

const Scene* find_scene(const std::string& name) {
  for (const Scene& s : registered_scenes())
    if (s.name == name) return &s;
  return nullptr;
}

}  // namespace vessel::runtime::scenes
