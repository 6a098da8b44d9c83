// The update's batch assembly (learner/update_batch.h) against hand-computed values: trajectory
// order, the batch's figures, explained variance, minibatch ranges, one-step GAE against the
// critics' own values, the critics' inputs and targets, and advantage standardization over a
// learner's own rows and over a group's agreed moments.
#include "learner/update_batch.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/learner/hand_made_task.h"

namespace macmappo::learner {
namespace {

common::MacroTransition Step(const common::TaskSpec& task, int agent, int seq, double reward, int64_t version = 0) {
  common::MacroTransition t;
  t.agent = agent;
  t.seq = seq;
  t.policy_version = version;
  t.duration = 1;
  t.obs = {0.1f * static_cast<float>(agent), 0.2f};
  t.next_obs = t.obs;
  t.state = {1.0f, 2.0f, 3.0f, static_cast<float>(seq)};
  t.next_state = {4.0f, 5.0f, 6.0f, static_cast<float>(seq + 1)};
  t.action.assign(static_cast<size_t>(task.agents[agent].action_dim()), 0.5f);
  t.reward = reward;
  t.gamma_pow = 0.99;
  return t;
}

TEST(UpdateBatchTest, TrajectoriesAreEachAgentsTransitionsInSeqOrderEpisodeByEpisode) {
  const common::TaskSpec task = TwoAgentTask();
  const Episodes episodes = {
      {Step(task, 1, 1, 0), Step(task, 0, 1, 0), Step(task, 0, 0, 0), Step(task, 1, 0, 0)},
      {Step(task, 1, 0, 0)},
  };
  const auto trajs = AgentTrajectories(episodes, 2);
  ASSERT_EQ(trajs.size(), 3u) << "agent 0 has no transition in the second episode";
  EXPECT_EQ(trajs[0][0], &episodes[0][2]);
  EXPECT_EQ(trajs[0][1], &episodes[0][1]);
  EXPECT_EQ(trajs[1][0], &episodes[0][3]);
  EXPECT_EQ(trajs[1][1], &episodes[0][0]);
  EXPECT_EQ(trajs[2][0], &episodes[1][0]);
}

TEST(UpdateBatchTest, TheBatchsFiguresAreItsCountsLagsAndSummedCost) {
  const common::TaskSpec task = TwoAgentTask();
  Episodes episodes = {{Step(task, 0, 0, 0, 5), Step(task, 1, 0, 0, 3)}, {Step(task, 0, 0, 0, 4)}};
  episodes[0][0].cost_undiscounted = 1.0;
  episodes[1][0].cost_undiscounted = 0.5;
  const BatchFigures f = MeasureBatch(episodes, 6, 75);
  EXPECT_EQ(f.transitions, 3);
  EXPECT_EQ(f.episodes, 2);
  EXPECT_EQ(f.env_steps, 75);
  EXPECT_EQ(f.lag_min, 1.0);
  EXPECT_EQ(f.lag_max, 3.0);
  EXPECT_DOUBLE_EQ(f.lag_mean, 2.0);
  EXPECT_DOUBLE_EQ(f.cost_sum, 1.5);
  const BatchFigures none = MeasureBatch({}, 6, 0);
  EXPECT_EQ(none.lag_min, 0.0) << "an empty batch has no lag";
}

TEST(UpdateBatchTest, ExplainedVarianceByHand) {
  const std::vector<double> ret = {1, 2, 3, 4};
  EXPECT_DOUBLE_EQ(ExplainedVariance(ret, ret), 1.0);
  EXPECT_DOUBLE_EQ(ExplainedVariance(ret, {0, 0, 0, 0}), 0.0);
  // errors {-1, 0, 0, 1}: variance 0.5 against the returns' 1.25
  EXPECT_DOUBLE_EQ(ExplainedVariance(ret, {2, 2, 3, 3}), 1.0 - 0.5 / 1.25);
  EXPECT_EQ(ExplainedVariance({2, 2}, {0, 1}), 0.0) << "constant returns";
  EXPECT_EQ(ExplainedVariance({}, {}), 0.0);
}

TEST(UpdateBatchTest, MinibatchesSplitTheRowsInOrderWithoutGapOrOverlap) {
  using Range = std::pair<int64_t, int64_t>;
  EXPECT_EQ(MinibatchRange(10, 0, 3), Range(0, 3));
  EXPECT_EQ(MinibatchRange(10, 1, 3), Range(3, 6));
  EXPECT_EQ(MinibatchRange(10, 2, 3), Range(6, 10));
  EXPECT_EQ(MinibatchRange(2, 0, 4).second, 0) << "fewer rows than minibatches leaves some empty";
}

TEST(UpdateBatchTest, OneStepEpisodesGiveTheRewardMinusTheValueAndTheCriticsTheirOwnRows) {
  const common::TaskSpec task = TwoAgentTask();
  PpoConfig ppo;
  ppo.critic_per_agent = true;
  common::MlpConfig mlp;
  mlp.hidden = 8;
  torch::manual_seed(1);
  std::vector<Critic> members = {Critic(6, mlp), Critic(6, mlp)};
  CriticEnsemble critics(members, 6, mlp);
  const std::vector<ValueNorm> norms = {ValueNorm(ppo.valuenorm_beta), ValueNorm(ppo.valuenorm_beta)};
  Episodes episodes = {{Step(task, 0, 0, 1.5), Step(task, 1, 0, -2.0)}};
  for (common::MacroTransition& t : episodes[0]) t.terminated = true;
  const UpdateBatch b = AssembleBatch(episodes, task, ppo, critics, 2, norms, {}, 1);
  ASSERT_EQ(b.rows.size(), 2u);
  ASSERT_EQ(b.signals.size(), 1u) << "no cost signal without cost_limit";
  const SignalTargets& s = b.signals[0];
  for (size_t i = 0; i < 2; ++i) {
    // terminated after one step: no bootstrap, the return is the reward
    EXPECT_DOUBLE_EQ(s.ret[i], b.rows[i]->reward);
    EXPECT_DOUBLE_EQ(s.advantage[i], b.rows[i]->reward - s.values.v_raw[i]);
  }
  // one critic per agent, each on its own row: state then the agent's one-hot
  EXPECT_EQ(b.critic_rows, (std::vector<std::vector<int64_t>>{{0}, {1}}));
  EXPECT_EQ(b.critic_dim, 6);
  EXPECT_TRUE(torch::equal(b.critic_in[1], torch::tensor({{1.0f, 2.0f, 3.0f, 0.0f, 0.0f, 1.0f}})));
  EXPECT_TRUE(torch::equal(b.critic_next_in[0], torch::tensor({{4.0f, 5.0f, 6.0f, 1.0f, 1.0f, 0.0f}})));
  EXPECT_EQ(b.signals[0].old_value[1].item<float>(), s.values.v_norm[1]);
  EXPECT_EQ(b.signals[0].returns[0].item<double>(), 1.5);
  // the values are critic 0's output on its row, de-normalized by its ValueNorm
  torch::NoGradGuard no_grad;
  const float out = critics->forward(torch::stack({b.critic_in[0], b.critic_in[0]}))[0][0].item<float>();
  EXPECT_EQ(s.values.v_norm[0], out);
  EXPECT_DOUBLE_EQ(s.values.v_raw[0], norms[0].Denormalize(out));
}

TEST(UpdateBatchTest, AdvantagesAreStandardizedOverTheRolesRowsOrWithTheGroupsMoments) {
  const common::TaskSpec task = TwoAgentTask();
  common::PolicyConfig pc;
  pc.mlp.hidden = 8;
  const PolicyBank policy(task, pc);
  PpoConfig ppo;
  ppo.advantage_norm = true;
  UpdateBatch b;
  const Episodes episodes = {{Step(task, 0, 0, 0), Step(task, 1, 0, 0), Step(task, 0, 1, 0)}};
  for (const common::MacroTransition& t : episodes[0]) b.rows.push_back(&t);
  b.signals.resize(1);
  b.signals[0].advantage = {1.0, 2.0, 6.0};
  // this learner's rows: mean 3, unbiased std sqrt(7)
  const std::vector<RoleBatch> own = BuildRoleBatches(b, policy, task, ppo, 0.0, nullptr, {});
  ASSERT_EQ(own.size(), 1u) << "both agents are of one role";
  const float sd = static_cast<float>(std::sqrt(7.0) + 1e-5);
  EXPECT_TRUE(torch::allclose(own[0].advantage, torch::tensor({-2.0f / sd, -1.0f / sd, 3.0f / sd})));
  EXPECT_EQ(own[0].rows, (std::vector<size_t>{0, 1, 2}));
  EXPECT_EQ(own[0].input.size(0), 3);
  // a group's moments: 4 rows summing to 4 with squares summing to 8: mean 1, variance 4/3
  const std::vector<Moments> agreed = {Moments{4, 4, 8}};
  const std::vector<RoleBatch> group = BuildRoleBatches(b, policy, task, ppo, 0.0, &agreed, {});
  const float gsd = static_cast<float>(std::sqrt(4.0 / 3.0) + 1e-5);
  EXPECT_TRUE(torch::allclose(group[0].advantage, torch::tensor({0.0f, 1.0f / gsd, 5.0f / gsd})));
  // with a cost signal and lambda = 1: (A - A_c) / 2 of the standardized pair
  b.signals.resize(2);
  b.signals[1].advantage = {1.0, 2.0, 6.0};
  const std::vector<RoleBatch> combined = BuildRoleBatches(b, policy, task, ppo, 1.0, nullptr, {});
  EXPECT_TRUE(torch::allclose(combined[0].advantage, torch::zeros({3})));
}

}  // namespace
}  // namespace macmappo::learner
