// The MM-Model's local patch (runtime/local_patch.h): in local mode only the moving part of the
// surface mass-spring is stepped. Checked against the full-surface step (MMOptions::local_patch
// off), through runtime::step: exact when every node is awake or the capacity is 0, within 2%
// of the dent on a poke; it grows with a longer and a larger poke, falls back to the full step at
// its capacity, returns to rest after release, switches without a jump, never allocates.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <utility>
#include <vector>

#include "runtime/local_patch.h"
#include "runtime/scenes.h"
#include "runtime/step.h"
#include "tests/counting_allocator.h"

namespace vessel::runtime {
namespace {

ModelOptions patch_options(bool enabled) {
  ModelOptions options = scenes::scene_model_options();
  options.build_volume_ms = false;
  options.mm.local_patch.enabled = enabled;
  return options;
}

// A poke of `force_mN` along the inward normal of the Table 1 load point, ramped over `ramp`
// steps, held until `release`, then removed (step index k, 0-based).
struct Poke {
  double force_mN = 10.0;
  int ramp = 50;
  int release = 600;
};
// Where and which way the Table 1 load pushes (found once: load_vertices allocates).
struct PokePoint {
  int32_t vertex;
  Eigen::Vector3d direction;
  explicit PokePoint(const Model& model)
      : vertex(scenes::load_vertices(model, 1)[0]), direction(scenes::inward_normal(model, vertex)) {}
};
void set_poke(const PokePoint& at, const Poke& poke, int k, Inputs& inputs) {
  inputs.model = ModelKind::mm;
  inputs.clear_forces();
  if (k >= poke.release) return;
  const double scale = std::min(1.0, double(k + 1) / std::max(1, poke.ramp));
  inputs.add_force(at.vertex, poke.force_mN * scale * at.direction);
}

struct Comparison {
  double peak_mm = 0;       // largest displacement of the loaded point (full step)
  double point_error = 0;   // largest |patch − full| at the loaded point over the run, mm
  double surface_error = 0; // largest |patch − full| over every node and step, mm
  double loaded_error = 0;  // the same while the poke is on, mm
  double release_error = 0; // the same after release, mm
  double end_hold_error = 0;  // over every node at the end of the hold, mm
  bool bitwise_equal = true;
};

// Runs the same poke with and without the patch; `patched` may change the patch options. The
// patch's CG is preconditioned by block Jacobi alone; `jacobi_full_step` gives the full step
// the same preconditioner (ModelOptions::cg_coarse_correction off), for the bit-exact checks.
// `assemble_from` >= 0 sets both models' ModelOptions::cg_assemble_from_iteration, `product` their
// CG product (runtime/kernels/system_matrix.h).
Comparison compare(const Package& package, const Poke& poke, int steps, const LocalPatchOptions& patched,
                   State* patch_state_out = nullptr, bool jacobi_full_step = false, int assemble_from = -1,
                   CgProduct product = CgProduct::automatic) {
  ModelOptions full_options = patch_options(false), patch = patch_options(true);
  // The patch step always relinearises (runtime/local_patch.h); the bit-exact comparisons give the
  // full step the same (ModelOptions::relinearize_fraction off: no lagged full steps).
  if (jacobi_full_step) {
    full_options.cg_coarse_correction = patch.cg_coarse_correction = false;
    full_options.relinearize_fraction = patch.relinearize_fraction = 0.0;
  }
  if (assemble_from >= 0) full_options.cg_assemble_from_iteration = patch.cg_assemble_from_iteration = assemble_from;
  full_options.cg_product = patch.cg_product = product;
  patch.mm.local_patch = patched;
  patch.mm.local_patch.enabled = true;
  const Model full_model = build_model(package, full_options), patch_model = build_model(package, patch);
  State full = make_state(full_model), local = make_state(patch_model);
  const PokePoint at(full_model);
  const int32_t loaded = at.vertex;
  Comparison c;
  Inputs inputs;
  for (int k = 0; k < steps; ++k) {
    set_poke(at, poke, k, inputs);
    step(full_model, full, inputs, 1e-3);
    step(patch_model, local, inputs, 1e-3);
    c.peak_mm = std::max(c.peak_mm, (full.surface.row(loaded) - full_model.surface_rest.row(loaded)).norm());
    c.point_error = std::max(c.point_error, (full.surface.row(loaded) - local.surface.row(loaded)).norm());
    const double e = (full.surface - local.surface).rowwise().norm().maxCoeff();
    c.surface_error = std::max(c.surface_error, e);
    (k < poke.release ? c.loaded_error : c.release_error) = std::max(k < poke.release ? c.loaded_error : c.release_error, e);
    if (k == poke.release - 1) c.end_hold_error = e;
    c.bitwise_equal = c.bitwise_equal && full.surface == local.surface && full.mm_local.velocity == local.mm_local.velocity;
  }
  if (patch_state_out) *patch_state_out = local;
  return c;
}

TEST(MMLocalPatch, EveryNodeAwakeGivesTheFullStepBitForBit) {
  // A core that reaches every node and zero wake thresholds: the patch is the whole free surface
  // and must reproduce the full step exactly (same sums in the same order).
  LocalPatchOptions all;
  all.core_radius_mm = 1e9;
  all.wake_speed_mm_per_s = 0.0;
  all.wake_force_mN = 0.0;
  all.wake_distance_mm = 0.0;
  all.max_awake_fraction = 1.0;
  all.compare_work = false;  // a patch step on every update, even where the full step is cheaper
  // With the default CG product, with the assembled matrix filled before every step's first
  // iteration (the patch fills its awake rows), and matrix-free.
  const std::pair<int, CgProduct> variants[] = {
      {-1, CgProduct::automatic}, {0, CgProduct::assembled}, {-1, CgProduct::matrix_free}};
  for (const auto& [assemble_from, product] : variants) {
    State patched;
    const Comparison c =
        compare(scenes::small_tube_package(), {10.0, 20, 150}, 250, all, &patched, true, assemble_from, product);
    EXPECT_TRUE(c.bitwise_equal) << "largest difference " << c.surface_error << " mm, product " << int(product);
    EXPECT_GT(c.peak_mm, 0.05);
    EXPECT_GT(patched.mm_patch.patch_steps, 0);
    EXPECT_EQ(patched.mm_patch.full_steps, 0);
  }
}

TEST(MMLocalPatch, ZeroCapacityFallsBackToTheFullStepExactly) {
  LocalPatchOptions none;
  none.max_awake_fraction = 0.0;
  State patched;
  const Comparison c = compare(scenes::small_tube_package(), {10.0, 20, 150}, 250, none, &patched);
  EXPECT_TRUE(c.bitwise_equal) << "largest difference " << c.surface_error << " mm";
  EXPECT_EQ(patched.mm_patch.patch_steps, 0);
  EXPECT_GT(patched.mm_patch.full_steps, 0);
}

TEST(MMLocalPatch, PokeMatchesTheFullSurfaceStepWithinTwoPercentWhileLoaded) {
  // LF(10) on the paper's artificial vessel, ramped over 50 ms, held 0.55 s, released 0.25 s.
  // After release the patch settles a little sooner than the full surface (its held boundary
  // damps the last percent of the vessel's ringing), hence the looser bound there.
  State patched;
  const Comparison c = compare(scenes::artificial_vessel_package(), {10.0, 50, 600}, 850, LocalPatchOptions{}, &patched);
  ASSERT_GT(c.peak_mm, 0.25);
  std::printf("peak %.4f mm; error at the loaded point %.5f mm (%.2f%%), over the surface: poke on %.5f mm (%.2f%%), "
              "end of hold %.5f mm (%.2f%%), after release %.5f mm (%.2f%%)\n",
              c.peak_mm, c.point_error, 100 * c.point_error / c.peak_mm, c.loaded_error, 100 * c.loaded_error / c.peak_mm,
              c.end_hold_error, 100 * c.end_hold_error / c.peak_mm, c.release_error, 100 * c.release_error / c.peak_mm);
  EXPECT_LT(c.loaded_error, 0.02 * c.peak_mm);
  EXPECT_LT(c.end_hold_error, 0.01 * c.peak_mm);
  EXPECT_LT(c.release_error, 0.03 * c.peak_mm);
  // And it is a patch: most updates stepped a small part of the surface.
  EXPECT_GT(patched.mm_patch.patch_steps, patched.mm_patch.full_steps);
  EXPECT_GT(patched.mm_patch.resyncs, 1);  // the poke and its release
}

// Awake nodes after `steps` steps of a poke, with the resync off so that the patch starts from
// its core and grows on its own.
int32_t awake_after(const Package& package, double force_mN, int steps) {
  ModelOptions options = patch_options(true);
  options.mm.local_patch.resync_load_fraction = std::numeric_limits<double>::infinity();
  options.mm.local_patch.max_awake_fraction = 1.0;
  options.mm.local_patch.compare_work = false;  // the patch itself, however large it grows
  const Model model = build_model(package, options);
  const PokePoint at(model);
  State state = make_state(model);
  Inputs inputs;
  for (int k = 0; k < steps; ++k) {
    set_poke(at, {force_mN, 1, 1 << 30}, k, inputs);
    step(model, state, inputs, 1e-3);
  }
  EXPECT_EQ(state.mm_patch.full_steps, 0);
  return state.mm_patch.nawake;
}

TEST(MMLocalPatch, GrowsWhenThePokeIsHeldLongerOrIsLarger) {
  const Package package = scenes::artificial_vessel_package();
  const int32_t early = awake_after(package, 10.0, 2), later = awake_after(package, 10.0, 12);
  const int32_t small = awake_after(package, 0.05, 12);
  std::printf("awake: 10 mN after 2 steps %d, after 12 steps %d; 0.05 mN after 12 steps %d\n", early, later, small);
  EXPECT_GT(later, early + 50);  // about one ring of neighbours per step while the boundary moves
  EXPECT_GT(later, small);
}

TEST(MMLocalPatch, FallsBackToTheFullStepAtCapacityAndComesBack) {
  // Capacity 20% of the nodes: the poke's ringing needs more, so full steps run, then the
  // patch takes over again once the far field settles; still within 2% of the full step.
  LocalPatchOptions small;
  small.max_awake_fraction = 0.2;
  State patched;
  const Comparison c = compare(scenes::artificial_vessel_package(), {10.0, 50, 1 << 30}, 900, small, &patched);
  EXPECT_GT(patched.mm_patch.full_steps - patched.mm_patch.work_full_steps, 0);  // chosen by the capacity
  EXPECT_GT(patched.mm_patch.patch_steps, 0);
  EXPECT_FALSE(patched.mm_patch.last_full);
  EXPECT_LE(patched.mm_patch.max_awake, patched.mm_patch.capacity);
  EXPECT_LT(c.surface_error, 0.02 * c.peak_mm);
}

// Under the trainer's probe (press and tremor, scenes::probe_*), a half-awake patch needs several
// block-Jacobi iterations where the full step's two-level CG needs two, so the work rule
// (LocalPatchOptions::compare_work) runs full steps there; once the probe is lifted the patch
// takes over again. Within 1% of the full step throughout, with fewer CG iterations than the patch
// without the rule.
TEST(MMLocalPatch, WorkRuleRunsTheFullStepWhereItIsCheaperAndComesBack) {
  const Package package = scenes::artificial_vessel_package();
  ModelOptions with_rule = patch_options(true), without_rule = patch_options(true), full_options = patch_options(false);
  without_rule.mm.local_patch.compare_work = false;
  const Model a = build_model(package, with_rule), b = build_model(package, without_rule),
              full_model = build_model(package, full_options);
  State sa = make_state(a), sb = make_state(b), sf = make_state(full_model);
  const std::vector<int32_t> path = scenes::probe_path(a);
  Inputs inputs;
  inputs.model = ModelKind::mm;
  double peak = 0, error = 0, error_without = 0;
  int64_t cg_tremor_a = 0, cg_tremor_b = 0;
  // The probe's press and tremor (to 0.6 s), then held at its last pose to 0.9 s, then lifted at once.
  const int tremor_end = 600, lifted = 900;
  for (int k = 0; k < 1500; ++k) {
    if (k < lifted) scenes::apply_probe(a, path, std::min(k, tremor_end - 1) * 1e-3, inputs);
    else inputs.clear_forces();
    const int64_t ca = sa.stats.cg_iterations, cb = sb.stats.cg_iterations;
    step(a, sa, inputs, 1e-3);
    step(b, sb, inputs, 1e-3);
    step(full_model, sf, inputs, 1e-3);
    if (k >= 100 && k < tremor_end) cg_tremor_a += sa.stats.cg_iterations - ca, cg_tremor_b += sb.stats.cg_iterations - cb;
    peak = std::max(peak, (sf.surface - full_model.surface_rest).rowwise().norm().maxCoeff());
    error = std::max(error, (sa.surface - sf.surface).rowwise().norm().maxCoeff());
    error_without = std::max(error_without, (sb.surface - sf.surface).rowwise().norm().maxCoeff());
  }
  std::printf("peak %.4f mm, error %.5f mm (%.2f%%; without the rule %.5f mm); tremor CG %lld with the rule, %lld without; "
              "work-rule full steps %lld, patch steps %lld\n",
              peak, error, 100 * error / peak, error_without, (long long)cg_tremor_a, (long long)cg_tremor_b,
              (long long)sa.mm_patch.work_full_steps, (long long)sa.mm_patch.patch_steps);
  EXPECT_GT(sa.mm_patch.work_full_steps, 0);
  EXPECT_EQ(sb.mm_patch.work_full_steps, 0);
  EXPECT_LT(cg_tremor_a, cg_tremor_b);
  EXPECT_LT(error, 0.01 * peak);
  EXPECT_TRUE(sa.mm_local.asleep);  // back to the patch, then asleep at rest
  EXPECT_FALSE(sa.mm_patch.last_full);
}

TEST(MMLocalPatch, ReleaseReturnsExactlyToRest) {
  const Model model = build_model(scenes::artificial_vessel_package(), patch_options(true));
  const PokePoint at(model);
  State state = make_state(model);
  Inputs inputs;
  const Poke poke{20.0, 20, 300};
  for (int k = 0; k < 1800 && !(k > poke.release && state.mm_local.asleep); ++k) {
    set_poke(at, poke, k, inputs);
    step(model, state, inputs, 1e-3);
  }
  EXPECT_TRUE(state.mm_local.asleep);
  EXPECT_EQ(state.mm_local.position, model.surface_ms->system.rest_position);
  EXPECT_LT((state.surface - model.surface_rest).rowwise().norm().maxCoeff(), 1e-9);
}

TEST(MMLocalPatch, DeterministicAndNoJumpAtTheSwitches) {
  // local poke -> global push -> local poke -> nothing, twice on two states: identical, and no
  // step moves the surface by more than twice the moves around it at a switch.
  const Model model = build_model(scenes::artificial_vessel_package(), patch_options(true));
  auto run = [&model](std::vector<double>& moves, std::vector<size_t>& switches) {
    State state = make_state(model);
    Inputs local, global, none;
    local.model = global.model = none.model = ModelKind::mm;
    scenes::apply_load(model, 20.0, 1, Eigen::Vector3d(0, 0, -1), local);
    scenes::apply_load(model, 200.0, 10, Eigen::Vector3d(0, 0, -1), global);
    const std::vector<std::pair<const Inputs*, int>> phases = {{&local, 150}, {&global, 150}, {&local, 150}, {&none, 150}};
    MatrixX3d previous = state.surface;
    for (size_t p = 0; p < phases.size(); ++p) {
      if (p > 0) switches.push_back(moves.size());
      for (int k = 0; k < phases[p].second; ++k) {
        step(model, state, *phases[p].first, 1e-3);
        moves.push_back((state.surface - previous).rowwise().norm().maxCoeff());
        previous = state.surface;
      }
    }
    return state;
  };
  std::vector<double> moves_a, moves_b;
  std::vector<size_t> switches_a, switches_b;
  const State a = run(moves_a, switches_a), b = run(moves_b, switches_b);
  EXPECT_EQ(a.surface, b.surface);
  EXPECT_EQ(a.mm_local.position, b.mm_local.position);
  EXPECT_EQ(moves_a, moves_b);
  EXPECT_GT(a.mm_patch.patch_steps, 0);
  for (size_t s : switches_a) {
    double around = 0;
    for (size_t k = s - 5; k < s + 6; ++k)
      if (k != s) around = std::max(around, moves_a[k]);
    EXPECT_LT(moves_a[s], 2.0 * around + 1e-6) << "jump at step " << s << ": " << moves_a[s] << " mm vs " << around;
  }
}

TEST(MMLocalPatch, NoHeapAllocationWhileStepping) {
  for (const double capacity : {0.6, 0.05}) {  // the patch, and the full-step fallback
    ModelOptions options = patch_options(true);
    options.mm.local_patch.max_awake_fraction = capacity;
    const Model model = build_model(scenes::artificial_vessel_package(), options);
    const PokePoint at(model);
    State state = make_state(model);
    Inputs inputs;
    const long before = g_allocations.load();
    for (int k = 0; k < 400; ++k) {
      set_poke(at, {15.0, 30, 250}, k, inputs);
      if (k == 100) inputs.add_held(inputs.forces[0].vertex + 1);  // a grasped neighbour
      step(model, state, inputs, 1e-3);
    }
    EXPECT_EQ(g_allocations.load() - before, 0) << "capacity " << capacity;
    EXPECT_GT(state.mm_patch.patch_steps + state.mm_patch.full_steps, 0);
    EXPECT_TRUE(state.surface.allFinite());
  }
}

// The same patch for the plain surface mass-spring model (ModelOptions::surface_local_patch, off
// by default): through runtime::step with ModelKind::surface_ms, a poke within 2% of its full
// step while loaded, and no allocation.
TEST(SurfaceLocalPatch, PokeMatchesTheFullSurfaceStepAndNeverAllocates) {
  ModelOptions full_options = patch_options(false), patch_options_on = patch_options(false);
  full_options.build_mm = patch_options_on.build_mm = false;
  patch_options_on.surface_local_patch.enabled = true;
  const Package package = scenes::artificial_vessel_package();
  const Model full_model = build_model(package, full_options), patch_model = build_model(package, patch_options_on);
  State full = make_state(full_model), local = make_state(patch_model);
  const PokePoint at(full_model);
  Inputs inputs;
  double peak = 0, loaded_error = 0;
  const Poke poke{10.0, 50, 400};
  const long before = g_allocations.load();
  for (int k = 0; k < 400; ++k) {
    set_poke(at, poke, k, inputs);
    inputs.model = ModelKind::surface_ms;
    step(full_model, full, inputs, 1e-3);
    step(patch_model, local, inputs, 1e-3);
    peak = std::max(peak, (full.surface.row(at.vertex) - full_model.surface_rest.row(at.vertex)).norm());
    loaded_error = std::max(loaded_error, (full.surface - local.surface).rowwise().norm().maxCoeff());
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  ASSERT_GT(peak, 0.25);
  EXPECT_LT(loaded_error, 0.02 * peak) << "peak " << peak << " mm";
  EXPECT_GT(local.surface_patch.patch_steps, local.surface_patch.full_steps);
  EXPECT_EQ(full.surface_patch.patch_steps + full.surface_patch.full_steps, 0);  // off: the full step only
}

}  // namespace
}  // namespace vessel::runtime
