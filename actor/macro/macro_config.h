// Configuration of the macro-action layer, validated once at the edge.
#pragma once

#include <string>
#include <vector>

#include "common/kv.h"

namespace macmappo::actor::macro {

// Which low-level controller turns waypoints into primitive actions (controller.h).
enum class ControllerKind { kAxisAlternating, kGreedyDiscrete, kPdContinuous, kMinTime };

// How a waypoint action a in [-1, 1]^2 becomes a target position.
enum class WaypointMapping {
  kAbsolute,  // target = waypoint_scale * a (the arena is [-1, 1]^2)
  kRelative,  // target = current position + waypoint_radius * a
  // target = current position + waypoint_radius * a |a| (per axis): as far as `relative` at the
  // edges, four times finer near the agent at a = 0.5 (a fast approach with far waypoints and fine
  // placement without a noisier action)
  kRelativeQuadratic,
};

// Who sees an observation extra (observe_waypoints, observe_time).
enum class ObserveExtra {
  kOff,     // nobody (default)
  kOn,      // appended to the agent's observation, so the actor and the critic (state) see it
  kCritic,  // appended to the state only: the centralized critics see it, the actors do not
};

// Whose reward an agent accumulates over its macro-action.
enum class RewardSource {
  kOwn,   // the agent's own per-step reward
  kTeam,  // the mean of its team's per-step rewards
};

// Settings of MacroEnv. Every field has a `key=value` override of the same name.
struct MacroConfig {
  bool primitive = false;     // mode=primitive: every macro-action is one primitive step
  ControllerKind controller = ControllerKind::kAxisAlternating;  // controller=
  WaypointMapping waypoint_mapping = WaypointMapping::kAbsolute;
  double waypoint_scale = 1.0;    // absolute mapping scale [world units], > 0
  double waypoint_radius = 0.5;   // relative mapping radius [world units], > 0
  double reach_tolerance = 0.1;   // a macro-action is reached within this distance [world units];
                                  // 0: reaching never ends one (it runs max_macro_steps)
  double axis_tolerance = -1.0;   // axis_alternating per-axis tolerance; < 0: reach_tolerance/sqrt 2
  int max_macro_steps = 10;       // cap on primitive steps per macro-action, >= 1
  int comm_hold_steps = 5;        // primitive steps a comm-only macro-action lasts, >= 1
  bool sync = false;              // sync: all agents decide together (default async)
  double gamma = 0.99;            // discount per primitive step, in [0, 1]
  bool collision_in_reward = false;  // true restores upstream rewards exactly (no cost split)
  RewardSource reward_source = RewardSource::kOwn;
  double pd_kp = 3.0;             // pd_continuous proportional gain [action / world unit], > 0
  double pd_kd = 1.0;             // pd_continuous derivative gain [action / (world unit / s)], >= 0
  // pd_continuous / min_time collision avoidance (controller.h): pushes away from other colliding
  // agents closer than contact + avoid_radius, up to avoid_gain at contact. 0: off.
  double avoid_radius = 0.0;      // [world units], >= 0; > 0 needs pd_continuous or min_time
  double avoid_gain = 2.0;        // [action units], > 0
  // Observation extras of each agent (docs/macro.md "Observation extras"):
  // observe_waypoints (macro only): per other moving agent (world order) [running, dx, dy,
  //   steps left / max_macro_steps], where (dx, dy) = its current waypoint - own position; all 0
  //   while that agent decides. observe_time: [steps left in the episode / max_cycles].
  ObserveExtra observe_waypoints = ObserveExtra::kOff;
  ObserveExtra observe_time = ObserveExtra::kOff;
  // Event-driven termination (macro only; the MacDec-POMDP termination condition, Amato et al.
  // 2019): a moving agent's macro-action also ends (reason "event") at the first step after
  //   end_on_comm_change: another agent's comm state (what this agent hears) changed since the
  //     macro-action started;
  //   end_on_teammate_waypoint > 0: a teammate's waypoint moved more than this [world units] from
  //     where it was when the macro-action started (a teammate that re-plans far away).
  // The discount follows the realized length as always (gamma^tau).
  bool end_on_comm_change = false;
  double end_on_teammate_waypoint = 0.0;  // [world units], >= 0; 0: off
  // Learned duration (macro only): every moving agent gets a "duration" head d in [-1, 1] after
  // its waypoint, and its macro-action's step cap becomes 1 + round((d + 1) / 2 (max_macro_steps
  // - 1)) instead of max_macro_steps: the policy chooses how long to commit (reaching the waypoint
  // or an event still ends it sooner); gamma^tau follows the realized length.
  bool learned_duration = false;
  // Staggered start (macro only): at each episode start the k-th moving agent (world order, k =
  // 0, 1, ...) holds its first macro-action for at most max_macro_steps - (k mod max_macro_steps)
  // steps, so agents with fixed-length macro-actions re-plan at different steps instead of all
  // together. Only the first macro-action of an episode is shortened.
  bool stagger_start = false;
  // The comm head of a speaking agent (macro only): gaussian (default) = one value c in [-1, 1]
  // binned into dim_c symbols; categorical = a Categorical over the dim_c symbols, as primitive
  // agents speak.
  bool comm_categorical = false;
  // Deliberation cost (macro only; Harb et al. 2018, "When Waiting Is Not an Option"): every
  // macro-action of a moving agent pays this much reward at its first step, so re-planning has a
  // price and a learned duration need not collapse to one step. A training shaping: evaluation
  // episodes (RolloutWorker::Evaluate) do not pay it, nor do the env's upstream returns.
  double decision_cost = 0.0;  // [reward units per decision], >= 0; 0: off

  // Throws std::invalid_argument naming the first bad field and what is allowed.
  void Validate() const;
  // Effective axis tolerance of axis_alternating.
  double EffectiveAxisTolerance() const;
};

// Applies the macro keys of `kv` (mode, controller, waypoint_mapping, waypoint_scale,
// waypoint_radius, reach_tolerance, axis_tolerance, max_macro_steps, comm_hold_steps,
// macro_sync, gamma, collision_in_reward, reward_source, pd_kp, pd_kd, avoid_radius, avoid_gain,
// observe_waypoints,
// observe_time, end_on_comm_change, end_on_teammate_waypoint, learned_duration, stagger_start,
// comm_head, decision_cost) to `config` and removes them from `kv`. Throws std::invalid_argument naming the
// key on a bad value.
void ApplyMacroOverrides(common::KeyValues& kv, MacroConfig& config);

// The resolved config as key=value (every macro key).
common::KeyValues MacroConfigToKeyValues(const MacroConfig& config);

// The keys ApplyMacroOverrides understands.
const std::vector<std::string>& MacroKeys();

// Names used by the CLI and configs.
const char* ControllerName(ControllerKind k);
// Whether the controller steers through the continuous action path (pd_continuous, min_time):
// the ones that can avoid other agents and that mode=primitive would ignore.
bool IsContinuousController(ControllerKind k);
const char* ObserveExtraName(ObserveExtra e);  // off, on, critic
const char* WaypointMappingName(WaypointMapping m);  // absolute, relative, relative_quadratic

}  // namespace macmappo::actor::macro
