// Switching between the MM-Model's global mode (force on the centerline, surface rebuilt from
// the spokes) and its local mode (surface mass-spring in rest space), through runtime::step:
// the surface must not jump when the rule switches, and a poke after a global move dents the
// moved wall along the poke.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "runtime/mm_model.h"
#include "runtime/model.h"
#include "runtime/state.h"
#include "runtime/step.h"
#include "tests/runtime/mm_fixtures.h"

namespace vessel::runtime {
namespace {

using mm_test::Vec3;

int vertex_towards(const Model& model, int atom, const Vec3& dir) {
  const CenterlineModel& m = *model.mm;
  int best = -1;
  double score = -1e300;
  for (int s = 0; s < m.nspoke; ++s) {
    if (m.axis_atoms(m.spoke_axis[s], 0) != atom) continue;
    const int v = m.spoke_vertex[s];
    const Vec3 d = (m.surface_rest.row(v) - m.rest_position.row(atom)).transpose();
    const double sc = d.normalized().dot(dir);
    if (sc > score) { score = sc; best = v; }
  }
  return best;
}

TEST(MMSwitching, NoJumpWhenTheRuleSwitchesBackAndForth) {
  const Package pkg = mm_test::make_fixture_package(mm_test::curved_centerline(21), {16, 2, true, 0.5});
  ModelOptions options;
  options.build_volume_ms = false;
  const Model model = build_model(pkg, options);
  ASSERT_TRUE(model.has(ModelKind::mm));
  State state = make_state(model);
  const double threshold = model.mm->switch_force_mN;

  // A global push: 10 nodes around atoms 9..11 facing +z, 400 mN in total.
  Inputs global;
  global.model = ModelKind::mm;
  for (int i = 0; i < 10; ++i) {
    const int atom = 9 + i % 3;
    global.add_force(vertex_towards(model, atom, Vec3(0.2 * (i - 5), 0, 1).normalized()), Vec3(0, 0, -40));
  }
  ASSERT_GT(global.total_force_mN().norm(), threshold);
  // A local poke below the threshold on the outer wall of atom 15.
  const int poked = vertex_towards(model, 15, Vec3(0, 0, 1));
  Inputs local;
  local.model = ModelKind::mm;
  local.add_force(poked, Vec3(0, 0, -0.5 * threshold));
  Inputs none;
  none.model = ModelKind::mm;

  const double dt = 1e-3;
  struct Phase { const Inputs* in; int steps; };
  const std::vector<Phase> phases = {{&global, 300}, {&local, 300}, {&global, 200}, {&local, 200}, {&none, 200}};
  MatrixX3d previous = state.surface;
  std::vector<double> moves;       // largest node move of each step, mm
  std::vector<size_t> switches;    // indices into moves where the phase changed
  Vec3 dent_before_release = Vec3::Zero();
  for (size_t p = 0; p < phases.size(); ++p) {
    if (p > 0) switches.push_back(moves.size());
    for (int k = 0; k < phases[p].steps; ++k) {
      step(model, state, *phases[p].in, dt);
      ASSERT_TRUE(state.surface.allFinite());
      moves.push_back((state.surface - previous).rowwise().norm().maxCoeff());
      previous = state.surface;
    }
    if (p == 1) {
      // Local mode: the global mode is off and the poked node is dented along the poke,
      // relative to the reconstruction of the (still moving) centerline.
      EXPECT_FALSE(state.mm.global_mode);
      dent_before_release = (state.surface.row(poked) - state.mm.surface_base.row(poked)).transpose();
    }
    if (p == 0 || p == 2) {
      EXPECT_TRUE(state.mm.global_mode);
    }
  }
  EXPECT_GT(dent_before_release.norm(), 0.05);
  EXPECT_GT(dent_before_release.normalized().dot(Vec3(0, 0, -1)), 0.8) << dent_before_release.transpose();

  // The global push moves the wall by millimetres over hundreds of steps; a jump at a switch
  // would be a step move far above the moves just before and after it.
  const double largest = *std::max_element(moves.begin(), moves.end());
  EXPECT_GT(largest, 0.0);
  for (size_t s : switches) {
    double around = 0;
    for (size_t k = s - 5; k < s + 6; ++k)
      if (k != s) around = std::max(around, moves[k]);
    EXPECT_LT(moves[s], 2.0 * around + 1e-6) << "jump at step " << s << ": " << moves[s] << " mm vs " << around;
  }
}

TEST(MMSwitching, PokeAfterAGlobalMoveFollowsTheMovedWall) {
  // The local displacement lives in the atom frames: after the centerline has turned, a poke
  // along the current wall normal dents the wall along that normal, not along the rest normal.
  const Package pkg = mm_test::make_fixture_package(mm_test::straight_centerline(21), {16, 1, true, 0.5});
  ModelOptions options;
  options.build_volume_ms = false;
  const Model model = build_model(pkg, options);
  State state = make_state(model);
  const CenterlineModel& m = *model.mm;
  // Turn the whole centerline by 40° about z through its middle atom (a state the global mode
  // can reach), then let the reconstruction see it.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Vec3::UnitZ()).toRotationMatrix();
  const Vec3 centre = m.rest_position.row(10).transpose();
  for (int a = 0; a < m.natom; ++a)
    state.mm.position.row(a) = (R * (m.rest_position.row(a).transpose() - centre) + centre).transpose();
  // The centerline swings back towards rest meanwhile; the frames follow it.
  Inputs poke;
  poke.model = ModelKind::mm;
  const int v = vertex_towards(model, 10, Vec3(0, 1, 0));
  const Vec3 normal = R * Vec3(0, 1, 0);
  poke.add_force(v, -0.5 * m.switch_force_mN * normal);
  step(model, state, poke, 1e-3);  // rebuilds axes for the turned pose
  for (int k = 0; k < 200; ++k) step(model, state, poke, 1e-3);
  const Vec3 dent = (state.surface.row(v) - state.mm.surface_base.row(v)).transpose();
  EXPECT_GT(dent.norm(), 0.05);
  EXPECT_GT(dent.normalized().dot(-normal), 0.9) << dent.transpose();
}

}  // namespace
}  // namespace vessel::runtime
