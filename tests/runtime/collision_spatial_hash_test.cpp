// Tests of runtime/collision/spatial_hash.cpp (the adaptive multi-resolution hash),
// uniform_hash.cpp and brute_force.cpp through detect(): the contact sets of the hash methods
// equal brute force's exactly on every frame of every scene; the level rule's properties; no
// allocation per frame; non-finite positions; extreme scales.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <new>
#include <set>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "common/error.h"
#include "runtime/collision/collision_world.h"
#include "runtime/collision/detect_common.h"
#include "runtime/collision/point_in_tet.h"
#include "runtime/collision/spatial_hash.h"
#include "tools/collision_scenes.h"

#include "tests/counting_allocator.h"

namespace vessel::collision {
namespace {

using collision_scenes::Scene;
using ContactSet = std::set<std::pair<int32_t, int32_t>>;

ContactSet contact_set(const CollisionState& state) {
  ContactSet s;
  for (int32_t i = 0; i < state.ncontact; ++i) s.insert({state.contact_vertex[i], state.contact_tet[i]});
  return s;
}

std::vector<const double*> pointers(const std::vector<MatrixX3d>& x) {
  std::vector<const double*> p;
  for (const auto& m : x) p.push_back(m.data());
  return p;
}

// Every frame of every scene: adaptive hash (with the default per-axis, the paper's and the
// extent level rule) and uniform hash, each with and without the region of interest, find
// exactly brute force's (vertex, tet) set, with no duplicates.
TEST(CollisionSpatialHash, EqualsBruteForceOnEveryFrameOfEveryScene) {
  for (const std::string& name : collision_scenes::scene_names()) {
    SCOPED_TRACE(name);
    const Scene scene = collision_scenes::make_named_scene(name);
    const CollisionScene cs = collision_scenes::make_scene(scene);
    CollisionState with_roi = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    CollisionCapacity no_roi_capacity;
    no_roi_capacity.region_of_interest = false;
    CollisionState without_roi =
        make_collision_state(cs, collision_scenes::rest_pointers(scene), no_roi_capacity);
    CollisionCapacity extent_capacity;
    extent_capacity.level_rule = LevelRule::extent;
    CollisionState extent_roi = make_collision_state(cs, collision_scenes::rest_pointers(scene), extent_capacity);
    extent_capacity.region_of_interest = false;
    CollisionState extent_no_roi = make_collision_state(cs, collision_scenes::rest_pointers(scene), extent_capacity);
    CollisionCapacity paper_capacity;
    paper_capacity.level_rule = LevelRule::paper;
    CollisionState paper_roi = make_collision_state(cs, collision_scenes::rest_pointers(scene), paper_capacity);
    paper_capacity.region_of_interest = false;
    CollisionState paper_no_roi = make_collision_state(cs, collision_scenes::rest_pointers(scene), paper_capacity);
    std::vector<MatrixX3d> x;
    int frames_with_contact = 0;
    for (int f = 0; f < scene.frames; ++f) {
      SCOPED_TRACE("frame " + std::to_string(f));
      scene.pose(f, x);
      const auto p = pointers(x);
      detect(cs, with_roi, p.data(), Method::brute_force);
      ASSERT_FALSE(with_roi.stats.overflowed);
      const ContactSet truth = contact_set(with_roi);
      EXPECT_EQ(static_cast<size_t>(with_roi.ncontact), truth.size()) << "brute force duplicates";
      frames_with_contact += !truth.empty();
      for (Method m : {Method::adaptive_hash, Method::uniform_hash}) {
        for (CollisionState* st : {&with_roi, &without_roi, &extent_roi, &extent_no_roi, &paper_roi, &paper_no_roi}) {
          const bool extent = st == &extent_roi || st == &extent_no_roi, paper = st == &paper_roi || st == &paper_no_roi;
          if (m == Method::uniform_hash && (extent || paper)) continue;  // the rule is the adaptive hash's
          SCOPED_TRACE(std::string(method_name(m)) +
                       (st == &with_roi || st == &extent_roi || st == &paper_roi ? " roi" : " no-roi") +
                       (extent ? " extent rule" : (paper ? " paper rule" : " axis rule")));
          detect(cs, *st, p.data(), m);
          ASSERT_FALSE(st->stats.overflowed);
          const ContactSet found = contact_set(*st);
          EXPECT_EQ(static_cast<size_t>(st->ncontact), found.size()) << "duplicate contacts";
          EXPECT_EQ(found, truth);
          EXPECT_LE(st->stats.narrow_phase_tests, st->stats.candidate_pairs);
        }
      }
    }
    // Every scene has contacts; the moving ones also have frames without.
    EXPECT_GT(frames_with_contact, 0);
    if (name != "stretched" && name != "mixed-sizes") {
      EXPECT_LT(frames_with_contact, scene.frames);
    }
  }
}

// The level rule: never more than 8 cells; fewer than 8 whenever any tried level allows it;
// the finest such level (so the count is the largest below 8, i.e. inside the paper's 5..7
// window whenever some power-of-two level is).
TEST(CollisionSpatialHash, AdaptiveLevelRule) {
  std::srand(7);
  auto uniform = [](double a, double b) { return a + (b - a) * (std::rand() / (RAND_MAX + 1.0)); };
  int in_window = 0, total = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    double lo[3], hi[3];
    const double size = std::pow(10.0, uniform(-3, 3));
    for (int k = 0; k < 3; ++k) {
      lo[k] = uniform(-100, 100) * size;
      hi[k] = lo[k] + size * uniform(0.05, 1.0);
    }
    const TetGridBlock b = adaptive_tet_block(lo, hi);
    ASSERT_GT(b.cells, 0);
    ASSERT_LE(b.cells, 8);
    // Direct recount at the chosen level.
    int64_t cells = 1;
    for (int k = 0; k < 3; ++k)
      cells *= static_cast<int64_t>(std::floor(std::ldexp(hi[k], -b.level))) -
               static_cast<int64_t>(std::floor(std::ldexp(lo[k], -b.level))) + 1;
    ASSERT_EQ(cells, b.cells);
    // Any finer level gives 8 or more (so no finer level satisfies "fewer than eight").
    if (b.cells < 8) {
      int64_t finer = 1;
      for (int k = 0; k < 3; ++k)
        finer *= static_cast<int64_t>(std::floor(std::ldexp(hi[k], -(b.level - 1)))) -
                 static_cast<int64_t>(std::floor(std::ldexp(lo[k], -(b.level - 1)))) + 1;
      ASSERT_GE(finer, 8);
    }
    in_window += b.cells > 4 && b.cells < 8;
    ++total;
  }
  // A sanity check that the rule lands in the paper's window for a fair share of random,
  // strongly anisotropic boxes (about 20%; the benchmark reports the distribution on meshes).
  EXPECT_GT(in_window, total / 8);
}

// A vertex exactly on a face, an edge and a node shared by several tets: every method finds the
// same (closed-tet) set.
TEST(CollisionSpatialHash, BoundaryCasesAgreeWithBruteForce) {
  // Object 0: a cube [0,2]^3 split into Kuhn tets; object 1: points placed exactly on its
  // faces, edges, interior diagonal and nodes (as degenerate one-tet objects so they have tets).
  collision_scenes::Scene s;
  s.name = "boundary-cases";
  collision_scenes::SceneObject cube;
  cube.name = "cube";
  // A cube [0,2]^3 of 2x2x2 cells, 6 Kuhn tets each (the tube generator's topology, whose node
  // numbering, i fastest, then j, then k, matches this grid), so faces lie on exact planes.
  TetMesh grid;
  grid.nodes.resize(27, 3);
  for (int k = 0, n = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i, ++n) grid.nodes.row(n) << i, j, k;
  grid.tets = collision_scenes::structured_tube(1.0, 2.0, 2, 2).tets;
  // Orientation was chosen on the tube's nodes; re-check it on the grid's.
  for (Eigen::Index t = 0; t < grid.tets.rows(); ++t) {
    const Vector3d a = grid.nodes.row(grid.tets(t, 0)).transpose(), b = grid.nodes.row(grid.tets(t, 1)).transpose();
    const Vector3d c = grid.nodes.row(grid.tets(t, 2)).transpose(), d = grid.nodes.row(grid.tets(t, 3)).transpose();
    if ((b - a).dot((c - a).cross(d - a)) < 0) std::swap(grid.tets(t, 2), grid.tets(t, 3));
  }
  cube.rest = grid;
  s.objects.push_back(cube);
  collision_scenes::SceneObject probes;
  probes.name = "points";
  const std::vector<Vector3d> points = {
      {1, 1, 1},       {0.5, 0.5, 0.5}, {1, 0.5, 0.5}, {0.5, 1, 0.25}, {2, 1, 1},  {0, 0, 0},
      {1.5, 1.5, 1.5}, {2, 2, 2},       {0.25, 0.25, 2}, {1, 1, 0},    {2.0, 0.5, 1.5}};
  probes.rest.nodes.resize(static_cast<Eigen::Index>(4 * points.size()), 3);
  probes.rest.tets.resize(static_cast<Eigen::Index>(points.size()), 4);
  for (size_t i = 0; i < points.size(); ++i) {
    // A tiny tet with its first node on the probe point and the others outside the cube.
    const Eigen::Index b = static_cast<Eigen::Index>(4 * i);
    probes.rest.nodes.row(b) = points[i].transpose();
    probes.rest.nodes.row(b + 1) << 10 + i, 0, 0;
    probes.rest.nodes.row(b + 2) << 10 + i, 1, 0;
    probes.rest.nodes.row(b + 3) << 10 + i, 0, 1;
    probes.rest.tets.row(static_cast<Eigen::Index>(i)) << int32_t(b), int32_t(b + 1), int32_t(b + 2), int32_t(b + 3);
  }
  s.objects.push_back(probes);
  s.pairs = {{0, 1}};
  const CollisionScene cs = collision_scenes::make_scene(s);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(s));
  const double* p[2] = {s.objects[0].rest.nodes.data(), s.objects[1].rest.nodes.data()};
  detect(cs, st, p, Method::brute_force);
  const ContactSet truth = contact_set(st);
  size_t probe_contacts = 0;  // contacts of the probe points (local node 4i of object 1)
  for (const auto& c : truth)
    probe_contacts += c.first >= cs.objects[1].vertex_offset && (c.first - cs.objects[1].vertex_offset) % 4 == 0;
  // Count them independently: the number of closed grid tets containing each point (the
  // point-in-tet kernel itself is tested in collision_point_in_tet_test).
  size_t expected = 0;
  for (const Vector3d& q : points)
    for (Eigen::Index t = 0; t < grid.tets.rows(); ++t)
      expected += point_in_closed_tet(q.data(), grid.nodes.row(grid.tets(t, 0)).data(),
                                      grid.nodes.row(grid.tets(t, 1)).data(),
                                      grid.nodes.row(grid.tets(t, 2)).data(),
                                      grid.nodes.row(grid.tets(t, 3)).data());
  EXPECT_EQ(probe_contacts, expected);
  // The cube's centre (1,1,1) is a node of 24 of the 48 tets: all of them contain it.
  EXPECT_GE(probe_contacts, 24u);
  for (Method m : {Method::adaptive_hash, Method::uniform_hash}) {
    detect(cs, st, p, m);
    EXPECT_EQ(contact_set(st), truth) << method_name(m);
  }
}

TEST(CollisionSpatialHash, NoAllocationPerFrame) {
  const Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  std::vector<std::vector<MatrixX3d>> frames(static_cast<size_t>(scene.frames));
  for (int f = 0; f < scene.frames; ++f) scene.pose(f, frames[static_cast<size_t>(f)]);
  std::vector<std::vector<const double*>> p;
  for (const auto& x : frames) p.push_back(pointers(x));
  const long before = g_allocations.load();
  int64_t contacts = 0;
  for (int f = 0; f < scene.frames; ++f)
    for (Method m : {Method::adaptive_hash, Method::uniform_hash, Method::brute_force}) {
      detect(cs, st, p[static_cast<size_t>(f)].data(), m);
      contacts += st.ncontact;
    }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(contacts, 0);
}

// NaN and Inf positions exclude their vertex and its tets, identically for every method, and
// never crash.
TEST(CollisionSpatialHash, NonFinitePositionsAreSkipped) {
  const Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  std::vector<MatrixX3d> x;
  scene.pose(scene.frames / 2, x);
  for (Eigen::Index i = 0; i < x[1].rows(); i += 7) x[1](i, i % 3) = (i % 2) ? NAN : INFINITY;
  const auto p = pointers(x);
  detect(cs, st, p.data(), Method::brute_force);
  const ContactSet truth = contact_set(st);
  EXPECT_FALSE(truth.empty());
  for (const auto& [v, t] : truth) {
    EXPECT_TRUE(st.vertex_valid[v]);
    for (int k = 0; k < 4; ++k) EXPECT_TRUE(st.vertex_valid[cs.tet_nodes[4 * t + k]]);
  }
  for (Method m : {Method::adaptive_hash, Method::uniform_hash}) {
    detect(cs, st, p.data(), m);
    EXPECT_EQ(contact_set(st), truth) << method_name(m);
  }
}

// The same scene at 1e-3 and 1e3 times the size finds the same contacts (exact predicates are
// scale-free for power-of-ten scalings up to rounding of the scaled coordinates, so compare
// each scale with brute force at that scale, and the counts across scales loosely).
TEST(CollisionSpatialHash, ExtremeScales) {
  const Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  for (double scale : {1e-3, 1.0, 1e3}) {
    SCOPED_TRACE(scale);
    Scene scaled = scene;
    for (auto& o : scaled.objects) o.rest.nodes *= scale;
    const CollisionScene cs = collision_scenes::make_scene(scaled);
    CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scaled));
    std::vector<MatrixX3d> x;
    scene.pose(scene.frames / 2, x);
    for (auto& m : x) m *= scale;
    const auto p = pointers(x);
    detect(cs, st, p.data(), Method::brute_force);
    const ContactSet truth = contact_set(st);
    EXPECT_GT(truth.size(), 10u);
    for (Method m : {Method::adaptive_hash, Method::uniform_hash}) {
      detect(cs, st, p.data(), m);
      EXPECT_EQ(contact_set(st), truth) << method_name(m);
    }
  }
}

// Nothing is carried from frame to frame: frames given in a scrambled order (large jumps, a copy
// teleported far away and back, so the region of interest and its grid change) must still give
// brute force's set.
TEST(CollisionSpatialHash, ExactWhenFramesJump) {
  for (const std::string& name : {std::string("stretched"), std::string("tubes-crossing")}) {
    SCOPED_TRACE(name);
    const Scene scene = collision_scenes::make_named_scene(name);
    const CollisionScene cs = collision_scenes::make_scene(scene);
    CollisionState hash = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    CollisionState brute = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    std::vector<int> order;
    for (int f = 0; f < scene.frames; ++f) order.push_back((f * 7) % scene.frames);
    std::vector<MatrixX3d> x;
    for (size_t i = 0; i < order.size(); ++i) {
      scene.pose(order[i], x);
      if (i % 5 == 3) x[1].array() += 1e4;  // far away: every bound and cell changes
      const auto p = pointers(x);
      detect(cs, brute, p.data(), Method::brute_force);
      detect(cs, hash, p.data(), Method::adaptive_hash);
      EXPECT_EQ(contact_set(hash), contact_set(brute)) << "step " << i;
      detect(cs, hash, p.data(), Method::uniform_hash);
      EXPECT_EQ(contact_set(hash), contact_set(brute)) << "step " << i;
    }
  }
}

// Cut tets (tet_enabled = 0) disappear from every method's contacts.
TEST(CollisionSpatialHash, DisabledTetsAreSkipped) {
  const Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  std::vector<MatrixX3d> x;
  scene.pose(scene.frames / 2, x);
  const auto p = pointers(x);
  detect(cs, st, p.data(), Method::brute_force);
  const ContactSet all = contact_set(st);
  ASSERT_FALSE(all.empty());
  const int32_t cut = all.begin()->second;
  st.tet_enabled[cut] = 0;
  for (Method m : {Method::brute_force, Method::adaptive_hash, Method::uniform_hash}) {
    detect(cs, st, p.data(), m);
    const ContactSet found = contact_set(st);
    EXPECT_LT(found.size(), all.size()) << method_name(m);
    for (const auto& c : found) EXPECT_NE(c.second, cut);
  }
}

// Self-collision of a vessel folded on itself (scene "tube-self-fold": a U whose arms are
// pressed together): no contact while the arms are apart, contacts once they are pressed, and
// every contact pairs a vertex of one arm with a tet of the other (rest x < 0 vs. x > 0), none
// inside the bend, where neighbouring tets touch. All three methods agree.
TEST(CollisionSpatialHash, SelfCollisionOfAFoldPairsOppositeArms) {
  const Scene scene = collision_scenes::make_named_scene("tube-self-fold");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  const MatrixX3d& rest = scene.objects[0].rest.nodes;
  std::vector<MatrixX3d> x;
  for (int f : {0, scene.frames - 1}) {
    SCOPED_TRACE("frame " + std::to_string(f));
    scene.pose(f, x);
    const auto p = pointers(x);
    detect(cs, st, p.data(), Method::brute_force);
    const ContactSet truth = contact_set(st);
    for (Method m : {Method::adaptive_hash, Method::uniform_hash}) {
      detect(cs, st, p.data(), m);
      EXPECT_EQ(contact_set(st), truth) << method_name(m);
    }
    if (f == 0) {
      EXPECT_TRUE(truth.empty()) << truth.size() << " contacts while the arms are 2r apart";
      continue;
    }
    EXPECT_GT(truth.size(), 10u);
    for (const auto& [v, t] : truth) {
      double tet_x = 0.0;
      for (int k = 0; k < 4; ++k) tet_x += 0.25 * rest(cs.tet_nodes[4 * static_cast<size_t>(t) + k], 0);
      EXPECT_LT(rest(v, 0) * tet_x, 0.0) << "vertex " << v << " and tet " << t << " on the same arm";
    }
  }
}

// Neighbour skipping (SceneOptions::self_neighbour_rings): a node pushed into a tet of its
// 1-ring is a contact with rings = 0 and skipped with rings = 1; a node from the far end pushed
// into the same tet is found either way. With rings = 1, no contact names a tet with a node
// sharing a tet with the vertex (checked against adjacency built here from the tets).
TEST(CollisionSpatialHash, SelfCollisionSkipsTopologicalNeighbours) {
  collision_scenes::Scene scene;
  scene.name = "short-tube";
  collision_scenes::SceneObject tube;
  tube.name = "tube";
  tube.rest = collision_scenes::structured_tube(1.0, 4.0, 2, 4);
  scene.objects = {tube};
  scene.pairs = {{0, 0}};
  const MatrixX4i& tets = tube.rest.tets;
  const MatrixX3d& rest = tube.rest.nodes;
  const int32_t nv = static_cast<int32_t>(rest.rows());
  std::vector<std::set<int32_t>> adjacent(static_cast<size_t>(nv));
  for (Eigen::Index t = 0; t < tets.rows(); ++t)
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) adjacent[static_cast<size_t>(tets(t, i))].insert(tets(t, j));
  // v: the first node at z = 0; t: a tet away from v whose nodes include a neighbour of v.
  int32_t v = -1;
  for (int32_t i = 0; i < nv && v < 0; ++i)
    if (rest(i, 2) == 0.0) v = i;
  int32_t near_tet = -1;
  for (Eigen::Index t = 0; t < tets.rows() && near_tet < 0; ++t) {
    bool has_v = false, touches = false;
    for (int k = 0; k < 4; ++k) {
      has_v = has_v || tets(t, k) == v;
      touches = touches || adjacent[static_cast<size_t>(v)].count(tets(t, k));
    }
    if (!has_v && touches) near_tet = static_cast<int32_t>(t);
  }
  int32_t far = -1;  // a node at the other end, z = 4
  for (int32_t i = 0; i < nv && far < 0; ++i)
    if (rest(i, 2) == 4.0) far = i;
  ASSERT_GE(v, 0);
  ASSERT_GE(near_tet, 0);
  ASSERT_GE(far, 0);
  Vector3d centroid = Vector3d::Zero();
  for (int k = 0; k < 4; ++k) centroid += 0.25 * rest.row(tets(near_tet, k)).transpose();
  MatrixX3d x = rest;
  x.row(v) = centroid.transpose();
  x.row(far) = (centroid + Vector3d(1e-3, 0, 0)).transpose();  // also inside the small tet
  for (int rings : {0, 1}) {
    SCOPED_TRACE("rings " + std::to_string(rings));
    SceneOptions options;
    options.self_neighbour_rings = rings;
    const CollisionScene cs = collision_scenes::make_scene(scene, options);
    CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    for (Method m : {Method::brute_force, Method::adaptive_hash, Method::uniform_hash}) {
      SCOPED_TRACE(method_name(m));
      detect(cs, st, {x.data()}, m);
      const ContactSet found = contact_set(st);
      EXPECT_EQ(found.count({v, near_tet}), rings == 0 ? 1u : 0u);
      EXPECT_EQ(found.count({far, near_tet}), 1u);
      for (const auto& [cv, ct] : found)
        for (int k = 0; k < 4; ++k) {
          EXPECT_NE(tets(ct, k), cv) << "own tet reported";
          if (rings == 1) {
            EXPECT_EQ(adjacent[static_cast<size_t>(cv)].count(tets(ct, k)), 0u) << "neighbour reported";
          }
        }
    }
  }
}

// The extent rule (LevelRule::extent): the cell is the smallest power of two >= the box's
// largest extent, so the box covers 1 or 2 cells per axis, counted exactly.
TEST(CollisionSpatialHash, ExtentLevelRule) {
  std::srand(11);
  auto uniform = [](double a, double b) { return a + (b - a) * (std::rand() / (RAND_MAX + 1.0)); };
  for (int trial = 0; trial < 20000; ++trial) {
    double lo[3], hi[3], extent = 0.0;
    const double size = std::pow(10.0, uniform(-3, 3));
    for (int k = 0; k < 3; ++k) {
      lo[k] = uniform(-100, 100) * size;
      hi[k] = lo[k] + size * uniform(0.05, 1.0);
      extent = std::max(extent, hi[k] - lo[k]);
    }
    const TetGridBlock b = extent_tet_block(lo, hi);
    const double cell = std::ldexp(1.0, b.level);
    ASSERT_GE(cell, extent);
    ASSERT_LT(cell, 2.0 * extent);
    int64_t cells = 1;
    for (int k = 0; k < 3; ++k) {
      ASSERT_GE(b.count[k], 1);
      ASSERT_LE(b.count[k], 2);
      ASSERT_EQ(b.lowest[k], static_cast<int64_t>(std::floor(std::ldexp(lo[k], -b.level))));
      cells *= b.count[k];
    }
    ASSERT_EQ(cells, b.cells);
  }
  const double point[3] = {1, 2, 3};
  EXPECT_EQ(extent_tet_block(point, point).cells, 0);  // no extent: contains nothing
}

// The per-axis rule (LevelRule::axis): per axis the cell inv-factor is the object's scaled factor
// times 2^-level, the level is the smallest whose cells bound the box's scaled extent on every
// axis, so 1 or 2 cells per axis, counted exactly; axis_grid_factor gives the query the same
// doubles; and axis_anisotropy sees a stretched box's finer axes.
TEST(CollisionSpatialHash, AxisLevelRule) {
  std::srand(13);
  auto uniform = [](double a, double b) { return a + (b - a) * (std::rand() / (RAND_MAX + 1.0)); };
  const double inv_base[3] = {1.0 / 1.3, 1.0 / 1.7, 1.0};
  for (int trial = 0; trial < 20000; ++trial) {
    double lo[3], hi[3];
    const double size = std::pow(10.0, uniform(-3, 3));
    for (int k = 0; k < 3; ++k) {
      lo[k] = uniform(-100, 100) * size;
      hi[k] = lo[k] + size * uniform(0.0, 1.0) * (k == trial % 3 ? 8.0 : 1.0);
    }
    int delta[3];
    for (int k = 0; k < 3; ++k) delta[k] = (trial / 3 + k) % (kMaxAxisDelta + 1);
    const double inv_scale = trial % 2 ? 1.0 : 0.70710678118654752;  // a cell scale of sqrt(2)
    double inv_scaled[3], inv_cell[3];
    for (int k = 0; k < 3; ++k) {
      inv_scaled[k] = axis_scaled_factor(inv_base[k], delta[k]);
      inv_cell[k] = axis_cell_factor(inv_base[k], delta[k], inv_scale);
    }
    const TetGridBlock b = axis_tet_block(lo, hi, inv_scaled, delta, inv_cell);
    ASSERT_GT(b.cells, 0);
    ASSERT_LE(b.cells, 8);
    const uint32_t code = adaptive_level_code(b);
    double scaled_max = 0.0;
    for (int k = 0; k < 3; ++k) scaled_max = std::max(scaled_max, (hi[k] - lo[k]) * inv_scaled[k]);
    ASSERT_GE(std::ldexp(1.0, b.level), scaled_max);  // the level bounds every scaled extent
    ASSERT_LT(std::ldexp(1.0, b.level - 1), scaled_max);  // and is the smallest that does
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(b.delta[k], delta[k]);
      ASSERT_EQ(b.inv[k], axis_grid_factor(inv_base, inv_scale, code, k));  // the query's factor
      ASSERT_GE(b.count[k], 1);
      ASSERT_LE(b.count[k], 2);
      ASSERT_EQ(b.lowest[k], static_cast<int64_t>(std::floor(lo[k] * b.inv[k])));
      ASSERT_EQ(b.lowest[k] + b.count[k] - 1, static_cast<int64_t>(std::floor(hi[k] * b.inv[k])));
    }
    // A box 10x longer on one axis (unit base; cells 4 and 0.5 bound its extents): the other axes
    // can be 3 levels finer.
    const double box_lo[3] = {0.1, 0.2, 0.3};
    double box_hi[3] = {0.1 + 0.3, 0.2 + 0.3, 0.3 + 0.3};
    box_hi[trial % 3] = box_lo[trial % 3] + 3.0;
    const double unit[3] = {1, 1, 1};
    int natural[3];
    axis_anisotropy(box_lo, box_hi, unit, natural);
    for (int k = 0; k < 3; ++k) ASSERT_EQ(natural[k], k == trial % 3 ? 0 : 3);
  }
  const double point[3] = {1, 2, 3}, unit[3] = {1, 1, 1};
  const int zero[3] = {0, 0, 0};
  EXPECT_EQ(axis_tet_block(point, point, unit, zero, unit).cells, 0);  // no extent: contains nothing
}

// The stretched scene (two tubes stretched 1x to 4x along their axes) is what the per-axis rule
// is for: as the tubes stretch, each object's cells become finer across its axis than along it,
// the vertices look up about one grid each, and the work the rule weighs (entries at 4 times a
// candidate, spatial_hash.cpp update_axis_rule) is less than in the paper's cubic cells, with the
// same contacts.
TEST(CollisionSpatialHash, AxisRuleRefinesAcrossAStretchedTube) {
  const Scene scene = collision_scenes::make_named_scene("stretched");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState axis = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  ASSERT_EQ(axis.capacity.level_rule, LevelRule::axis);  // the default
  CollisionCapacity paper_rule;
  paper_rule.level_rule = LevelRule::paper;
  CollisionState paper = make_collision_state(cs, collision_scenes::rest_pointers(scene), paper_rule);
  std::vector<MatrixX3d> x;
  int64_t axis_candidates = 0, paper_candidates = 0, axis_entries = 0, paper_entries = 0, axis_lookups = 0,
          queried = 0;
  for (int f = 0; f < scene.frames; ++f) {
    scene.pose(f, x);
    const auto p = pointers(x);
    detect(cs, axis, p.data(), Method::adaptive_hash);
    detect(cs, paper, p.data(), Method::adaptive_hash);
    ASSERT_EQ(contact_set(axis), contact_set(paper));
    if (2 * f >= scene.frames) {  // stretched 2.5x to 4x
      axis_candidates += axis.stats.candidate_pairs;
      paper_candidates += paper.stats.candidate_pairs;
      axis_entries += axis.stats.hash_entries;
      paper_entries += paper.stats.hash_entries;
      axis_lookups += axis.stats.cell_lookups;
      queried += axis.stats.vertices_queried;
    }
  }
  // Tube A lies along x, tube B along y: finer across than along.
  EXPECT_EQ(axis.axis_delta[0], 0);
  EXPECT_GE(axis.axis_delta[1], 1);
  EXPECT_GE(axis.axis_delta[2], 1);
  EXPECT_GE(axis.axis_delta[3], 1);
  EXPECT_EQ(axis.axis_delta[4], 0);
  EXPECT_GE(axis.axis_delta[5], 1);
  EXPECT_LT(4 * axis_entries + axis_candidates, 4 * paper_entries + paper_candidates);
  EXPECT_LT(axis_lookups, 2 * queried);  // the objects' tets share few grids
  std::printf("stretched, second half: entries / candidates axis rule %lld / %lld, paper's rule %lld / %lld; lookups "
              "per queried vertex %.2f\n", static_cast<long long>(axis_entries), static_cast<long long>(axis_candidates),
              static_cast<long long>(paper_entries), static_cast<long long>(paper_candidates),
              static_cast<double>(axis_lookups) / static_cast<double>(std::max<int64_t>(1, queried)));
}

// The mixed-sizes scene is there to make both grids meet coarse and fine tets in one contact
// (paper section 3.1: one uniform cell fits neither). Until 2026-12-15 its coarse parts never
// came near the partner and no coarse tet was ever hashed. Checks: coarse tets (rest box extent
// above twice the scene's smallest) are hashed near the contact, the same ones by both grids,
// and the adaptive grid maps them into fewer cells than the uniform grid.
TEST(CollisionSpatialHash, MixedSizesSceneHashesCoarseTetsAtTheContact) {
  const Scene scene = collision_scenes::make_named_scene("mixed-sizes");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  std::vector<double> extent(static_cast<size_t>(cs.ntet), 0.0);
  double smallest = INFINITY;
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const TetMesh& mesh = scene.objects[o].rest;
    for (Eigen::Index t = 0; t < mesh.tets.rows(); ++t) {
      double e = 0.0;
      for (int k = 0; k < 3; ++k) {
        double lo = INFINITY, hi = -INFINITY;
        for (int i = 0; i < 4; ++i) {
          lo = std::min(lo, mesh.nodes(mesh.tets(t, i), k));
          hi = std::max(hi, mesh.nodes(mesh.tets(t, i), k));
        }
        e = std::max(e, hi - lo);
      }
      extent[static_cast<size_t>(cs.objects[o].tet_offset + t)] = e;
      smallest = std::min(smallest, e);
    }
  }
  // The paper's rule (the effect section 3.1 claims; the default per-axis rule is tested below).
  CollisionCapacity paper_rule;
  paper_rule.level_rule = LevelRule::paper;
  CollisionState adaptive = make_collision_state(cs, collision_scenes::rest_pointers(scene), paper_rule);
  CollisionState uniform = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  // Per grid: coarse tets hashed, the cells they were mapped into, and fine tets hashed.
  struct Count {
    int64_t coarse = 0, coarse_cells = 0, fine = 0;
  };
  auto is_coarse = [&](const CollisionState& st, int32_t item) {
    return extent[static_cast<size_t>(st.hashed[static_cast<size_t>(item)].tet)] > 2.0 * smallest;
  };
  auto count = [&](const CollisionState& st, Count& c) {
    for (int32_t i = 0; i < st.nhashed; ++i) ++(is_coarse(st, i) ? c.coarse : c.fine);
    // The cells of the coarse tets: their entries in the table (one per cell).
    for (int32_t e = 0; e < st.table.size(); ++e) c.coarse_cells += is_coarse(st, st.table.entries()[e].item);
  };
  Count a, u;
  std::vector<MatrixX3d> x;
  for (int f = 0; f < scene.frames; ++f) {
    scene.pose(f, x);
    const auto p = pointers(x);
    detect(cs, adaptive, p.data(), Method::adaptive_hash);
    detect(cs, uniform, p.data(), Method::uniform_hash);
    count(adaptive, a);
    count(uniform, u);
  }
  EXPECT_GT(a.coarse, 0);
  EXPECT_GT(a.fine, 0);
  EXPECT_EQ(a.coarse, u.coarse);  // the culling does not depend on the grid
  EXPECT_EQ(a.fine, u.fine);
  EXPECT_LT(a.coarse_cells, u.coarse_cells);
  std::printf("mixed-sizes, %d frames: %lld coarse and %lld fine tets hashed; cells per coarse tet: adaptive %.2f, "
              "uniform %.2f\n", scene.frames, static_cast<long long>(a.coarse), static_cast<long long>(a.fine),
              static_cast<double>(a.coarse_cells) / static_cast<double>(std::max<int64_t>(1, a.coarse)),
              static_cast<double>(u.coarse_cells) / static_cast<double>(std::max<int64_t>(1, u.coarse)));
}

// The quantized box test of the table (cell_hash.h) never rejects a point of the box, for
// power-of-two and arbitrary cells, negative coordinates and points on the box's faces; and it
// rejects points well outside.
TEST(CollisionSpatialHash, QuantizedBoxTestIsConservative) {
  std::srand(5);
  auto uniform = [](double a, double b) { return a + (b - a) * (std::rand() / (RAND_MAX + 1.0)); };
  int64_t rejected_outside = 0, outside = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    const double inv = trial % 2 ? std::ldexp(1.0, static_cast<int>(uniform(-6, 6))) : 1.0 / uniform(0.1, 10.0);
    double lo[3], hi[3], p[3];
    bool inside = true;
    for (int k = 0; k < 3; ++k) {
      lo[k] = uniform(-50, 50);
      hi[k] = lo[k] + uniform(0.0, 3.0) / inv;
      const int where = std::rand() % 8;
      p[k] = where == 0 ? lo[k] : (where == 1 ? hi[k] : uniform(lo[k] - 0.2 / inv, hi[k] + 0.2 / inv));
      inside = inside && lo[k] <= p[k] && p[k] <= hi[k];
    }
    // The point's cell, and the box's word in that cell (as detect_common.h builds it).
    uint64_t box_word = 0, q[3];
    bool in_block = true;
    for (int k = 0; k < 3; ++k) {
      const double t = p[k] * inv;
      const int64_t c = floor_to_cell(t), first = floor_to_cell(lo[k] * inv), last = floor_to_cell(hi[k] * inv);
      in_block = in_block && first <= c && c <= last;
      q[k] = quantize_in_cell(t, static_cast<double>(c));
      const uint64_t lo_step = c == first ? quantize_in_cell(lo[k] * inv, static_cast<double>(c)) : 0u;
      const uint64_t hi_step = c == last ? quantize_in_cell(hi[k] * inv, static_cast<double>(c)) : 127u;
      box_word |= (lo_step | (127u - hi_step) << 32) << (8 * k);
    }
    if (inside) {
      ASSERT_TRUE(in_block);
    }
    if (!in_block) continue;
    const bool pass = box_word_contains(box_word, point_word(q[0], q[1], q[2]));
    // The lookup's form of the test (complemented point word) gives the same answer.
    ASSERT_EQ(box_word_contains_complement(box_word, point_word_complement(point_word(q[0], q[1], q[2]))), pass)
        << "trial " << trial;
    if (inside) {
      ASSERT_TRUE(pass) << "trial " << trial;
    }
    if (!inside) {
      ++outside;
      rejected_outside += !pass;
    }
  }
  EXPECT_GT(rejected_outside, outside * 8 / 10);  // 7-bit steps reject most points outside
}

// The tabulated level bit equals its formula for every 13-bit level code, and the branch-free
// ceil log2 bounds its argument's successor tightly.
TEST(CollisionSpatialHash, LevelBitTableAndCeilLog2) {
  for (uint32_t code = 0; code < 8192; ++code) ASSERT_EQ(detail::level_code_bit(code), detail::level_code_bit_reference(code)) << code;
  for (double x : {0.0, -0.0, 1e-310, 0.25, 0.5, 0.75, 1.0, 1.0000000000000002, 3.0, 4.0, 1e300,
                   std::numeric_limits<double>::infinity()}) {
    const int e = ceil_log2_above(x);
    if (x == 0.0) {
      EXPECT_EQ(e, -1022);
      continue;
    }
    if (std::isinf(x)) {
      EXPECT_GT(e, 1023);
      continue;
    }
    EXPECT_GT(std::ldexp(1.0, e), x) << x;              // 2^e > x (bounds even the successor)
    if (x >= std::numeric_limits<double>::min()) {
      EXPECT_LE(std::ldexp(1.0, e - 1), x) << x;  // the smallest such (normal x)
    }
  }
}

// The clusters of the two-level culling partition the tets and the query vertices, own each
// node of a tet once, and their per-frame boxes contain their tets' boxes.
TEST(CollisionSpatialHash, ClustersPartitionTheMeshAndBoundTheirTets) {
  for (int cluster_tets : {1, 7, 32, 100000}) {
    SCOPED_TRACE(cluster_tets);
    const Scene scene = collision_scenes::make_named_scene("tube-self-fold");
    SceneOptions options;
    options.cluster_tets = cluster_tets;
    options.group_clusters = cluster_tets == 7 ? 1 : (cluster_tets == 32 ? 16 : 3);
    const CollisionScene cs = collision_scenes::make_scene(scene, options);
    // The groups partition the clusters, each group within one object.
    std::vector<int> group_seen(cs.clusters.size(), 0);
    int32_t next_member = 0;
    for (const auto& gr : cs.cluster_groups) {
      EXPECT_EQ(gr.cluster_begin, next_member);
      EXPECT_GT(gr.cluster_end, gr.cluster_begin);
      EXPECT_LE(gr.cluster_end - gr.cluster_begin, options.group_clusters);
      for (int32_t m = gr.cluster_begin; m < gr.cluster_end; ++m) {
        const int32_t c = cs.group_clusters[static_cast<size_t>(m)];
        ++group_seen[static_cast<size_t>(c)];
        EXPECT_EQ(cs.clusters[static_cast<size_t>(c)].object, cs.clusters[static_cast<size_t>(cs.group_clusters[static_cast<size_t>(gr.cluster_begin)])].object);
      }
      next_member = gr.cluster_end;
    }
    EXPECT_EQ(next_member, static_cast<int32_t>(cs.clusters.size()));
    for (int n : group_seen) EXPECT_EQ(n, 1);
    std::vector<int> tet_seen(static_cast<size_t>(cs.ntet), 0), query_seen(static_cast<size_t>(cs.nvertex), 0);
    std::vector<int> owner(static_cast<size_t>(cs.nvertex), -1);
    for (size_t c = 0; c < cs.clusters.size(); ++c) {
      const auto& cl = cs.clusters[c];
      EXPECT_LE(cl.tet_end - cl.tet_begin, cluster_tets);
      for (int32_t i = cl.tet_begin; i < cl.tet_end; ++i) {
        const int32_t t = cs.cluster_tets[static_cast<size_t>(i)];
        ++tet_seen[static_cast<size_t>(t)];
        EXPECT_EQ(cs.tet_object[static_cast<size_t>(t)], cl.object);
        for (int k = 0; k < 4; ++k) EXPECT_EQ(cs.cluster_tet_nodes[4 * static_cast<size_t>(i) + k], cs.tet_nodes[4 * static_cast<size_t>(t) + k]);
      }
      for (int32_t i = cl.query_begin; i < cl.query_end; ++i) ++query_seen[static_cast<size_t>(cs.cluster_queries[static_cast<size_t>(i)])];
      for (int32_t i = cl.node_begin; i < cl.node_end; ++i) {
        const int32_t v = cs.cluster_nodes[static_cast<size_t>(i)];
        EXPECT_EQ(owner[static_cast<size_t>(v)], -1) << "node owned twice";
        owner[static_cast<size_t>(v)] = static_cast<int>(c);
      }
    }
    for (int n : tet_seen) EXPECT_EQ(n, 1);
    for (int32_t v : cs.query_vertices) EXPECT_EQ(query_seen[static_cast<size_t>(v)], 1);
    for (size_t c = 0; c < cs.clusters.size(); ++c) {
      const auto& cl = cs.clusters[c];
      std::set<int32_t> touch(cs.cluster_touch.begin() + cl.touch_begin, cs.cluster_touch.begin() + cl.touch_end);
      for (int32_t i = cl.tet_begin; i < cl.tet_end; ++i)
        for (int k = 0; k < 4; ++k) EXPECT_EQ(touch.count(owner[static_cast<size_t>(cs.cluster_tet_nodes[4 * static_cast<size_t>(i) + k])]), 1u);
      for (int32_t i = cl.query_begin; i < cl.query_end; ++i) EXPECT_EQ(owner[static_cast<size_t>(cs.cluster_queries[static_cast<size_t>(i)])], static_cast<int>(c));
    }
    // Per frame: the cluster boxes contain their tets' boxes; detection stays exact.
    CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    CollisionState brute = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    std::vector<MatrixX3d> x;
    for (int f = 0; f < scene.frames; f += 3) {
      scene.pose(f, x);
      const auto p = pointers(x);
      // Poison one node (every third frame): the region pass loads the positions, validity included.
      if (f % 9 == 3) x[0](f % x[0].rows(), 1) = std::numeric_limits<double>::quiet_NaN();
      detect(cs, st, p.data(), Method::adaptive_hash);
      detect(cs, brute, p.data(), Method::brute_force);
      EXPECT_EQ(contact_set(st), contact_set(brute)) << "frame " << f;
      for (size_t o = 0; o < cs.objects.size(); ++o)
        for (int32_t v = 0; v < cs.objects[o].nvertex; ++v) {
          const size_t g = static_cast<size_t>(cs.objects[o].vertex_offset + v);
          const bool finite = std::isfinite(x[o](v, 0)) && std::isfinite(x[o](v, 1)) && std::isfinite(x[o](v, 2));
          ASSERT_EQ(st.vertex_valid[g], finite ? 1 : 0) << "vertex " << g;
          for (int k = 0; k < 3; ++k)
            if (finite) {
              ASSERT_EQ(st.positions[3 * g + static_cast<size_t>(k)], x[o](v, k));
            }
        }
      // Group boxes hold their clusters' tets and owned nodes; the tet box of each cluster
      // found near the region (the only ones written this frame) holds its tets.
      if (!st.roi_active) continue;
      std::vector<char> active(cs.clusters.size(), 0);
      for (int32_t i = 0; i < st.nactive; ++i) active[static_cast<size_t>(st.active_clusters[static_cast<size_t>(i)])] = 1;
      auto inside = [&](const double* b, int32_t v) {
        const double* q = st.positions.data() + 3 * static_cast<size_t>(v);
        for (int a = 0; a < 3; ++a)
          if (!(b[a] <= q[a] && q[a] <= b[3 + a])) return false;
        return true;
      };
      for (size_t g = 0; g < cs.cluster_groups.size(); ++g) {
        const auto& gr = cs.cluster_groups[g];
        const double* gb = st.group_box.data() + 6 * g;
        for (int32_t m = gr.cluster_begin; m < gr.cluster_end; ++m) {
          const int32_t c = cs.group_clusters[static_cast<size_t>(m)];
          const auto& cl = cs.clusters[static_cast<size_t>(c)];
          const double* b = st.cluster_box.data() + 6 * static_cast<size_t>(c);
          for (int32_t i = cl.tet_begin; i < cl.tet_end; ++i)
            for (int k = 0; k < 4; ++k) {
              const int32_t v = cs.cluster_tet_nodes[4 * static_cast<size_t>(i) + k];
              if (!st.vertex_valid[static_cast<size_t>(v)]) continue;
              ASSERT_TRUE(inside(gb, v)) << "group " << g;
              if (active[static_cast<size_t>(c)]) {
                ASSERT_TRUE(inside(b, v)) << "cluster " << c;
              }
            }
          for (int32_t i = cl.node_begin; i < cl.node_end; ++i)
            if (st.vertex_valid[static_cast<size_t>(cs.cluster_nodes[static_cast<size_t>(i)])]) {
              ASSERT_TRUE(inside(gb, cs.cluster_nodes[static_cast<size_t>(i)])) << "group " << g;
            }
        }
      }
    }
  }
}

// A tiny fine grid (the region's cell grows until it fits; 27 cells = one cell and its margin
// per axis) and one bucket per many entries (long buckets with entries of other cells) stay
// exact.
TEST(CollisionSpatialHash, ExactWithTinyGridAndCrowdedBuckets) {
  const Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionCapacity tiny;
  tiny.max_grid_cells = 27;
  tiny.entries_per_bucket = 64;
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene), tiny);
  CollisionState brute = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  std::vector<MatrixX3d> x;
  int with_contact = 0, with_region = 0;
  for (int f = 0; f < scene.frames; ++f) {
    scene.pose(f, x);
    const auto p = pointers(x);
    detect(cs, brute, p.data(), Method::brute_force);
    with_contact += brute.ncontact > 0;
    for (Method m : {Method::adaptive_hash, Method::uniform_hash}) {
      detect(cs, st, p.data(), m);
      with_region += st.stats.roi_cell_mm > 0;
      EXPECT_LE(st.stats.roi_cell_mm > 0 ? st.fine_dims[0] * st.fine_dims[1] * st.fine_dims[2] : 0, 27);
      EXPECT_EQ(contact_set(st), contact_set(brute)) << method_name(m) << " frame " << f;
    }
  }
  EXPECT_GT(with_contact, 0);
  EXPECT_GT(with_region, 0);  // the region of interest was used, on its one-cell grid
}

// The per-tet culling's lane-wise min / max of packed node cells (SSE2 where available)
// equals the portable version, on random 15-bit lanes with the validity flag lane.
TEST(CollisionSpatialHash, PackedNodeMinMaxMatchesPortable) {
  std::srand(11);
  auto lane = [] { return static_cast<uint64_t>(std::rand() % 32768); };
  auto node = [&] { return lane() | lane() << 16 | lane() << 32 | static_cast<uint64_t>(std::rand() % 2) << 48; };
  for (int trial = 0; trial < 100000; ++trial) {
    const uint64_t a = node(), b = node(), c = node(), d = node();
    uint64_t lo = 0, hi = 0, lo_ref = 0, hi_ref = 0;
    detail::packed_min_max(a, b, c, d, lo, hi);
    detail::packed_min_max_portable(a, b, c, d, lo_ref, hi_ref);
    ASSERT_EQ(lo, lo_ref) << trial;
    ASSERT_EQ(hi, hi_ref) << trial;
  }
}

// The cluster-level mark test (fine_box_marked: four cells per SSE2 load, rows of any length,
// overlapping last vectors) against a plain loop over the box's cells, on random sparse marks
// and boxes of 1 to 12 cells per axis, at the grid's corners and margins too, and empty boxes.
TEST(CollisionSpatialHash, FineBoxMarkedMatchesTheCellLoop) {
  std::srand(13);
  CollisionState s;
  s.fine_inv = 0.5;
  s.fine_dims[0] = 9;
  s.fine_dims[1] = 11;
  s.fine_dims[2] = 14;
  for (int k = 0; k < 3; ++k) {
    s.region_lo[k] = -3.0;
    s.region_hi[k] = -3.0 + 2.0 * static_cast<double>(s.fine_dims[k] - 2);
    s.fine_top[k] = static_cast<double>(s.fine_dims[k] - 1);
  }
  const int64_t ncell = s.fine_dims[0] * s.fine_dims[1] * s.fine_dims[2];
  std::vector<uint32_t> marks(static_cast<size_t>(ncell));  // exactly the grid: ASan sees any read past it
  int hits = 0, misses = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    for (auto& m : marks) m = std::rand() % 61 == 0 ? 1u << (std::rand() % 3) : 0u;
    double lo[3], hi[3];
    for (int k = 0; k < 3; ++k) {
      const double span = 2.0 * static_cast<double>(s.fine_dims[k]);
      lo[k] = s.region_lo[k] - 4.0 + (span + 4.0) * (std::rand() / double(RAND_MAX));
      hi[k] = lo[k] + 24.0 * (std::rand() / double(RAND_MAX)) * (std::rand() / double(RAND_MAX));
    }
    if (trial % 50 == 0) std::swap(lo[2], hi[2]);  // an empty box on z (nothing marked in it)
    const uint32_t mask = 1u << (std::rand() % 3);
    bool expected = false;
    for (int64_t ix = detail::fine_coordinate(s, lo[0], 0); ix <= detail::fine_coordinate(s, hi[0], 0); ++ix)
      for (int64_t iy = detail::fine_coordinate(s, lo[1], 1); iy <= detail::fine_coordinate(s, hi[1], 1); ++iy)
        for (int64_t iz = detail::fine_coordinate(s, lo[2], 2); iz <= detail::fine_coordinate(s, hi[2], 2); ++iz)
          expected = expected ||
                     (marks[static_cast<size_t>((ix * s.fine_dims[1] + iy) * s.fine_dims[2] + iz)] & mask) != 0;
    ASSERT_EQ(detail::fine_box_marked(s, marks.data(), lo, hi, mask), expected) << trial;
    (expected ? hits : misses) += 1;
  }
  EXPECT_GT(hits, 2000);
  EXPECT_GT(misses, 2000);
}

// The per-tet culling's fine block (fine_tet_block: SSE2 lanes where available) against the
// formulas on the portable min / max: validity, "at most 2 cells per axis", the lowest cell's
// index and the steps (or the lowest and highest cells), on nodes spread over 1..3 cells per
// axis (all near one cell) and over the whole 15-bit range.
TEST(CollisionSpatialHash, FineTetBlockMatchesTheFormulas) {
  std::srand(12);
  const int64_t stride_x = 700 * 300, dim_z = 300;
  int small = 0, wide = 0, invalid = 0;
  for (int trial = 0; trial < 200000; ++trial) {
    const bool near = trial % 2 == 0;
    const uint64_t corner[3] = {static_cast<uint64_t>(std::rand() % 32000), static_cast<uint64_t>(std::rand() % 32000),
                                static_cast<uint64_t>(std::rand() % 32000)};
    auto node = [&] {
      uint64_t w = 0;
      for (int k = 0; k < 3; ++k)
        w |= (near ? std::min<uint64_t>(corner[k] + static_cast<uint64_t>(std::rand() % 3), 32767)
                   : static_cast<uint64_t>(std::rand() % 32768)) << (16 * k);
      return w | static_cast<uint64_t>(std::rand() % 50 == 0) << 48;
    };
    const uint64_t a = node(), b = node(), c = node(), d = node();
    uint64_t lo = 0, hi = 0;
    detail::packed_min_max_portable(a, b, c, d, lo, hi);
    detail::FineTetBlock fb{};
    const bool valid = detail::fine_tet_block(a, b, c, d, stride_x, dim_z, fb);
    ASSERT_EQ(valid, (hi >> 48) == 0) << trial;
    if (!valid) {
      ++invalid;
      continue;
    }
    int64_t f0[3], f1[3];
    for (int k = 0; k < 3; ++k) {
      f0[k] = static_cast<int64_t>(lo >> (16 * k) & 0xffff);
      f1[k] = static_cast<int64_t>(hi >> (16 * k) & 0xffff);
    }
    const bool is_small = f1[0] - f0[0] <= 1 && f1[1] - f0[1] <= 1 && f1[2] - f0[2] <= 1;
    ASSERT_EQ(fb.small, is_small) << trial;
    if (is_small) {
      ++small;
      ASSERT_EQ(fb.base, f0[0] * stride_x + f0[1] * dim_z + f0[2]) << trial;
      ASSERT_EQ(fb.ox, (f1[0] - f0[0]) * stride_x) << trial;
      ASSERT_EQ(fb.oy, (f1[1] - f0[1]) * dim_z) << trial;
      ASSERT_EQ(fb.oz, f1[2] - f0[2]) << trial;
    } else {
      ++wide;
    }
    int64_t g0[3], g1[3];
    fb.cells(g0, g1);
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(g0[k], f0[k]) << trial;
      ASSERT_EQ(g1[k], f1[k]) << trial;
    }
  }
  EXPECT_GT(small, 3000);
  EXPECT_GT(wide, 10000);
  EXPECT_GT(invalid, 1000);
}

// The SSE2 forms of the per-tet helpers give the scalar formulas' values bit for bit: the tet
// box (min / max, the sign of a zero included), the quantized sides of a box in its block
// (cell_hash.h quantize_in_cell, with sides far outside the block and infinite products) and
// the exact point-in-box test.
TEST(CollisionSpatialHash, SimdTetHelpersMatchTheScalarFormulas) {
  std::srand(23);
  auto coordinate = [] {
    const int pick = std::rand() % 8;
    if (pick == 0) return 0.0;
    if (pick == 1) return -0.0;
    if (pick == 2) return static_cast<double>(std::rand() % 5 - 2);  // repeated values
    return (std::rand() / static_cast<double>(RAND_MAX) - 0.5) * 8.0;
  };
  CollisionState state;
  state.positions.resize(15);
  const int32_t nodes[4] = {0, 1, 2, 3};
  for (int trial = 0; trial < 200000; ++trial) {
    for (double& x : state.positions) x = coordinate();
    double lo[3], hi[3];
    detail::tet_box_of_nodes(state, nodes, lo, hi);
    const double* x = state.positions.data();
    for (int k = 0; k < 3; ++k) {
      const double a = x[k], b = x[3 + k], c = x[6 + k], d = x[9 + k];
      const double ab_lo = a < b ? a : b, ab_hi = a < b ? b : a, cd_lo = c < d ? c : d, cd_hi = c < d ? d : c;
      const double lo_ref = ab_lo < cd_lo ? ab_lo : cd_lo, hi_ref = ab_hi < cd_hi ? cd_hi : ab_hi;
      ASSERT_EQ(std::signbit(lo[k]), std::signbit(lo_ref)) << trial;
      ASSERT_EQ(std::signbit(hi[k]), std::signbit(hi_ref)) << trial;
      ASSERT_EQ(lo[k], lo_ref) << trial;
      ASSERT_EQ(hi[k], hi_ref) << trial;
    }
    const double* p = x + 12;
    bool in_box = true;
    for (int k = 0; k < 3; ++k) in_box = in_box && !(p[k] < lo[k] || p[k] > hi[k]);
    ASSERT_EQ(point_in_box_of_tet(p, x, x + 3, x + 6, x + 9), in_box) << trial;
    // A block from the box's low cell (or, shifted, away from it) at a random factor (1e308:
    // infinite products), 1 to 3 cells per axis.
    TetGridBlock block;
    for (int k = 0; k < 3; ++k) {
      block.inv[k] = trial % 97 == 0 ? 1e308 : std::ldexp(1.0, std::rand() % 9 - 4) * 1.3;
      block.lowest[k] = floor_to_cell(lo[k] * block.inv[k]) + (trial % 3 == 0 ? std::rand() % 5 - 2 : 0);
      block.count[k] = 1 + std::rand() % 3;
    }
    uint64_t q_lo[3], q_hi[3];
    detail::quantized_sides(lo, hi, block, q_lo, q_hi);
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(q_lo[k], quantize_in_cell(lo[k] * block.inv[k], static_cast<double>(block.lowest[k]))) << trial;
      ASSERT_EQ(q_hi[k], quantize_in_cell(hi[k] * block.inv[k], static_cast<double>(block.lowest[k] + block.count[k] - 1)))
          << trial;
    }
  }
}

// With the region of interest the positions are loaded by the region pass: every node, those
// owned by no cluster (in no tet, not queried) included, with its validity.
TEST(CollisionSpatialHash, RegionPassLoadsEveryPosition) {
  CollisionObjectDesc a, b;
  a.name = "a";
  a.nvertex = 5;  // a tet and a loose node
  a.tets.resize(1, 4);
  a.tets << 0, 1, 2, 3;
  a.query = QueryVertices::boundary;  // the loose node is neither in a tet nor queried
  b.name = "b";
  b.nvertex = 4;
  b.tets = a.tets;
  const CollisionScene cs = make_collision_scene({a, b}, {{0, 1}});
  ASSERT_EQ(cs.unowned_nodes.size(), 1u);
  EXPECT_EQ(cs.unowned_nodes[0], 4);
  MatrixX3d xa(5, 3), xb(4, 3);
  xa << 0, 0, 0, 2, 0, 0, 0, 2, 0, 0, 0, 2, 7, 7, 7;
  xb << 0.2, 0.2, 0.2, 3, 0.1, 0.1, 0.1, 3, 0.1, 0.1, 0.1, 3;
  CollisionState st = make_collision_state(cs, {xa.data(), xb.data()});
  CollisionState brute = make_collision_state(cs, {xa.data(), xb.data()});
  for (int round = 0; round < 3; ++round) {
    if (round == 1) xa(4, 0) = std::numeric_limits<double>::quiet_NaN();
    if (round == 2) xb(1, 2) = std::numeric_limits<double>::infinity();
    detect(cs, st, {xa.data(), xb.data()}, Method::adaptive_hash);
    detect(cs, brute, {xa.data(), xb.data()}, Method::brute_force);
    EXPECT_EQ(contact_set(st), contact_set(brute)) << "round " << round;
    EXPECT_GT(st.ncontact, 0) << "round " << round;
    EXPECT_TRUE(st.roi_active);  // the region pass did the loading
    auto coord = [&](int v, int k) { return v < 5 ? xa(v, k) : xb(v - 5, k); };
    for (int v = 0; v < 9; ++v) {
      const bool finite = std::isfinite(coord(v, 0)) && std::isfinite(coord(v, 1)) && std::isfinite(coord(v, 2));
      EXPECT_EQ(st.vertex_valid[static_cast<size_t>(v)], finite ? 1 : 0) << "round " << round << " vertex " << v;
      for (int k = 0; k < 3; ++k) {
        const double want = coord(v, k);
        if (std::isfinite(want)) {
          EXPECT_EQ(st.positions[3 * static_cast<size_t>(v) + static_cast<size_t>(k)], want);
        }
      }
    }
  }
}

TEST(CollisionSpatialHash, BadSceneInputIsRejected) {
  CollisionObjectDesc d;
  d.name = "broken";
  d.nvertex = 3;
  d.tets.resize(1, 4);
  d.tets << 0, 1, 2, 3;
  try {
    make_collision_scene({d}, {{0, 0}}, {}, "test.vpkg");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("test.vpkg"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("names node 3"), std::string::npos);
  }
  d.nvertex = 4;
  EXPECT_THROW(make_collision_scene({d}, {{0, 1}}), InputError);
  EXPECT_NO_THROW(make_collision_scene({d}, {{0, 0}}));
  for (int bad : {0, -3}) {
    SceneOptions options;
    options.group_clusters = bad;
    try {
      make_collision_scene({d}, {{0, 0}}, options, "test.vpkg");
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("group_clusters must be positive"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace vessel::collision
