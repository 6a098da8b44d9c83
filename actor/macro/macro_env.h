// Macro-action MPE: continuous waypoint (and comm) macro-actions over an Env, asynchronous
// per-agent termination, the cost channel and the terminal flush. Single-threaded, no locks.
//
// Loop: while (running) { for i in deciding(): SetAction(i, policy(observation(i))); Advance(out); }
// Advance() auto-resets at episode end, so deciding() then lists every agent of the new episode.
//
// Cost channel (collision_in_reward = false, the default): per primitive step an agent's cost is
// the number of other agents it touches (both collide, d < size_i + size_j). Reward terms that
// move from the reward into the cost, per scenario:
//   simple_spread: the local collision term; reward = G * (1 - local_ratio) + 0 * local_ratio.
//   simple_tag, simple_world_comm, simple_push: none (catch rewards stay in the reward); the cost
//     still reports contacts.
//   simple, simple_adversary, simple_crypto, simple_reference, simple_speaker_listener: agents do
//     not collide; cost is always 0.
// collision_in_reward = true keeps the upstream reward exactly (costs are still reported).
// Reward source: `own` (default in every scenario; the cooperative scenarios already mix or share
// rewards upstream) or `team` (mean of the agent's team's rewards at each step).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "actor/env/env.h"
#include "actor/macro/controller.h"
#include "actor/macro/macro_config.h"
#include "common/task_spec.h"
#include "common/transition.h"

namespace macmappo::actor::macro {

// Totals of one finished episode (the wire and the learner share the struct).
using EpisodeStats = common::EpisodeSummary;

// One primitive step, for dumps (`macmappo rollout --dump`).
struct StepRecord {
  int64_t episode_id = 0;
  int t = 0;                          // 0-based step index within the episode
  std::span<const double> env_rewards;  // plain env per-agent rewards
  std::span<const double> rewards;      // what the macro layer accumulates
  std::span<const double> costs;        // per-agent cost
};

// Result of one Advance().
struct AdvanceResult {
  int primitive_steps = 0;    // world steps taken
  bool episode_ended = false; // an episode ended (and the env was reset)
};

// A uniformly random action for `agent`'s heads: Gaussian values in [-1, 1] (a `box` head in
// [0, 1]), categorical indices uniform over their choices. For random policies and benches.
std::vector<float> RandomAction(const common::AgentTaskSpec& agent, std::mt19937_64& rng);

// The action layout of every agent for `spec` under `config` (macro or primitive heads).
common::TaskSpec MakeTaskSpec(const env::EnvSpec& spec, const MacroConfig& config);

class MacroEnv {
 public:
  // Builds the env (params resolved and validated), validates `config` and resets with `seed`.
  // Throws std::invalid_argument on bad parameters or config.
  MacroEnv(const std::string& scenario, const env::ScenarioParams& params,
           const MacroConfig& config, uint64_t seed, int32_t env_id = 0);
  ~MacroEnv();
  MacroEnv(MacroEnv&&) noexcept;
  MacroEnv& operator=(MacroEnv&&) noexcept;

  // Agents' observation and action layouts.
  const common::TaskSpec& task() const { return task_; }
  const env::Env& env() const { return env_; }
  const MacroConfig& config() const { return config_; }
  int32_t env_id() const { return env_id_; }
  // Index of the current episode of this env (from 0).
  int64_t episode_id() const { return episode_id_; }

  // Re-seeds and starts a new episode; every agent must decide.
  void Reset(uint64_t seed);

  // Starts a new episode from a recorded or crafted env state (e.g. for evaluation or tests);
  // every agent must decide. Throws std::invalid_argument as env::Env::SetState does.
  void ResetToState(const env::WorldState& state);

  // Agents that must choose a macro-action before the next Advance (world order).
  const std::vector<int>& deciding() const { return deciding_; }
  // Agent `agent`'s observation at the current decision point [obs_dim].
  std::span<const float> observation(int agent) const;
  // The global state (joint observation) at the current decision point [state_dim].
  std::span<const float> state() const { return joint_; }

  // Starts agent `agent`'s next macro-action with the raw policy output `action` (action_dim
  // floats in head order; see common::TaskSpec). Gaussian values are clipped to [-1, 1] (macro)
  // or [0, 1] (primitive box) when applied; the raw values are what the transition records.
  // Throws std::invalid_argument for a wrong length, a non-finite value or a categorical index
  // out of range, and std::logic_error when the agent is not deciding.
  void SetAction(int agent, std::span<const float> action, float log_prob = 0.0f,
                 int64_t policy_version = 0);

  // Runs primitive steps until (async) at least one agent's macro-action ends, (sync) all have
  // ended, or the episode ends; appends every finished macro-transition to `out` (at episode end
  // every unfinished one, with reason episode_end: the terminal flush), records the episode's
  // totals (last_episode()) and resets. Throws std::logic_error when a deciding agent has no
  // action.
  AdvanceResult Advance(common::TransitionBatch& out);

  // Agent `agent`'s current waypoint [world units]; nullopt for agents that do not move, in
  // primitive mode, or while it is deciding.
  std::optional<env::Vec2> target(int agent) const;
  // Agent `agent`'s held comm symbol, or -1 when it does not speak (or in primitive mode).
  int comm_symbol(int agent) const;

  // Totals of the most recently finished episode.
  const EpisodeStats& last_episode() const { return last_episode_; }
  // Calls `observer` after every primitive step (for dumps); empty to stop.
  void set_step_observer(std::function<void(const StepRecord&)> observer);

 private:
  struct AgentMacro;  // per-agent running macro-action

  void StartEpisode();
  // Fills joint_ from the env's observations and the configured extras.
  void Observe();
  // Writes agent `i`'s extras that go where `who` says at `out`; returns the end.
  float* WriteExtras(int i, ObserveExtra who, float* out) const;
  // The step cap of agent m's running macro-action: max_macro_steps, its learned cap with
  // learned_duration, at most its stagger cap for its first one with stagger_start.
  int StepCap(const AgentMacro& m) const;
  void ApplyPrimitive(int agent);
  // Whether an event ends agent `agent`'s running macro-action now (end_on_comm_change,
  // end_on_teammate_waypoint; macro_config.h).
  bool EventEnds(int agent) const;
  void StepRewards();
  void Emit(int agent, common::EndReason reason, bool terminated, bool truncated,
            common::TransitionBatch& out);

  env::Env env_;
  MacroConfig config_;
  common::TaskSpec task_;
  std::unique_ptr<Controller> controller_;
  int32_t env_id_ = 0;
  int64_t episode_id_ = 0;
  bool spread_cost_split_ = false;
  std::vector<AgentMacro> agents_;
  std::vector<int> deciding_;
  std::vector<float> joint_;        // [state_dim] at the current decision point
  bool extras_ = false;             // observe_waypoints or observe_time
  std::vector<float> env_joint_;    // [env total_obs_dim] scratch when extras_
  std::vector<double> step_rewards_, step_costs_, team_sum_;
  std::vector<int> team_of_, team_size_;
  std::vector<double> box_;         // scratch continuous primitive action
  std::vector<Neighbor> neighbors_;  // scratch: the agents a pd_continuous controller avoids
  EpisodeStats episode_, last_episode_;
  std::function<void(const StepRecord&)> observer_;
};

}  // namespace macmappo::actor::macro
