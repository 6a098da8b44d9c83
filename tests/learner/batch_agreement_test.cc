// A learner group's agreement on a batch (learner/batch_agreement.h) against hand-computed
// moments: one rank's own figures, and two ranks' sums.
#include "learner/batch_agreement.h"

#include <gtest/gtest.h>

namespace macmappo::learner {
namespace {

// A batch of three rows of one critic (returns 10, 20, 30) whose advantages are 1, 2, 3, in two
// minibatches under the identity permutation.
struct ThreeRows {
  std::vector<common::MacroTransition> transitions = std::vector<common::MacroTransition>(3);
  UpdateBatch batch;
  Permutations perms;
  BatchFigures figures;
  ThreeRows() {
    for (const common::MacroTransition& t : transitions) batch.rows.push_back(&t);
    batch.critic_rows = {{0, 1, 2}};
    batch.signals.resize(1);
    batch.signals[0].advantage = {1.0, 2.0, 3.0};
    batch.signals[0].old_value = {torch::zeros({3})};
    batch.signals[0].returns = {torch::tensor({10.0, 20.0, 30.0}, torch::kFloat64)};
    perms.critic = {{torch::arange(3, torch::kLong)}};
    figures.env_steps = 50, figures.episodes = 2, figures.transitions = 3, figures.cost_sum = 1.5;
  }
};

TEST(BatchAgreementTest, ARanksOwnShareGivesItsMomentsAndFigures) {
  const ThreeRows r;
  const auto alone = [](const std::vector<double>& v) { return v; };
  const BatchAgreement a = BatchAgreement::Reach(r.figures, r.batch, {0, 0, 0}, 1, r.perms, 2, alone);
  EXPECT_EQ(a.env_steps(), 50);
  EXPECT_EQ(a.episodes(), 2);
  EXPECT_EQ(a.transitions(), 3);
  EXPECT_EQ(a.cost_sum(), 1.5);
  ASSERT_EQ(a.advantage_moments().size(), 1u);
  EXPECT_EQ(a.advantage_moments()[0].n, 3);
  EXPECT_EQ(a.advantage_moments()[0].sum, 6);
  EXPECT_EQ(a.advantage_moments()[0].sum_sq, 14);
  // minibatch 0 holds row 0 (3 * 0 / 2 .. 3 * 1 / 2), minibatch 1 rows 1 and 2
  const Moments mb0 = a.ReturnMoments(0, 0, 0, 0), mb1 = a.ReturnMoments(0, 0, 1, 0);
  EXPECT_EQ(mb0.n, 1);
  EXPECT_EQ(mb0.sum, 10);
  EXPECT_EQ(mb1.n, 2);
  EXPECT_EQ(mb1.sum, 50);
  EXPECT_EQ(mb1.sum_sq, 1300);
}

TEST(BatchAgreementTest, TwoRanksAgreeOnTheSumOfTheirShares) {
  const ThreeRows r;
  // the other rank holds the same batch: every figure and moment doubles
  const auto two_alike = [](const std::vector<double>& v) {
    std::vector<double> out = v;
    for (double& x : out) x *= 2;
    return out;
  };
  const BatchAgreement a = BatchAgreement::Reach(r.figures, r.batch, {0, 0, 0}, 1, r.perms, 2, two_alike);
  EXPECT_EQ(a.env_steps(), 100);
  EXPECT_EQ(a.transitions(), 6);
  EXPECT_EQ(a.advantage_moments()[0].sum_sq, 28);
  EXPECT_EQ(a.ReturnMoments(0, 0, 1, 0).n, 4);
}

TEST(BatchAgreementTest, RowsCountForTheirRoles) {
  const ThreeRows r;
  const auto alone = [](const std::vector<double>& v) { return v; };
  const BatchAgreement a = BatchAgreement::Reach(r.figures, r.batch, {1, 0, 1}, 2, r.perms, 2, alone);
  ASSERT_EQ(a.advantage_moments().size(), 2u);
  EXPECT_EQ(a.advantage_moments()[0].sum, 2);
  EXPECT_EQ(a.advantage_moments()[1].sum, 4);
  EXPECT_EQ(a.advantage_moments()[1].sum_sq, 10);
}

}  // namespace
}  // namespace macmappo::learner
