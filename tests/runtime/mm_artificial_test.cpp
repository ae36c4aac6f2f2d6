// The MM-Model on the paper's artificial vessel (runtime/scenes.h: datasets' 38 rings x 30 points
// + 2 cap centres, atoms at the ring centroids): rest reconstruction, a GF(400) push through
// runtime::step, and the return to rest after it.
#include <gtest/gtest.h>

#include "runtime/mm_model.h"
#include "runtime/scenes.h"
#include "runtime/step.h"
#include "runtime/surface_reconstruction.h"

namespace vessel::runtime {
namespace {

TEST(MMArtificialVessel, RestReconstructionGivesBackEveryNode) {
  const Package pkg = scenes::artificial_vessel_package();
  ASSERT_EQ(pkg.surface->vertices.rows(), 1142);
  for (Reconstruction mech : {Reconstruction::basic, Reconstruction::advanced}) {
    MMOptions opt;
    opt.reconstruction = mech;
    const CenterlineModel m = build_centerline_model(pkg, opt);
    const CenterlineState s = make_centerline_state(m);
    EXPECT_LT((s.surface_base - m.surface_rest).rowwise().norm().maxCoeff(), 1e-6) << int(mech);
    EXPECT_EQ(count_spoke_crossings(m, s.position, s.surface_base), 0);
  }
}

TEST(MMArtificialVessel, GlobalPushAndRelease) {
  const Package pkg = scenes::artificial_vessel_package();
  ModelOptions options = scenes::scene_model_options();
  options.build_volume_ms = false;
  const Model model = build_model(pkg, options);
  ASSERT_TRUE(model.has(ModelKind::mm));
  State state = make_state(model);
  Inputs push;
  scenes::apply_load(model, scenes::table1_loads().back(), push);  // GF(400)
  push.model = ModelKind::mm;
  Inputs none;
  none.model = ModelKind::mm;
  const double dt = 1e-3;
  double largest = 0;
  for (int k = 0; k < 500; ++k) {
    step(model, state, push, dt);
    largest = std::max(largest, (state.surface - model.surface_rest).rowwise().norm().maxCoeff());
  }
  ASSERT_TRUE(state.surface.allFinite());
  EXPECT_TRUE(state.mm.global_mode);
  EXPECT_GT(largest, 1.0);  // mm: the push moves the vessel
  EXPECT_EQ(count_spoke_crossings(*model.mm, state.mm.position, state.mm.surface_base), 0);
  EXPECT_EQ(state.mm.guard_resets, 0);
  for (int k = 0; k < 4000; ++k) step(model, state, none, dt);
  const double left = (state.surface - model.surface_rest).rowwise().norm().maxCoeff();
  EXPECT_LT(left, 0.01 * largest) << "largest " << largest;
}

}  // namespace
}  // namespace vessel::runtime
