// MM-Model compilation (build_centerline_model), rest reconstruction, rigid motions, and the
// no-allocation / determinism contract of mm_step.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "common/error.h"
#include "runtime/deformable_centerline.h"
#include "runtime/mm_model.h"
#include "runtime/surface_reconstruction.h"
#include "tests/runtime/mm_fixtures.h"

#include "tests/counting_allocator.h"

namespace vessel::runtime {
namespace {

using mm_test::Vec3;

double max_rest_error(const CenterlineModel& m, const MatrixX3d& surface) {
  return (surface - m.surface_rest).rowwise().norm().maxCoeff();
}

struct Case {
  const char* name;
  mm_test::CenterlineFixture fx;
  mm_test::RingOptions ro;
};

std::vector<Case> cases() {
  std::vector<Case> out;
  out.push_back({"straight", mm_test::straight_centerline(), {}});
  mm_test::RingOptions two;
  two.rings_per_segment = 2;
  two.ring_points = 16;
  out.push_back({"straight-2rings", mm_test::straight_centerline(), two});
  out.push_back({"curved", mm_test::curved_centerline(), two});
  out.push_back({"y-junction", mm_test::y_centerline(), two});
  return out;
}

TEST(MMModel, RestReconstructionGivesBackEveryNode) {
  for (const Case& c : cases()) {
    const Package pkg = mm_test::make_fixture_package(c.fx, c.ro);
    for (Reconstruction mech : {Reconstruction::basic, Reconstruction::advanced}) {
      MMOptions opt;
      opt.reconstruction = mech;
      const CenterlineModel m = build_centerline_model(pkg, opt);
      CenterlineState s = make_centerline_state(m);
      EXPECT_LT(max_rest_error(m, s.surface_base), 1e-6) << c.name << " " << int(mech);
      EXPECT_EQ(s.last_crossings, 0) << c.name;
      MatrixX3d out(m.nvert, 3);
      mm_step(m, s, MMForces{}, 1e-3, out);  // no force: stays at rest
      EXPECT_LT(max_rest_error(m, out), 1e-6) << c.name << " " << int(mech);
    }
  }
}

TEST(MMModel, CompiledTopology) {
  const Package pkg = mm_test::make_fixture_package(mm_test::y_centerline(8));
  const CenterlineModel m = build_centerline_model(pkg);
  EXPECT_EQ(m.natom, 22);
  EXPECT_EQ(m.nspring, 21);
  // Angular springs: one per interior chain atom, three at the junction.
  int junctions = 0;
  for (int a = 0; a < m.natom; ++a) junctions += m.junction[a];
  EXPECT_EQ(junctions, 1);
  EXPECT_EQ(m.nangular, (22 - 1 - 3) + 3);
  EXPECT_EQ(m.nspoke, m.nvert);
  EXPECT_GT(m.nline, 0);
  for (int a = 0; a < m.natom; ++a) EXPECT_GT(m.mass[a], 0);
  // Lines estimated from the mesh: 12 points per ring.
  EXPECT_EQ(m.line_offsets[m.nline], m.nvert - 3) << "all but the 3 cap nodes are on lines";
}

TEST(MMModel, RigidMotionMovesTheSurfaceRigidly) {
  // Both mechanisms must reproduce a rigid motion of the centerline exactly. The centerline does
  // not spin (paper section 2.2), so the rotation's axis is taken normal to the tangent of the
  // frame tree's root; the frames carried along the centerline then follow it everywhere.
  for (const Case& c : cases()) {
    const Package pkg = mm_test::make_fixture_package(c.fx, c.ro);
    const Vec3 shift(3, -2, 7);
    for (Reconstruction mech : {Reconstruction::basic, Reconstruction::advanced}) {
      MMOptions opt;
      opt.reconstruction = mech;
      const CenterlineModel m = build_centerline_model(pkg, opt);
      const int root = m.frame_order[0];
      ASSERT_EQ(m.frame_parent[root], -1);
      const Vec3 t_root = m.atom_rest_tangent.row(root).transpose();
      const Vec3 axis = (Vec3(0.3, -0.5, 0.8) - Vec3(0.3, -0.5, 0.8).dot(t_root) * t_root).normalized();
      const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, axis).toRotationMatrix();
      CenterlineState s = make_centerline_state(m);
      for (int a = 0; a < m.natom; ++a)
        s.position.row(a) = (R * m.rest_position.row(a).transpose() + shift).transpose();
      reconstruct_surface(m, s);
      double worst = 0;
      for (int v = 0; v < m.nvert; ++v)
        worst = std::max(worst, (s.surface_base.row(v).transpose() - (R * m.surface_rest.row(v).transpose() + shift)).norm());
      EXPECT_LT(worst, 1e-6) << c.name << " " << int(mech);
    }
  }
}

void expect_input_error(const Package& pkg, const std::string& fragment) {
  try {
    build_centerline_model(pkg, {}, "fixture.vpkg");
    ADD_FAILURE() << "no error for " << fragment;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fixture.vpkg"), std::string::npos) << e.what();
  }
}

TEST(MMModel, BadInputIsAClearError) {
  const Package good = mm_test::make_fixture_package(mm_test::straight_centerline(6));
  {
    Package p = good;
    p.spokes.reset();
    expect_input_error(p, "section 'spokes': missing");
  }
  {
    Package p = good;
    p.medial_atoms.reset();
    expect_input_error(p, "section 'medial_atoms': missing");
  }
  {
    Package p = good;
    p.medial_atoms->springs(2, 1) = 99;
    expect_input_error(p, "spring 2 names atom 99");
  }
  {
    Package p = good;
    p.medial_atoms->springs(1, 1) = p.medial_atoms->springs(1, 0);
    expect_input_error(p, "to itself");
  }
  {
    Package p = good;
    p.spokes->vertex[3] = p.spokes->vertex[4];
    expect_input_error(p, "has two spokes");
  }
  {
    Package p = good;
    p.spokes->atom[0] = 6;
    expect_input_error(p, "hub atom 6");
  }
  {
    Package p = good;
    p.spokes->theta[5] += 0.3;  // no longer rebuilds its node
    expect_input_error(p, "does not rebuild vertex");
  }
  {
    Package p = good;
    p.medial_atoms->position(2, 0) = std::nan("");
    expect_input_error(p, "atom 2");
  }
}

TEST(MMModel, StepDoesNotAllocateAndIsDeterministic) {
  const Package pkg = mm_test::make_fixture_package(mm_test::y_centerline(8), {16, 2, true, 0.5});
  const CenterlineModel m = build_centerline_model(pkg);
  CenterlineState s1 = make_centerline_state(m), s2 = make_centerline_state(m);
  MatrixX3d out1(m.nvert, 3), out2(m.nvert, 3), local = m.surface_rest;
  local(5, 1) += 0.3;
  Inputs in;
  for (int i = 0; i < 10; ++i) in.add_force(20 + i, Vec3(0, 30, 10));  // 10 x 31.6 mN: global
  const long before = g_allocations.load();
  for (int k = 0; k < 200; ++k) {
    Inputs& use = in;
    if (k == 120) use.clear_forces();  // release: DAL dropped
    mm_step(m, s1, mm_forces(use), 1.0 / 60, local, out1);
  }
  const long after = g_allocations.load();
  EXPECT_EQ(after - before, 0);
  // Same inputs, same result, bit for bit.
  Inputs again;
  for (int i = 0; i < 10; ++i) again.add_force(20 + i, Vec3(0, 30, 10));
  for (int k = 0; k < 200; ++k) {
    if (k == 120) again.clear_forces();
    mm_step(m, s2, mm_forces(again), 1.0 / 60, local, out2);
  }
  EXPECT_EQ((out1 - out2).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_TRUE(out1.allFinite());
}

}  // namespace
}  // namespace vessel::runtime
