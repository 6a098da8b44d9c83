// The one place where a scenario declares its agents, observation layouts and action spaces.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/kv.h"

namespace macmappo::actor::env {

// Every scenario this library implements, in the golden traces' order (SPEC §6).
const std::vector<std::string>& ScenarioNames();

// Constructor parameters of a scenario (SPEC §6). Fields a scenario does not take keep their
// defaults and are ignored by it; `Validate` rejects setting them.
struct ScenarioParams {
  int max_cycles = 25;              // episode length in world steps, >= 1
  bool continuous_actions = false;  // Box actions instead of Discrete
  int n = -1;                       // N: simple_spread (default 3), simple_adversary (default 2)
  double local_ratio = 0.5;         // simple_spread / simple_reference, in [0, 1]
  int num_good = -1;                // simple_tag (1), simple_world_comm (2), >= 1
  int num_adversaries = -1;         // simple_tag (3), simple_world_comm (4), >= 1
  int num_obstacles = -1;           // simple_tag (2), simple_world_comm (1), >= 0
  int num_food = -1;                // simple_world_comm (2), >= 1
  int num_forests = -1;             // simple_world_comm (2), >= 0
};

// Parses `key=value` scenario parameters for `scenario` (keys as upstream: N, local_ratio,
// num_good, num_adversaries, num_obstacles, num_food, num_forests, max_cycles,
// continuous_actions), fills the scenario's defaults for the rest and validates. Throws
// std::invalid_argument naming the bad scenario, key or value and what is allowed.
ScenarioParams ParseScenarioParams(const std::string& scenario, const common::KeyValues& kv);

// Fills defaults for `scenario` into unset fields and validates ranges; throws
// std::invalid_argument naming the field and the allowed range, or the unknown scenario.
ScenarioParams ResolveScenarioParams(const std::string& scenario, ScenarioParams params);

// The scenario parameters that `scenario` takes, as `key=value` strings of `params`.
common::KeyValues ScenarioParamsToKeyValues(const std::string& scenario,
                                            const ScenarioParams& params);

// What kind of value one observation entry holds; used for bounds and by renderers.
enum class ObsKind : uint8_t { kVelocity, kPosition, kRelPosition, kColor, kComm, kFlag };

// One agent as the learner and the macro layer see it.
struct AgentSpec {
  std::string name;        // upstream agent name, e.g. "adversary_0"
  std::string team;        // side in competitive scenarios: "good" or "adversary"
  std::string role;        // agent type; agents of one role share observation and action
                           // layouts (e.g. "good", "adversary", "leader", "speaker", "listener")
  int index = 0;           // position in the world's agent order
  int obs_dim = 0;         // float32 observation length
  int obs_offset = 0;      // start of this agent's block in a joint observation
  bool moves = false;      // movable: has a physical force
  bool speaks = false;     // not silent: sets a comm vector
  int comm_dim = 0;        // comm vector length when it speaks, else 0
  int discrete_n = 0;      // Discrete(n) size (SPEC §3)
  int continuous_dim = 0;  // Box(k) length (SPEC §3)
  double size = 0.0;       // radius [world units]
  double max_speed = -1.0; // speed clamp [world units / s]; < 0 when unset
  double sensitivity = 5.0;// force scale applied to decoded moves (accel, else 5)
  std::vector<ObsKind> obs_kinds;  // obs_dim entries
  std::vector<float> obs_low;      // obs_dim inclusive lower bounds (may be -inf)
  std::vector<float> obs_high;     // obs_dim inclusive upper bounds (may be +inf)
};

// A landmark as the renderer and tests see it.
struct LandmarkSpec {
  std::string name;  // e.g. "landmark 0", "food 1", "forest 0"
  std::string kind;  // "landmark", "food" or "forest"
  double size = 0.0; // radius [world units]
  bool collide = false;
};

// A scenario instance: its agents in world order and the episode settings.
struct EnvSpec {
  std::string scenario;             // e.g. "simple_spread"
  ScenarioParams params;            // resolved parameters
  std::vector<AgentSpec> agents;    // world order
  std::vector<LandmarkSpec> landmarks;
  int dim_c = 0;                    // world comm size
  int total_obs_dim = 0;            // sum of agents' obs_dim (the joint observation / state)
  int total_discrete_actions = 0;   // number of agents (one index each)
  int total_continuous_dim = 0;     // sum of agents' continuous_dim
  bool has_global_reward = false;   // spread and reference mix global and local rewards

  // Number of agents.
  int num_agents() const { return static_cast<int>(agents.size()); }
};

}  // namespace macmappo::actor::env
