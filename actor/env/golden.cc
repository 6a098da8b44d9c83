#include "actor/env/golden.h"

#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "actor/env/env.h"

namespace macmappo::actor::env {
namespace {

using nlohmann::json;

constexpr size_t kMaxFailuresKept = 20;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

std::string Num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

// Scenario parameters from the file's "params" object (the file's values, not our defaults).
ScenarioParams ParamsFromJson(const std::string& scenario, const json& params, bool continuous) {
  common::KeyValues kv;
  for (const auto& [key, value] : params.items()) {
    if (value.is_boolean()) kv[key] = value.get<bool>() ? "true" : "false";
    else if (value.is_number_integer()) kv[key] = std::to_string(value.get<int64_t>());
    else if (value.is_number()) kv[key] = Num(value.get<double>());
    else throw std::runtime_error("param '" + key + "' is not a number or boolean");
  }
  kv["continuous_actions"] = continuous ? "true" : "false";
  return ParseScenarioParams(scenario, kv);
}

Vec2 ToVec2(const json& j) { return Vec2{j.at(0).get<double>(), j.at(1).get<double>()}; }

int GoalEntity(const json& g, const WorldSpec& w) {
  if (g.is_null()) return -1;
  const std::string type = g.at("type").get<std::string>();
  const int index = g.at("index").get<int>();
  return type == "agent" ? index : w.landmark(index);
}

// The recorded initial state as a WorldState for `env`.
WorldState StateFromJson(const json& init, const Env& env) {
  const WorldSpec& w = env.world();
  WorldState s = env.state();
  const json& agents = init.at("agents");
  const json& landmarks = init.at("landmarks");
  if (static_cast<int>(agents.size()) != w.num_agents ||
      static_cast<int>(landmarks.size()) != w.num_landmarks()) {
    throw std::runtime_error("initial_state entity counts do not match the scenario");
  }
  const auto set_color = [&](int e, const json& c) {
    s.color[e] = {0.0, 0.0, 0.0, 0.0};
    for (size_t k = 0; k < c.size() && k < 4; ++k) s.color[e][k] = c[k].get<double>();
    s.color_dim = static_cast<int>(c.size());
  };
  for (int i = 0; i < w.num_agents; ++i) {
    const json& a = agents[i];
    s.pos[i] = ToVec2(a.at("p_pos"));
    s.vel[i] = ToVec2(a.at("p_vel"));
    const json& c = a.at("c");
    for (int k = 0; k < w.dim_c; ++k) {
      s.comm[static_cast<size_t>(i) * w.dim_c + k] = c.empty() ? 0.0 : c.at(k).get<double>();
    }
    if (a.contains("color")) set_color(i, a["color"]);
    s.goal_a[i] = a.contains("goal_a") ? GoalEntity(a["goal_a"], w) : -1;
    s.goal_b[i] = a.contains("goal_b") ? GoalEntity(a["goal_b"], w) : -1;
    if (a.contains("key_landmark") && !a["key_landmark"].is_null()) {
      s.key_landmark = w.landmark(a["key_landmark"].get<int>());
    }
  }
  for (int j = 0; j < w.num_landmarks(); ++j) {
    const json& l = landmarks[j];
    s.pos[w.landmark(j)] = ToVec2(l.at("p_pos"));
    s.vel[w.landmark(j)] = ToVec2(l.at("p_vel"));
    if (l.contains("color")) set_color(w.landmark(j), l["color"]);
  }
  s.steps = 0;
  return s;
}

// Checks the built scenario against the file's "world" description; throws on a mismatch.
void CheckSpec(const json& world, const Env& env) {
  const EnvSpec& spec = env.spec();
  const json& agents = world.at("agents");
  const auto fail = [](const std::string& what) { throw std::runtime_error("spec mismatch: " + what); };
  if (static_cast<int>(agents.size()) != spec.num_agents()) fail("number of agents");
  if (world.at("dim_c").get<int>() != spec.dim_c) fail("dim_c");
  for (int i = 0; i < spec.num_agents(); ++i) {
    const json& a = agents[i];
    const AgentSpec& s = spec.agents[i];
    const EntityProps& p = env.world().entities[i];
    if (a.at("name").get<std::string>() != s.name) fail("agent " + std::to_string(i) + " name");
    if (a.at("size").get<double>() != p.size) fail(s.name + " size");
    if (a.at("movable").get<bool>() != p.movable) fail(s.name + " movable");
    if (a.at("collide").get<bool>() != p.collide) fail(s.name + " collide");
    if (a.at("silent").get<bool>() != p.silent) fail(s.name + " silent");
    const double accel = a.at("accel").is_null() ? -1.0 : a["accel"].get<double>();
    const double max_speed = a.at("max_speed").is_null() ? -1.0 : a["max_speed"].get<double>();
    if (accel != p.accel) fail(s.name + " accel");
    if (max_speed != p.max_speed) fail(s.name + " max_speed");
    if (world.at("obs_dims").at(s.name).get<int>() != s.obs_dim) fail(s.name + " obs_dim");
    if (world.at("action_spaces").at(s.name).at("n").get<int>() != s.discrete_n) {
      fail(s.name + " discrete n");
    }
  }
  const json& landmarks = world.at("landmarks");
  if (static_cast<int>(landmarks.size()) != env.world().num_landmarks()) fail("number of landmarks");
  for (int j = 0; j < env.world().num_landmarks(); ++j) {
    const EntityProps& p = env.world().entities[env.world().landmark(j)];
    const LandmarkSpec& l = spec.landmarks[j];
    if (landmarks[j].at("name").get<std::string>() != l.name) fail("landmark " + std::to_string(j) + " name");
    if (landmarks[j].at("kind").get<std::string>() != l.kind) fail(l.name + " kind");
    if (landmarks[j].at("size").get<double>() != p.size) fail(l.name + " size");
    if (landmarks[j].at("collide").get<bool>() != p.collide) fail(l.name + " collide");
  }
}

// Compares one episode; appends mismatches to `errors`. Returns true when it matched.
bool ReplayEpisode(const std::string& scenario, const json& file, const json& ep, int ep_index,
                   GoldenFileResult& result, std::vector<std::string>& errors) {
  const bool continuous = ep.at("mode").get<std::string>() == "continuous";
  Env env(scenario, ParamsFromJson(scenario, file.at("params"), continuous));
  const EnvSpec& spec = env.spec();
  const bool exp_rewards = scenario == "simple_tag" || scenario == "simple_world_comm";
  if (ep_index == 0) CheckSpec(file.at("world"), env);
  env.SetState(StateFromJson(ep.at("initial_state"), env));

  const size_t errors_before = errors.size();
  std::string where;
  const auto mismatch = [&](const std::string& what, double got, double want) {
    if (errors.size() < kMaxFailuresKept) {
      errors.push_back("episode " + std::to_string(ep_index) + " " + where + ": " + what +
                       ": got " + Num(got) + ", want " + Num(want));
    } else {
      errors.push_back("");  // counted, not kept
    }
  };
  const auto exact = [&](const std::string& what, double got, const json& want) {
    ++result.values_compared;
    const double w = want.get<double>();
    if (!SameBits(got, w)) mismatch(what, got, w);
  };
  std::vector<double> obs64(64);
  std::vector<float> obs32(64);
  const auto check_obs = [&](const json& want_obs) {
    for (int i = 0; i < spec.num_agents(); ++i) {
      const AgentSpec& a = spec.agents[i];
      const json& want = want_obs.at(i);
      if (static_cast<int>(want.size()) != a.obs_dim) {
        mismatch(a.name + " obs length", a.obs_dim, static_cast<double>(want.size()));
        continue;
      }
      obs64.resize(a.obs_dim);
      obs32.resize(a.obs_dim);
      env.ObserveDouble(i, obs64.data());
      env.Observe(i, obs32.data());
      for (int k = 0; k < a.obs_dim; ++k) {
        exact(a.name + " obs[" + std::to_string(k) + "]", obs64[k], want[k]);
        const float want32 = static_cast<float>(want[k].get<double>());
        if (std::memcmp(&obs32[k], &want32, sizeof(float)) != 0) {
          mismatch(a.name + " float32 obs[" + std::to_string(k) + "]", obs32[k], want32);
        }
      }
    }
  };

  where = "initial";
  check_obs(ep.at("initial_obs"));
  std::vector<double> cont;
  for (const json& step : ep.at("steps")) {
    where = "step " + std::to_string(step.at("t").get<int>());
    // apply the recorded actions
    const json& actions = step.at("actions");
    for (int i = 0; i < spec.num_agents(); ++i) {
      if (continuous) {
        cont = actions.at(i).get<std::vector<double>>();
        env.SetContinuousAction(i, cont);
      } else {
        env.SetDiscreteAction(i, actions.at(i).get<int64_t>());
      }
    }
    env.Step();
    // decoded forces, agent state, observations, rewards, truncation
    for (int i = 0; i < spec.num_agents(); ++i) {
      const std::string& name = spec.agents[i].name;
      const Vec2 u = spec.agents[i].moves ? env.last_actions().u[i] : Vec2{};
      exact(name + " u.x", u.x, step.at("u").at(i).at(0));
      exact(name + " u.y", u.y, step.at("u").at(i).at(1));
      const json& ag = step.at("agents").at(i);
      exact(name + " p_pos.x", env.state().pos[i].x, ag.at("p_pos").at(0));
      exact(name + " p_pos.y", env.state().pos[i].y, ag.at("p_pos").at(1));
      exact(name + " p_vel.x", env.state().vel[i].x, ag.at("p_vel").at(0));
      exact(name + " p_vel.y", env.state().vel[i].y, ag.at("p_vel").at(1));
      const json& c = ag.at("c");
      for (size_t k = 0; k < c.size(); ++k) {
        exact(name + " c[" + std::to_string(k) + "]",
              env.state().comm[static_cast<size_t>(i) * spec.dim_c + k], c[k]);
      }
      const double got_r = env.rewards()[i];
      const double want_r = step.at("rewards").at(i).get<double>();
      ++result.values_compared;
      if (!SameBits(got_r, want_r)) {
        const double tol = kExpRewardTol * std::max(1.0, std::abs(want_r));
        if (exp_rewards && std::abs(got_r - want_r) <= tol) {
          ++result.rewards_within_tolerance;
        } else {
          mismatch(name + " reward", got_r, want_r);
        }
      }
    }
    check_obs(step.at("obs"));
    if (step.at("truncated").get<bool>() != env.truncated()) {
      mismatch("truncated flag", env.truncated(), step.at("truncated").get<bool>());
    }
  }
  (continuous ? result.continuous_episodes : result.discrete_episodes)++;
  return errors.size() == errors_before;
}

}  // namespace

GoldenFileResult ReplayGoldenFile(const std::string& path) {
  GoldenFileResult result;
  result.path = path;
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  json file;
  try {
    file = json::parse(in);
  } catch (const json::exception& e) {
    throw std::runtime_error(path + ": not valid JSON: " + e.what());
  }
  if (!file.is_object() || !file.contains("episodes")) {
    throw NotATraceError(path + ": not a golden trace (no \"episodes\")");
  }
  try {
    if (file.value("format_version", 0) != 1) {
      throw std::runtime_error("format_version is not 1");
    }
    result.scenario = file.at("scenario").get<std::string>();
    std::vector<std::string> errors;
    int index = 0;
    for (const json& ep : file.at("episodes")) {
      const bool ok = ReplayEpisode(result.scenario, file, ep, index++, result, errors);
      (ok ? result.episodes_passed : result.episodes_failed)++;
    }
    for (const std::string& e : errors) {
      if (!e.empty()) result.failures.push_back(e);
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  return result;
}

}  // namespace macmappo::actor::env
