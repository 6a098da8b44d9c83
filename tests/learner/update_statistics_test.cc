// An update's figures (learner/update_statistics.h) summed from hand-made minibatch results.
#include "learner/update_statistics.h"

#include <gtest/gtest.h>

namespace macmappo::learner {
namespace {

MinibatchTask ActorStep(double loss, double kl, double norm) {
  MinibatchTask t(MinibatchTask::kActor, 0);
  t.ran = true;
  t.loss = loss, t.entropy = 1.0, t.approx_kl = kl, t.clip_fraction = 0.5, t.grad_norm = norm;
  t.stats.forward_s = 1.0;
  return t;
}

// A shard of an ensemble of two critics: members 0 and 1 the value critics, 2 and 3 their cost
// critics.
MinibatchTask CriticStep(std::vector<char> ran, std::vector<double> loss, std::vector<double> norm) {
  MinibatchTask t(MinibatchTask::kCritics, 0, 0, static_cast<int>(ran.size()));
  t.ran = true;
  t.member_ran = std::move(ran);
  t.member_loss = std::move(loss);
  t.member_norm = std::move(norm);
  t.stats.optimizer_s = 0.25;
  return t;
}

TEST(UpdateFiguresTest, MeansAreOverTheStepsThatRanAndNormsAreTheLastOnes) {
  UpdateFigures figures(2);
  UpdateStats st;
  // two minibatches of [actor, critics]; the second minibatch's critic 1 had no rows
  const std::vector<MinibatchTask> epoch = {
      ActorStep(1.0, 0.1, 5.0), CriticStep({1, 1, 1, 1}, {2.0, 4.0, 8.0, 8.0}, {1.0, 3.0, 9.0, 9.0}),
      ActorStep(3.0, 0.3, 7.0), CriticStep({1, 0, 1, 0}, {6.0, 0.0, 4.0, 0.0}, {5.0, 0.0, 9.0, 0.0}),
  };
  const EpochKl kl = figures.AddEpoch(epoch, 2, st);
  EXPECT_DOUBLE_EQ(kl.sum, 0.4);
  EXPECT_EQ(kl.steps, 2);
  EXPECT_EQ(st.epochs, 1);
  EXPECT_EQ(st.actor_grad_norm, 7.0) << "the last actor step's";
  EXPECT_EQ(st.critic_grad_norm, 5.0) << "the mean over the value critics that ran at the last minibatch";
  EXPECT_EQ(st.forward_s, 2.0);
  EXPECT_EQ(st.optimizer_s, 0.5);
  figures.Finish(st);
  EXPECT_EQ(st.policy_loss, 2.0);
  EXPECT_DOUBLE_EQ(st.approx_kl, 0.2);
  EXPECT_EQ(st.entropy, 1.0);
  EXPECT_EQ(st.value_loss, 4.0) << "(2 + 4 + 6) over three value-critic steps";
  EXPECT_EQ(st.cost_value_loss, 20.0 / 3.0) << "the cost critics' losses over the same count";
}

TEST(UpdateFiguresTest, StepsThatDidNotRunAddNothing) {
  UpdateFigures figures(1);
  UpdateStats st;
  MinibatchTask idle(MinibatchTask::kActor, 0);
  idle.approx_kl = 99;
  const std::vector<MinibatchTask> epoch = {idle};
  const EpochKl kl = figures.AddEpoch(epoch, 1, st);
  EXPECT_EQ(kl.steps, 0);
  figures.Finish(st);
  EXPECT_EQ(st.approx_kl, 0.0);
  EXPECT_EQ(st.epochs, 1);
}

}  // namespace
}  // namespace macmappo::learner
