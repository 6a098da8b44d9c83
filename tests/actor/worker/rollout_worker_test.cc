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

}  // namespace
}  // namespace macmappo::actor
