// The rollout worker's training and evaluation episodes (no LibTorch: the Eigen actor).
#include <gtest/gtest.h>

#include <vector>

#include "actor/env/env_spec.h"
#include "actor/macro/macro_config.h"
#include "actor/worker/rollout_worker.h"
#include "common/policy_config.h"

namespace macmappo::actor {
namespace {

// decision_cost is a training shaping: a worker's evaluation episodes do not pay it, so with the
// same weights and seed they return exactly what a worker without it returns (what training
// episodes pay: MacroEnvTest.ADecisionCostIsPaidAtEachMacroActionsFirstStep).
TEST(RolloutWorkerTest, ADecisionCostIsPaidInTrainingEpisodesOnly) {
  const env::ScenarioParams params = env::ResolveScenarioParams("simple_spread", {});
  macro::MacroConfig plain;
  plain.max_macro_steps = 4;
  macro::MacroConfig charged = plain;
  charged.decision_cost = 0.25;
  WorkerConfig wc;
  wc.num_envs = 2;
  wc.base_seed = 11;
  const common::PolicyConfig pc;
  RolloutWorker a("simple_spread", params, plain, wc, pc), b("simple_spread", params, charged, wc, pc);
  b.LoadWeights(a.policy().Export(1));
  a.LoadWeights(a.policy().Export(1));

  std::vector<FinishedEpisode> ea, eb;
  a.Evaluate(2, 777, ea);
  b.Evaluate(2, 777, eb);
  ASSERT_EQ(ea.size(), 2u);
  ASSERT_EQ(eb.size(), 2u);
  for (size_t k = 0; k < ea.size(); ++k) {
    EXPECT_EQ(ea[k].stats.returns, eb[k].stats.returns) << "evaluation episode " << k;
    EXPECT_EQ(ea[k].stats.team_return, eb[k].stats.team_return);
  }
}

// With macro-actions that end early (reaching a waypoint), envs leave lockstep and their
// episodes end at different steps. A worker told to start no episodes (a paced worker at the end
// of its grant) finishes each running one exactly once and begins none: every env ends at the
// start of an episode, and stepping on takes no step.
TEST(RolloutWorkerTest, WithoutStartingEpisodesTheRunningOnesFinishAndNoneBegins) {
  const env::ScenarioParams params = env::ResolveScenarioParams("simple_spread", {});
  macro::MacroConfig mc;
  mc.max_macro_steps = 4;
  mc.reach_tolerance = 0.3;
  WorkerConfig wc;
  wc.num_envs = 6;
  wc.base_seed = 5;
  RolloutWorker w("simple_spread", params, mc, wc, common::PolicyConfig{});
  std::vector<FinishedEpisode> out;
  // past the first episodes, until some envs are mid-episode at different steps
  for (int round = 0; round < 1000 && out.size() < 2 * static_cast<size_t>(wc.num_envs); ++round) w.Step(out);
  ASSERT_GE(out.size(), 2 * static_cast<size_t>(wc.num_envs));
  ASSERT_TRUE(w.EpisodesRunning());
  const size_t before = out.size();
  for (int round = 0; round < 200 && w.EpisodesRunning(); ++round) w.Step(out, /*start_episodes=*/false);
  EXPECT_FALSE(w.EpisodesRunning());
  // each env inside an episode finished it, once, at its full length
  EXPECT_GT(out.size(), before);
  EXPECT_LE(out.size() - before, static_cast<size_t>(wc.num_envs));
  for (const FinishedEpisode& e : out) EXPECT_EQ(e.stats.length, params.max_cycles);
  // and none began: every step taken belongs to a finished episode
  EXPECT_EQ(w.env_steps(), static_cast<int64_t>(out.size()) * params.max_cycles);
  EXPECT_EQ(w.Step(out, false), 0) << "no episode begins";
  EXPECT_EQ(w.unfinished_transitions(), 0);
}

}  // namespace
}  // namespace macmappo::actor
