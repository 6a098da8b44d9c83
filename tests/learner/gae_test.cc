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

// With lambda = 1, one macro-action of tau steps (its reward discounted within, gamma^tau) must
// return exactly what tau primitive steps with the same rewards and the same end value return,
// whatever the values in between: the discount follows the duration. A learner that discounted
// each macro-action by one gamma would get 3 + 0.9 * 5 = 7.5 instead of 3 + 0.729 * 5 = 6.645.
TEST(GaeTest, AMacroActionOfTauStepsReturnsWhatTauPrimitiveStepsReturn) {
  const double g = 0.9, r0 = 1.0, r1 = 2.0, r2 = -0.5, v_end = 5.0;
  const double macro_reward = r0 + g * r1 + g * g * r2;  // 1 + 1.8 - 0.405 = 2.395
  const std::vector<GaeStep> macro = {{macro_reward, g * g * g, false, true, 0.7, v_end}};
  // the same three steps one at a time, with arbitrary values in between
  const std::vector<GaeStep> prim = {
      {r0, g, false, false, 0.7, -3.0}, {r1, g, false, false, -3.0, 11.0}, {r2, g, false, true, 11.0, v_end}};
  std::vector<double> adv_m(1), ret_m(1), adv_p(3), ret_p(3);
  ComputeGae(macro, 1.0, true, adv_m, ret_m);
  ComputeGae(prim, 1.0, true, adv_p, ret_p);
  EXPECT_NEAR(ret_m[0], 2.395 + 0.729 * 5.0, kTol);
  EXPECT_NEAR(ret_p[0], ret_m[0], kTol);
  EXPECT_NEAR(adv_p[0], adv_m[0], kTol);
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
