// A learning test that can fail: Macro-Action MAPPO on `simple` improves clearly within a small
// in-process budget (runs in well under a minute on 2 cores).
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "actor/worker/rollout_worker.h"
#include "learner/learner.h"

namespace macmappo {
namespace {

double EvalReturn(actor::RolloutWorker& w, int episodes) {
  std::vector<actor::FinishedEpisode> eps;
  w.Evaluate(episodes, 1000000, eps);
  double sum = 0.0;
  for (const auto& e : eps) sum += e.stats.returns[0];
  return sum / static_cast<double>(eps.size());
}

TEST(LearningTest, MacroMappoImprovesOnSimpleWithinBudget) {
  // simple observes the landmark relative to the agent, so waypoints are relative
  actor::macro::MacroConfig macro;
  macro.waypoint_mapping = actor::macro::WaypointMapping::kRelative;
  macro.waypoint_radius = 1.5;
  actor::env::ScenarioParams params;
  params = actor::env::ResolveScenarioParams("simple", params);
  actor::WorkerConfig wc;
  wc.num_envs = 16;
  wc.base_seed = 3;
  learner::LearnerConfig lc;
  lc.batch_size = 2000;  // env steps per update (80 episodes)
  lc.seed = 5;
  actor::RolloutWorker worker("simple", params, macro, wc, lc.policy);
  learner::Learner learner(worker.task(), lc);
  worker.LoadWeights(learner.ExportWeights());

  const double before = EvalReturn(worker, 40);
  constexpr int kUpdates = 25;  // budget: 50,000 env steps
  std::vector<actor::FinishedEpisode> eps;
  while (learner.counters().updates < kUpdates) {
    eps.clear();
    worker.Step(eps);
    for (const auto& e : eps) learner.AddEpisode(e.transitions, e.stats.length);
    if (learner.ReadyToUpdate()) {
      learner.Update();
      worker.LoadWeights(learner.ExportWeights());
    }
  }
  const double after = EvalReturn(worker, 40);
  std::printf("simple: deterministic return before %.3f after %.3f\n", before, after);
  // margin: at least 40% of the initial (negative) return recovered
  EXPECT_GT(after, before + 0.4 * std::abs(before)) << "before " << before << " after " << after;
  EXPECT_EQ(learner.counters().version, kUpdates);
  EXPECT_GE(learner.counters().env_steps, kUpdates * 2000);
}

}  // namespace
}  // namespace macmappo
