// The per-scenario part of an MPE env: world construction, reset draws, observations, rewards.
// Internal to actor/env: users go through Env (env.h).
#pragma once

#include <memory>
#include <string>

#include "actor/env/env_spec.h"
#include "actor/env/numpy_rng.h"
#include "actor/env/world.h"

namespace macmappo::actor::env {

// One scenario (SPEC §6). Stateless after construction: every per-episode value lives in
// WorldState. Single-threaded use per instance; methods never throw.
class Scenario {
 public:
  virtual ~Scenario() = default;

  // Called once, first. Fills the world constants and entities, and the agent / landmark specs (names, teams,
  // observation layouts, action spaces) for `params` (already resolved and validated).
  virtual void Build(const ScenarioParams& params, WorldSpec& world, EnvSpec& spec) = 0;

  // `reset_world`: draws positions, goals and colours from `rng` in upstream order (SPEC §6);
  // `state` is already sized and zeroed.
  virtual void Reset(const WorldSpec& world, NumpyRng& rng, WorldState& state) const = 0;

  // Writes agent `agent`'s float64 observation (spec.agents[agent].obs_dim values) into `out`.
  virtual void Observe(const WorldSpec& world, const WorldState& state, int agent,
                       double* out) const = 0;

  // Returns "" when `state`'s goal / key assignments are usable by this scenario, else what is
  // wrong (Env::SetState turns it into an error). Default: no assignments needed.
  virtual std::string CheckAssignments(const WorldSpec& world, const WorldState& state) const;

  // Writes every agent's final reward (after any local_ratio mix) into `rewards` and returns the
  // scenario's global reward (0 where it has none). Uses the post-step state.
  virtual double Rewards(const WorldSpec& world, const WorldState& state,
                         double* rewards) const = 0;
};

// Returns the scenario named `name` for resolved `params` (not yet built), or throws
// std::invalid_argument listing the valid names.
std::unique_ptr<Scenario> MakeScenario(const std::string& name, const ScenarioParams& params);

// Helpers for CheckAssignments: "" when entity `e` is an agent / a landmark, else a message.
std::string ExpectAgent(const WorldSpec& world, int e, const std::string& what);
std::string ExpectLandmark(const WorldSpec& world, int e, const std::string& what);

// Builds observation layouts; used by the scenarios' Build.
class ObsLayout {
 public:
  // Appends `count` entries of `kind` to `agent`; velocity bounds use `agent.max_speed`.
  static void Add(AgentSpec& agent, ObsKind kind, int count);
};

// Fills an AgentSpec's action spaces from its flags and `dim_c` (SPEC §3).
void SetActionSpaces(const EntityProps& props, int dim_c, AgentSpec& agent);

}  // namespace macmappo::actor::env
