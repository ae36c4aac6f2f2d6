// vessel-bench collision: the collision benchmark of issue 5 (paper section 3.1).
//
//   vessel-bench collision [--json FILE] [--frames N] [--sampled N] [--scene NAME]... [--data DIR]
//
// For each scene and method: median and 99th-percentile wall time per frame (the structure's
// update included), candidate pairs and narrow-phase tests per frame, contacts per frame, and
// precision / recall of the (vertex, tet) contact set against brute force. Large scenes compare
// on `--sampled` evenly spaced frames (brute force and FCL's broad-phase manager are too slow
// for every frame); the others on every frame. One core: nothing here is threaded.
#include <algorithm>
#include <array>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/atomic_file.h"
#include "common/error.h"
#include "common/package.h"
#include "datasets/synthetic_vessels.h"
#include "runtime/collision/collision_world.h"
#include "tools/bench_registry.h"
#include "tools/collision_scenes.h"
#include "tools/fcl_reference.h"

#ifdef VESSEL_BENCH_HAVE_PREP
#include "prep/import_mesh.h"
#include "prep/tetrahedralize.h"
#endif

namespace vessel::bench {
namespace {

using collision::CollisionScene;
using collision::CollisionState;
using collision::Method;
using collision_scenes::Scene;
using ContactPairs = std::vector<std::pair<int32_t, int32_t>>;

constexpr double kPi = 3.14159265358979323846;

struct Options {
  std::string json_path;
  std::string data_dir;
  std::string aorta_package;  // a .vpkg whose tet mesh is the aorta's (instead of running Mesh_3)
  int frames = 100;
  int sampled = 8;
  std::vector<std::string> scenes;
  std::vector<std::string> methods;  // empty = all
  bool verbose = false;              // per-frame statistics of the hash methods on stderr
  // Which nodes look themselves up: every node (Teschner et al. 2003, the default) or only the
  // boundary surface's (what the surface contact response needs; a node buried inside without any
  // boundary node inside is then missed, see runtime/README.md).
  collision::QueryVertices query = collision::QueryVertices::all;
  bool wants(const std::string& m) const {
    return methods.empty() || std::find(methods.begin(), methods.end(), m) != methods.end();
  }
};

// ---- scenes -------------------------------------------------------------------------------

// Two copies of one tet mesh crossing each other, deforming every frame. B is A turned by 90
// degrees about the unit `normal` (through A's centroid), so the copies cross like an X instead
// of lying on top of each other everywhere, then shifted along `normal` by a distance sweeping
// from shift_max (t = 0, apart) to shift_min (t = 1/2, deep overlap at the crossing) and back.
// Both are deformed by the smooth field (amplitude 0.5 mm, wavelength 40 mm), different phases.
Scene two_copies(const std::string& name, const TetMesh& mesh, const Vector3d& normal,
                 double shift_min, double shift_max, int frames) {
  Scene s;
  s.name = name;
  const Vector3d centre = mesh.nodes.colwise().mean().transpose();
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.5 * kPi, normal).toRotationMatrix();
  collision_scenes::SceneObject a;
  a.name = name + "-a";
  a.rest = mesh;
  collision_scenes::SceneObject b = a;
  b.name = name + "-b";
  for (Eigen::Index i = 0; i < b.rest.nodes.rows(); ++i)
    b.rest.nodes.row(i) = (turn * (mesh.nodes.row(i).transpose() - centre) + centre + shift_max * normal).transpose();
  s.objects = {a, b};
  s.pairs = {{0, 1}};
  s.frames = frames;
  const MatrixX3d rest_a = a.rest.nodes;
  MatrixX3d rest_b = b.rest.nodes;
  for (Eigen::Index i = 0; i < rest_b.rows(); ++i) rest_b.row(i) -= (shift_max * normal).transpose();
  s.pose = [rest_a, rest_b, normal, shift_min, shift_max, frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / frames;
    collision_scenes::smooth_deform(rest_a, t, 0.5, 40.0, x[0]);
    collision_scenes::smooth_deform(rest_b, t + 0.41, 0.5, 40.0, x[1]);
    const double shift = shift_min + (shift_max - shift_min) * 0.5 * (1.0 + std::cos(2.0 * kPi * t));
    for (Eigen::Index i = 0; i < x[1].rows(); ++i) x[1].row(i) += (shift * normal).transpose();
  };
  return s;
}

// Direction of least spread of the nodes (the normal of a flat shape such as the aorta's Y).
Vector3d thinnest_direction(const MatrixX3d& nodes) {
  const Vector3d mean = nodes.colwise().mean().transpose();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < nodes.rows(); ++i) {
    const Vector3d d = nodes.row(i).transpose() - mean;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  return eig.eigenvectors().col(0).normalized();
}

// The stand-in for the aorta: a structured solid tube of 50,112 tets (radius 6 mm like the
// aorta's trunk, 100 mm long), two copies crossing at right angles.
Scene tube_2x50k(int frames) {
  const TetMesh tube = collision_scenes::structured_tube(6.0, 100.0, 12, 58);
  return two_copies("tube-2x50k", tube, Vector3d(1, 0, 0), 4.0, 16.0, frames);
}

#ifdef VESSEL_BENCH_HAVE_PREP
// Mesh_3 at a tet size tuned (one secant step on log size) to land near `target` tets.
TetMesh tetrahedralize_to_count(const SurfaceMesh& surface, double size, int64_t target,
                                const std::string& name) {
  prep::TetrahedralizeOptions opt;
  opt.tet_size_mm = size;
  TetMesh mesh = prep::tetrahedralize(surface, opt, name);
  opt.tet_size_mm = size * std::cbrt(static_cast<double>(mesh.tets.rows()) / static_cast<double>(target));
  TetMesh second = prep::tetrahedralize(surface, opt, name);
  std::fprintf(stderr, "  %s: %lld tets at %.3f mm, %lld tets at %.3f mm (target %lld)\n", name.c_str(),
               static_cast<long long>(mesh.tets.rows()), size, static_cast<long long>(second.tets.rows()),
               opt.tet_size_mm, static_cast<long long>(target));
  return std::llabs(second.tets.rows() - target) < std::llabs(mesh.tets.rows() - target) ? second : mesh;
}
#endif

// The paper's case: the aorta tetrahedralized to about 49,848 tets, two copies crossing (the
// second turned a quarter turn in the plane of the Y and moved along its normal, in and out of
// overlap). Empty scene when it cannot be built.
Scene paper_2x50k(const Options& opt) {
  if (!opt.aorta_package.empty()) {
    // The tets of a package made by vessel-prep from the same surface (e.g. a build without prep).
    const Package package = read_package(opt.aorta_package, section_bit(SectionKind::tet_mesh));
    if (!package.tet_mesh)
      throw InputError(opt.aorta_package, "tet mesh", "the package has no tet mesh section");
    TetMesh mesh;
    mesh.nodes = package.tet_mesh->nodes;
    mesh.tets = package.tet_mesh->tets;
    return two_copies("paper-2x50k", mesh, thinnest_direction(mesh.nodes), 4.0, 16.0, opt.frames);
  }
#ifdef VESSEL_BENCH_HAVE_PREP
  const std::string path = opt.data_dir + "/vmtk/aorta-surface.stl";
  if (!std::ifstream(path).good()) {
    std::fprintf(stderr, "paper-2x50k: skipped, %s is missing\n", path.c_str());
    return Scene{};
  }
  const SurfaceMesh surface = prep::import_mesh(path);
  const TetMesh mesh = tetrahedralize_to_count(surface, 1.06, 49848, "aorta");
  return two_copies("paper-2x50k", mesh, thinnest_direction(mesh.nodes), 4.0, 16.0, opt.frames);
#else
  (void)opt;
  std::fprintf(stderr, "paper-2x50k: skipped, vessel-bench was built without prep (Mesh_3)\n");
  return Scene{};
#endif
}

// The paper's artificial vessel (Mesh_3 tets near the paper's 17,887) and a kinematic probe
// pushed into the middle of its arc and withdrawn.
Scene artificial_vessel_probe(const Options& opt) {
#ifdef VESSEL_BENCH_HAVE_PREP
  const datasets::SyntheticVessel vessel = datasets::paper_artificial_vessel();
  const TetMesh mesh = tetrahedralize_to_count(vessel.surface, 0.9, 17887, "artificial vessel");
  const auto& centre = vessel.truth.branches.at(0);
  const Eigen::Index mid = centre.points.rows() / 2;
  const Vector3d target = centre.points.row(mid).transpose();
  const double radius = centre.radius(mid);
  Scene s;
  s.name = "artificial-probe";
  collision_scenes::SceneObject v;
  v.name = "artificial-vessel";
  v.rest = mesh;
  collision_scenes::SceneObject tool;
  tool.name = "probe";
  tool.kinematic = true;
  tool.rest = collision_scenes::structured_tube(0.8, 20.0, 2, 16);
  s.objects = {v, tool};
  s.pairs = {{0, 1}};
  s.frames = opt.frames;
  const MatrixX3d rest_v = mesh.nodes, rest_t = tool.rest.nodes;
  s.pose = [rest_v, rest_t, target, radius, frames = opt.frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / frames;
    collision_scenes::smooth_deform(rest_v, t, 0.2, 30.0, x[0]);
    // Tip (z = 0 of the probe) from 2 mm above the wall's top to half a radius into it.
    const double tip = target.z() + radius + 2.0 - (2.0 + 0.5 * radius) * std::sin(kPi * t);
    x[1] = rest_t;
    x[1].col(0).array() += target.x();
    x[1].col(1).array() += target.y();
    x[1].col(2).array() += tip;
  };
  return s;
#else
  (void)opt;
  std::fprintf(stderr, "artificial-probe: skipped, vessel-bench was built without prep (Mesh_3)\n");
  return Scene{};
#endif
}

Scene scaled_scene(const std::string& name, const std::string& base, int scale, int frames) {
  Scene s = collision_scenes::make_named_scene(base, scale);
  s.name = name;
  // Re-time the pose over `frames` frames of the same motion.
  const int base_frames = s.frames;
  auto pose = s.pose;
  s.pose = [pose, base_frames, frames](int f, std::vector<MatrixX3d>& x) {
    // The scene's own frame index runs over [0, base_frames); map ours onto it continuously by
    // evaluating at the nearest base frame (the motions are smooth and slow).
    pose(static_cast<int>(std::lround(static_cast<double>(f) * (base_frames - 1) / std::max(1, frames - 1))), x);
  };
  s.frames = frames;
  return s;
}

// ---- measurement --------------------------------------------------------------------------

struct MethodResult {
  std::string method;
  std::vector<double> ms;  // per measured frame
  double contacts = 0, candidates = 0, narrow = 0;  // sums over measured frames
  int measured = 0;
  bool compared = false;
  int64_t true_positive = 0, false_positive = 0, false_negative = 0;
  int compared_frames = 0;
  // fcl (a): frames where FCL and the hash agree on "is there contact", and the exceptions
  int agree = 0, fcl_only = 0, hash_only_contained = 0, hash_only_other = 0;
  std::array<int64_t, 11> cells_per_tet{};
  int levels = 0;
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(pos);
  const double frac = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - frac) + v[i + 1] * frac : v[i];
}

// Time of this thread on the CPU, ms. The machine is shared (2 cores, several builds at once),
// so wall time would charge us for other processes' slices; the code under test is
// single-threaded, so its thread CPU time is its cost on one core.
double now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

std::vector<const double*> pointers(const std::vector<MatrixX3d>& x) {
  std::vector<const double*> p;
  for (const auto& m : x) p.push_back(m.data());
  return p;
}

void compare(const ContactPairs& found, const std::set<std::pair<int32_t, int32_t>>& truth, MethodResult& r) {
  const std::set<std::pair<int32_t, int32_t>> f(found.begin(), found.end());
  for (const auto& c : f) (truth.count(c) ? r.true_positive : r.false_positive)++;
  for (const auto& c : truth) r.false_negative += !f.count(c);
  ++r.compared_frames;
  r.compared = true;
}

ContactPairs pairs_of(const CollisionState& st) {
  ContactPairs p;
  p.reserve(static_cast<size_t>(st.ncontact));
  for (int32_t i = 0; i < st.ncontact; ++i) p.emplace_back(st.contact_vertex[static_cast<size_t>(i)], st.contact_tet[static_cast<size_t>(i)]);
  return p;
}

bool wholly_inside(const CollisionScene& cs, const ContactPairs& contacts, int inner) {
  const auto& obj = cs.objects[static_cast<size_t>(inner)];
  std::set<int32_t> covered;
  for (const auto& c : contacts)
    if (cs.vertex_object[static_cast<size_t>(c.first)] == inner) covered.insert(c.first - obj.vertex_offset);
  for (int32_t v : obj.boundary_vertices)
    if (!covered.count(v)) return false;
  return !obj.boundary_vertices.empty();
}

struct SceneReport {
  std::string name;
  std::vector<int64_t> tets;
  int64_t vertices = 0;
  int frames = 0;
  int sampled = 0;
  std::vector<MethodResult> methods;
};

SceneReport run_scene(const Scene& scene, const Options& opt) {
  SceneReport rep;
  rep.name = scene.name;
  rep.frames = scene.frames;
  const CollisionScene cs = collision_scenes::make_scene(scene);
  for (const auto& o : cs.objects) rep.tets.push_back(o.ntet);
  rep.vertices = cs.nvertex;
  const auto rest = collision_scenes::rest_pointers(scene);
  std::fprintf(stderr, "%s: %d objects, %lld tets, %d vertices, %d frames\n", scene.name.c_str(),
               static_cast<int>(cs.objects.size()), static_cast<long long>(cs.ntet), cs.nvertex, scene.frames);

  // Sampled frames: all of them when brute force is cheap, else `sampled` evenly spaced.
  int64_t pair_work = 0;
  for (const auto& o : cs.objects)
    for (size_t j = 0; j < cs.objects.size(); ++j)
      if (o.partners >> j & 1u) pair_work += int64_t(o.query_end - o.query_begin) * cs.objects[j].ntet;
  std::vector<int> sample;
  if (pair_work * scene.frames < 4'000'000'000LL) {
    for (int f = 0; f < scene.frames; ++f) sample.push_back(f);
  } else {
    for (int i = 0; i < opt.sampled; ++i) sample.push_back(static_cast<int>((2 * i + 1) * scene.frames / (2 * opt.sampled)));
  }
  rep.sampled = static_cast<int>(sample.size());
  const std::set<int> sampled(sample.begin(), sample.end());

  std::vector<MatrixX3d> x;
  // Brute force first: the truth on the sampled frames.
  std::map<int, std::set<std::pair<int32_t, int32_t>>> truth;
  CollisionState brute = collision::make_collision_state(cs, rest);
  MethodResult bf;
  bf.method = "brute-force";
  const bool have_truth = opt.wants("brute-force");
  for (int f : sample) {
    if (!have_truth) break;
    scene.pose(f, x);
    const auto p = pointers(x);
    const double t0 = now_ms();
    collision::detect(cs, brute, p.data(), Method::brute_force);
    bf.ms.push_back(now_ms() - t0);
    const ContactPairs c = pairs_of(brute);
    truth[f] = std::set<std::pair<int32_t, int32_t>>(c.begin(), c.end());
    bf.contacts += brute.ncontact;
    bf.candidates += static_cast<double>(brute.stats.candidate_pairs);
    bf.narrow += static_cast<double>(brute.stats.narrow_phase_tests);
    ++bf.measured;
    compare(c, truth[f], bf);
  }
  std::fprintf(stderr, "  brute-force: %d frames, median %.1f ms\n", bf.measured, percentile(bf.ms, 0.5));

  // The hash methods on every frame (compared on the sampled ones).
  std::vector<int> hash_penetrates(static_cast<size_t>(scene.frames), 0);
  std::vector<uint8_t> hash_contained(static_cast<size_t>(scene.frames), 0);
  // The adaptive hash three times: with the default, per-axis level rule (collision::LevelRule::axis,
  // reported as "adaptive-hash"), with the paper's rule ("adaptive-hash-paper") and with the extent
  // rule ("adaptive-hash-extent"); the last two are beyond the schema.
  struct Variant {
    const char* name;
    Method method;
    collision::LevelRule rule;
  };
  const Variant variants[] = {{"adaptive-hash", Method::adaptive_hash, collision::LevelRule::axis},
                              {"adaptive-hash-paper", Method::adaptive_hash, collision::LevelRule::paper},
                              {"adaptive-hash-extent", Method::adaptive_hash, collision::LevelRule::extent},
                              {"uniform-hash", Method::uniform_hash, collision::LevelRule::paper}};
  for (const Variant& variant : variants) {
    const Method m = variant.method;
    if (!opt.wants(variant.name)) continue;
    collision::CollisionCapacity capacity;
    capacity.level_rule = variant.rule;
    CollisionState st = collision::make_collision_state(cs, rest, capacity);
    MethodResult r;
    r.method = variant.name;
    for (int f = 0; f < scene.frames; ++f) {
      scene.pose(f, x);
      const auto p = pointers(x);
      const double t0 = now_ms();
      collision::detect(cs, st, p.data(), m);
      r.ms.push_back(now_ms() - t0);
      if (st.stats.overflowed) std::fprintf(stderr, "  %s frame %d: capacity overflow\n", r.method.c_str(), f);
      if (opt.verbose) {
        const auto& q = st.stats;
        std::fprintf(stderr, "  %s frame %3d: %.3f ms, roi cell %.2f mm, tets visited %lld hashed %lld, entries %lld, "
                     "vertices %lld, lookups %lld, candidates %lld, narrow %lld, contacts %d\n", r.method.c_str(), f,
                     r.ms.back(), q.roi_cell_mm, static_cast<long long>(q.tets_visited),
                     static_cast<long long>(q.tets_hashed), static_cast<long long>(q.hash_entries),
                     static_cast<long long>(q.vertices_queried), static_cast<long long>(q.cell_lookups),
                     static_cast<long long>(q.candidate_pairs), static_cast<long long>(q.narrow_phase_tests), q.contacts);
      }
      r.contacts += st.ncontact;
      r.candidates += static_cast<double>(st.stats.candidate_pairs);
      r.narrow += static_cast<double>(st.stats.narrow_phase_tests);
      for (size_t k = 0; k < r.cells_per_tet.size(); ++k) r.cells_per_tet[k] += st.stats.cells_per_tet[k];
      r.levels = std::max(r.levels, st.stats.levels_used);
      ++r.measured;
      if (have_truth && sampled.count(f)) compare(pairs_of(st), truth[f], r);
      if (m == Method::adaptive_hash && variant.rule == collision::LevelRule::axis) {
        hash_penetrates[static_cast<size_t>(f)] = st.ncontact > 0;
        if (st.ncontact > 0 && cs.objects.size() == 2) {
          const ContactPairs c = pairs_of(st);
          hash_contained[static_cast<size_t>(f)] = wholly_inside(cs, c, 0) || wholly_inside(cs, c, 1);
        }
      }
    }
    std::fprintf(stderr, "  %s: median %.3f ms\n", r.method.c_str(), percentile(r.ms, 0.5));
    rep.methods.push_back(std::move(r));
  }

  // FCL (a): surfaces, every frame; contact frames compared with the adaptive hash's.
  if (cs.objects.size() == 2) {
    for (auto bv : {fcl_reference::SurfaceBv::aabb, fcl_reference::SurfaceBv::obbrss}) {
      if (!opt.wants(fcl_reference::surface_bv_name(bv))) continue;
      fcl_reference::FclSurfacePair fcl(cs, 0, 1, bv, rest);
      MethodResult r;
      r.method = fcl_reference::surface_bv_name(bv);
      for (int f = 0; f < scene.frames; ++f) {
        scene.pose(f, x);
        const auto p = pointers(x);
        const double t0 = now_ms();
        const int64_t n = fcl.update_and_collide(p.data());
        r.ms.push_back(now_ms() - t0);
        r.contacts += static_cast<double>(n);
        ++r.measured;
        const bool fcl_contact = n > 0, hash_contact = hash_penetrates[static_cast<size_t>(f)];
        if (fcl_contact == hash_contact) ++r.agree;
        else if (fcl_contact) ++r.fcl_only;
        else if (hash_contained[static_cast<size_t>(f)]) ++r.hash_only_contained;
        else ++r.hash_only_other;
      }
      std::fprintf(stderr, "  %s: median %.3f ms, contact frames agree %d/%d\n", r.method.c_str(),
                   percentile(r.ms, 0.5), r.agree, r.measured);
      rep.methods.push_back(std::move(r));
    }
  }

  // FCL (b): the broad-phase manager on the sampled frames.
  if (opt.wants("fcl-broadphase")) {
    fcl_reference::FclBroadphase fcl(cs, rest);
    MethodResult r;
    r.method = "fcl-broadphase";
    ContactPairs c;
    for (int f : sample) {
      scene.pose(f, x);
      const auto p = pointers(x);
      const double t0 = now_ms();
      fcl.update_and_collide(p.data(), c);
      r.ms.push_back(now_ms() - t0);
      r.contacts += static_cast<double>(c.size());
      r.candidates += static_cast<double>(fcl.candidate_pairs());
      r.narrow += static_cast<double>(fcl.narrow_phase_tests());
      ++r.measured;
      if (have_truth) compare(c, truth[f], r);
    }
    std::fprintf(stderr, "  fcl-broadphase: median %.1f ms\n", percentile(r.ms, 0.5));
    rep.methods.push_back(std::move(r));
  }
  if (opt.wants("brute-force")) rep.methods.push_back(std::move(bf));
  return rep;
}

double precision_of(const MethodResult& r) {
  const int64_t reported = r.true_positive + r.false_positive;
  return reported == 0 ? 1.0 : static_cast<double>(r.true_positive) / static_cast<double>(reported);
}
double recall_of(const MethodResult& r) {
  const int64_t actual = r.true_positive + r.false_negative;
  return actual == 0 ? 1.0 : static_cast<double>(r.true_positive) / static_cast<double>(actual);
}

nlohmann::json to_json(const std::vector<SceneReport>& reports) {
  nlohmann::json scenes = nlohmann::json::array();
  for (const SceneReport& s : reports) {
    nlohmann::json methods = nlohmann::json::array();
    for (const MethodResult& r : s.methods) {
      nlohmann::json m;
      m["method"] = r.method;
      m["median_ms"] = percentile(r.ms, 0.5);
      m["p99_ms"] = percentile(r.ms, 0.99);
      m["contacts"] = r.measured ? r.contacts / r.measured : 0.0;  // per frame
      const bool surface = r.method == "fcl-aabb" || r.method == "fcl-obbrss";
      m["contacts_are"] = surface ? "intersecting triangle pairs per frame" : "(vertex, tet) pairs per frame";
      m["precision"] = r.compared ? nlohmann::json(precision_of(r)) : nlohmann::json(nullptr);
      m["recall"] = r.compared ? nlohmann::json(recall_of(r)) : nlohmann::json(nullptr);
      // Beyond the schema, for the design notes:
      m["frames_measured"] = r.measured;
      m["frames_compared"] = r.compared_frames;
      if (r.method.rfind("fcl-", 0) != 0 || r.method == "fcl-broadphase") {
        m["candidate_pairs"] = r.measured ? r.candidates / r.measured : 0.0;
        m["narrow_phase_tests"] = r.measured ? r.narrow / r.measured : 0.0;
      } else {
        m["contact_frames_agree"] = r.agree;
        m["fcl_only_frames"] = r.fcl_only;
        m["hash_only_contained_frames"] = r.hash_only_contained;
        m["hash_only_other_frames"] = r.hash_only_other;
      }
      if (r.method.rfind("adaptive-hash", 0) == 0 || r.method == "uniform-hash") {
        // Share of hashed tets (summed over the frames) mapped into k cells.
        nlohmann::json cells = nlohmann::json::object();
        int64_t total = 0;
        for (int64_t c : r.cells_per_tet) total += c;
        const char* label[] = {"0", "1", "2", "3", "4", "5", "6", "7", "8", "9-64", ">64"};
        for (size_t k = 1; k < r.cells_per_tet.size(); ++k)
          cells[label[k]] = total ? static_cast<double>(r.cells_per_tet[k]) / static_cast<double>(total) : 0.0;
        m["cells_per_tet_share"] = cells;
        m["levels_used"] = r.levels;
      }
      methods.push_back(m);
    }
    nlohmann::json sj;
    sj["name"] = s.name;
    sj["tets"] = s.tets;
    sj["vertices"] = s.vertices;
    sj["frames"] = s.frames;
    sj["frames_compared"] = s.sampled;
    sj["methods"] = methods;
    scenes.push_back(sj);
  }
  nlohmann::json root;
  root["timing"] = "thread CPU time per frame (update included), ms; one core";
  root["scenes"] = scenes;
  return root;
}

std::string fmt(double v, const char* f = "%.3f") {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

void print_markdown(const std::vector<SceneReport>& reports) {
  std::printf("| scene | tets | method | median ms | p99 ms | candidates/frame | narrow tests/frame | contacts/frame | precision | recall |\n");
  std::printf("|---|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const SceneReport& s : reports) {
    std::string tets;
    for (int64_t t : s.tets) tets += (tets.empty() ? "" : " + ") + std::to_string(t);
    for (const MethodResult& r : s.methods) {
      const bool surface = r.method == "fcl-aabb" || r.method == "fcl-obbrss";
      std::printf("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", s.name.c_str(), tets.c_str(),
                  r.method.c_str(), fmt(percentile(r.ms, 0.5)).c_str(), fmt(percentile(r.ms, 0.99)).c_str(),
                  surface ? "-" : fmt(r.candidates / std::max(1, r.measured), "%.0f").c_str(),
                  surface ? "-" : fmt(r.narrow / std::max(1, r.measured), "%.0f").c_str(),
                  fmt(r.contacts / std::max(1, r.measured), "%.0f").c_str(),
                  r.compared ? fmt(precision_of(r), "%.4f").c_str() : "-",
                  r.compared ? fmt(recall_of(r), "%.4f").c_str() : "-");
    }
  }
  std::printf("\n");
  for (const SceneReport& s : reports) {
    for (const MethodResult& r : s.methods) {
      if (r.method.rfind("adaptive-hash", 0) == 0 || r.method == "uniform-hash") {
        int64_t total = 0;
        for (int64_t c : r.cells_per_tet) total += c;
        std::printf("%s %s: cells per tet (share of hashed tets) ", s.name.c_str(), r.method.c_str());
        for (size_t k = 1; k < r.cells_per_tet.size(); ++k) {
          if (!r.cells_per_tet[k]) continue;
          const char* label[] = {"", "1", "2", "3", "4", "5", "6", "7", "8", "9-64", ">64"};
          std::printf("%s:%.1f%% ", label[k], 100.0 * static_cast<double>(r.cells_per_tet[k]) / static_cast<double>(std::max<int64_t>(1, total)));
        }
        std::printf("(levels used: %d)\n", r.levels);
      }
      if (r.method == "fcl-aabb" || r.method == "fcl-obbrss")
        std::printf("%s %s: contact frames agree with the hash on %d of %d frames (FCL only: %d, hash only "
                    "with containment: %d, hash only otherwise: %d)\n",
                    s.name.c_str(), r.method.c_str(), r.agree, r.measured, r.fcl_only, r.hash_only_contained,
                    r.hash_only_other);
    }
  }
  // The goals of issue 5.
  std::printf("\n");
  for (const SceneReport& s : reports) {
    auto find = [&](const char* m) -> const MethodResult* {
      for (const auto& r : s.methods)
        if (r.method == m) return &r;
      return nullptr;
    };
    const MethodResult* uniform = find("uniform-hash");
    double fastest_fcl = INFINITY;
    for (const char* m : {"fcl-aabb", "fcl-obbrss", "fcl-broadphase"})
      if (const MethodResult* r = find(m)) fastest_fcl = std::min(fastest_fcl, percentile(r->ms, 0.5));
    for (const char* name : {"adaptive-hash", "adaptive-hash-paper", "adaptive-hash-extent"}) {
      const MethodResult* adaptive = find(name);
      if (!adaptive) continue;
      const double a = percentile(adaptive->ms, 0.5);
      std::printf("%s: %s %.3f ms; %.2fx faster than the fastest FCL variant; %.2fx the uniform hash's speed\n",
                  s.name.c_str(), name, a, fastest_fcl / a, uniform ? percentile(uniform->ms, 0.5) / a : NAN);
    }
  }
}

int usage(std::FILE* out) {
  std::fprintf(out,
               "usage: vessel-bench collision [--json FILE] [--frames N] [--sampled N] [--scene NAME]... "
               "[--data DIR] [--query all|boundary]\n"
               "  scenes: paper-2x50k tube-2x50k artificial-probe stretched mixed-sizes (default: all)\n"
               "  --frames N   frames per scene (default 100)\n"
               "  --sampled N  frames compared with brute force on large scenes (default 8)\n"
               "  --data DIR   shared data folder holding vmtk/aorta-surface.stl\n"
               "  --aorta-package FILE  paper-2x50k from this .vpkg's tet mesh (made by vessel-prep from that\n"
               "               surface) instead of tetrahedralizing it (needed when built without prep)\n"
               "  --query Q    nodes that look themselves up: all (default, as Teschner) or boundary\n"
               "  --method M   only this method (repeatable): adaptive-hash adaptive-hash-paper adaptive-hash-extent\n"
               "               uniform-hash"
               " fcl-aabb fcl-obbrss fcl-broadphase brute-force\n");
  return out == stdout ? 0 : 2;
}

}  // namespace

int run_collision_bench(int argc, char** argv) {
  Options opt;
#ifdef VESSEL_BENCH_SHARED_DATA_DIR
  opt.data_dir = VESSEL_BENCH_SHARED_DATA_DIR;
#else
  opt.data_dir = "../shared/data";
#endif
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "vessel-bench collision: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") return usage(stdout);
    if (a == "--json") opt.json_path = value();
    else if (a == "--frames") opt.frames = std::max(2, std::atoi(value().c_str()));
    else if (a == "--sampled") opt.sampled = std::max(1, std::atoi(value().c_str()));
    else if (a == "--scene") opt.scenes.push_back(value());
    else if (a == "--data") opt.data_dir = value();
    else if (a == "--aorta-package") opt.aorta_package = value();
    else if (a == "--method") opt.methods.push_back(value());
    else if (a == "--verbose") opt.verbose = true;
    else if (a == "--query") {
      const std::string q = value();
      if (q == "all") opt.query = collision::QueryVertices::all;
      else if (q == "boundary") opt.query = collision::QueryVertices::boundary;
      else {
        std::fprintf(stderr, "vessel-bench collision: --query takes all or boundary, not '%s'\n", q.c_str());
        return usage(stderr);
      }
    }
    else {
      std::fprintf(stderr, "vessel-bench collision: unknown option '%s'\n", a.c_str());
      return usage(stderr);
    }
  }
  const std::vector<std::string> all = {"paper-2x50k", "tube-2x50k", "artificial-probe", "stretched", "mixed-sizes"};
  if (opt.scenes.empty()) opt.scenes = all;
  for (const auto& s : opt.scenes)
    if (std::find(all.begin(), all.end(), s) == all.end()) {
      std::fprintf(stderr, "vessel-bench collision: unknown scene '%s'\n", s.c_str());
      return usage(stderr);
    }

  std::vector<SceneReport> reports;
  try {
    for (const std::string& name : opt.scenes) {
      Scene scene;
      if (name == "paper-2x50k") scene = paper_2x50k(opt);
      else if (name == "tube-2x50k") scene = tube_2x50k(opt.frames);
      else if (name == "artificial-probe") scene = artificial_vessel_probe(opt);
      else if (name == "stretched") scene = scaled_scene(name, "stretched", 3, opt.frames);
      else if (name == "mixed-sizes") scene = scaled_scene(name, "mixed-sizes", 3, opt.frames);
      if (scene.objects.empty()) continue;  // skipped, with its message
      for (auto& o : scene.objects) o.query = opt.query;
      reports.push_back(run_scene(scene, opt));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vessel-bench collision: %s\n", e.what());
    return 1;
  }
  print_markdown(reports);
  double load[3] = {NAN, NAN, NAN};
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3) load[0] = load[1] = load[2] = NAN;
    std::fclose(f);
  }
  char date[64] = "";
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  std::printf("\nquery vertices: %s\n", opt.query == collision::QueryVertices::all ? "all nodes" : "boundary nodes");
  std::printf("finished %s, load average %.2f %.2f %.2f (1, 5, 15 min)\n", date, load[0], load[1], load[2]);
  if (!opt.json_path.empty()) {
    try {
      nlohmann::json root = to_json(reports);
      root["finished_utc"] = date;
      root["query_vertices"] = opt.query == collision::QueryVertices::all ? "all" : "boundary";
      root["load_average_1_5_15"] = {load[0], load[1], load[2]};
      write_file_atomically(opt.json_path, root.dump(2) + "\n");
    } catch (const std::exception& e) {
      std::fprintf(stderr, "vessel-bench collision: %s\n", e.what());
      return 1;
    }
  }
  return 0;
}

}  // namespace vessel::bench

VESSEL_BENCH_COMMAND(collision, "Collision: adaptive vs uniform hash vs FCL vs brute force (issue 5)",
                     vessel::bench::run_collision_bench)
