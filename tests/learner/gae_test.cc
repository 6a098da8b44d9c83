#include "learner/gae.h"

#include <gtest/gtest.h>

#include <vector>

#include "learner/value_norm.h"

namespace macmappo::learner {
namespace {

constexpr double kTol = 1e-12;  // a few roundings of doubles of order 1

// Agent A of the tests below, gamma 0.9: tau = 2, 3, 1, the last one truncated at the time limit.
std::vector<GaeStep> AgentA(double g) {
  return {
      {1.0, g * g, false, false, 0.5, 0.4},
      {2.0, g * g * g, false, false, 0.4, 0.3},
      {0.5, g, false, true, 0.3, 0.2},
  };
}

// Two agents with unequal macro-action durations over one 6-step episode, gamma 0.9, lambda 0.5.
// Agent A: tau = 2, 3, 1 (last one truncated at the time limit, bootstrapped);
// Agent B: tau = 4 then a flushed partial of 2 (episode end), terminated.
TEST(GaeTest, HandComputedForUnequalDurationsAcrossAgents) {
  const double g = 0.9, lam = 0.5;
  const std::vector<GaeStep> a = AgentA(g);
  std::vector<double> adv(3), ret(3);
  ComputeGae(a, lam, true, adv, ret);
  // by hand, last to first
  const double d2 = 0.5 + 0.9 * 0.2 - 0.3;            // 0.38
  const double a2 = d2;
  const double d1 = 2.0 + 0.729 * 0.3 - 0.4;          // 1.8187
  const double a1 = d1 + 0.729 * 0.5 * a2;            // 1.95721
  const double d0 = 1.0 + 0.81 * 0.4 - 0.5;           // 0.824
  const double a0 = d0 + 0.81 * 0.5 * a1;             // 1.6166700...
  EXPECT_NEAR(adv[2], 0.38, kTol);
  EXPECT_NEAR(adv[1], 1.95721, kTol);
  EXPECT_NEAR(adv[0], 0.824 + 0.405 * 1.95721, kTol);
  EXPECT_NEAR(adv[0], a0, kTol);
  EXPECT_NEAR(ret[0], a0 + 0.5, kTol);
  EXPECT_NEAR(ret[2], 0.68, kTol);

  // agent B: the flushed partial macro-action is terminated: no bootstrap from next_value
  std::vector<GaeStep> b = {
      {3.0, g * g * g * g, false, false, 1.0, 2.0},
      {-1.0, g * g, true, false, 2.0, 99.0},
  };
  std::vector<double> adv_b(2), ret_b(2);
  ComputeGae(b, lam, true, adv_b, ret_b);
  EXPECT_NEAR(adv_b[1], -3.0, kTol);                                 // -1 - 2
  EXPECT_NEAR(adv_b[0], 3.0 + 0.6561 * 2.0 - 1.0 + 0.6561 * 0.5 * -3.0, kTol);
  EXPECT_NEAR(ret_b[1], -1.0, kTol);
}

TEST(GaeTest, TruncationWithoutBootstrapTreatsTheTimeLimitAsTerminal) {
  const std::vector<GaeStep> s = {{0.5, 0.9, false, true, 0.3, 0.2}};
  std::vector<double> adv(1), ret(1);
  ComputeGae(s, 0.95, true, adv, ret);
  EXPECT_NEAR(adv[0], 0.5 + 0.9 * 0.2 - 0.3, kTol);
  ComputeGae(s, 0.95, false, adv, ret);
  EXPECT_NEAR(adv[0], 0.5 - 0.3, kTol);
}

TEST(GaeTest, ConstantGammaGivesADifferentWrongAnswer) {
  // the same data as agent A above, but discounting every macro-action by one gamma
  const double g = 0.9, lam = 0.5;
  const std::vector<GaeStep> a = AgentA(g);
  std::vector<double> adv(3), ret(3);
  ComputeGae(a, lam, true, adv, ret);
  std::vector<GaeStep> constant = a;
  for (GaeStep& s : constant) s.gamma_pow = g;  // the reference code's formula
  std::vector<double> adv_c(3), ret_c(3);
  ComputeGae(constant, lam, true, adv_c, ret_c);
  EXPECT_NEAR(adv_c[2], adv[2], kTol) << "a one-step macro-action agrees";
  EXPECT_GT(std::abs(adv_c[0] - adv[0]), 0.05);
  EXPECT_GT(std::abs(adv_c[1] - adv[1]), 0.05);
}

TEST(ValueNormTest, MatchesHandComputedStatistics) {
  ValueNorm vn(0.9);
  const std::vector<double> x1 = {1.0, 3.0};  // mean 2, mean sq 5
  vn.Update(x1);
  EXPECT_NEAR(vn.running_mean, 0.2, kTol);
  EXPECT_NEAR(vn.running_mean_sq, 0.5, kTol);
  EXPECT_NEAR(vn.debiasing_term, 0.1, kTol);
  EXPECT_NEAR(vn.mean(), 2.0, kTol);
  EXPECT_NEAR(vn.var(), 1.0, kTol);
  const std::vector<double> x2 = {10.0};  // mean 10, mean sq 100
  vn.Update(x2);
  // m = 0.18 + 1.0 = 1.18; m2 = 0.45 + 10 = 10.45; d = 0.09 + 0.1 = 0.19
  EXPECT_NEAR(vn.mean(), 1.18 / 0.19, kTol);
  EXPECT_NEAR(vn.var(), 10.45 / 0.19 - (1.18 / 0.19) * (1.18 / 0.19), 1e-10);
  const double y = 7.5;
  EXPECT_NEAR(vn.Denormalize(vn.Normalize(y)), y, 1e-12);
  EXPECT_NEAR(vn.Normalize(vn.mean()), 0.0, kTol);
}

TEST(ValueNormTest, VarianceIsClampedForConstantTargets) {
  ValueNorm vn(0.99999);
  const std::vector<double> x = {4.0, 4.0, 4.0};
  vn.Update(x);
  EXPECT_NEAR(vn.mean(), 4.0, 1e-9);
  EXPECT_EQ(vn.var(), 1e-2);
}

}  // namespace
}  // namespace macmappo::learner
