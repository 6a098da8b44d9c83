#include "actor/macro/macro_config.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

namespace macmappo::actor::macro {

bool IsContinuousController(ControllerKind k) {
  return k == ControllerKind::kPdContinuous || k == ControllerKind::kMinTime;
}

const char* ControllerName(ControllerKind k) {
  switch (k) {
    case ControllerKind::kAxisAlternating:
      return "axis_alternating";
    case ControllerKind::kGreedyDiscrete:
      return "greedy_discrete";
    case ControllerKind::kPdContinuous:
      return "pd_continuous";
    case ControllerKind::kMinTime:
      return "min_time";
  }
  return "?";
}

const char* WaypointMappingName(WaypointMapping m) {
  switch (m) {
    case WaypointMapping::kAbsolute:
      return "absolute";
    case WaypointMapping::kRelative:
      return "relative";
    case WaypointMapping::kRelativeQuadratic:
      return "relative_quadratic";
  }
  return "?";
}

const char* ObserveExtraName(ObserveExtra e) {
  switch (e) {
    case ObserveExtra::kOff:
      return "off";
    case ObserveExtra::kOn:
      return "on";
    case ObserveExtra::kCritic:
      return "critic";
  }
  return "?";
}

namespace {

// critic, or a boolean (off / on, false / true, 0 / 1, no / yes) for off / on.
ObserveExtra ParseObserveExtra(const std::string& key, const std::string& text) {
  if (text == "critic") return ObserveExtra::kCritic;
  try {
    return common::ParseBool(key, text) ? ObserveExtra::kOn : ObserveExtra::kOff;
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument(key + "='" + text +
                                "' is not allowed (allowed: off, on, critic; false / true mean off / on)");
  }
}

}  // namespace

const std::vector<std::string>& MacroKeys() {
  static const std::vector<std::string> kKeys = {
      "mode",          "controller",      "waypoint_mapping", "waypoint_scale", "waypoint_radius",
      "reach_tolerance", "axis_tolerance", "max_macro_steps",  "comm_hold_steps", "macro_sync",
      "gamma",         "collision_in_reward", "reward_source", "pd_kp",          "pd_kd",
      "avoid_radius",  "avoid_gain",      "observe_waypoints", "observe_time", "end_on_comm_change",
      "end_on_teammate_waypoint", "learned_duration", "stagger_start", "comm_head", "decision_cost"};
  return kKeys;
}

common::KeyValues MacroConfigToKeyValues(const MacroConfig& c) {
  const auto num = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.17g", v);
    return std::string(buf);
  };
  const auto b = [](bool x) { return std::string(x ? "true" : "false"); };
  return {{"mode", c.primitive ? "primitive" : "macro"},
          {"controller", ControllerName(c.controller)},
          {"waypoint_mapping", WaypointMappingName(c.waypoint_mapping)},
          {"waypoint_scale", num(c.waypoint_scale)},
          {"waypoint_radius", num(c.waypoint_radius)},
          {"reach_tolerance", num(c.reach_tolerance)},
          {"axis_tolerance", num(c.EffectiveAxisTolerance())},
          {"max_macro_steps", std::to_string(c.max_macro_steps)},
          {"comm_hold_steps", std::to_string(c.comm_hold_steps)},
          {"macro_sync", c.sync ? "sync" : "async"},
          {"gamma", num(c.gamma)},
          {"collision_in_reward", b(c.collision_in_reward)},
          {"reward_source", c.reward_source == RewardSource::kOwn ? "own" : "team"},
          {"pd_kp", num(c.pd_kp)},
          {"pd_kd", num(c.pd_kd)},
          {"avoid_radius", num(c.avoid_radius)},
          {"avoid_gain", num(c.avoid_gain)},
          {"observe_waypoints", ObserveExtraName(c.observe_waypoints)},
          {"observe_time", ObserveExtraName(c.observe_time)},
          {"end_on_comm_change", b(c.end_on_comm_change)},
          {"end_on_teammate_waypoint", num(c.end_on_teammate_waypoint)},
          {"learned_duration", b(c.learned_duration)},
          {"stagger_start", b(c.stagger_start)},
          {"comm_head", c.comm_categorical ? "categorical" : "gaussian"},
          {"decision_cost", num(c.decision_cost)}};
}

double MacroConfig::EffectiveAxisTolerance() const {
  return axis_tolerance >= 0.0 ? axis_tolerance : reach_tolerance / std::sqrt(2.0);
}

void MacroConfig::Validate() const {
  const auto bad = [](const std::string& what) { throw std::invalid_argument(what); };
  if (!(waypoint_scale > 0.0 && std::isfinite(waypoint_scale))) bad("waypoint_scale must be > 0");
  if (!(waypoint_radius > 0.0 && std::isfinite(waypoint_radius))) bad("waypoint_radius must be > 0");
  if (!(reach_tolerance >= 0.0 && std::isfinite(reach_tolerance))) {
    bad("reach_tolerance must be >= 0 (0: reaching never ends a macro-action)");
  }
  if (!std::isfinite(axis_tolerance)) bad("axis_tolerance must be finite");
  if (max_macro_steps < 1) bad("max_macro_steps must be >= 1");
  if (comm_hold_steps < 1) bad("comm_hold_steps must be >= 1");
  if (!(gamma >= 0.0 && gamma <= 1.0)) bad("gamma must be in [0, 1]");
  if (!(pd_kp > 0.0 && std::isfinite(pd_kp))) bad("pd_kp must be > 0");
  if (!(pd_kd >= 0.0 && std::isfinite(pd_kd))) bad("pd_kd must be >= 0");
  if (!(avoid_radius >= 0.0 && std::isfinite(avoid_radius))) bad("avoid_radius must be >= 0");
  if (!(avoid_gain > 0.0 && std::isfinite(avoid_gain))) bad("avoid_gain must be > 0");
  if (avoid_radius > 0.0 && (!IsContinuousController(controller) || primitive)) {
    bad("avoid_radius > 0 steers a continuous controller (needs controller=pd_continuous or min_time and "
        "mode=macro; allowed otherwise: avoid_radius=0)");
  }
  if (!(end_on_teammate_waypoint >= 0.0 && std::isfinite(end_on_teammate_waypoint))) {
    bad("end_on_teammate_waypoint must be >= 0 (0: off)");
  }
  if ((end_on_comm_change || end_on_teammate_waypoint > 0.0) && primitive) {
    bad("end_on_comm_change and end_on_teammate_waypoint end macro-actions early; primitive actions last one "
        "step (allowed with mode=primitive: end_on_comm_change=false, end_on_teammate_waypoint=0)");
  }
  if (stagger_start && primitive) {
    bad("stagger_start shortens first macro-actions; primitive actions last one step (allowed with "
        "mode=primitive: stagger_start=false)");
  }
  if (learned_duration && primitive) {
    bad("learned_duration chooses how long a macro-action commits; primitive actions last one step (allowed "
        "with mode=primitive: learned_duration=false)");
  }
  if (!(decision_cost >= 0.0 && std::isfinite(decision_cost))) bad("decision_cost must be >= 0 (0: off)");
  if (decision_cost > 0.0 && primitive) {
    bad("decision_cost charges each macro-action's decision; primitive agents decide every step (allowed with "
        "mode=primitive: decision_cost=0)");
  }
  if (comm_categorical && primitive) {
    bad("comm_head=categorical chooses the macro-action's comm head; primitive agents always speak through a "
        "categorical (allowed with mode=primitive: comm_head=gaussian, the default)");
  }
  if (observe_waypoints != ObserveExtra::kOff && primitive) {
    bad(std::string("observe_waypoints=") + ObserveExtraName(observe_waypoints) +
        " needs mode=macro (primitive agents have no waypoints; allowed with mode=primitive: off)");
  }
}

void ApplyMacroOverrides(common::KeyValues& kv, MacroConfig& c) {
  using common::ParseBool;
  using common::ParseChoice;
  using common::ParseDouble;
  using common::ParseInt;
  for (auto it = kv.begin(); it != kv.end();) {
    const std::string& k = it->first;
    const std::string& v = it->second;
    bool used = true;
    if (k == "mode") {
      c.primitive = ParseChoice(k, v, {"macro", "primitive"}) == "primitive";
    } else if (k == "controller") {
      const std::string s =
          ParseChoice(k, v, {"axis_alternating", "greedy_discrete", "pd_continuous", "min_time"});
      c.controller = s == "axis_alternating" ? ControllerKind::kAxisAlternating
                     : s == "greedy_discrete" ? ControllerKind::kGreedyDiscrete
                     : s == "pd_continuous"   ? ControllerKind::kPdContinuous
                                              : ControllerKind::kMinTime;
    } else if (k == "waypoint_mapping") {
      const std::string s = ParseChoice(k, v, {"absolute", "relative", "relative_quadratic"});
      c.waypoint_mapping = s == "absolute"   ? WaypointMapping::kAbsolute
                           : s == "relative" ? WaypointMapping::kRelative
                                             : WaypointMapping::kRelativeQuadratic;
    } else if (k == "waypoint_scale") {
      c.waypoint_scale = ParseDouble(k, v, 1e-6, 1e6);
    } else if (k == "waypoint_radius") {
      c.waypoint_radius = ParseDouble(k, v, 1e-6, 1e6);
    } else if (k == "reach_tolerance") {
      c.reach_tolerance = ParseDouble(k, v, 0.0, 1e6);
    } else if (k == "axis_tolerance") {
      c.axis_tolerance = ParseDouble(k, v, 0.0, 1e6);
    } else if (k == "max_macro_steps") {
      c.max_macro_steps = static_cast<int>(ParseInt(k, v, 1, 1000000));
    } else if (k == "comm_hold_steps") {
      c.comm_hold_steps = static_cast<int>(ParseInt(k, v, 1, 1000000));
    } else if (k == "macro_sync") {
      c.sync = ParseChoice(k, v, {"async", "sync"}) == "sync";
    } else if (k == "gamma") {
      c.gamma = ParseDouble(k, v, 0.0, 1.0);
    } else if (k == "collision_in_reward") {
      c.collision_in_reward = ParseBool(k, v);
    } else if (k == "reward_source") {
      c.reward_source = ParseChoice(k, v, {"own", "team"}) == "own" ? RewardSource::kOwn
                                                                   : RewardSource::kTeam;
    } else if (k == "pd_kp") {
      c.pd_kp = ParseDouble(k, v, 1e-9, 1e6);
    } else if (k == "pd_kd") {
      c.pd_kd = ParseDouble(k, v, 0.0, 1e6);
    } else if (k == "avoid_radius") {
      c.avoid_radius = ParseDouble(k, v, 0.0, 1e6);
    } else if (k == "avoid_gain") {
      c.avoid_gain = ParseDouble(k, v, 1e-9, 1e6);
    } else if (k == "observe_waypoints") {
      c.observe_waypoints = ParseObserveExtra(k, v);
    } else if (k == "observe_time") {
      c.observe_time = ParseObserveExtra(k, v);
    } else if (k == "end_on_comm_change") {
      c.end_on_comm_change = ParseBool(k, v);
    } else if (k == "end_on_teammate_waypoint") {
      c.end_on_teammate_waypoint = ParseDouble(k, v, 0.0, 1e6);
    } else if (k == "learned_duration") {
      c.learned_duration = ParseBool(k, v);
    } else if (k == "stagger_start") {
      c.stagger_start = ParseBool(k, v);
    } else if (k == "decision_cost") {
      c.decision_cost = ParseDouble(k, v, 0.0, 1e6);
    } else if (k == "comm_head") {
      c.comm_categorical = ParseChoice(k, v, {"gaussian", "categorical"}) == "categorical";
    } else {
      used = false;
    }
    it = used ? kv.erase(it) : std::next(it);
  }
  c.Validate();
}

}  // namespace macmappo::actor::macro
