// Macro-action accounting, asynchrony, cost channel and terminal flush.
#include "actor/macro/macro_env.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <random>

namespace macmappo::actor::macro {
namespace {

using common::EndReason;
using common::HeadKind;
using common::HeadMeaning;
using common::MacroTransition;

env::ScenarioParams Params(const std::string& scenario, bool continuous = false) {
  env::ScenarioParams p;
  p.continuous_actions = continuous;
  return env::ResolveScenarioParams(scenario, p);
}

// A random policy over the task's heads.
void DecideRandomly(MacroEnv& e, std::mt19937_64& rng) {
  for (int i : e.deciding()) {
    std::vector<float> a;
    for (const auto& h : e.task().agents[i].heads) {
      if (h.kind == HeadKind::kCategorical) {
        a.push_back(static_cast<float>(rng() % h.size));
      } else {
        for (int d = 0; d < h.size; ++d) a.push_back(std::uniform_real_distribution<float>(-1.2f, 1.2f)(rng));
      }
    }
    e.SetAction(i, a);
  }
}

struct Recorded {
  std::vector<MacroTransition> transitions;
  std::map<int64_t, std::vector<std::vector<double>>> rewards, costs, env_rewards;  // [episode][t][agent]
  std::vector<EpisodeStats> episodes;
};

Recorded RunEpisodes(const std::string& scenario, const MacroConfig& config, int episodes, uint64_t seed,
             bool continuous = false) {
  MacroEnv e(scenario, Params(scenario, continuous), config, seed);
  Recorded rec;
  e.set_step_observer([&](const StepRecord& s) {
    rec.rewards[s.episode_id].emplace_back(s.rewards.begin(), s.rewards.end());
    rec.costs[s.episode_id].emplace_back(s.costs.begin(), s.costs.end());
    rec.env_rewards[s.episode_id].emplace_back(s.env_rewards.begin(), s.env_rewards.end());
    EXPECT_EQ(static_cast<int>(rec.rewards[s.episode_id].size()) - 1, s.t);
  });
  std::mt19937_64 rng(seed);
  common::TransitionBatch batch;
  while (static_cast<int>(rec.episodes.size()) < episodes) {
    DecideRandomly(e, rng);
    batch.Clear();
    const AdvanceResult r = e.Advance(batch);
    for (const MacroTransition& t : batch) rec.transitions.push_back(t);
    if (r.episode_ended) rec.episodes.push_back(e.last_episode());
  }
  return rec;
}

struct ModeCase {
  std::string scenario;
  std::string mode;  // async, sync, primitive, primitive_continuous, pd
};

// How gtest names a case in its listing and messages (not the raw bytes of the struct).
void PrintTo(const ModeCase& c, std::ostream* os) { *os << c.scenario << "/" << c.mode; }

class MacroAccountingTest : public ::testing::TestWithParam<ModeCase> {};

MacroConfig ConfigFor(const std::string& mode) {
  MacroConfig c;
  c.sync = mode == "sync";
  c.primitive = mode == "primitive" || mode == "primitive_continuous";
  if (mode == "pd" || mode == "pd_avoid") c.controller = ControllerKind::kPdContinuous;
  if (mode == "pd_avoid") c.avoid_radius = 0.2;
  if (mode == "min_time_avoid") {
    c.controller = ControllerKind::kMinTime;
    c.avoid_radius = 0.2;
  }
  if (mode == "greedy") c.controller = ControllerKind::kGreedyDiscrete;
  if (mode == "extras") c.observe_waypoints = c.observe_time = ObserveExtra::kOn;
  if (mode == "critic_extras") c.observe_waypoints = c.observe_time = ObserveExtra::kCritic;
  if (mode == "learned_duration") c.learned_duration = true;
  if (mode == "stagger") c.stagger_start = true;
  if (mode == "comm_categorical") c.comm_categorical = true;
  if (mode == "decision_cost") c.decision_cost = 0.25;
  if (mode == "events") {  // event-driven termination on both conditions
    c.end_on_comm_change = true;
    c.end_on_teammate_waypoint = 0.2;
  }
  c.gamma = 0.97;
  return c;
}

TEST_P(MacroAccountingTest, TransitionsTileEachEpisodeAndCarryExactSums) {
  const ModeCase& mc = GetParam();
  const MacroConfig config = ConfigFor(mc.mode);
  const Recorded rec = RunEpisodes(mc.scenario, config, 12, 5, mc.mode == "primitive_continuous");
  const int n = static_cast<int>(rec.episodes.front().returns.size());
  // group by (episode, agent) in emission order
  std::map<std::pair<int64_t, int>, std::vector<const MacroTransition*>> by;
  for (const MacroTransition& t : rec.transitions) by[{t.episode_id, t.agent}].push_back(&t);
  for (const EpisodeStats& ep : rec.episodes) {
    const auto& rewards = rec.rewards.at(ep.episode_id);
    const auto& costs = rec.costs.at(ep.episode_id);
    ASSERT_EQ(static_cast<int>(rewards.size()), ep.length);
    for (int i = 0; i < n; ++i) {
      const auto& ts = by[{ep.episode_id, i}];
      ASSERT_FALSE(ts.empty());
      EXPECT_EQ(static_cast<int>(ts.size()), ep.macro_actions[i]) << "macro-action count metric";
      int t0 = 0;
      double total_r = 0.0, total_c = 0.0, step_total_r = 0.0, step_total_c = 0.0;
      for (size_t k = 0; k < ts.size(); ++k) {
        const MacroTransition& t = *ts[k];
        // contiguous tiling, sequence numbers, exactly one final transition
        EXPECT_EQ(t.seq, static_cast<int>(k));
        EXPECT_EQ(t.start_t, t0);
        EXPECT_GE(t.duration, 1);
        EXPECT_EQ(t.done(), k + 1 == ts.size());
        // sums over its own steps, in step order: exact
        double r = 0.0, ru = 0.0, c = 0.0, cu = 0.0, g = 1.0;
        for (int s = t.start_t; s < t.start_t + t.duration; ++s) {
          r += g * rewards[s][i];
          ru += rewards[s][i];
          c += g * costs[s][i];
          cu += costs[s][i];
          g *= config.gamma;
        }
        EXPECT_EQ(t.reward, r);
        EXPECT_EQ(t.reward_undiscounted, ru);
        EXPECT_EQ(t.cost, c);
        EXPECT_EQ(t.cost_undiscounted, cu);
        EXPECT_EQ(t.gamma_pow, g);
        EXPECT_DOUBLE_EQ(t.gamma_pow, std::pow(config.gamma, t.duration));
        if (config.primitive) {
          EXPECT_EQ(t.duration, 1);
        }
        total_r += t.reward_undiscounted;
        total_c += t.cost_undiscounted;
        t0 += t.duration;
      }
      for (int s = 0; s < ep.length; ++s) {
        step_total_r += rewards[s][i];
        step_total_c += costs[s][i];
      }
      // durations sum to the episode length; totals agree (association order differs)
      EXPECT_EQ(t0, ep.length);
      EXPECT_NEAR(total_r, step_total_r, 1e-9 * (1.0 + std::abs(step_total_r)));
      EXPECT_NEAR(total_c, step_total_c, 1e-9);
      EXPECT_NEAR(ep.returns[i], step_total_r, 1e-9 * (1.0 + std::abs(step_total_r)));
      EXPECT_TRUE(ts.back()->truncated) << "the final transition carries the truncated flag";
    }
  }
}

std::vector<ModeCase> AllCases() {
  std::vector<ModeCase> cases;
  for (const std::string& s : env::ScenarioNames()) {
    for (const char* m : {"async", "sync", "primitive", "primitive_continuous", "pd", "pd_avoid", "min_time_avoid", "greedy", "extras", "critic_extras", "events", "learned_duration", "stagger", "comm_categorical", "decision_cost"}) {
      cases.push_back({s, m});
    }
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(AllScenariosAndModes, MacroAccountingTest, ::testing::ValuesIn(AllCases()),
                         [](const auto& info) { return info.param.scenario + "_" + info.param.mode; });

// Every agent's transitions stitch into one trajectory of states: transition k starts in the
// state where transition k-1 ended, and each ends in the joint observation the env shows at
// start_t + duration, the last one in the final observation before the reset. The expected
// states come from the plain env after every primitive step (the step observer), not from the
// macro layer's own bookkeeping.
class MacroStitchingTest : public ::testing::TestWithParam<ModeCase> {};

TEST_P(MacroStitchingTest, EachTransitionEndsInTheStateTheNextOneStartsFrom) {
  const ModeCase& mc = GetParam();
  MacroConfig config;
  config.sync = mc.mode == "sync";
  MacroEnv e(mc.scenario, Params(mc.scenario), config, 11);
  const common::TaskSpec& task = e.task();
  ASSERT_EQ(task.state_dim, e.env().spec().total_obs_dim) << "no extras: the state is the joint observation";
  // the env's joint observation after step t (= at t + 1), per episode
  std::map<int64_t, std::map<int, std::vector<float>>> seen;
  e.set_step_observer([&](const StepRecord& s) {
    std::vector<float> obs(static_cast<size_t>(task.state_dim));
    e.env().ObserveAll(obs.data());
    seen[s.episode_id][s.t + 1] = std::move(obs);
  });
  std::map<std::pair<int64_t, int>, std::vector<MacroTransition>> by;  // (episode, agent)
  std::map<int64_t, std::vector<float>> first_state;                   // at t = 0
  std::map<int64_t, int> lengths;
  std::mt19937_64 rng(3);
  common::TransitionBatch batch;
  while (lengths.size() < 4) {
    if (first_state.count(e.episode_id()) == 0) first_state[e.episode_id()].assign(e.state().begin(), e.state().end());
    const int64_t episode = e.episode_id();
    DecideRandomly(e, rng);
    batch.Clear();
    const AdvanceResult r = e.Advance(batch);
    for (const MacroTransition& t : batch) by[{t.episode_id, t.agent}].push_back(t);
    if (r.episode_ended) lengths[episode] = e.last_episode().length;
  }
  for (const auto& [episode, length] : lengths) {
    for (int i = 0; i < task.num_agents(); ++i) {
      const std::vector<MacroTransition>& ts = by[{episode, i}];
      ASSERT_FALSE(ts.empty());
      const int off = task.agents[i].obs_offset, dim = task.agents[i].obs_dim;
      std::vector<float> expected_state = first_state.at(episode);
      for (size_t k = 0; k < ts.size(); ++k) {
        const MacroTransition& t = ts[k];
        SCOPED_TRACE("episode " + std::to_string(episode) + " agent " + std::to_string(i) + " transition " +
                     std::to_string(k));
        // it starts where the previous one ended (the reset's observation for the first)
        EXPECT_EQ(t.state, expected_state);
        EXPECT_EQ(t.obs, std::vector<float>(expected_state.begin() + off, expected_state.begin() + off + dim));
        // it ends in what the env showed at start_t + duration
        const int end_t = t.start_t + t.duration;
        ASSERT_EQ(seen[episode].count(end_t), 1u) << "step " << end_t;
        const std::vector<float>& at_end = seen[episode].at(end_t);
        EXPECT_EQ(t.next_state, at_end);
        EXPECT_EQ(t.next_obs, std::vector<float>(at_end.begin() + off, at_end.begin() + off + dim));
        expected_state = t.next_state;
      }
      // the last one ends at the episode's end, in the final observation before the reset
      EXPECT_EQ(ts.back().start_t + ts.back().duration, length);
      EXPECT_EQ(ts.back().next_state, seen[episode].at(length));
      EXPECT_TRUE(ts.back().done());
    }
  }
}

std::vector<ModeCase> StitchingCases() {
  std::vector<ModeCase> cases;
  for (const std::string& s : env::ScenarioNames()) {
    for (const char* m : {"async", "sync"}) cases.push_back({s, m});
  }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(AllScenariosBothSyncModes, MacroStitchingTest, ::testing::ValuesIn(StitchingCases()),
                         [](const auto& info) { return info.param.scenario + "_" + info.param.mode; });

class MacroScenarioTest : public ::testing::TestWithParam<std::string> {};

TEST_P(MacroScenarioTest, PrimitiveWithCollisionsInRewardEqualsThePlainEnv) {
  MacroConfig c;
  c.primitive = true;
  c.collision_in_reward = true;
  const Recorded rec = RunEpisodes(GetParam(), c, 4, 9);
  for (const auto& [ep, steps] : rec.rewards) {
    EXPECT_EQ(steps, rec.env_rewards.at(ep));
  }
  for (const MacroTransition& t : rec.transitions) {
    EXPECT_EQ(t.reward, rec.env_rewards.at(t.episode_id)[t.start_t][t.agent]);
  }
}

TEST_P(MacroScenarioTest, SyncModeNeverEndsMacroActionsAtDifferentSteps) {
  MacroConfig c;
  c.sync = true;
  const Recorded rec = RunEpisodes(GetParam(), c, 6, 3);
  std::map<std::pair<int64_t, int>, std::vector<int>> durations;  // (episode, start_t) -> taus
  for (const MacroTransition& t : rec.transitions) durations[{t.episode_id, t.start_t}].push_back(t.duration);
  for (const auto& [key, taus] : durations) {
    EXPECT_EQ(static_cast<int>(taus.size()), static_cast<int>(rec.episodes.front().returns.size()));
    for (int tau : taus) EXPECT_EQ(tau, taus.front());
  }
}

INSTANTIATE_TEST_SUITE_P(AllScenarios, MacroScenarioTest, ::testing::ValuesIn(env::ScenarioNames()),
                         [](const auto& info) { return info.param; });

// simple_spread with the agents far apart at rest: (0, 0), (0.8, 0.8), (-0.8, -0.8)
MacroEnv CraftedSpread(bool sync, MacroConfig c = {}) {
  c.sync = sync;
  MacroEnv e("simple_spread", Params("simple_spread"), c, 0);
  env::WorldState s = e.env().state();
  s.pos[0] = {0.0, 0.0};
  s.pos[1] = {0.8, 0.8};
  s.pos[2] = {-0.8, -0.8};
  e.ResetToState(s);
  return e;
}

// First macro-actions on CraftedSpread: agent 0 targets its own position (reached after one
// step), agents 1 and 2 cross the arena to (-0.8, 0.8) and (0.8, -0.8) (absolute waypoints: the
// target is the float action widened to double); one Advance.
void AdvanceStayAndCross(MacroEnv& e, common::TransitionBatch& out) {
  e.SetAction(0, std::vector<float>{0.0f, 0.0f});
  e.SetAction(1, std::vector<float>{-0.8f, 0.8f});
  e.SetAction(2, std::vector<float>{0.8f, -0.8f});
  e.Advance(out);
}

// reach_tolerance=0: agent 0, on its waypoint from the start, holds it for max_macro_steps like
// the crossing agents (with the default tolerance it ends after one step, as above).
TEST(MacroEnvTest, AZeroReachToleranceHoldsEveryWaypointForMaxMacroSteps) {
  for (const char* controller : {"pd_continuous", "min_time"}) {
    MacroConfig c;
    common::KeyValues kv = {{"controller", controller}, {"reach_tolerance", "0"}, {"max_macro_steps", "4"}};
    ApplyMacroOverrides(kv, c);
    EXPECT_EQ(c.reach_tolerance, 0.0);
    MacroEnv e = CraftedSpread(false, c);
    common::TransitionBatch out;
    AdvanceStayAndCross(e, out);
    ASSERT_EQ(out.size(), 3u) << controller;
    for (const auto& t : out) {
      EXPECT_EQ(t.reason, EndReason::kTimedOut) << controller << " agent " << t.agent;
      EXPECT_EQ(t.duration, 4) << controller << " agent " << t.agent;
    }
    MacroConfig d;
    common::KeyValues dk = {{"controller", controller}, {"max_macro_steps", "4"}};
    ApplyMacroOverrides(dk, d);
    MacroEnv f = CraftedSpread(false, d);
    out.Clear();
    AdvanceStayAndCross(f, out);
    ASSERT_EQ(out.size(), 1u) << controller;
    EXPECT_EQ(out[0].reason, EndReason::kReached) << controller;
    EXPECT_EQ(out[0].duration, 1) << controller;
  }
  MacroConfig bad;
  common::KeyValues negative = {{"reach_tolerance", "-0.1"}};
  EXPECT_THROW(ApplyMacroOverrides(negative, bad), std::invalid_argument);
}

// stagger_start: with 4-step macro-actions that never end early, agents 0, 1, 2 hold their first
// ones 4, 3, 2 steps and every later one 4 (the last cut by the episode end); without it every
// agent re-plans at steps 4, 8, ...
TEST(MacroEnvTest, AStaggeredStartOffsetsTheAgentsFirstDecisionsByOneStepEach) {
  for (const bool stagger : {false, true}) {
    MacroConfig c;
    common::KeyValues kv = {{"controller", "pd_continuous"}, {"reach_tolerance", "0"}, {"max_macro_steps", "4"},
                            {"stagger_start", stagger ? "true" : "false"}};
    ApplyMacroOverrides(kv, c);
    EXPECT_EQ(c.stagger_start, stagger);
    EXPECT_EQ(MacroConfigToKeyValues(c).at("stagger_start"), stagger ? "true" : "false");
    MacroEnv e("simple_spread", Params("simple_spread"), c, 3);
    std::vector<std::vector<int>> durations(3), starts(3);
    common::TransitionBatch out;
    bool ended = false;
    for (int round = 0; round < 100 && !ended; ++round) {
      for (int i : e.deciding()) e.SetAction(i, std::vector<float>{0.3f, -0.2f});
      out.Clear();
      ended = e.Advance(out).episode_ended;
      for (const auto& t : out) {
        durations[t.agent].push_back(t.duration);
        starts[t.agent].push_back(t.start_t);
      }
    }
    ASSERT_TRUE(ended);
    for (int i = 0; i < 3; ++i) {
      SCOPED_TRACE("stagger " + std::to_string(stagger) + " agent " + std::to_string(i));
      const int first = stagger ? 4 - i : 4;
      ASSERT_FALSE(durations[i].empty());
      EXPECT_EQ(durations[i].front(), first);
      int t = 0;
      for (size_t k = 0; k < durations[i].size(); ++k) {
        EXPECT_EQ(starts[i][k], t);
        if (k > 0 && k + 1 < durations[i].size()) {
          EXPECT_EQ(durations[i][k], 4);
        }
        t += durations[i][k];
      }
      EXPECT_EQ(t, 25);  // they tile the episode
    }
  }
  MacroConfig p;
  common::KeyValues primitive = {{"mode", "primitive"}, {"stagger_start", "true"}};
  EXPECT_THROW(ApplyMacroOverrides(primitive, p), std::invalid_argument);
}

// end_on_teammate_waypoint: on CraftedSpread agent 0 reaches its own position after one step and
// re-plans 1.6 away; the crossing agents 1 and 2 (teammates, in the middle of 10-step
// macro-actions) end at the next step with reason "event", their durations following what they
// ran. Without the key they run on; a re-plan within the threshold ends nothing.
TEST(MacroEnvTest, ATeammatesFarReplanEndsTheOthersMacroActionsWhenAsked) {
  for (const double threshold : {0.0, 0.5, 2.0}) {
    MacroConfig c;
    c.max_macro_steps = 10;
    c.end_on_teammate_waypoint = threshold;
    MacroEnv e = CraftedSpread(false, c);
    common::TransitionBatch out;
    AdvanceStayAndCross(e, out);
    ASSERT_EQ(out.size(), 1u);
    ASSERT_EQ(out[0].agent, 0);
    // agent 0 re-plans from (0, 0) to (0.8, 0.8) + ... : 1.13 away from its old waypoint
    e.SetAction(0, std::vector<float>{0.8f, 0.8f});
    out.Clear();
    e.Advance(out);
    ASSERT_GE(out.size(), 1u);
    SCOPED_TRACE("threshold " + std::to_string(threshold));
    if (threshold == 0.5) {
      ASSERT_EQ(out.size(), 2u) << "both crossing agents end, agent 0 runs on";
      for (const auto& t : out) {
        EXPECT_NE(t.agent, 0);
        EXPECT_EQ(t.reason, EndReason::kEvent);
        EXPECT_EQ(t.start_t, 0);
        EXPECT_EQ(t.duration, 2) << "one step before the re-plan, one after";
        EXPECT_DOUBLE_EQ(t.gamma_pow, std::pow(c.gamma, 2));
      }
    } else {
      for (const auto& t : out) EXPECT_NE(t.reason, EndReason::kEvent) << "agent " << t.agent;
    }
  }
}

// end_on_comm_change: the listener of simple_speaker_listener, on a long macro-action, ends with
// reason "event" when what it hears changes: the speaker's first word (silence -> symbol 0), and
// later its switch to symbol 2; a speaker that repeats its symbol ends nothing. Without the key
// the listener runs on through all of it.
TEST(MacroEnvTest, AHeardCommChangeEndsTheListenersMacroActionWhenAsked) {
  for (const bool on : {false, true}) {
    SCOPED_TRACE(on ? "end_on_comm_change" : "off");
    MacroConfig c;
    c.max_macro_steps = 12;
    c.comm_hold_steps = 3;
    c.end_on_comm_change = on;
    MacroEnv e("simple_speaker_listener", Params("simple_speaker_listener"), c, 2);
    ASSERT_EQ(e.deciding(), (std::vector<int>{0, 1}));
    const env::Vec2 pos = e.env().state().pos[1];
    const std::vector<float> corner = {pos.x > 0 ? -1.0f : 1.0f, pos.y > 0 ? -1.0f : 1.0f};  // far away
    common::TransitionBatch out;
    const auto listener = [&]() { return std::find_if(out.begin(), out.end(), [](const MacroTransition& t) { return t.agent == 1; }); };
    // the speaker says symbol 0 (c = -1) for 3 steps; the listener heads for the far corner
    e.SetAction(0, std::vector<float>{-1.0f});
    e.SetAction(1, corner);
    e.Advance(out);
    if (on) {
      // its first word is news: the listener ends after step 1 and re-plans
      ASSERT_NE(listener(), out.end());
      EXPECT_EQ(listener()->reason, EndReason::kEvent);
      EXPECT_EQ(listener()->duration, 1);
      e.SetAction(1, corner);
      out.Clear();
      e.Advance(out);
    }
    ASSERT_EQ(e.deciding(), std::vector<int>{0}) << "the speaker's hold ended after step 3";
    EXPECT_EQ(listener(), out.end());
    // the same symbol again: nothing the listener hears changes
    e.SetAction(0, std::vector<float>{-1.0f});
    out.Clear();
    e.Advance(out);
    ASSERT_EQ(e.deciding(), std::vector<int>{0}) << "the speaker's second hold ended after step 6";
    EXPECT_EQ(listener(), out.end());
    // symbol 2 (c = 1): the comm state changes at step 7
    e.SetAction(0, std::vector<float>{1.0f});
    out.Clear();
    e.Advance(out);
    if (on) {
      ASSERT_NE(listener(), out.end());
      EXPECT_EQ(listener()->reason, EndReason::kEvent);
      EXPECT_EQ(listener()->start_t, 1);
      EXPECT_EQ(listener()->duration, 6);
    } else {
      EXPECT_EQ(listener(), out.end()) << "the listener runs on";
    }
  }
}

// learned_duration: a "duration" head after each moving agent's waypoint sets its macro-action's
// cap, 1 + round((d + 1) / 2 (max_macro_steps - 1)): on CraftedSpread the crossing agent 1 with
// d = -1 stops after one step (timed_out), agent 2 with d = 0 after 1 + round(3.5) = 5 steps of
// its long crossing, and gamma^tau follows each realized length.
TEST(MacroEnvTest, ALearnedDurationSetsEachMacroActionsCap) {
  MacroConfig c;
  c.max_macro_steps = 8;
  c.learned_duration = true;
  MacroEnv e = CraftedSpread(false, c);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(e.task().agents[i].heads.size(), 2u);
    EXPECT_EQ(e.task().agents[i].heads[1].meaning, common::HeadMeaning::kDuration);
    EXPECT_EQ(e.task().agents[i].action_dim(), 3);
  }
  e.SetAction(0, std::vector<float>{0.0f, 0.0f, 1.0f});    // stays: reached after one step
  e.SetAction(1, std::vector<float>{-0.8f, 0.8f, -1.0f});  // crosses, cap 1
  e.SetAction(2, std::vector<float>{0.8f, -0.8f, 0.0f});   // crosses, cap 5
  common::TransitionBatch out;
  e.Advance(out);
  ASSERT_EQ(out.size(), 2u);
  for (const auto& t : out) {
    EXPECT_EQ(t.duration, 1);
    EXPECT_EQ(t.reason, t.agent == 0 ? EndReason::kReached : EndReason::kTimedOut) << "agent " << t.agent;
  }
  // agents 0 and 1 go on with caps 8; agent 2 ends at its cap of 5
  e.SetAction(0, std::vector<float>{0.0f, 0.0f, 1.0f});
  e.SetAction(1, std::vector<float>{-0.8f, 0.8f, 1.0f});
  for (int guard = 0; guard < 10; ++guard) {
    out.Clear();
    e.Advance(out);
    const auto two = std::find_if(out.begin(), out.end(), [](const MacroTransition& t) { return t.agent == 2; });
    if (two != out.end()) {
      EXPECT_EQ(two->duration, 5);
      EXPECT_EQ(two->reason, EndReason::kTimedOut);
      EXPECT_DOUBLE_EQ(two->gamma_pow, std::pow(c.gamma, 5));
      return;
    }
    for (int i : e.deciding()) e.SetAction(i, std::vector<float>{0.0f, 0.0f, 1.0f});
  }
  FAIL() << "agent 2's macro-action never ended";
}

// The key is refused where it cannot apply.
TEST(MacroConfigTest, LearnedDurationNeedsMacroMode) {
  MacroConfig c;
  c.primitive = true;
  c.learned_duration = true;
  try {
    c.Validate();
    FAIL() << "accepted learned_duration in primitive mode";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("learned_duration=false"), std::string::npos) << e.what();
  }
}

// comm_head=categorical: a speaking agent's comm head is a Categorical over the dim_c symbols and
// the index it picks is the symbol it holds, which the env puts in its comm state (one-hot) and
// the listener hears; the Gaussian comm value's bins are not used.
TEST(MacroEnvTest, ACategoricalCommHeadSaysTheSymbolItPicks) {
  MacroConfig c;
  c.comm_categorical = true;
  c.comm_hold_steps = 2;
  MacroEnv e("simple_speaker_listener", Params("simple_speaker_listener"), c, 4);
  const common::AgentTaskSpec& speaker = e.task().agents[0];
  ASSERT_EQ(speaker.heads.size(), 1u);
  EXPECT_EQ(speaker.heads[0].kind, common::HeadKind::kCategorical);
  EXPECT_EQ(speaker.heads[0].meaning, common::HeadMeaning::kComm);
  EXPECT_EQ(speaker.heads[0].size, 3);
  EXPECT_EQ(speaker.action_dim(), 1);
  EXPECT_EQ(e.task().agents[1].heads[0].kind, common::HeadKind::kGaussian) << "the listener's waypoint";
  for (const int symbol : {2, 0, 1}) {
    const auto decides = [&](int i) { return std::find(e.deciding().begin(), e.deciding().end(), i) != e.deciding().end(); };
    ASSERT_TRUE(decides(0));
    e.SetAction(0, std::vector<float>{static_cast<float>(symbol)});
    common::TransitionBatch out;
    for (int guard = 0; guard < 4; ++guard) {  // until the speaker's hold of 2 steps ends
      if (decides(1)) e.SetAction(1, std::vector<float>{0.0f, 0.0f});
      e.Advance(out);
      if (decides(0)) break;
    }
    ASSERT_TRUE(decides(0)) << "the speaker's hold did not end";
    EXPECT_EQ(e.comm_symbol(0), symbol);
    const std::vector<double>& comm = e.env().state().comm;
    const size_t dim = comm.size() / 2;
    for (size_t d = 0; d < dim; ++d) EXPECT_EQ(comm[d], d == static_cast<size_t>(symbol) ? 1.0 : 0.0) << "symbol " << symbol;
    const auto spoke = std::find_if(out.begin(), out.end(), [](const MacroTransition& t) { return t.agent == 0; });
    ASSERT_NE(spoke, out.end());
    EXPECT_EQ(spoke->action, std::vector<float>{static_cast<float>(symbol)});
    EXPECT_EQ(spoke->duration, 2);
  }
  for (const float bad : {3.0f, -1.0f, 0.5f}) {
    try {
      e.SetAction(0, std::vector<float>{bad});
      FAIL() << "accepted comm index " << bad;
    } catch (const std::invalid_argument& x) {
      EXPECT_NE(std::string(x.what()).find("allowed: integers 0..2"), std::string::npos) << x.what();
    }
  }
}

// decision_cost: on CraftedSpread with the same actions, every macro-action's reward is the one
// without the cost less the cost at its first step (gamma^0: the discounted sum too), and the
// env's own returns are untouched.
TEST(MacroEnvTest, ADecisionCostIsPaidAtEachMacroActionsFirstStep) {
  MacroConfig charged;
  charged.decision_cost = 0.5;
  MacroEnv plain = CraftedSpread(false), paid = CraftedSpread(false, charged);
  std::vector<MacroTransition> a, b;
  for (int round = 0; round < 6; ++round) {
    common::TransitionBatch oa, ob;
    if (round == 0) {
      AdvanceStayAndCross(plain, oa);
      AdvanceStayAndCross(paid, ob);
    } else {
      ASSERT_EQ(plain.deciding(), paid.deciding());
      for (int i : plain.deciding()) {
        const std::vector<float> w = {0.1f * static_cast<float>(round), -0.2f};
        plain.SetAction(i, w);
        paid.SetAction(i, w);
      }
      plain.Advance(oa);
      paid.Advance(ob);
    }
    a.insert(a.end(), oa.begin(), oa.end());
    b.insert(b.end(), ob.begin(), ob.end());
  }
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GE(a.size(), 6u);
  for (size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(a[k].agent, b[k].agent);
    ASSERT_EQ(a[k].duration, b[k].duration);
    EXPECT_NEAR(b[k].reward_undiscounted, a[k].reward_undiscounted - 0.5, 1e-12) << "transition " << k;
    EXPECT_NEAR(b[k].reward, a[k].reward - 0.5, 1e-12) << "transition " << k;
  }
  EXPECT_EQ(plain.env().global_reward(), paid.env().global_reward());
}

TEST(MacroConfigTest, DecisionCostParsesAndNeedsMacroMode) {
  common::KeyValues kv = {{"decision_cost", "0.1"}};
  MacroConfig c;
  ApplyMacroOverrides(kv, c);
  EXPECT_DOUBLE_EQ(c.decision_cost, 0.1);
  for (const char* bad : {"-1", "nan", "x"}) {
    kv = {{"decision_cost", bad}};
    MacroConfig d;
    EXPECT_THROW(ApplyMacroOverrides(kv, d), std::invalid_argument) << bad;
  }
  kv = {{"decision_cost", "0.1"}, {"mode", "primitive"}};
  try {
    MacroConfig p;
    ApplyMacroOverrides(kv, p);
    FAIL() << "accepted decision_cost in primitive mode";
  } catch (const std::invalid_argument& x) {
    EXPECT_NE(std::string(x.what()).find("decision_cost=0"), std::string::npos) << x.what();
  }
}

TEST(MacroConfigTest, CommHeadParsesAndNeedsMacroMode) {
  common::KeyValues kv = {{"comm_head", "categorical"}};
  MacroConfig c;
  ApplyMacroOverrides(kv, c);
  EXPECT_TRUE(c.comm_categorical);
  EXPECT_EQ(MacroConfigToKeyValues(c).at("comm_head"), "categorical");
  kv = {{"comm_head", "softmax"}};
  try {
    ApplyMacroOverrides(kv, c);
    FAIL() << "accepted comm_head=softmax";
  } catch (const std::invalid_argument& x) {
    EXPECT_NE(std::string(x.what()).find("comm_head"), std::string::npos) << x.what();
    EXPECT_NE(std::string(x.what()).find("categorical"), std::string::npos) << x.what();
  }
  kv = {{"comm_head", "categorical"}, {"mode", "primitive"}};
  try {
    MacroConfig p;
    ApplyMacroOverrides(kv, p);
    FAIL() << "accepted comm_head=categorical in primitive mode";
  } catch (const std::invalid_argument& x) {
    EXPECT_NE(std::string(x.what()).find("comm_head=gaussian"), std::string::npos) << x.what();
  }
}

TEST(MacroEnvTest, AsyncAgentsEndAtDifferentStepsOnACraftedState) {
  for (bool sync : {false, true}) {
    MacroEnv e = CraftedSpread(sync);
    common::TransitionBatch out;
    AdvanceStayAndCross(e, out);
    if (!sync) {
      ASSERT_EQ(out.size(), 1u);
      EXPECT_EQ(out[0].agent, 0);
      EXPECT_EQ(out[0].duration, 1);
      EXPECT_EQ(out[0].reason, EndReason::kReached);
      EXPECT_EQ(e.deciding(), std::vector<int>{0});
      // the others keep running while agent 0 decides again
      e.SetAction(0, std::vector<float>{0.0f, 0.0f});
      out.Clear();
      e.Advance(out);
      ASSERT_GE(out.size(), 1u);
      EXPECT_EQ(out[0].start_t, 1);
    } else {
      ASSERT_EQ(out.size(), 3u);
      for (const auto& t : out) EXPECT_EQ(t.duration, out[0].duration);
      EXPECT_GT(out[0].duration, 1);
      EXPECT_EQ(out[0].reason, EndReason::kReached);
    }
  }
}

TEST(MacroEnvTest, ObservedWaypointsAndTimeFollowTheOtherAgentsMacroActions) {
  MacroConfig c;
  c.observe_waypoints = ObserveExtra::kOn;
  c.observe_time = ObserveExtra::kOn;
  MacroEnv e = CraftedSpread(false, c);
  const env::EnvSpec& spec = e.env().spec();
  // layout: env observation (18), 2 others x [running, dx, dy, steps left], time left
  ASSERT_EQ(e.task().state_dim, 3 * 27);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(e.task().agents[i].obs_dim, 27);
    EXPECT_EQ(e.task().agents[i].obs_offset, 27 * i);
  }
  std::vector<float> env_obs(spec.total_obs_dim);
  const auto check_env_prefix = [&] {
    e.env().ObserveAll(env_obs.data());
    for (int i = 0; i < 3; ++i) {
      const auto o = e.observation(i);
      ASSERT_EQ(o.size(), 27u);
      for (int k = 0; k < 18; ++k) EXPECT_EQ(o[k], env_obs[spec.agents[i].obs_offset + k]);
      // the state is the agents' observations side by side
      for (int k = 0; k < 27; ++k) EXPECT_EQ(e.state()[27 * i + k], o[k]);
    }
  };
  // episode start: everyone decides, so nobody's waypoint is known; the whole episode is left
  check_env_prefix();
  for (int i = 0; i < 3; ++i) {
    const auto o = e.observation(i);
    for (int k = 18; k < 26; ++k) EXPECT_EQ(o[k], 0.0f);
    EXPECT_EQ(o[26], 1.0f);
  }
  common::TransitionBatch out;
  AdvanceStayAndCross(e, out);
  ASSERT_EQ(e.deciding(), std::vector<int>{0});
  check_env_prefix();
  const auto& pos = e.env().state().pos;
  const auto o0 = e.observation(0);
  const float left = 9.0f / 10.0f;  // one of max_macro_steps = 10 taken
  EXPECT_EQ(o0[18], 1.0f);
  EXPECT_EQ(o0[19], static_cast<float>(-0.8f - pos[0].x));
  EXPECT_EQ(o0[20], static_cast<float>(0.8f - pos[0].y));
  EXPECT_EQ(o0[21], left);
  EXPECT_EQ(o0[22], 1.0f);
  EXPECT_EQ(o0[23], static_cast<float>(0.8f - pos[0].x));
  EXPECT_EQ(o0[24], static_cast<float>(-0.8f - pos[0].y));
  EXPECT_EQ(o0[25], left);
  EXPECT_EQ(o0[26], 24.0f / 25.0f);
  // agent 1 sees agent 0 deciding (zeros) and agent 2 running
  const auto o1 = e.observation(1);
  for (int k = 18; k < 22; ++k) EXPECT_EQ(o1[k], 0.0f);
  EXPECT_EQ(o1[22], 1.0f);
  EXPECT_EQ(o1[23], static_cast<float>(0.8f - pos[1].x));
  // the emitted transition carries the extended observations
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].next_obs, std::vector<float>(o0.begin(), o0.end()));
  EXPECT_EQ(out[0].obs.size(), 27u);
  EXPECT_EQ(out[0].obs[26], 1.0f);
}

TEST(MacroEnvTest, CriticOnlyExtrasFollowTheAgentsInTheStateAndLeaveTheObservations) {
  MacroConfig c;
  c.observe_waypoints = ObserveExtra::kCritic;
  c.observe_time = ObserveExtra::kCritic;
  MacroEnv e = CraftedSpread(false, c);
  const env::EnvSpec& spec = e.env().spec();
  // state: the three env observations (18 each), then 9 extras per agent
  ASSERT_EQ(e.task().state_dim, 3 * 18 + 3 * 9);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(e.task().agents[i].obs_dim, 18);
    EXPECT_EQ(e.task().agents[i].obs_offset, 18 * i);
  }
  common::TransitionBatch out;
  AdvanceStayAndCross(e, out);
  ASSERT_EQ(e.deciding(), std::vector<int>{0});
  std::vector<float> env_obs(spec.total_obs_dim);
  e.env().ObserveAll(env_obs.data());
  for (int k = 0; k < spec.total_obs_dim; ++k) EXPECT_EQ(e.state()[k], env_obs[k]);
  const auto o0 = e.observation(0);
  EXPECT_EQ(std::vector<float>(o0.begin(), o0.end()), std::vector<float>(env_obs.begin(), env_obs.begin() + 18));
  const auto& pos = e.env().state().pos;
  const float* x0 = e.state().data() + 54;  // agent 0's extras: agents 1 and 2, then time
  EXPECT_EQ(x0[0], 1.0f);
  EXPECT_EQ(x0[1], static_cast<float>(-0.8f - pos[0].x));
  EXPECT_EQ(x0[6], static_cast<float>(-0.8f - pos[0].y));
  EXPECT_EQ(x0[8], 24.0f / 25.0f);
  const float* x2 = e.state().data() + 54 + 18;  // agent 2's: agent 0 deciding, agent 1 running
  for (int k = 0; k < 4; ++k) EXPECT_EQ(x2[k], 0.0f);
  EXPECT_EQ(x2[4], 1.0f);
  EXPECT_EQ(x2[5], static_cast<float>(-0.8f - pos[2].x));
  EXPECT_EQ(x2[6], static_cast<float>(0.8f - pos[2].y));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].next_state, std::vector<float>(e.state().begin(), e.state().end()));
  EXPECT_EQ(out[0].obs.size(), 18u);
}

TEST(MacroEnvTest, WithoutExtrasTheObservationIsTheEnvs) {
  MacroEnv e("simple_tag", Params("simple_tag"), MacroConfig{}, 3);
  const env::EnvSpec& spec = e.env().spec();
  EXPECT_EQ(e.task().state_dim, spec.total_obs_dim);
  std::vector<float> env_obs(spec.total_obs_dim);
  e.env().ObserveAll(env_obs.data());
  for (int i = 0; i < spec.num_agents(); ++i) {
    EXPECT_EQ(e.task().agents[i].obs_offset, spec.agents[i].obs_offset);
    const auto o = e.observation(i);
    EXPECT_EQ(std::vector<float>(o.begin(), o.end()),
              std::vector<float>(env_obs.begin() + spec.agents[i].obs_offset,
                                 env_obs.begin() + spec.agents[i].obs_offset + spec.agents[i].obs_dim));
  }
}

TEST(MacroEnvTest, TerminalFlushEmitsEveryUnfinishedMacroActionOnce) {
  // macro-actions longer than the episode: only the flush can end them
  MacroConfig c;
  c.max_macro_steps = 1000;
  c.reach_tolerance = 1e-9;
  MacroEnv e("simple_spread", Params("simple_spread"), c, 4);
  for (int i = 0; i < 3; ++i) e.SetAction(i, std::vector<float>{0.99f, 0.99f});
  common::TransitionBatch out;
  const AdvanceResult r = e.Advance(out);
  EXPECT_TRUE(r.episode_ended);
  EXPECT_EQ(r.primitive_steps, 25);
  ASSERT_EQ(out.size(), 3u);
  for (const auto& t : out) {
    EXPECT_EQ(t.reason, EndReason::kEpisodeEnd);
    EXPECT_TRUE(t.truncated);
    EXPECT_FALSE(t.terminated);
    EXPECT_EQ(t.duration, 25);
    EXPECT_EQ(t.start_t, 0);
  }
  EXPECT_EQ(e.last_episode().macro_actions, (std::vector<int>{1, 1, 1}));
  // the env was reset: every agent decides in episode 1
  EXPECT_EQ(e.deciding(), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(e.episode_id(), 1);
}

// Collisions (step, agent pair contacts) of one simple_spread episode in which agents 1 and 2
// swap sides on nearly the same line, through the pd_continuous controller with absolute
// waypoints; agent 0 stays out of their way. Every decision repeats the agent's target.
int64_t CollisionsOfAHeadOnSwap(double avoid_radius) {
  MacroConfig c;
  c.controller = ControllerKind::kPdContinuous;
  c.max_macro_steps = 1000;
  c.avoid_radius = avoid_radius;
  MacroEnv e("simple_spread", Params("simple_spread"), c, 0);
  env::WorldState s = e.env().state();
  s.pos[0] = {0.0, 0.9};
  s.pos[1] = {-0.6, 0.0};
  s.pos[2] = {0.6, 0.1};
  e.ResetToState(s);
  const std::vector<std::vector<float>> targets = {{0.0f, 0.9f}, {0.6f, 0.0f}, {-0.6f, 0.1f}};
  common::TransitionBatch out;
  for (;;) {
    for (int i : e.deciding()) e.SetAction(i, targets[i]);
    out.Clear();
    if (e.Advance(out).episode_ended) return e.last_episode().collisions;
  }
}

TEST(MacroEnvTest, AvoidanceStopsAHeadOnCollisionThatThePlainPdControllerHas) {
  EXPECT_GT(CollisionsOfAHeadOnSwap(0.0), 0) << "without avoidance the two agents touch";
  EXPECT_EQ(CollisionsOfAHeadOnSwap(0.2), 0);
}

TEST(MacroEnvTest, SpreadCollisionsMoveFromRewardToCost) {
  MacroConfig split;
  split.primitive = true;
  MacroConfig kept = split;
  kept.collision_in_reward = true;
  const Recorded a = RunEpisodes("simple_spread", split, 30, 1);
  const Recorded b = RunEpisodes("simple_spread", kept, 30, 1);
  double cost = 0.0;
  const double lr = 0.5;
  for (const auto& [ep, steps] : a.rewards) {
    for (size_t t = 0; t < steps.size(); ++t) {
      for (int i = 0; i < 3; ++i) {
        const double c = a.costs.at(ep)[t][i];
        cost += c;
        // kept = G (1 - lr) - c lr; split = G (1 - lr)
        EXPECT_NEAR(b.rewards.at(ep)[t][i], steps[t][i] - c * lr, 1e-12);
        EXPECT_EQ(a.env_rewards.at(ep)[t][i], b.rewards.at(ep)[t][i]);
      }
    }
  }
  EXPECT_GT(cost, 0.0) << "random spread episodes should contain collisions";
}

TEST(MacroEnvTest, BadActionsAreRejected) {
  MacroEnv e("simple_reference", Params("simple_reference"), MacroConfig{}, 0);
  EXPECT_THROW(e.SetAction(0, std::vector<float>{0.1f, 0.2f}), std::invalid_argument);
  EXPECT_THROW(e.SetAction(0, std::vector<float>{0.1f, std::numeric_limits<float>::quiet_NaN(), 0.0f}),
               std::invalid_argument);
  EXPECT_THROW(e.SetAction(0, std::vector<float>{std::numeric_limits<float>::infinity(), 0.0f, 0.0f}),
               std::invalid_argument);
  EXPECT_THROW(e.SetAction(7, std::vector<float>{0, 0, 0}), std::invalid_argument);
  common::TransitionBatch out;
  EXPECT_THROW(e.Advance(out), std::logic_error) << "agents have not decided";
  MacroConfig prim;
  prim.primitive = true;
  MacroEnv p("simple_reference", Params("simple_reference"), prim, 0);
  EXPECT_THROW(p.SetAction(0, std::vector<float>{5.0f, 0.0f}), std::invalid_argument);
  EXPECT_THROW(p.SetAction(0, std::vector<float>{1.5f, 0.0f}), std::invalid_argument);
  EXPECT_THROW(p.SetAction(0, std::vector<float>{1.0f, 10.0f}), std::invalid_argument);
  EXPECT_NO_THROW(p.SetAction(0, std::vector<float>{4.0f, 9.0f}));
}

TEST(MacroEnvTest, WaypointsAreClippedAndMapped) {
  MacroConfig c;
  c.waypoint_scale = 0.5;
  c.max_macro_steps = 1;
  MacroEnv e("simple", Params("simple"), c, 0);
  e.SetAction(0, std::vector<float>{7.0f, -3.0f});
  common::TransitionBatch out;
  e.Advance(out);
  // first primitive move heads toward (+0.5, -0.5): +x on step 0 (x preferred)
  EXPECT_EQ(e.env().last_actions().u[0].x, 5.0);
  EXPECT_EQ(out[0].action, (std::vector<float>{7.0f, -3.0f})) << "raw action is recorded";
}

TEST(MacroEnvTest, RelativeWaypointsMapLinearlyOrQuadratically) {
  // a = (0.5, -1) (and 3 clipped to 1) from the agent's position, waypoint_radius 0.8: relative
  // gives an offset of 0.8 a, relative_quadratic 0.8 a |a|: (0.2, -0.8)
  for (const char* mapping : {"relative", "relative_quadratic"}) {
    MacroConfig c;
    common::KeyValues kv = {{"waypoint_mapping", mapping}, {"waypoint_radius", "0.8"}};
    ApplyMacroOverrides(kv, c);
    EXPECT_STREQ(WaypointMappingName(c.waypoint_mapping), mapping);
    for (const auto& [ax, ay] : std::vector<std::pair<float, float>>{{0.5f, -1.0f}, {-0.25f, 3.0f}}) {
      // agents 1 and 2 stay (a = 0: reached at once), so Advance returns after one step with
      // agent 0's macro-action still running
      MacroEnv e("simple_spread", Params("simple_spread"), c, 0);
      const env::Vec2 pos = e.env().state().pos[0];
      e.SetAction(0, std::vector<float>{ax, ay});
      e.SetAction(1, std::vector<float>{0.0f, 0.0f});
      e.SetAction(2, std::vector<float>{0.0f, 0.0f});
      common::TransitionBatch out;
      e.Advance(out);
      const double cx = std::clamp(static_cast<double>(ax), -1.0, 1.0);
      const double cy = std::clamp(static_cast<double>(ay), -1.0, 1.0);
      const bool quadratic = std::string(mapping) == "relative_quadratic";
      const double dx = quadratic ? 0.8 * cx * std::abs(cx) : 0.8 * cx;
      const double dy = quadratic ? 0.8 * cy * std::abs(cy) : 0.8 * cy;
      ASSERT_TRUE(e.target(0).has_value());
      EXPECT_DOUBLE_EQ(e.target(0)->x, pos.x + dx) << mapping << " a=" << ax;
      EXPECT_DOUBLE_EQ(e.target(0)->y, pos.y + dy) << mapping << " a=" << ay;
    }
  }
  common::KeyValues bad = {{"waypoint_mapping", "cubic"}};
  MacroConfig c;
  try {
    ApplyMacroOverrides(bad, c);
    FAIL() << "an unknown mapping is accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("relative_quadratic"), std::string::npos) << e.what();
  }
}

TEST(MacroEnvTest, CommValueMapsToSymbols) {
  // speaker of simple_speaker_listener: comm-only, dim_c = 3
  MacroConfig c;
  c.comm_hold_steps = 1;
  MacroEnv e("simple_speaker_listener", Params("simple_speaker_listener"), c, 0);
  common::TransitionBatch out;
  const std::vector<std::pair<float, int>> cases = {{-1.0f, 0}, {-0.4f, 0}, {0.0f, 1}, {0.5f, 2}, {1.0f, 2}, {9.0f, 2}};
  for (const auto& [value, symbol] : cases) {
    while (std::find(e.deciding().begin(), e.deciding().end(), 0) == e.deciding().end()) {
      for (int i : e.deciding()) e.SetAction(i, std::vector<float>{0.0f, 0.0f});
      out.Clear();
      e.Advance(out);
    }
    for (int i : e.deciding()) {
      if (i == 0) e.SetAction(0, std::vector<float>{value});
      else e.SetAction(i, std::vector<float>{0.0f, 0.0f});
    }
    out.Clear();
    e.Advance(out);
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(e.env().last_actions().c[k], k == symbol ? 1.0 : 0.0) << "c=" << value;
    }
  }
}

TEST(MacroConfigTest, OverridesAreParsedAndBadValuesNamed) {
  common::KeyValues kv = {{"controller", "greedy_discrete"}, {"gamma", "0.9"}, {"macro_sync", "sync"},
                          {"lr", "0.1"}};
  MacroConfig c;
  ApplyMacroOverrides(kv, c);
  EXPECT_EQ(c.controller, ControllerKind::kGreedyDiscrete);
  EXPECT_EQ(c.gamma, 0.9);
  EXPECT_TRUE(c.sync);
  EXPECT_EQ(kv.size(), 1u) << "unknown keys are left for the caller";
  common::KeyValues bad = {{"controller", "teleport"}};
  try {
    ApplyMacroOverrides(bad, c);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("axis_alternating"), std::string::npos);
  }
  common::KeyValues bad_gamma = {{"gamma", "1.5"}};
  EXPECT_THROW(ApplyMacroOverrides(bad_gamma, c), std::invalid_argument);
  common::KeyValues bad_steps = {{"max_macro_steps", "0"}};
  EXPECT_THROW(ApplyMacroOverrides(bad_steps, c), std::invalid_argument);
  common::KeyValues extras = {{"observe_waypoints", "true"}, {"observe_time", "critic"}};
  MacroConfig x;
  ApplyMacroOverrides(extras, x);
  EXPECT_EQ(x.observe_waypoints, ObserveExtra::kOn);
  EXPECT_EQ(x.observe_time, ObserveExtra::kCritic);
  common::KeyValues off = {{"observe_waypoints", "no"}, {"observe_time", "off"}};
  ApplyMacroOverrides(off, x);
  EXPECT_EQ(x.observe_waypoints, ObserveExtra::kOff);
  EXPECT_EQ(x.observe_time, ObserveExtra::kOff);
  common::KeyValues bad_extra = {{"observe_time", "actor"}};
  try {
    ApplyMacroOverrides(bad_extra, x);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("off, on, critic"), std::string::npos) << e.what();
  }
  common::KeyValues primitive_waypoints = {{"mode", "primitive"}, {"observe_waypoints", "true"}};
  try {
    MacroConfig p;
    ApplyMacroOverrides(primitive_waypoints, p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("mode=macro"), std::string::npos);
  }
  common::KeyValues avoid = {{"controller", "pd_continuous"}, {"avoid_radius", "0.2"}, {"avoid_gain", "3"}};
  MacroConfig a;
  ApplyMacroOverrides(avoid, a);
  EXPECT_EQ(a.avoid_radius, 0.2);
  EXPECT_EQ(a.avoid_gain, 3.0);
  common::KeyValues saved = MacroConfigToKeyValues(a);
  MacroConfig back;
  ApplyMacroOverrides(saved, back);
  EXPECT_EQ(back.avoid_radius, 0.2);
  common::KeyValues min_time_avoid = {{"controller", "min_time"}, {"avoid_radius", "0.2"}};
  MacroConfig mt;
  ApplyMacroOverrides(min_time_avoid, mt);
  EXPECT_EQ(mt.controller, ControllerKind::kMinTime);
  EXPECT_EQ(MacroConfigToKeyValues(mt).at("controller"), "min_time");
  common::KeyValues axis_avoid = {{"avoid_radius", "0.2"}};
  try {
    MacroConfig p;
    ApplyMacroOverrides(axis_avoid, p);
    FAIL() << "the default controller does not avoid";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("controller=pd_continuous"), std::string::npos) << e.what();
  }
}

// A scripted planner through the macro-action interface: each agent heads for its landmark of
// the cheapest assignment (sum of distances, all 3! tried). It measures what the action space
// allows (learning aside); it must come near the oracle on the upstream anchors.
double PlannerTeamReturn(const MacroConfig& config, int episodes) {
  MacroEnv e("simple_spread", Params("simple_spread"), config, 7);
  common::TransitionBatch batch;
  std::vector<int> assigned(3, 0);
  std::vector<std::array<double, 2>> landmarks(3);
  double sum = 0.0;
  int done = 0;
  bool fresh = true;
  while (done < episodes) {
    if (fresh) {  // every agent decides at an episode's start: read the landmarks, assign
      const std::span<const float> o = e.observation(0);
      for (int j = 0; j < 3; ++j) landmarks[j] = {o[2] + o[4 + 2 * j], o[3] + o[5 + 2 * j]};
      std::vector<int> perm = {0, 1, 2}, best = perm;
      double best_cost = 1e300;
      do {
        double c = 0.0;
        for (int i = 0; i < 3; ++i) {
          const std::span<const float> oi = e.observation(i);
          c += std::hypot(landmarks[perm[i]][0] - oi[2], landmarks[perm[i]][1] - oi[3]);
        }
        if (c < best_cost) best_cost = c, best = perm;
      } while (std::next_permutation(perm.begin(), perm.end()));
      assigned = best;
      fresh = false;
    }
    for (int i : e.deciding()) {
      const std::span<const float> o = e.observation(i);
      const auto& l = landmarks[assigned[i]];
      std::vector<float> a(2);
      for (int d = 0; d < 2; ++d) {
        if (config.waypoint_mapping == WaypointMapping::kAbsolute) {
          a[d] = static_cast<float>(l[d] / config.waypoint_scale);
        } else {
          const double r = (l[d] - o[2 + d]) / config.waypoint_radius;
          a[d] = static_cast<float>(config.waypoint_mapping == WaypointMapping::kRelative
                                        ? r
                                        : std::copysign(std::sqrt(std::abs(r)), r));
        }
      }
      e.SetAction(i, a);
    }
    batch.Clear();
    if (e.Advance(batch).episode_ended) {
      sum += e.last_episode().team_return;
      ++done;
      fresh = true;
    }
  }
  return sum / episodes;
}

TEST(MacroEnvTest, AScriptedPlannerThroughMacroActionsNearlyReachesTheOracle) {
  // the upstream anchors (Python MPE), from their one copy
  std::ifstream in(std::string(MACMAPPO_TEST_DATA_DIR) + "/../../docs/data/upstream_anchors.json");
  ASSERT_TRUE(in) << "docs/data/upstream_anchors.json";
  const nlohmann::json spread = nlohmann::json::parse(in).at("simple_spread");
  const double random = spread.at("random").get<double>(), oracle = spread.at("oracle").get<double>();
  for (const char* controller : {"axis_alternating", "pd_continuous", "min_time"}) {
    for (const char* mapping : {"absolute", "relative", "relative_quadratic"}) {
      for (const char* steps : {"5", "10"}) {
        MacroConfig c;
        common::KeyValues kv = {{"controller", controller}, {"waypoint_mapping", mapping}, {"max_macro_steps", steps}};
        ApplyMacroOverrides(kv, c);
        const double r = PlannerTeamReturn(c, 200);
        const double score = (r - random) / (oracle - random);
        std::printf("planner %s %s max_macro_steps %s: team return %.2f, normalized %.3f\n", controller, mapping, steps,
                    r, score);
        // straight PD steering to absolute waypoints matches the planner oracle; the others lose
        // time to one-axis-at-a-time paths or to waypoints capped at waypoint_radius away
        const bool straight = std::string(controller) != "axis_alternating" && std::string(mapping) == "absolute";
        EXPECT_GT(score, straight ? 0.95 : 0.8) << controller << " " << mapping << " " << steps;
      }
    }
  }
}

}  // namespace
}  // namespace macmappo::actor::macro
