#include "actor/env/env.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "actor/env/scenario.h"

namespace macmappo::actor::env {
namespace {

std::string AgentLabel(const EnvSpec& spec, int agent) {
  return "agent " + std::to_string(agent) + " (" + spec.agents[agent].name + ")";
}

bool Finite(const Vec2& v) { return std::isfinite(v.x) && std::isfinite(v.y); }

}  // namespace

Env::Env(const std::string& scenario, const ScenarioParams& params, uint64_t seed) {
  // build the world and the spec once
  spec_.scenario = scenario;
  spec_.params = ResolveScenarioParams(scenario, params);
  scenario_ = MakeScenario(scenario, spec_.params);
  scenario_->Build(spec_.params, world_, spec_);
  world_.BuildCollidePairs();
  spec_.dim_c = world_.dim_c;

  // joint layout offsets and action totals
  int offset = 0;
  size_t max_obs = 0;
  for (AgentSpec& a : spec_.agents) {
    a.obs_offset = offset;
    offset += a.obs_dim;
    max_obs = std::max(max_obs, static_cast<size_t>(a.obs_dim));
    spec_.total_continuous_dim += a.continuous_dim;
  }
  spec_.total_obs_dim = offset;
  spec_.total_discrete_actions = spec_.num_agents();

  // buffers, allocated once
  state_.Resize(world_);
  actions_.Resize(world_);
  force_.assign(world_.num_agents, Vec2{});
  action_set_.assign(world_.num_agents, 0);
  rewards_.assign(world_.num_agents, 0.0);
  obs_scratch_.assign(max_obs, 0.0);
  Reset(seed);
}

Env::~Env() = default;
Env::Env(Env&&) noexcept = default;
Env& Env::operator=(Env&&) noexcept = default;

void Env::Reset(uint64_t seed) {
  rng_.Seed(seed);
  Reset();
}

void Env::Reset() {
  state_.Resize(world_);
  scenario_->Reset(world_, rng_, state_);
  FinishReset();
}

void Env::FinishReset() {
  std::fill(rewards_.begin(), rewards_.end(), 0.0);
  std::fill(action_set_.begin(), action_set_.end(), 0);
  global_reward_ = 0.0;
  terminated_ = false;
}

void Env::CheckAgent(int agent) const {
  if (agent < 0 || agent >= spec_.num_agents()) {
    throw std::invalid_argument("agent index " + std::to_string(agent) + " out of range (allowed 0.." +
                                std::to_string(spec_.num_agents() - 1) + ")");
  }
}

void Env::SetDiscreteAction(int agent, int64_t index) {
  CheckAgent(agent);
  const AgentSpec& a = spec_.agents[agent];
  if (index < 0 || index >= a.discrete_n) {
    throw std::invalid_argument(AgentLabel(spec_, agent) + ": discrete action " +
                                std::to_string(index) + " out of range (allowed 0.." +
                                std::to_string(a.discrete_n - 1) + ")");
  }
  // movement is the low digit: move = a % 5, comm = a / 5 (SPEC §3)
  Vec2 u{};
  if (a.moves) {
    const int64_t move = index % 5;
    index /= 5;
    if (move == 1) u.x = -1.0;
    if (move == 2) u.x = +1.0;
    if (move == 3) u.y = -1.0;
    if (move == 4) u.y = +1.0;
    u.x *= a.sensitivity;
    u.y *= a.sensitivity;
  }
  actions_.u[agent] = u;
  double* c = actions_.c.data() + static_cast<size_t>(agent) * world_.dim_c;
  std::fill(c, c + world_.dim_c, 0.0);
  if (a.speaks) c[index] = 1.0;
  action_set_[agent] = 1;
}

void Env::SetContinuousAction(int agent, std::span<const double> values) {
  CheckAgent(agent);
  const AgentSpec& a = spec_.agents[agent];
  if (static_cast<int>(values.size()) != a.continuous_dim) {
    throw std::invalid_argument(AgentLabel(spec_, agent) + ": continuous action has " +
                                std::to_string(values.size()) + " values (allowed: exactly " +
                                std::to_string(a.continuous_dim) + ")");
  }
  for (size_t k = 0; k < values.size(); ++k) {
    if (!std::isfinite(values[k])) {
      throw std::invalid_argument(AgentLabel(spec_, agent) + ": continuous action value " +
                                  std::to_string(k) + " is not finite (allowed: [0, 1])");
    }
  }
  const auto clip = [](double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); };
  // [noop, -x, +x, -y, +y, comm...]: u = (a2 - a1, a4 - a3) * sensitivity (SPEC §3)
  size_t k = 0;
  Vec2 u{};
  if (a.moves) {
    u.x = 0.0 + (clip(values[2]) - clip(values[1]));
    u.y = 0.0 + (clip(values[4]) - clip(values[3]));
    u.x *= a.sensitivity;
    u.y *= a.sensitivity;
    k = 5;
  }
  actions_.u[agent] = u;
  double* c = actions_.c.data() + static_cast<size_t>(agent) * world_.dim_c;
  std::fill(c, c + world_.dim_c, 0.0);
  if (a.speaks) {
    for (int j = 0; j < world_.dim_c; ++j) c[j] = clip(values[k + j]);
  }
  action_set_[agent] = 1;
}

void Env::Step() {
  if (done()) {
    throw std::logic_error("Env::Step called on a finished episode (steps=" +
                           std::to_string(state_.steps) + ", max_cycles=" +
                           std::to_string(spec_.params.max_cycles) + "); call Reset first");
  }
  for (int i = 0; i < world_.num_agents; ++i) {
    if (!action_set_[i]) {
      throw std::logic_error("Env::Step: " + AgentLabel(spec_, i) + " has no action for this step");
    }
  }
  StepWorld(world_, actions_, force_, state_);
  std::fill(action_set_.begin(), action_set_.end(), 0);

  // a non-finite state ends the episode as terminated, so nothing bootstraps from it
  for (int i = 0; i < world_.num_agents; ++i) {
    if (!Finite(state_.pos[i]) || !Finite(state_.vel[i])) {
      terminated_ = true;
      ++nonfinite_count_;
      break;
    }
  }
  global_reward_ = scenario_->Rewards(world_, state_, rewards_.data());
}

void Env::StepDiscrete(std::span<const int64_t> actions) {
  if (static_cast<int>(actions.size()) != world_.num_agents) {
    throw std::invalid_argument("StepDiscrete: got " + std::to_string(actions.size()) +
                                " actions (allowed: exactly one per agent, " +
                                std::to_string(world_.num_agents) + ")");
  }
  for (int i = 0; i < world_.num_agents; ++i) SetDiscreteAction(i, actions[i]);
  Step();
}

void Env::StepContinuous(std::span<const double> actions) {
  if (static_cast<int>(actions.size()) != spec_.total_continuous_dim) {
    throw std::invalid_argument("StepContinuous: got " + std::to_string(actions.size()) +
                                " values (allowed: exactly " +
                                std::to_string(spec_.total_continuous_dim) +
                                ", the agents' Box sizes concatenated)");
  }
  size_t k = 0;
  for (int i = 0; i < world_.num_agents; ++i) {
    const size_t n = static_cast<size_t>(spec_.agents[i].continuous_dim);
    SetContinuousAction(i, actions.subspan(k, n));
    k += n;
  }
  Step();
}

void Env::ObserveDouble(int agent, double* out) const {
  scenario_->Observe(world_, state_, agent, out);
}

void Env::Observe(int agent, float* out) const {
  const int n = spec_.agents[agent].obs_dim;
  scenario_->Observe(world_, state_, agent, obs_scratch_.data());
  for (int k = 0; k < n; ++k) out[k] = static_cast<float>(obs_scratch_[k]);
}

void Env::ObserveAll(float* out) const {
  for (const AgentSpec& a : spec_.agents) Observe(a.index, out + a.obs_offset);
}

void Env::SetState(const WorldState& s) {
  // sizes and indices must fit this scenario
  const size_t n_ent = world_.entities.size();
  const size_t n_ag = static_cast<size_t>(world_.num_agents);
  const auto fail = [&](const std::string& what) {
    throw std::invalid_argument(spec_.scenario + ": SetState: " + what);
  };
  if (s.pos.size() != n_ent || s.vel.size() != n_ent || s.color.size() != n_ent) {
    fail("pos/vel/color need " + std::to_string(n_ent) + " entities, got " +
         std::to_string(s.pos.size()) + "/" + std::to_string(s.vel.size()) + "/" +
         std::to_string(s.color.size()));
  }
  if (s.comm.size() != n_ag * world_.dim_c) {
    fail("comm needs " + std::to_string(n_ag * world_.dim_c) + " values, got " +
         std::to_string(s.comm.size()));
  }
  if (s.goal_a.size() != n_ag || s.goal_b.size() != n_ag) fail("goal_a/goal_b need one per agent");
  for (size_t i = 0; i < n_ag; ++i) {
    if (s.goal_a[i] < -1 || s.goal_a[i] >= static_cast<int>(n_ent) || s.goal_b[i] < -1 ||
        s.goal_b[i] >= static_cast<int>(n_ent)) {
      fail("goal index out of range for agent " + std::to_string(i) + " (allowed -1.." +
           std::to_string(n_ent - 1) + ")");
    }
  }
  if (s.key_landmark < -1 || s.key_landmark >= static_cast<int>(n_ent)) fail("key_landmark out of range");
  if (s.color_dim < 3 || s.color_dim > 4) fail("color_dim must be 3 or 4");
  if (s.steps < 0 || s.steps > spec_.params.max_cycles) {
    fail("steps=" + std::to_string(s.steps) + " out of range (allowed 0.." +
         std::to_string(spec_.params.max_cycles) + ")");
  }
  for (size_t e = 0; e < n_ent; ++e) {
    if (!Finite(s.pos[e]) || !Finite(s.vel[e])) fail("non-finite position or velocity");
  }
  for (double c : s.comm) {
    if (!std::isfinite(c)) fail("non-finite comm value");
  }
  if (const std::string e = scenario_->CheckAssignments(world_, s); !e.empty()) fail(e);
  state_ = s;
  std::fill(action_set_.begin(), action_set_.end(), 0);
  terminated_ = false;
}

}  // namespace macmappo::actor::env
