// What Learner::Update feeds its pieces: hand-made episodes with chosen durations, gamma^tau,
// flags and states, against advantages, returns and critic targets worked out by hand from the
// critics' own values of those states. Each test names the mistakes it catches.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "learner/learner.h"
#include "tests/learner/hand_made_task.h"

namespace macmappo::learner {
namespace {

constexpr double kTol = 1e-9;     // doubles of order 1 after a few roundings
// what depends on a critic's output: the learner evaluates every critic at once (the batched
// ensemble), Value() below a copy of one as a separate module; float rounding differs (~1e-7)
constexpr double kValueTol = 1e-6;
constexpr double kGamma = 0.9, kLambda = 0.5;

// Two agents of one role (hand_made_task.h).
common::TaskSpec TwoAgents() { return TwoAgentTask(); }

// The state at primitive step t of the hand-made episode: distinct for every t.
std::vector<float> StateAt(int t) {
  return {0.1f * static_cast<float>(t) - 0.4f, std::sin(static_cast<float>(t)), 0.3f - 0.05f * t * t,
          std::cos(1.7f * static_cast<float>(t))};
}

// Agent `agent`'s macro-action over [start, start + tau) with reward `r` and cost `c`.
common::MacroTransition Macro(int agent, int seq, int start, int tau, double r, double c = 0.0) {
  common::MacroTransition t;
  t.agent = agent;
  t.seq = seq;
  t.start_t = start;
  t.duration = tau;
  t.state = StateAt(start);
  t.next_state = StateAt(start + tau);
  t.obs = {t.state[2 * agent], t.state[2 * agent + 1]};
  t.next_obs = {t.next_state[2 * agent], t.next_state[2 * agent + 1]};
  t.action = {0.2f * static_cast<float>(seq), -0.1f};
  t.log_prob = -1.5f;
  t.reward = r;
  t.reward_undiscounted = r;
  t.cost = c;
  t.cost_undiscounted = c;
  t.gamma_pow = std::pow(kGamma, tau);
  return t;
}

// One 6-step episode, its transitions given out of order: agent 0 acts for 2 then 4 steps, agent 1
// for 4 then 2 (a flushed macro-action); both last ones end the episode at t = 6, `terminated`
// or else truncated at the time limit.
std::vector<common::MacroTransition> Episode(bool terminated) {
  std::vector<common::MacroTransition> ts = {
      Macro(1, 0, 0, 4, 3.0, 2.0), Macro(0, 1, 2, 4, 2.0, 0.0), Macro(0, 0, 0, 2, 1.0, 1.0),
      Macro(1, 1, 4, 2, -1.0, 1.0)};
  for (common::MacroTransition& t : ts) {
    if (t.start_t + t.duration == 6) (terminated ? t.terminated : t.truncated) = true;
  }
  return ts;
}

LearnerConfig WiringConfig() {
  LearnerConfig lc;
  lc.ppo.gae_lambda = kLambda;
  lc.ppo.ppo_epochs = 1;
  lc.ppo.num_minibatches = 1;
  lc.ppo.use_valuenorm = true;  // with fresh statistics: de-normalized = 0.1 x the critic's output
  lc.ppo.bootstrap_on_truncation = true;
  lc.batch_size = 1;
  lc.seed = 5;
  return lc;
}

// V(s) in raw units as the learner must see it: critic c's output on (s, one-hot of agent c),
// de-normalized by its ValueNorm.
double Value(Learner& l, int c, const std::vector<float>& s) {
  torch::NoGradGuard no_grad;
  torch::Tensor in = torch::zeros({1, 6});
  for (int k = 0; k < 4; ++k) in[0][k] = s[static_cast<size_t>(k)];
  in[0][4 + c] = 1.0f;
  return l.value_norm(c).Denormalize(l.critic(c)->forward(in).item<double>());
}

// The expected advantages and returns of the episode above, by hand: agent 0 (tau 2, then 4),
// agent 1 (tau 4, then 2), both ending at t = 6. Index [agent][seq].
struct ByHand {
  double adv[2][2], ret[2][2];
};

ByHand HandGae(Learner& l, bool bootstrap_last) {
  ByHand h{};
  // V of the states each macro-action starts and ends in, by each agent's own critic
  const double v0_0 = Value(l, 0, StateAt(0)), v0_2 = Value(l, 0, StateAt(2)), v0_6 = Value(l, 0, StateAt(6));
  const double v1_0 = Value(l, 1, StateAt(0)), v1_4 = Value(l, 1, StateAt(4)), v1_6 = Value(l, 1, StateAt(6));
  const double g2 = kGamma * kGamma, g4 = g2 * g2, boot = bootstrap_last ? 1.0 : 0.0;
  // agent 0: the last macro-action (reward 2, tau 4) bootstraps from V(s_6) only when allowed
  const double d01 = 2.0 + g4 * boot * v0_6 - v0_2;
  const double d00 = 1.0 + g2 * v0_2 - v0_0;
  h.adv[0][1] = d01;
  h.adv[0][0] = d00 + g2 * kLambda * d01;
  h.ret[0][1] = h.adv[0][1] + v0_2;
  h.ret[0][0] = h.adv[0][0] + v0_0;
  // agent 1: tau 4 (reward 3), then the flushed 2 steps (reward -1)
  const double d11 = -1.0 + g2 * boot * v1_6 - v1_4;
  const double d10 = 3.0 + g4 * v1_4 - v1_0;
  h.adv[1][1] = d11;
  h.adv[1][0] = d10 + g4 * kLambda * d11;
  h.ret[1][1] = h.adv[1][1] + v1_4;
  h.ret[1][0] = h.adv[1][0] + v1_0;
  return h;
}

// `x` standardized as the learner does it: (x - mean) / (std + 1e-5), torch's std (n - 1).
std::vector<double> Standardized(std::vector<double> x) {
  double mean = 0.0, ss = 0.0;
  for (double v : x) mean += v / static_cast<double>(x.size());
  for (double v : x) ss += (v - mean) * (v - mean);
  const double sd = std::sqrt(ss / static_cast<double>(x.size() - 1));
  for (double& v : x) v = (v - mean) / (sd + 1e-5);
  return x;
}

// Catches: a constant gamma instead of each macro-action's gamma^tau, V(s') from the wrong row
// (the transition's own state, or another transition's next state), values used without
// ValueNorm's de-normalization, a truncated episode treated as terminated, and returns or
// advantages attached to the wrong transition.
TEST(LearnerWiringTest, TruncatedEpisodeAdvantagesReturnsAndTargetsMatchTheHandComputation) {
  Learner l(TwoAgents(), WiringConfig());
  const std::vector<common::MacroTransition> ep = Episode(false);
  ASSERT_EQ(l.AddEpisode(ep, 6), 4);
  const ByHand h = HandGae(l, true);
  // the raw values of each transition's start and end states, before the update changes the critics
  std::vector<double> v_start, v_end;
  for (const common::MacroTransition& t : ep) {
    v_start.push_back(Value(l, t.agent, StateAt(t.start_t)));
    v_end.push_back(Value(l, t.agent, StateAt(t.start_t + t.duration)));
  }
  UpdateRecord rec;
  l.Update(&rec);
  ASSERT_EQ(rec.rows.size(), 1u);
  ASSERT_EQ(rec.rows[0].size(), ep.size());
  for (size_t j = 0; j < ep.size(); ++j) {
    const common::MacroTransition& t = ep[j];
    const UpdateRecord::Row& r = rec.rows[0][j];
    SCOPED_TRACE("agent " + std::to_string(t.agent) + " seq " + std::to_string(t.seq));
    EXPECT_NEAR(r.value, v_start[j], kValueTol);
    EXPECT_NEAR(r.next_value, v_end[j], kValueTol);
    EXPECT_NEAR(r.advantage, h.adv[t.agent][t.seq], kValueTol);
    EXPECT_NEAR(r.ret, h.ret[t.agent][t.seq], kValueTol);
  }
}

// The same episode terminated: no bootstrap at its end (catches a terminal treated as a time limit).
TEST(LearnerWiringTest, TerminatedEpisodesDoNotBootstrapAndTruncatedOnesDoOnlyWhenAllowed) {
  {
    Learner l(TwoAgents(), WiringConfig());
    ASSERT_EQ(l.AddEpisode(Episode(true), 6), 4);
    const ByHand h = HandGae(l, false);
    UpdateRecord rec;
    l.Update(&rec);
    const std::vector<common::MacroTransition> ep = Episode(true);  // outlives the references below
    for (size_t j = 0; j < 4; ++j) {
      const common::MacroTransition& t = ep[j];
      EXPECT_NEAR(rec.rows[0][j].advantage, h.adv[t.agent][t.seq], kValueTol) << j;
    }
  }
  {
    // bootstrap_on_truncation=false: the time limit counts as an end
    LearnerConfig lc = WiringConfig();
    lc.ppo.bootstrap_on_truncation = false;
    Learner l(TwoAgents(), lc);
    ASSERT_EQ(l.AddEpisode(Episode(false), 6), 4);
    const ByHand h = HandGae(l, false);
    UpdateRecord rec;
    l.Update(&rec);
    const std::vector<common::MacroTransition> ep = Episode(false);  // outlives the references below
    for (size_t j = 0; j < 4; ++j) {
      const common::MacroTransition& t = ep[j];
      EXPECT_NEAR(rec.rows[0][j].advantage, h.adv[t.agent][t.seq], kValueTol) << j;
    }
  }
}

// The critic's targets: its ValueNorm folds in exactly the batch's returns (one minibatch, one
// epoch), so afterwards its mean and mean square are those of the hand-computed returns.
TEST(LearnerWiringTest, EachCriticsValueNormLearnsFromItsOwnAgentsReturns) {
  Learner l(TwoAgents(), WiringConfig());
  ASSERT_EQ(l.AddEpisode(Episode(false), 6), 4);
  const ByHand h = HandGae(l, true);
  const double beta = l.value_norm(0).beta;
  l.Update();
  for (int c = 0; c < 2; ++c) {
    const double m = (h.ret[c][0] + h.ret[c][1]) / 2.0;
    const double m2 = (h.ret[c][0] * h.ret[c][0] + h.ret[c][1] * h.ret[c][1]) / 2.0;
    EXPECT_NEAR(l.value_norm(c).running_mean, (1.0 - beta) * m, kTol) << "critic " << c;
    EXPECT_NEAR(l.value_norm(c).running_mean_sq, (1.0 - beta) * m2, kTol) << "critic " << c;
    EXPECT_NEAR(l.value_norm(c).mean(), m, 1e-6 * (1.0 + std::abs(m))) << "critic " << c;
  }
}

// The policy's advantage is the batch-standardized GAE advantage of its role (both agents here).
TEST(LearnerWiringTest, ThePolicyAdvantageIsTheRolesStandardizedAdvantage) {
  Learner l(TwoAgents(), WiringConfig());
  ASSERT_EQ(l.AddEpisode(Episode(false), 6), 4);
  const ByHand h = HandGae(l, true);
  UpdateRecord rec;
  l.Update(&rec);
  // the hand-computed advantages in the batch's transition order
  const std::vector<common::MacroTransition> ep = Episode(false);
  std::vector<double> a;
  for (const common::MacroTransition& t : ep) a.push_back(h.adv[t.agent][t.seq]);
  const std::vector<double> expected = Standardized(a);
  for (size_t j = 0; j < 4; ++j) EXPECT_NEAR(rec.rows[0][j].policy_advantage, expected[j], kValueTol) << j;
}

// PPO-Lagrangian: A and A_c are each standardized, then combined as (A - lambda A_c) / (1 + lambda)
// with the lambda this update uses; nothing rescales the result (catches a second standardization
// and cost advantages left at their raw scale).
TEST(LearnerWiringTest, TheConstrainedAdvantageIsTheDocumentedCombinationOfStandardizedAdvantages) {
  LearnerConfig lc = WiringConfig();
  lc.ppo.cost_limit = 0.5;
  lc.ppo.lagrange_init = 0.8;
  lc.ppo.lagrange_lr = 0.1;
  Learner l(TwoAgents(), lc);
  const std::vector<common::MacroTransition> ep = Episode(false);
  ASSERT_EQ(l.AddEpisode(ep, 6), 4);
  UpdateRecord rec;
  const UpdateStats st = l.Update(&rec);
  // episode cost: half the summed agent costs (2 + 0 + 1 + 1) / 2 = 2; lambda = 0.8 + 0.1 (2 - 0.5)
  EXPECT_NEAR(st.episode_cost, 2.0, kTol);
  const double lambda = 0.8 + 0.1 * 1.5;
  EXPECT_NEAR(st.lagrange_multiplier, lambda, kTol);
  const auto standardized = [&](auto get) {
    std::vector<double> x;
    for (const UpdateRecord::Row& r : rec.rows[0]) x.push_back(get(r));
    return Standardized(x);
  };
  const std::vector<double> za = standardized([](const UpdateRecord::Row& r) { return r.advantage; });
  const std::vector<double> zc = standardized([](const UpdateRecord::Row& r) { return r.cost_advantage; });
  for (size_t j = 0; j < 4; ++j) {
    EXPECT_NEAR(rec.rows[0][j].policy_advantage, (za[j] - lambda * zc[j]) / (1.0 + lambda), kTol) << j;
  }
}

// The PID multiplier (Stooke et al. 2020): I <- max(0, I + lr e); lambda = max(0, I + kp e + kd
// max(0, J - J_prev)), on three updates with episode costs 1, 2, 0.2 against a limit of 0.5.
TEST(LagrangianTest, ThePidMultiplierAddsProportionalAndDerivativeTermsToTheIntegral) {
  LearnerConfig lc = WiringConfig();
  lc.ppo.cost_limit = 0.5;
  lc.ppo.lagrange_lr = 0.1;
  lc.ppo.lagrange_kp = 1.0;
  lc.ppo.lagrange_kd = 2.0;
  Learner l(TwoAgents(), lc);
  const double costs[3] = {1.0, 2.0, 0.2};
  const double expected[3] = {0.05 + 0.5, 0.2 + 1.5 + 2.0 * 1.0, 0.0};  // the last: 0.17 - 0.3 < 0
  const double integral[3] = {0.05, 0.2, 0.17};
  for (int u = 0; u < 3; ++u) {
    std::vector<common::MacroTransition> ep = Episode(false);
    for (common::MacroTransition& t : ep) t.cost = t.cost_undiscounted = 0.0;
    ep[0].cost = ep[0].cost_undiscounted = 2.0 * costs[u];  // episode cost = half the agents' sum
    ASSERT_EQ(l.AddEpisode(ep, 6), 4);
    const UpdateStats st = l.Update();
    EXPECT_NEAR(st.episode_cost, costs[u], kTol) << "update " << u;
    EXPECT_NEAR(st.lagrange_multiplier, expected[u], kTol) << "update " << u;
    EXPECT_NEAR(l.lagrange_integral(), integral[u], kTol) << "update " << u;
  }
}

}  // namespace
}  // namespace macmappo::learner
