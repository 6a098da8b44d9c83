// Env behaviour the golden traces cover rarely: seeded resets, determinism, bounds, errors.
#include "actor/env/env.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "actor/env/vec_env.h"

namespace macmappo::actor::env {
namespace {

using nlohmann::json;

ScenarioParams Defaults(const std::string& scenario, bool continuous = false) {
  ScenarioParams p;
  p.continuous_actions = continuous;
  return ResolveScenarioParams(scenario, p);
}

// Runs one seeded episode with actions from a fixed-seed mt19937 and returns every observation
// and reward concatenated.
std::vector<double> Trajectory(const std::string& scenario, uint64_t seed, bool continuous) {
  Env env(scenario, Defaults(scenario, continuous), seed);
  std::mt19937_64 rng(7);
  std::vector<double> out;
  std::vector<float> obs(env.spec().total_obs_dim);
  while (!env.done()) {
    for (const AgentSpec& a : env.spec().agents) {
      if (continuous) {
        std::vector<double> v(a.continuous_dim);
        for (double& x : v) x = std::uniform_real_distribution<double>(0, 1)(rng);
        env.SetContinuousAction(a.index, v);
      } else {
        env.SetDiscreteAction(a.index, static_cast<int64_t>(rng() % a.discrete_n));
      }
    }
    env.Step();
    env.ObserveAll(obs.data());
    out.insert(out.end(), obs.begin(), obs.end());
    out.insert(out.end(), env.rewards().begin(), env.rewards().end());
  }
  return out;
}

bool SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

class EnvScenarioTest : public ::testing::TestWithParam<std::string> {};

TEST_P(EnvScenarioTest, SameSeedGivesIdenticalTrajectory) {
  for (bool continuous : {false, true}) {
    EXPECT_TRUE(SameBits(Trajectory(GetParam(), 11, continuous), Trajectory(GetParam(), 11, continuous)));
  }
}

TEST_P(EnvScenarioTest, DifferentSeedsGiveDifferentTrajectories) {
  // simple_crypto has no positions in its observations; its episodes differ through goal / key
  EXPECT_FALSE(SameBits(Trajectory(GetParam(), 11, false), Trajectory(GetParam(), 12, false)) &&
               SameBits(Trajectory(GetParam(), 13, false), Trajectory(GetParam(), 14, false)));
}

TEST_P(EnvScenarioTest, ObservationsStayInsideSpecBounds) {
  VecEnv vec(GetParam(), Defaults(GetParam()), 8, 100);
  const EnvSpec& spec = vec.spec();
  std::mt19937_64 rng(3);
  std::vector<int64_t> actions(8 * spec.num_agents());
  for (int step = 0; step < 200; ++step) {
    for (int k = 0; k < 8; ++k) {
      for (const AgentSpec& a : spec.agents) {
        actions[k * spec.num_agents() + a.index] = static_cast<int64_t>(rng() % a.discrete_n);
      }
    }
    vec.StepDiscrete(actions);
    for (int k = 0; k < 8; ++k) {
      const float* o = vec.obs().data() + k * spec.total_obs_dim;
      for (const AgentSpec& a : spec.agents) {
        for (int d = 0; d < a.obs_dim; ++d) {
          const float v = o[a.obs_offset + d];
          ASSERT_TRUE(std::isfinite(v)) << a.name << " obs[" << d << "]";
          ASSERT_GE(v, a.obs_low[d]) << a.name << " obs[" << d << "]";
          ASSERT_LE(v, a.obs_high[d]) << a.name << " obs[" << d << "]";
        }
      }
    }
  }
  EXPECT_EQ(vec.episodes_completed(), 8 * (200 / 25));
}

TEST_P(EnvScenarioTest, SpecLayoutsAddUp) {
  Env env(GetParam(), Defaults(GetParam()));
  int offset = 0;
  for (const AgentSpec& a : env.spec().agents) {
    EXPECT_EQ(a.obs_offset, offset);
    EXPECT_EQ(static_cast<int>(a.obs_kinds.size()), a.obs_dim);
    EXPECT_GT(a.discrete_n, 0) << a.name << " can neither move nor speak";
    offset += a.obs_dim;
  }
  EXPECT_EQ(env.spec().total_obs_dim, offset);
}

// Reset(seed) reproduces upstream's reset_world draws exactly: every golden episode's recorded
// initial state comes from its reset seed.
TEST_P(EnvScenarioTest, SeededResetReproducesUpstreamInitialStates) {
  std::ifstream in(std::string(MACMAPPO_TEST_DATA_DIR) + "/golden/" + GetParam() + ".json");
  const json file = json::parse(in);
  Env env(GetParam(), Defaults(GetParam()));
  const WorldSpec& w = env.world();
  for (const json& ep : file.at("episodes")) {
    env.Reset(ep.at("reset_seed").get<uint64_t>());
    const json& agents = ep.at("initial_state").at("agents");
    const json& landmarks = ep.at("initial_state").at("landmarks");
    for (int i = 0; i < w.num_agents; ++i) {
      EXPECT_EQ(env.state().pos[i].x, agents[i]["p_pos"][0].get<double>()) << "agent " << i;
      EXPECT_EQ(env.state().pos[i].y, agents[i]["p_pos"][1].get<double>()) << "agent " << i;
      for (size_t k = 0; k < agents[i]["color"].size(); ++k) {
        EXPECT_EQ(env.state().color[i][k], agents[i]["color"][k].get<double>()) << "agent " << i;
      }
      if (agents[i].contains("goal_b") && !agents[i]["goal_b"].is_null()) {
        EXPECT_EQ(env.state().goal_b[i], w.landmark(agents[i]["goal_b"]["index"].get<int>()));
      }
      if (agents[i].contains("goal_a") && !agents[i]["goal_a"].is_null() &&
          agents[i]["goal_a"]["type"] == "landmark") {
        EXPECT_EQ(env.state().goal_a[i], w.landmark(agents[i]["goal_a"]["index"].get<int>()));
      }
      if (agents[i].contains("key_landmark")) {
        EXPECT_EQ(env.state().key_landmark, w.landmark(agents[i]["key_landmark"].get<int>()));
      }
    }
    for (int j = 0; j < w.num_landmarks(); ++j) {
      EXPECT_EQ(env.state().pos[w.landmark(j)].x, landmarks[j]["p_pos"][0].get<double>());
      EXPECT_EQ(env.state().pos[w.landmark(j)].y, landmarks[j]["p_pos"][1].get<double>());
      for (size_t k = 0; k < landmarks[j]["color"].size(); ++k) {
        EXPECT_EQ(env.state().color[w.landmark(j)][k], landmarks[j]["color"][k].get<double>());
      }
    }
  }
}

TEST_P(EnvScenarioTest, GetStateSetStateRoundTripsAnEpisode) {
  Env a(GetParam(), Defaults(GetParam()), 5);
  std::mt19937_64 rng(1);
  const auto act = [&](Env& e, std::mt19937_64& r) {
    for (const AgentSpec& s : e.spec().agents) e.SetDiscreteAction(s.index, r() % s.discrete_n);
    e.Step();
  };
  for (int t = 0; t < 7; ++t) act(a, rng);
  Env b(GetParam(), Defaults(GetParam()), 999);
  b.SetState(a.state());
  std::mt19937_64 rng_b = rng;
  for (int t = 0; t < 10; ++t) {
    act(a, rng);
    act(b, rng_b);
  }
  std::vector<float> oa(a.spec().total_obs_dim), ob(oa.size());
  a.ObserveAll(oa.data());
  b.ObserveAll(ob.data());
  EXPECT_EQ(oa, ob);
  EXPECT_EQ(std::vector<double>(a.rewards().begin(), a.rewards().end()),
            std::vector<double>(b.rewards().begin(), b.rewards().end()));
  EXPECT_EQ(a.steps(), b.steps());
}

INSTANTIATE_TEST_SUITE_P(AllScenarios, EnvScenarioTest, ::testing::ValuesIn(ScenarioNames()),
                         [](const auto& info) { return info.param; });

TEST(EnvTest, TruncatesAtMaxCycles) {
  ScenarioParams p = Defaults("simple");
  p.max_cycles = 3;
  Env env("simple", p, 0);
  for (int t = 0; t < 3; ++t) {
    EXPECT_FALSE(env.done());
    env.StepDiscrete(std::vector<int64_t>{0});
  }
  EXPECT_TRUE(env.truncated());
  EXPECT_FALSE(env.terminated());
  EXPECT_THROW(env.StepDiscrete(std::vector<int64_t>{0}), std::logic_error);
}

TEST(EnvTest, DefaultSizesMatchSpecTable) {
  // SPEC §6.10
  Env wc("simple_world_comm", Defaults("simple_world_comm"));
  ASSERT_EQ(wc.spec().num_agents(), 6);
  EXPECT_EQ(wc.spec().agents[0].obs_dim, 34);
  EXPECT_EQ(wc.spec().agents[0].discrete_n, 20);
  EXPECT_EQ(wc.spec().agents[0].continuous_dim, 9);
  EXPECT_EQ(wc.spec().agents[5].obs_dim, 28);
  Env ref("simple_reference", Defaults("simple_reference"));
  EXPECT_EQ(ref.spec().agents[0].discrete_n, 50);
  EXPECT_EQ(ref.spec().agents[0].continuous_dim, 15);
  ScenarioParams p = Defaults("simple_spread");
  p.n = 5;
  Env spread5("simple_spread", p);
  EXPECT_EQ(spread5.spec().agents[0].obs_dim, 30);
}

TEST(EnvTest, UnknownScenarioIsRejectedWithTheAllowedNames) {
  try {
    Env env("simple_spreadd", ScenarioParams{});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("simple_spreadd"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("simple_world_comm"), std::string::npos);
  }
}

TEST(EnvTest, OutOfRangeParametersAreRejected) {
  const auto expect_error = [](const std::string& scenario, const common::KeyValues& kv,
                               const std::string& needle) {
    try {
      ParseScenarioParams(scenario, kv);
      ADD_FAILURE() << "no exception for " << scenario;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error("simple_spread", {{"N", "0"}}, "N");
  expect_error("simple_spread", {{"local_ratio", "-0.1"}}, "local_ratio");
  expect_error("simple_spread", {{"local_ratio", "nan"}}, "local_ratio");
  expect_error("simple_reference", {{"local_ratio", "1.5"}}, "local_ratio");
  expect_error("simple_tag", {{"num_good", "0"}}, "num_good");
  expect_error("simple_tag", {{"num_obstacles", "-1"}}, "num_obstacles");
  expect_error("simple_world_comm", {{"num_food", "0"}}, "num_food");
  expect_error("simple", {{"max_cycles", "0"}}, "max_cycles");
  expect_error("simple", {{"N", "3"}}, "N");
  expect_error("simple_spread", {{"N", "three"}}, "three");
  expect_error("simple_spread", {{"continuous_actions", "maybe"}}, "continuous_actions");
  ScenarioParams p;
  p.n = 2;
  EXPECT_THROW(ResolveScenarioParams("simple_tag", p), std::invalid_argument);
}

TEST(EnvTest, BadActionsAreRejectedWithTheAllowedRange) {
  Env env("simple_spread", Defaults("simple_spread"));
  try {
    env.SetDiscreteAction(1, 5);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("agent_1"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("0..4"), std::string::npos);
  }
  EXPECT_THROW(env.SetDiscreteAction(0, -1), std::invalid_argument);
  EXPECT_THROW(env.SetDiscreteAction(3, 0), std::invalid_argument);
  EXPECT_THROW(env.StepDiscrete(std::vector<int64_t>{0, 0}), std::invalid_argument);
  EXPECT_THROW(env.SetContinuousAction(0, std::vector<double>{0, 0, 0, 0}), std::invalid_argument);
  EXPECT_THROW(env.SetContinuousAction(
                   0, std::vector<double>{0, std::numeric_limits<double>::quiet_NaN(), 0, 0, 0}),
               std::invalid_argument);
  EXPECT_THROW(env.SetContinuousAction(
                   0, std::vector<double>{0, std::numeric_limits<double>::infinity(), 0, 0, 0}),
               std::invalid_argument);
  // an agent without an action this step
  env.SetDiscreteAction(0, 1);
  EXPECT_THROW(env.Step(), std::logic_error);
}

TEST(EnvTest, ContinuousActionsAreClippedToTheBox) {
  Env a("simple", Defaults("simple", true), 1);
  Env b("simple", Defaults("simple", true), 1);
  a.SetContinuousAction(0, std::vector<double>{0, -3, 7, 0, 0.5});
  b.SetContinuousAction(0, std::vector<double>{0, 0, 1, 0, 0.5});
  EXPECT_EQ(a.last_actions().u[0].x, 5.0);
  EXPECT_EQ(a.last_actions().u[0].x, b.last_actions().u[0].x);
  EXPECT_EQ(a.last_actions().u[0].y, 2.5);
}

TEST(EnvTest, SetStateRejectsMismatchedOrNonFiniteStates) {
  Env env("simple_reference", Defaults("simple_reference"));
  WorldState s = env.state();
  s.pos.pop_back();
  EXPECT_THROW(env.SetState(s), std::invalid_argument);
  s = env.state();
  s.vel[0].x = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(env.SetState(s), std::invalid_argument);
  s = env.state();
  s.goal_b[0] = 0;  // an agent, but goal_b must be a landmark
  EXPECT_THROW(env.SetState(s), std::invalid_argument);
  s = env.state();
  s.comm.push_back(0.0);
  EXPECT_THROW(env.SetState(s), std::invalid_argument);
}

TEST(EnvTest, NonFiniteStateTerminatesTheEpisode) {
  // coincident centres of two colliding agents divide by a zero distance (SPEC §2.3)
  Env env("simple_spread", Defaults("simple_spread"));
  WorldState s = env.state();
  s.pos[1] = s.pos[0];
  env.SetState(s);
  env.StepDiscrete(std::vector<int64_t>{0, 0, 0});
  EXPECT_TRUE(env.terminated());
  EXPECT_TRUE(env.done());
  EXPECT_EQ(env.nonfinite_count(), 1);
}

TEST(VecEnvTest, AutoResetKeepsFinalObservationAndContinuesTheStream) {
  ScenarioParams p = Defaults("simple");
  p.max_cycles = 2;
  VecEnv vec("simple", p, 2, 40);
  Env ref("simple", p, 41);  // env 1 uses seed + 1
  std::vector<int64_t> actions{2, 2};
  vec.StepDiscrete(actions);
  ref.StepDiscrete(std::vector<int64_t>{2});
  EXPECT_FALSE(vec.dones()[1]);
  vec.StepDiscrete(actions);
  ref.StepDiscrete(std::vector<int64_t>{2});
  ASSERT_TRUE(vec.dones()[1]);
  EXPECT_TRUE(vec.truncated()[1]);
  std::vector<float> final_obs(4);
  ref.ObserveAll(final_obs.data());
  EXPECT_EQ(std::vector<float>(vec.final_obs().begin() + 4, vec.final_obs().begin() + 8), final_obs);
  EXPECT_EQ(vec.rewards()[1], ref.rewards()[0]);
  ref.Reset();  // unseeded: continues the stream
  std::vector<float> new_obs(4);
  ref.ObserveAll(new_obs.data());
  EXPECT_EQ(std::vector<float>(vec.obs().begin() + 4, vec.obs().begin() + 8), new_obs);
  EXPECT_EQ(vec.episodes_completed(), 2);
}

TEST(VecEnvTest, RejectsWrongActionCountsAndEnvCounts) {
  VecEnv vec("simple_tag", Defaults("simple_tag"), 3, 0);
  EXPECT_THROW(vec.StepDiscrete(std::vector<int64_t>(11, 0)), std::invalid_argument);
  EXPECT_THROW(vec.StepContinuous(std::vector<double>(10, 0.0)), std::invalid_argument);
  EXPECT_THROW(VecEnv("simple", Defaults("simple"), 0, 0), std::invalid_argument);
}

}  // namespace
}  // namespace macmappo::actor::env
