// Determinism (issue 6), on every registered scene of runtime/scenes.h:
// - the same scene run twice gives bit-identical state hashes at every step;
// - a State (with its Inputs) copied mid-run and resumed gives the same hashes as the original
//   run from there on (a trainer's rewind);
// - two States stepped alternately on one Model give the same hashes as one State alone (no
//   hidden mutable scratch shared through the Model or a static).
// The runtime is single-threaded (no TBB in runtime/), so no parallel-reduction bound is needed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "runtime/scenes.h"
#include "tests/reliability/state_hash.h"

namespace {

using vessel::reliability::state_hash;
using vessel::runtime::scenes::Scene;
using vessel::runtime::scenes::SceneInstance;

// Enough steps to cover each scene's load and (for the poke) its release at step 300, while
// keeping the sanitizer build's run short: the artificial-vessel scenes apply their load at
// step 0 and 200 steps take them through the transient; the volume model costs ~10 ms a step
// there (Release), so it runs 60 steps.
int steps_of(const Scene& scene) {
  if (scene.name.rfind("small-tube", 0) == 0) return std::min(scene.nsteps, 500);
  if (scene.name.find("volume-ms") != std::string::npos) return std::min(scene.nsteps, 60);
  return std::min(scene.nsteps, 200);
}

std::vector<uint64_t> run_hashes(const Scene& scene, int steps) {
  SceneInstance s = scene.make();
  std::vector<uint64_t> hashes;
  hashes.reserve(size_t(steps));
  for (int i = 0; i < steps; ++i) {
    scene.step(s, i);
    hashes.push_back(state_hash(s.state));
  }
  return hashes;
}

class Determinism : public ::testing::TestWithParam<std::string> {
 protected:
  const Scene& scene() const {
    const Scene* s = vessel::runtime::scenes::find_scene(GetParam());
    if (!s) throw std::runtime_error("no scene " + GetParam());
    return *s;
  }
};

TEST_P(Determinism, SameSceneTwiceGivesBitIdenticalHashesAtEveryStep) {
  const int steps = steps_of(scene());
  const std::vector<uint64_t> first = run_hashes(scene(), steps);
  const std::vector<uint64_t> second = run_hashes(scene(), steps);
  ASSERT_EQ(first.size(), second.size());
  for (int i = 0; i < steps; ++i) ASSERT_EQ(first[size_t(i)], second[size_t(i)]) << "first difference at step " << i;
  // The hash sees the motion: a scene that moves gives many distinct states.
  EXPECT_GT(std::set<uint64_t>(first.begin(), first.end()).size(), size_t(steps) / 10);
}

TEST_P(Determinism, StateCopiedMidRunAndResumedGivesTheSameResult) {
  const int steps = steps_of(scene());
  const int rewind_at = steps * 2 / 5;
  SceneInstance s = scene().make();
  std::vector<uint64_t> original;
  vessel::runtime::State saved_state;
  vessel::runtime::Inputs saved_inputs;
  for (int i = 0; i < steps; ++i) {
    if (i == rewind_at) {
      saved_state = s.state;
      saved_inputs = s.inputs;
    }
    scene().step(s, i);
    original.push_back(state_hash(s.state));
  }
  // Rewind the same instance to the copy and run the rest again.
  s.state = saved_state;
  s.inputs = saved_inputs;
  for (int i = rewind_at; i < steps; ++i) {
    scene().step(s, i);
    ASSERT_EQ(state_hash(s.state), original[size_t(i)]) << "resumed run differs at step " << i;
  }
}

TEST_P(Determinism, TwoStatesOnOneModelDoNotInterfere) {
  const int steps = steps_of(scene());
  const std::vector<uint64_t> alone = run_hashes(scene(), steps);
  SceneInstance s = scene().make();
  vessel::runtime::State other = s.state;
  for (int i = 0; i < steps; ++i) {
    std::swap(s.state, other);
    scene().step(s, i);  // advances `other`
    std::swap(s.state, other);
    scene().step(s, i);  // advances the instance's own state
    ASSERT_EQ(state_hash(other), alone[size_t(i)]) << "interleaved state differs at step " << i;
    ASSERT_EQ(state_hash(s.state), alone[size_t(i)]) << "interleaved state differs at step " << i;
  }
}

// Every small-tube scene, and on the artificial vessel the largest load of Table 1 with each
// model and the smallest with the surface and MM models: LF(10) keeps the MM-Model on its local
// (surface) path, GF(400) on its global (centerline) path. The other loads run the same code.
std::vector<std::string> scene_names() {
  std::vector<std::string> names;
  for (const Scene& s : vessel::runtime::scenes::registered_scenes())
    if (s.name.rfind("small-tube", 0) == 0 || s.name.find("GF(400)") != std::string::npos ||
        (s.name.find("LF(10)") != std::string::npos && s.name.find("volume-ms") == std::string::npos))
      names.push_back(s.name);
  return names;
}

TEST(DeterminismScenes, CoverEveryModelKind) {
  std::set<std::string> models;
  for (const std::string& name : scene_names())
    for (const char* kind : {"surface-ms", "volume-ms", "mm"})
      if (name.size() > std::string(kind).size() && name.compare(name.size() - std::string(kind).size(), std::string::npos, kind) == 0)
        models.insert(kind);
  EXPECT_EQ(models.size(), 3u);
}

std::string test_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string name;
  for (char c : info.param) name += (std::isalnum(static_cast<unsigned char>(c)) ? c : '_');
  return name;
}

INSTANTIATE_TEST_SUITE_P(RegisteredScenes, Determinism, ::testing::ValuesIn(scene_names()), test_name);

}  // namespace
