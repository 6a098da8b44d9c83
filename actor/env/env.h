// One MPE environment: a scenario, its world and its RNG, stepped with all agents acting at once
// (PettingZoo's parallel API, SPEC §2). Single-threaded, no locks; Step() allocates nothing.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "actor/env/env_spec.h"
#include "actor/env/numpy_rng.h"
#include "actor/env/world.h"

namespace macmappo::actor::env {

class Scenario;

// An MPE scenario instance. Typical loop: Reset(seed); while (!done()) { Set*Action for every
// agent; Step(); Observe...; rewards(); }. Bad input throws std::invalid_argument naming the agent,
// the bad value and what is allowed; physics itself never throws.
class Env {
 public:
  // Builds `scenario` with `params` (resolved and validated here) and resets it with `seed`.
  // Throws std::invalid_argument for an unknown scenario or bad parameters.
  Env(const std::string& scenario, const ScenarioParams& params, uint64_t seed = 0);
  ~Env();
  Env(Env&&) noexcept;
  Env& operator=(Env&&) noexcept;

  // The agents, layouts and action spaces; valid for the Env's lifetime.
  const EnvSpec& spec() const { return spec_; }
  // World constants and entity properties.
  const WorldSpec& world() const { return world_; }

  // Re-seeds the RNG like `env.reset(seed=seed)` (numpy PCG64 / SeedSequence, SPEC §5) and
  // starts a new episode; the same seed gives the same episode as upstream.
  void Reset(uint64_t seed);
  // Starts a new episode continuing the current RNG stream (`env.reset()` without a seed).
  void Reset();

  // Sets agent `agent`'s action for the next Step from a Discrete(n) index (SPEC §3). Throws
  // std::invalid_argument when `agent` or `index` is out of range.
  void SetDiscreteAction(int agent, int64_t index);
  // Sets agent `agent`'s action from a Box(k) vector of `values.size() == continuous_dim`
  // entries. Values are clipped to [0, 1] as upstream's ClipOutOfBoundsWrapper does; a wrong
  // length or a non-finite value throws std::invalid_argument.
  void SetContinuousAction(int agent, std::span<const double> values);
  // Advances one world step with the actions set since the last step and computes rewards
  // (SPEC §2). Throws std::logic_error when an agent has no action or the episode is over.
  void Step();
  // Sets every agent's discrete action (one index per agent, world order) and steps.
  void StepDiscrete(std::span<const int64_t> actions);
  // Sets every agent's continuous action (concatenated Box vectors, world order) and steps.
  void StepContinuous(std::span<const double> actions);

  // Writes agent `agent`'s float32 observation (obs_dim values) into `out`.
  void Observe(int agent, float* out) const;
  // Writes the joint observation (every agent's, world order; total_obs_dim values).
  void ObserveAll(float* out) const;
  // Writes agent `agent`'s float64 observation, before the float32 cast (for parity checks).
  void ObserveDouble(int agent, double* out) const;

  // Per-agent rewards of the last step (0 after reset), world order.
  std::span<const double> rewards() const { return rewards_; }
  // The scenario's global reward of the last step (spread, reference; 0 elsewhere).
  double global_reward() const { return global_reward_; }
  // World steps taken in this episode.
  int steps() const { return state_.steps; }
  // True once steps() reaches max_cycles.
  bool truncated() const { return state_.steps >= spec_.params.max_cycles; }
  // True when the episode ended early: a non-finite position or velocity appeared.
  bool terminated() const { return terminated_; }
  // truncated() || terminated().
  bool done() const { return truncated() || terminated(); }
  // Episodes ended because of a non-finite state since construction.
  int64_t nonfinite_count() const { return nonfinite_count_; }

  // The full state (positions, velocities, comm, goals, colours, key, step counter).
  const WorldState& state() const { return state_; }
  // Loads a state exactly (e.g. a recorded one). Throws std::invalid_argument when its sizes or
  // goal / key indices do not fit this scenario, or a value is non-finite.
  void SetState(const WorldState& state);
  // The decoded physical actions of the last step (force `u` after sensitivity, comm `c`).
  const WorldActions& last_actions() const { return actions_; }

 private:
  void CheckAgent(int agent) const;
  void FinishReset();

  EnvSpec spec_;
  WorldSpec world_;
  std::unique_ptr<Scenario> scenario_;
  NumpyRng rng_;
  WorldState state_;
  WorldActions actions_;
  std::vector<Vec2> force_;        // scratch for StepWorld
  std::vector<uint8_t> action_set_;  // per agent: action given since the last step
  std::vector<double> rewards_;
  mutable std::vector<double> obs_scratch_;  // float64 observation before the cast
  double global_reward_ = 0.0;
  bool terminated_ = false;
  int64_t nonfinite_count_ = 0;
};

}  // namespace macmappo::actor::env
