#include "actor/env/scenario.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "actor/env/scenarios.h"
#include "common/kv.h"

namespace macmappo::actor::env {
namespace {

// Which upstream constructor parameters each scenario takes, besides max_cycles and
// continuous_actions (SPEC §6).
std::vector<std::string> ScenarioKeys(const std::string& scenario) {
  if (scenario == "simple_spread") return {"N", "local_ratio"};
  if (scenario == "simple_adversary") return {"N"};
  if (scenario == "simple_reference") return {"local_ratio"};
  if (scenario == "simple_tag") return {"num_good", "num_adversaries", "num_obstacles"};
  if (scenario == "simple_world_comm") {
    return {"num_good", "num_adversaries", "num_obstacles", "num_food", "num_forests"};
  }
  return {};
}

void CheckKnown(const std::string& scenario) {
  for (const std::string& s : ScenarioNames()) {
    if (s == scenario) return;
  }
  throw std::invalid_argument("unknown scenario '" + scenario +
                              "' (allowed: " + common::Join(ScenarioNames()) + ")");
}

constexpr int kMaxEntities = 256;  // generous cap so a typo like N=1000000 fails fast
constexpr int kMaxForests = 64;    // forest membership is a 64-bit mask per agent

void CheckRange(const std::string& scenario, const char* key, int value, int lo, int hi) {
  if (value < lo || value > hi) {
    throw std::invalid_argument(scenario + ": " + key + "=" + std::to_string(value) +
                                " is out of range (allowed: " + std::to_string(lo) + ".." +
                                std::to_string(hi) + ")");
  }
}

}  // namespace

const std::vector<std::string>& ScenarioNames() {
  static const std::vector<std::string> kNames = {
      "simple",           "simple_adversary", "simple_crypto",
      "simple_push",      "simple_reference", "simple_speaker_listener",
      "simple_spread",    "simple_tag",       "simple_world_comm"};
  return kNames;
}

ScenarioParams ResolveScenarioParams(const std::string& scenario, ScenarioParams p) {
  CheckKnown(scenario);
  const std::vector<std::string> keys = ScenarioKeys(scenario);
  const auto takes = [&](const char* k) {
    for (const std::string& s : keys) {
      if (s == k) return true;
    }
    return false;
  };
  // reject parameters the scenario does not take
  const auto reject_if_set = [&](const char* key, bool set) {
    if (set && !takes(key)) {
      throw std::invalid_argument(scenario + " does not take parameter '" + key +
                                  "' (it takes: " +
                                  common::Join([&] {
                                    std::vector<std::string> all = keys;
                                    all.push_back("max_cycles");
                                    all.push_back("continuous_actions");
                                    return all;
                                  }()) +
                                  ")");
    }
  };
  reject_if_set("N", p.n != -1);
  reject_if_set("local_ratio", p.local_ratio != 0.5);
  reject_if_set("num_good", p.num_good != -1);
  reject_if_set("num_adversaries", p.num_adversaries != -1);
  reject_if_set("num_obstacles", p.num_obstacles != -1);
  reject_if_set("num_food", p.num_food != -1);
  reject_if_set("num_forests", p.num_forests != -1);

  // defaults (SPEC §6)
  if (scenario == "simple_spread" && p.n == -1) p.n = 3;
  if (scenario == "simple_adversary" && p.n == -1) p.n = 2;
  if (scenario == "simple_tag") {
    if (p.num_good == -1) p.num_good = 1;
    if (p.num_adversaries == -1) p.num_adversaries = 3;
    if (p.num_obstacles == -1) p.num_obstacles = 2;
  }
  if (scenario == "simple_world_comm") {
    if (p.num_good == -1) p.num_good = 2;
    if (p.num_adversaries == -1) p.num_adversaries = 4;
    if (p.num_obstacles == -1) p.num_obstacles = 1;
    if (p.num_food == -1) p.num_food = 2;
    if (p.num_forests == -1) p.num_forests = 2;
  }

  // ranges
  CheckRange(scenario, "max_cycles", p.max_cycles, 1, 1000000);
  if (takes("N")) CheckRange(scenario, "N", p.n, 1, kMaxEntities);
  if (takes("local_ratio") && !(p.local_ratio >= 0.0 && p.local_ratio <= 1.0)) {
    throw std::invalid_argument(scenario + ": local_ratio=" + std::to_string(p.local_ratio) +
                                " is out of range (allowed: 0 .. 1)");
  }
  if (takes("num_good")) CheckRange(scenario, "num_good", p.num_good, 1, kMaxEntities);
  if (takes("num_adversaries")) {
    CheckRange(scenario, "num_adversaries", p.num_adversaries, 1, kMaxEntities);
  }
  if (takes("num_obstacles")) {
    CheckRange(scenario, "num_obstacles", p.num_obstacles, 0, kMaxEntities);
  }
  if (takes("num_food")) CheckRange(scenario, "num_food", p.num_food, 1, kMaxEntities);
  if (takes("num_forests")) CheckRange(scenario, "num_forests", p.num_forests, 0, kMaxForests);
  return p;
}

ScenarioParams ParseScenarioParams(const std::string& scenario, const common::KeyValues& kv) {
  CheckKnown(scenario);
  ScenarioParams p;
  std::vector<std::string> allowed = ScenarioKeys(scenario);
  allowed.push_back("max_cycles");
  allowed.push_back("continuous_actions");
  for (const auto& [key, value] : kv) {
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
      throw std::invalid_argument("unknown key '" + key + "' for " + scenario +
                                  " (scenario parameters: " + common::Join(allowed) + ")");
    }
    const std::string k = scenario + "." + key;
    if (key == "max_cycles") p.max_cycles = static_cast<int>(common::ParseInt(k, value, 1, 1000000));
    if (key == "continuous_actions") p.continuous_actions = common::ParseBool(k, value);
    if (key == "N") p.n = static_cast<int>(common::ParseInt(k, value, 1, kMaxEntities));
    if (key == "local_ratio") p.local_ratio = common::ParseDouble(k, value, 0.0, 1.0);
    if (key == "num_good") p.num_good = static_cast<int>(common::ParseInt(k, value, 1, kMaxEntities));
    if (key == "num_adversaries") {
      p.num_adversaries = static_cast<int>(common::ParseInt(k, value, 1, kMaxEntities));
    }
    if (key == "num_obstacles") {
      p.num_obstacles = static_cast<int>(common::ParseInt(k, value, 0, kMaxEntities));
    }
    if (key == "num_food") p.num_food = static_cast<int>(common::ParseInt(k, value, 1, kMaxEntities));
    if (key == "num_forests") {
      p.num_forests = static_cast<int>(common::ParseInt(k, value, 0, kMaxForests));
    }
  }
  return ResolveScenarioParams(scenario, p);
}

common::KeyValues ScenarioParamsToKeyValues(const std::string& scenario,
                                            const ScenarioParams& p) {
  common::KeyValues kv;
  kv["max_cycles"] = std::to_string(p.max_cycles);
  kv["continuous_actions"] = p.continuous_actions ? "true" : "false";
  for (const std::string& key : ScenarioKeys(scenario)) {
    if (key == "N") kv[key] = std::to_string(p.n);
    if (key == "local_ratio") {
      char buf[32];
      std::snprintf(buf, sizeof(buf), "%.17g", p.local_ratio);
      kv[key] = buf;
    }
    if (key == "num_good") kv[key] = std::to_string(p.num_good);
    if (key == "num_adversaries") kv[key] = std::to_string(p.num_adversaries);
    if (key == "num_obstacles") kv[key] = std::to_string(p.num_obstacles);
    if (key == "num_food") kv[key] = std::to_string(p.num_food);
    if (key == "num_forests") kv[key] = std::to_string(p.num_forests);
  }
  return kv;
}

std::unique_ptr<Scenario> MakeScenario(const std::string& name, const ScenarioParams& params) {
  if (name == "simple") return detail::MakeSimple();
  if (name == "simple_adversary") return detail::MakeAdversary();
  if (name == "simple_crypto") return detail::MakeCrypto();
  if (name == "simple_push") return detail::MakePush();
  if (name == "simple_reference") return detail::MakeReference(params.local_ratio);
  if (name == "simple_speaker_listener") return detail::MakeSpeakerListener();
  if (name == "simple_spread") return detail::MakeSpread(params.local_ratio);
  if (name == "simple_tag") return detail::MakeTag();
  if (name == "simple_world_comm") return detail::MakeWorldComm();
  CheckKnown(name);
  return nullptr;
}

std::string Scenario::CheckAssignments(const WorldSpec&, const WorldState&) const { return ""; }

std::string ExpectAgent(const WorldSpec& world, int e, const std::string& what) {
  if (e >= 0 && e < world.num_agents) return "";
  return what + "=" + std::to_string(e) + " must be an agent index (0.." +
         std::to_string(world.num_agents - 1) + ")";
}

std::string ExpectLandmark(const WorldSpec& world, int e, const std::string& what) {
  if (e >= world.num_agents && e < static_cast<int>(world.entities.size())) return "";
  return what + "=" + std::to_string(e) + " must be a landmark entity index (" +
         std::to_string(world.num_agents) + ".." + std::to_string(world.entities.size() - 1) + ")";
}

void ObsLayout::Add(AgentSpec& agent, ObsKind kind, int count) {
  constexpr float kInf = std::numeric_limits<float>::infinity();
  float lo = -kInf;
  float hi = kInf;
  switch (kind) {
    case ObsKind::kVelocity:
      if (agent.max_speed >= 0.0) {
        // the clamp (v / s) * max_speed can land one ulp above max_speed
        hi = std::nextafter(static_cast<float>(agent.max_speed), kInf);
        lo = -hi;
      }
      break;
    case ObsKind::kColor:
    case ObsKind::kComm:
      lo = 0.0f;
      hi = 1.0f;
      break;
    case ObsKind::kFlag:
      lo = -1.0f;
      hi = 1.0f;
      break;
    case ObsKind::kPosition:
    case ObsKind::kRelPosition:
      break;
  }
  for (int i = 0; i < count; ++i) {
    agent.obs_kinds.push_back(kind);
    agent.obs_low.push_back(lo);
    agent.obs_high.push_back(hi);
  }
  agent.obs_dim = static_cast<int>(agent.obs_kinds.size());
}

void SetActionSpaces(const EntityProps& props, int dim_c, AgentSpec& agent) {
  agent.moves = props.movable;
  agent.speaks = !props.silent;
  agent.comm_dim = props.silent ? 0 : dim_c;
  agent.size = props.size;
  agent.max_speed = props.max_speed;
  agent.sensitivity = props.accel >= 0.0 ? props.accel : 5.0;
  // SPEC §3: Discrete 5 / 5*dim_c / dim_c; Box 5 (+ dim_c)
  if (props.movable) {
    agent.discrete_n = props.silent ? 5 : 5 * dim_c;
    agent.continuous_dim = props.silent ? 5 : 5 + dim_c;
  } else {
    agent.discrete_n = props.silent ? 0 : dim_c;
    agent.continuous_dim = props.silent ? 0 : dim_c;
  }
}

}  // namespace macmappo::actor::env
