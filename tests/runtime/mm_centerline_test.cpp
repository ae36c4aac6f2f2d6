// The deformable centerline (paper section 2.1): force distribution, integrator stability over
// the hard cases, return to rest, junctions, and the DAL's removal of the crest of
// Fig. 2(A).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "runtime/deformable_centerline.h"
#include "runtime/mm_model.h"
#include "runtime/surface_reconstruction.h"
#include "tests/runtime/mm_fixtures.h"

namespace vessel::runtime {
namespace {

using mm_test::Vec3;

double max_atom_displacement(const CenterlineModel& m, const CenterlineState& s) {
  return (s.position.topRows(m.natom) - m.rest_position).rowwise().norm().maxCoeff();
}

// Surface vertex of the ring at atom `atom` facing +y (the fixtures put ring point 0 on the
// frame normal; pick the ring node with the largest y).
int ring_vertex(const CenterlineModel& m, int atom, const Vec3& towards) {
  int best = -1;
  double best_dot = -1e300;
  for (int s = 0; s < m.nspoke; ++s) {
    if (m.axis_atoms(m.spoke_axis[s], 0) != atom) continue;
    const int v = m.spoke_vertex[s];
    const Vec3 d = m.surface_rest.row(v).transpose() - m.rest_position.row(atom).transpose();
    const double score = d.normalized().dot(towards) - 0.01 * std::abs(d.dot(m.atom_rest_tangent.row(atom).transpose()));
    if (score > best_dot) { best_dot = score; best = v; }
  }
  return best;
}

TEST(MMCenterline, GlobalForceGoesToTheThreeNearestAtomsAndKeepsItsTotal) {
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21));
  const CenterlineModel m = build_centerline_model(pkg);
  CenterlineState s = make_centerline_state(m);
  Inputs in;
  const int v = ring_vertex(m, 10, Vec3(0, 1, 0));
  in.add_force(v, Vec3(0, 80, 0));
  in.add_force(ring_vertex(m, 4, Vec3(0, 0, 1)), Vec3(0, 0, 40));
  EXPECT_EQ(distribute_global_forces(m, s, mm_forces(in)), 2);
  Vec3 total = Vec3::Zero();
  int loaded = 0;
  for (int a = 0; a < m.natom; ++a) {
    total += s.external.row(a).transpose();
    if (s.external.row(a).norm() > 0) ++loaded;
  }
  EXPECT_LT((total - Vec3(0, 80, 40)).norm(), 1e-9);
  EXPECT_EQ(loaded, 6);
  // Inverse distance: the ring's own atom gets the most; its two neighbours share the rest equally.
  EXPECT_GT(s.external(10, 1), s.external(9, 1));
  EXPECT_NEAR(s.external(9, 1), s.external(11, 1), 1e-9);
  EXPECT_NEAR(s.external(9, 1) + s.external(10, 1) + s.external(11, 1), 80.0, 1e-9);
  // Bad forces are skipped.
  Inputs bad;
  bad.add_force(-1, Vec3(0, 100, 0));
  bad.add_force(v, Vec3(NAN, 0, 0));
  EXPECT_EQ(distribute_global_forces(m, s, mm_forces(bad)), 0);
  EXPECT_EQ(s.external.norm(), 0.0);
}

TEST(MMCenterline, EnergyIsConservedWithoutDamping) {
  // Symplectic Euler below the stable step keeps the total energy within a small band. (A
  // straight rest centerline: its angular targets are zero, so the system is conservative; on a
  // curved one the targets turn with the frames between calls.)
  Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(15));
  pkg.material->damping_per_s = 0.0;
  MMOptions opt;
  opt.centerline_integrator = CenterlineIntegrator::substepped_explicit;  // backward Euler damps by design
  opt.substep_safety = 0.2;  // symplectic Euler's energy error is O(h omega): keep it small
  const CenterlineModel m = build_centerline_model(pkg, opt);
  CenterlineState s = make_centerline_state(m);
  for (int a = 0; a < m.natom; ++a) s.velocity.row(a) = Vec3(0, 0, 30.0 * std::sin(0.7 * a)).transpose();
  const double e0 = centerline_energy(m, s).total();
  double lo = e0, hi = e0;
  for (int k = 0; k < 2000; ++k) {
    advance_centerline(m, s, 2e-4);
    const double e = centerline_energy(m, s).total();
    lo = std::min(lo, e);
    hi = std::max(hi, e);
  }
  EXPECT_GT(e0, 0);
  EXPECT_LT((hi - lo) / e0, 0.05) << "energy band " << lo << " .. " << hi;
  EXPECT_EQ(s.guard_resets, 0);
}

struct LoadRun {
  double max_disp = 0;
  double final_disp = 0;
  bool finite = true;
  int64_t resets = 0;
};

// Applies a global force of `force_mN` on 10 ring nodes around the middle for `load_time`, then
// releases it for `release_time`.
LoadRun run_load(const CenterlineModel& m, CenterlineState& s, double force_mN, double dt, double load_time,
             double release_time, int middle_atom) {
  Inputs in;
  for (int i = 0; i < 10; ++i) {
    const int atom = middle_atom - 2 + i / 2;
    const double ang = 0.25 * (i % 2 ? 1 : -1);
    in.add_force(ring_vertex(m, atom, Vec3(0, std::cos(ang), std::sin(ang))), Vec3(0, force_mN / 10, 0));
  }
  Inputs none;
  MatrixX3d out(m.nvert, 3);
  LoadRun r;
  const int nload = int(std::ceil(load_time / dt)), nrel = int(std::ceil(release_time / dt));
  for (int k = 0; k < nload + nrel; ++k) {
    mm_step(m, s, mm_forces(k < nload ? in : none), dt, out);
    const double d = max_atom_displacement(m, s);
    r.max_disp = std::max(r.max_disp, d);
    if (!out.allFinite() || !s.position.allFinite()) r.finite = false;
  }
  r.final_disp = max_atom_displacement(m, s);
  r.resets = s.guard_resets;
  return r;
}

TEST(MMCenterline, StableFromTinyToLargeStepsAndForces) {
  const Package pkg = mm_test::make_fixture_package(mm_test::curved_centerline(21), {16, 1, true, 0.5});
  const CenterlineModel m = build_centerline_model(pkg);
  for (double dt : {1e-4, 1e-3, 1.0 / 60, 1.0 / 30}) {
    for (double force : {10.0, 100.0, 1e3, 1e4}) {
      CenterlineState s = make_centerline_state(m);
      const LoadRun r = run_load(m, s, force, dt, 0.1, 0.0, 10);
      EXPECT_TRUE(r.finite) << dt << " " << force;
      EXPECT_EQ(r.resets, 0) << dt << " " << force;
      // The return springs alone would hold the load at |F|/k_r per atom; the springs spread it,
      // so no atom may go further than that.
      EXPECT_LT(r.max_disp, force / m.material.return_stiffness_mN_per_mm) << dt << " " << force;
      // Below the switch threshold the force is local (the surface mass-spring's): the resting
      // centerline sleeps and does not move at all; above it, the centerline moves.
      if (force > m.switch_force_mN) {
        EXPECT_GT(r.max_disp, 0.0) << dt << " " << force;
      } else {
        EXPECT_EQ(r.max_disp, 0.0) << dt << " " << force;
      }
      EXPECT_TRUE(s.surface_base.allFinite());
    }
  }
}

TEST(MMCenterline, SameMotionWhateverTheTimeStep) {
  // Substepping makes the result nearly independent of the caller's dt (the substep follows
  // stability, not dt): the deflection after 0.2 s agrees within a few percent. (The implicit
  // step's dependence on dt is tested in mm_implicit_test.cpp.)
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21));
  MMOptions opt;
  opt.centerline_integrator = CenterlineIntegrator::substepped_explicit;
  const CenterlineModel m = build_centerline_model(pkg, opt);
  double ref = -1;
  for (double dt : {1e-4, 1.0 / 30}) {
    CenterlineState s = make_centerline_state(m);
    const LoadRun r = run_load(m, s, 200.0, dt, 0.2, 0.0, 10);
    if (ref < 0) ref = r.final_disp;
    else EXPECT_NEAR(r.final_disp, ref, 0.05 * ref);
  }
}

TEST(MMCenterline, ReturnsToRestWhenTheLoadIsRemoved) {
  const Package pkg = mm_test::make_fixture_package(mm_test::curved_centerline(21));
  const CenterlineModel m = build_centerline_model(pkg);
  CenterlineState s = make_centerline_state(m);
  const LoadRun r = run_load(m, s, 400.0, 1.0 / 60, 1.0, 4.0, 10);
  ASSERT_TRUE(r.finite);
  EXPECT_GT(r.max_disp, 1.0);
  EXPECT_LT(r.final_disp, 0.01 * r.max_disp) << "max " << r.max_disp;
  EXPECT_FALSE(s.dal_active);
}

// Issue 4's stiffness ratio of 1e4, on the centerline: every other centerline spring 1e4 times
// stiffer. Stays finite, bounded and returns to rest. (With the substepped integrator the substep
// follows the stiffest element, ~100 times more substeps; with the implicit one the lagged
// Jacobian's tolerance shrinks with m/(k h²), so it is refreshed nearly every step here: with a
// plain 5% strain tolerance this test kept 1.9 mm of 8.8 mm ringing after release.)
TEST(MMCenterline, StiffnessRatioOf1e4BetweenSprings) {
  const Package pkg = mm_test::make_fixture_package(mm_test::curved_centerline(11), {8, 1, true, 0.5});
  CenterlineModel m = build_centerline_model(pkg);
  for (int32_t sp = 0; sp < m.nspring; sp += 2) m.spring_stiffness[sp] *= 1e4;
  for (const double force : {100.0, 1e3, 1e4}) {
    CenterlineState s = make_centerline_state(m);
    const LoadRun r = run_load(m, s, force, 1e-3, 0.15, 2.0, 5);
    SCOPED_TRACE("force " + std::to_string(force));
    EXPECT_TRUE(r.finite);
    EXPECT_EQ(r.resets, 0);
    EXPECT_EQ(s.clamped_steps, 0);
    EXPECT_GT(r.max_disp, 0.01);
    EXPECT_LT(r.max_disp, force / m.material.return_stiffness_mN_per_mm);
    // 1e4 mN throws this light 25 mm fixture hundreds of mm against its weak return springs; it
    // stays bounded, and the return to rest is checked up to 1e3 mN.
    if (force <= 1e3) {
      EXPECT_LT(r.final_disp, 0.01 * r.max_disp) << "max " << r.max_disp;
    }
    std::printf("stiffness ratio 1e4, %g mN: largest %.3g mm, after release %.3g mm\n", force, r.max_disp, r.final_disp);
  }
}

TEST(MMCenterline, SteadyLoadForATenthOfAMillionSteps) {
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(15), {8, 1, true, 0.5});
  const CenterlineModel m = build_centerline_model(pkg);
  CenterlineState s = make_centerline_state(m);
  Inputs in;
  in.add_force(ring_vertex(m, 7, Vec3(0, 1, 0)), Vec3(0, 300, 0));
  MatrixX3d out(m.nvert, 3);
  double at_half = 0;
  for (int k = 0; k < 100000; ++k) {
    mm_step(m, s, mm_forces(in), 1e-4, out);
    if (k == 49999) at_half = max_atom_displacement(m, s);
  }
  ASSERT_TRUE(out.allFinite());
  const double at_end = max_atom_displacement(m, s);
  EXPECT_GT(at_end, 0.5);
  EXPECT_NEAR(at_end, at_half, 1e-4 * at_end) << "the steady state drifts: " << at_half << " -> " << at_end;
  EXPECT_LT(s.velocity.topRows(m.natom).norm(), 1e-6);
  EXPECT_EQ(s.guard_resets, 0);
}

TEST(MMCenterline, ForceOnTheJunction) {
  const Package pkg = mm_test::make_fixture_package(mm_test::y_centerline(8), {12, 1, true, 0.5});
  const CenterlineModel m = build_centerline_model(pkg);
  int junction = -1;
  for (int a = 0; a < m.natom; ++a) if (m.junction[a]) junction = a;
  ASSERT_GE(junction, 0);
  for (double force : {100.0, 1e4}) {
    for (const Vec3& dir : {Vec3(0, 0, 1), Vec3(0, 1, 0), Vec3(1, 0, 0)}) {
      if (force > 100.0 && dir.y() == 0) continue;  // the largest force once, in the plane of the Y
      CenterlineState s = make_centerline_state(m);
      Inputs in;
      in.add_force(ring_vertex(m, junction, dir), force * dir);
      MatrixX3d out(m.nvert, 3);
      for (int k = 0; k < 120; ++k) mm_step(m, s, mm_forces(in), 1.0 / 60, out);
      ASSERT_TRUE(out.allFinite()) << force;
      EXPECT_EQ(s.guard_resets, 0);
      const Vec3 dj = s.position.row(junction).transpose() - m.rest_position.row(junction).transpose();
      EXPECT_GT(dj.dot(dir), 0.3 * dj.norm()) << "the junction moves with the force";
      // Every branch follows: the neighbours of the junction in all three branches move along.
      for (int c = m.neighbour_offsets[junction]; c < m.neighbour_offsets[junction + 1]; ++c) {
        const int nb = m.neighbours[c];
        const Vec3 dn = s.position.row(nb).transpose() - m.rest_position.row(nb).transpose();
        EXPECT_GT(dn.dot(dir), 0.0) << "neighbour " << nb;
      }
      // Settled after 2 s under a moderate force (10⁴ mN on a few milligrams of wall keeps
      // whipping the light branches about: there only boundedness is asked).
      const Vec3 before = s.position.row(junction).transpose();
      for (int k = 0; k < 6; ++k) mm_step(m, s, mm_forces(in), 1.0 / 60, out);
      if (force <= 100.0) {
        EXPECT_LT((s.position.row(junction).transpose() - before).norm(), 0.02 * dj.norm() + 1e-6);
      }
      EXPECT_LT(max_atom_displacement(m, s), 10 * force / (m.natom * m.material.return_stiffness_mN_per_mm));
    }
  }
}

// Lateral (y) displacement profile after a static point force on the middle atom, and its
// crest measure: the largest second difference of the displacement at the load point relative
// to the displacement there, |y[j-1] − 2 y[j] + y[j+1]| / |y[j]|: 2 for a lone spike, near 0
// for a smooth bend spread over many atoms.
double crest_measure(bool use_dal, bool angular, double* peak = nullptr) {
  MMOptions opt;
  opt.use_dal = use_dal;
  opt.use_angular_springs = angular;
  opt.dal_reach_springs = 0;
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(41, 2.5, 4.0), {8, 1, true, 0.5});
  const CenterlineModel m = build_centerline_model(pkg, opt);
  CenterlineState s = make_centerline_state(m);
  const int mid = 20;
  s.external.setZero();
  s.external(mid, 1) = 20.0;  // mN, on the middle atom, as in Fig. 2
  if (use_dal) build_dal(m, s, Vec3(0, 1, 0));
  for (int k = 0; k < 600; ++k) advance_centerline(m, s, 1.0 / 60);
  const auto y = [&](int j) { return s.position(j, 1) - m.rest_position(j, 1); };
  if (peak) *peak = y(mid);
  return std::abs(y(mid - 1) - 2 * y(mid) + y(mid + 1)) / std::abs(y(mid));
}

TEST(MMCenterline, DynamicAssistantLinesRemoveTheCrest) {
  double peak_plain = 0, peak_dal = 0;
  const double plain = crest_measure(false, false, &peak_plain);
  const double with_dal = crest_measure(true, false, &peak_dal);
  // Fig. 2(A): the linear chain gives a crest at the load; Fig. 2(B): the DAL spreads it.
  EXPECT_GT(plain, 0.5) << "peak " << peak_plain;
  EXPECT_LT(with_dal, 0.15 * plain) << "peak " << peak_dal;
  // The angular springs alone also bend smoothly, and the DAL does not spoil that.
  const double angular_only = crest_measure(false, true);
  const double both = crest_measure(true, true);
  EXPECT_LT(angular_only, 0.5 * plain);
  EXPECT_LT(both, 0.5 * plain);
  EXPECT_GT(peak_plain, 0);
  EXPECT_GT(peak_dal, 0);
}

}  // namespace
}  // namespace vessel::runtime
