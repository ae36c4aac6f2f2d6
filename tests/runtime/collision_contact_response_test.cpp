// Tests of runtime/collision/contact_response.cpp: the closest-point kernel, the exactness of
// the closest surface point found through the triangle grid, action = reaction, no allocation,
// and two tubes pressed together by a load (a small self-contained integrator): at rest the
// penetration is tiny and the contact forces balance the load; friction holds below the
// Coulomb limit and lets go above it.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <map>
#include <new>
#include <random>
#include <utility>
#include <vector>

#include "runtime/collision/collision_world.h"
#include "runtime/collision/contact_response.h"
#include "tools/collision_scenes.h"

#include "tests/counting_allocator.h"  // compute_contact_forces must make no allocation

namespace vessel::collision {
namespace {

double dist(const double* a, const double* b) {
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

TEST(ContactResponse, ClosestPointOnTriangleMatchesDenseSampling) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 2000; ++trial) {
    double a[3], b[3], c[3], p[3];
    for (int k = 0; k < 3; ++k) {
      a[k] = u(rng);
      b[k] = u(rng);
      c[k] = u(rng);
      p[k] = 2 * u(rng);
    }
    double q[3], w[3];
    closest_point_on_triangle(p, a, b, c, q, w);
    // Weights are a convex combination reproducing q.
    EXPECT_NEAR(w[0] + w[1] + w[2], 1.0, 1e-12);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(w[k], -1e-12);
      EXPECT_NEAR(q[k], w[0] * a[k] + w[1] * b[k] + w[2] * c[k], 1e-12);
    }
    // No sample of the triangle is closer.
    const double d = dist(p, q);
    constexpr int kN = 40;
    for (int i = 0; i <= kN; ++i)
      for (int j = 0; i + j <= kN; ++j) {
        const double s = double(i) / kN, t = double(j) / kN;
        double x[3];
        for (int k = 0; k < 3; ++k) x[k] = a[k] + s * (b[k] - a[k]) + t * (c[k] - a[k]);
        ASSERT_GE(dist(p, x), d - 1e-12);
      }
  }
  // Degenerate triangles (three collinear or coincident corners) give finite weights and a point
  // on the triangle, never NaN: the response step must stay finite on a collapsed boundary face.
  const double a[3] = {0, 0, 0}, b[3] = {1, 1, 1}, c[3] = {2, 2, 2}, p[3] = {0.5, 1.5, 0.2};
  for (const double* corner : {b, a}) {
    double q[3], w[3];
    closest_point_on_triangle(p, a, corner, corner == a ? a : c, q, w);
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(std::isfinite(w[k]) && std::isfinite(q[k]));
      EXPECT_GE(w[k], -1e-12);
    }
    EXPECT_NEAR(w[0] + w[1] + w[2], 1.0, 1e-12);
  }
}

std::vector<const double*> pointers(const std::vector<MatrixX3d>& x) {
  std::vector<const double*> p;
  for (const auto& m : x) p.push_back(m.data());
  return p;
}

// The point found through the triangle grid is the closest point of the whole boundary (checked
// against every triangle), and action equals reaction.
TEST(ContactResponse, ClosestSurfacePointIsExactAndForcesCancel) {
  const collision_scenes::Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  ContactResponseState rs = make_contact_response_state(cs, st);
  std::vector<MatrixX3d> x;
  int checked = 0;
  for (int f = 0; f < scene.frames; ++f) {
    scene.pose(f, x);
    const auto p = pointers(x);
    detect(cs, st, p.data(), Method::adaptive_hash);
    std::vector<MatrixX3d> force(2);
    for (size_t k = 0; k < 2; ++k) force[k] = MatrixX3d::Zero(x[k].rows(), 3);
    double* fp[2] = {force[0].data(), force[1].data()};
    ContactResponseParams params;
    params.friction = 0.0;
    compute_contact_forces(cs, st, rs, nullptr, params, fp);
    EXPECT_EQ(rs.stats.unresolved, 0);
    EXPECT_EQ(rs.stats.uncertified, 0);
    for (int32_t i = 0; i < rs.npair; ++i) {
      const int32_t v = rs.pair_vertex[i], b = rs.pair_object[i];
      const double* pv = st.positions.data() + 3 * v;
      double best = INFINITY;
      const auto& obj = cs.objects[b];
      for (size_t t = 0; t < obj.triangles.size(); t += 3) {
        double q[3], w[3];
        const double* base = st.positions.data() + 3 * obj.vertex_offset;
        closest_point_on_triangle(pv, base + 3 * obj.triangles[t], base + 3 * obj.triangles[t + 1],
                                  base + 3 * obj.triangles[t + 2], q, w);
        best = std::min(best, dist(pv, q));
      }
      EXPECT_NEAR(rs.pair_depth[i], best, 1e-12 * (1 + best));
      ++checked;
    }
    // Newton's third law: the contact forces on both objects sum to zero.
    const Eigen::RowVector3d total = force[0].colwise().sum() + force[1].colwise().sum();
    EXPECT_LT(total.norm(), 1e-9 * (1.0 + force[0].cwiseAbs().sum()));
  }
  EXPECT_GT(checked, 100);
}

TEST(ContactResponse, NoAllocationPerCall) {
  const collision_scenes::Scene scene = collision_scenes::make_named_scene("tubes-crossing");
  const CollisionScene cs = collision_scenes::make_scene(scene);
  CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
  ContactResponseState rs = make_contact_response_state(cs, st);
  std::vector<MatrixX3d> x;
  scene.pose(scene.frames / 2, x);
  const auto p = pointers(x);
  std::vector<MatrixX3d> force = {MatrixX3d::Zero(x[0].rows(), 3), MatrixX3d::Zero(x[1].rows(), 3)};
  std::vector<MatrixX3d> velocity = {MatrixX3d::Ones(x[0].rows(), 3), MatrixX3d::Zero(x[1].rows(), 3)};
  double* fp[2] = {force[0].data(), force[1].data()};
  const double* vp[2] = {velocity[0].data(), velocity[1].data()};
  const long before = g_allocations.load();
  for (int repeat = 0; repeat < 3; ++repeat) {
    detect(cs, st, p.data(), Method::adaptive_hash);
    compute_contact_forces(cs, st, rs, vp, ContactResponseParams{}, fp);
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_GT(rs.npair, 0);
}

// A small explicit integrator for the tests below: a volume mass-spring on the tet edges of
// object 1 (object 0 is a fixed, kinematic tube), semi-implicit Euler, damping.
struct PressTest {
  collision_scenes::Scene scene;
  CollisionScene cs;
  CollisionState detection;
  ContactResponseState response;
  ContactResponseParams params;
  MatrixX3d fixed, x, v, f, contact;   // fixed: object 0; x, v, f, contact: object 1
  std::vector<std::pair<int32_t, int32_t>> edges;
  std::vector<double> rest_length;
  double mass = 1e-3;              // kg per node
  double spring = 200.0;           // mN/mm
  double spring_damping = 0.5;     // mN s/mm along each edge
  double damping_z = 100.0;        // 1/s, vertical velocity damping
  bool move_x = false, move_y = false;

  PressTest(double gap) {
    const double r = 3.0, len = 30.0;
    static constexpr double kZtoX[9] = {0, 0, 1, 0, 1, 0, -1, 0, 0}, kZtoY[9] = {1, 0, 0, 0, 0, 1, 0, -1, 0};
    collision_scenes::SceneObject a, b;
    a.name = "floor-tube";
    a.kinematic = true;
    a.rest = collision_scenes::structured_tube(r, len, 6, 14);
    collision_scenes::transform_nodes(a.rest.nodes, kZtoX, Vector3d(-len / 2, 0, 0));
    b.name = "pressed-tube";
    b.rest = collision_scenes::structured_tube(r, len, 6, 14);
    // The sections reach about 0.97 r (tools/collision_scenes.cpp): start `gap` above touching.
    collision_scenes::transform_nodes(b.rest.nodes, kZtoY, Vector3d(0, -len / 2, 2 * 0.97 * r + gap));
    scene.objects = {a, b};
    scene.pairs = {{0, 1}};
    cs = collision_scenes::make_scene(scene);
    detection = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    response = make_contact_response_state(cs, detection);
    fixed = a.rest.nodes;
    x = b.rest.nodes;
    v = MatrixX3d::Zero(x.rows(), 3);
    f = contact = MatrixX3d::Zero(x.rows(), 3);
    std::map<std::pair<int32_t, int32_t>, int> unique;
    for (Eigen::Index t = 0; t < b.rest.tets.rows(); ++t)
      for (int i = 0; i < 4; ++i)
        for (int j = i + 1; j < 4; ++j)
          unique[{std::min(b.rest.tets(t, i), b.rest.tets(t, j)), std::max(b.rest.tets(t, i), b.rest.tets(t, j))}] = 1;
    for (const auto& [e, one] : unique) {
      edges.push_back(e);
      rest_length.push_back((x.row(e.first) - x.row(e.second)).norm());
    }
    params.stiffness = 2000.0;
    params.damping = 0.5;
  }

  // One step with a body force per node (mN) and time step dt (s).
  void step(const Vector3d& load_per_node, double dt) {
    const double* p[2] = {fixed.data(), x.data()};
    detect(cs, detection, p, Method::adaptive_hash);
    contact.setZero();
    const MatrixX3d zero = MatrixX3d::Zero(fixed.rows(), 3);
    const double* vel[2] = {zero.data(), v.data()};
    double* forces[2] = {nullptr, contact.data()};  // the tube below is kinematic
    compute_contact_forces(cs, detection, response, vel, params, forces);
    f = contact;
    for (Eigen::Index i = 0; i < f.rows(); ++i) f.row(i) += load_per_node.transpose();
    for (size_t e = 0; e < edges.size(); ++e) {
      const auto [i, j] = edges[e];
      const Eigen::RowVector3d d = x.row(j) - x.row(i);
      const double l = d.norm();
      const Eigen::RowVector3d dir = d / l;
      const double relative = (v.row(j) - v.row(i)).dot(dir);
      const Eigen::RowVector3d fs = (spring * (l - rest_length[e]) + spring_damping * relative) * dir;
      f.row(i) += fs;
      f.row(j) -= fs;
    }
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      v.row(i) += dt * f.row(i) / mass;
      v(i, 2) *= 1.0 - damping_z * dt;
      if (!move_x) v(i, 0) = 0.0;
      if (!move_y) v(i, 1) = 0.0;
      x.row(i) += dt * v.row(i);
    }
  }
};

TEST(ContactResponse, PressedTubesBalanceTheLoad) {
  PressTest t(0.02);  // starts 0.02 mm above the tube below; slides only vertically
  t.damping_z = 30.0;
  const double load = 50.0;  // mN, total, downwards
  const Vector3d per_node(0, 0, -load / static_cast<double>(t.x.rows()));
  for (int i = 0; i < 4000; ++i) t.step(per_node, 2e-4);
  const double support = t.contact.col(2).sum();
  EXPECT_NEAR(support, load, 0.01 * load);                    // contact forces balance the load
  EXPECT_LT(t.v.cwiseAbs().maxCoeff(), 0.05);                 // at rest, mm/s
  EXPECT_GT(t.response.stats.penetrating, 3);                 // a real contact patch
  // Penalty depth ~ load / (k n): 50 mN over 4 contacts at 2000 mN/mm is about 0.006 mm.
  EXPECT_GT(t.response.stats.max_depth_mm, 0.0);
  EXPECT_LT(t.response.stats.max_depth_mm, 0.02);
  EXPECT_EQ(t.response.stats.uncertified, 0);
}

TEST(ContactResponse, FrictionHoldsBelowTheCoulombLimitAndSlidesAbove) {
  const double load = 50.0, mu = 0.5;
  for (const double pull : {0.4 * mu * load, 2.4 * mu * load}) {
    SCOPED_TRACE(pull);
    PressTest t(0.3);
    t.params.friction = mu;
    // The regularized Coulomb law is a viscous drag mu N / v_eps below v_eps: an explicit step
    // needs v_eps > dt mu N / (2 m) per contact (here about 0.5 mm/s), else contact nodes chatter.
    t.params.friction_velocity = 2.0;  // mm/s
    t.move_x = true;                    // free to slide along the lower tube's axis
    const double n = static_cast<double>(t.x.rows());
    // Settle under the load first, then pull along x.
    for (int i = 0; i < 3000; ++i) t.step(Vector3d(0, 0, -load / n), 2e-4);
    const double start_x = t.x.col(0).mean();
    constexpr int kPullSteps = 4000;
    for (int i = 0; i < kPullSteps; ++i) t.step(Vector3d(pull / n, 0, -load / n), 2e-4);
    const double slide_speed = (t.x.col(0).mean() - start_x) / (kPullSteps * 2e-4);  // mm/s
    const double friction_force = t.contact.col(0).sum();
    if (pull < mu * load) {
      // Sticks: only the regularization's creep, and friction balances the pull.
      EXPECT_LT(std::abs(slide_speed), t.params.friction_velocity);
      EXPECT_NEAR(friction_force, -pull, 0.05 * pull);
    } else {
      // Slides: accelerates (about (pull - mu N) / M), friction saturates at mu N.
      EXPECT_GT(slide_speed, 5 * t.params.friction_velocity);
      EXPECT_NEAR(-friction_force, mu * t.contact.col(2).sum(), 0.05 * mu * load);
    }
  }
}

}  // namespace
}  // namespace vessel::collision
