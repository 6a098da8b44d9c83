#include "actor/env/vec_env.h"

#include <stdexcept>

namespace macmappo::actor::env {

VecEnv::VecEnv(const std::string& scenario, const ScenarioParams& params, int num_envs,
               uint64_t seed)
    : seed_(seed) {
  if (num_envs < 1 || num_envs > 1000000) {
    throw std::invalid_argument("num_envs=" + std::to_string(num_envs) +
                                " is out of range (allowed: 1..1000000)");
  }
  envs_.reserve(num_envs);
  for (int j = 0; j < num_envs; ++j) envs_.emplace_back(scenario, params, seed + j);
  obs_dim_ = spec().total_obs_dim;
  n_agents_ = spec().num_agents();
  obs_.assign(static_cast<size_t>(num_envs) * obs_dim_, 0.0f);
  final_obs_.assign(obs_.size(), 0.0f);
  rewards_.assign(static_cast<size_t>(num_envs) * n_agents_, 0.0);
  dones_.assign(num_envs, 0);
  truncated_.assign(num_envs, 0);
  terminated_.assign(num_envs, 0);
  Reset();
}

void VecEnv::Reset() {
  for (int k = 0; k < num_envs(); ++k) {
    envs_[k].Reset(seed_ + static_cast<uint64_t>(k));
    envs_[k].ObserveAll(obs_.data() + static_cast<size_t>(k) * obs_dim_);
  }
  std::fill(rewards_.begin(), rewards_.end(), 0.0);
  std::fill(dones_.begin(), dones_.end(), 0);
  std::fill(truncated_.begin(), truncated_.end(), 0);
  std::fill(terminated_.begin(), terminated_.end(), 0);
}

void VecEnv::AfterStep(int k) {
  Env& e = envs_[k];
  const auto r = e.rewards();
  double* rk = rewards_.data() + static_cast<size_t>(k) * n_agents_;
  for (int i = 0; i < n_agents_; ++i) rk[i] = r[i];
  truncated_[k] = e.truncated() ? 1 : 0;
  terminated_[k] = e.terminated() ? 1 : 0;
  dones_[k] = e.done() ? 1 : 0;
  float* ok = obs_.data() + static_cast<size_t>(k) * obs_dim_;
  if (dones_[k]) {
    // keep the final observation for bootstrapping, then auto-reset
    e.ObserveAll(final_obs_.data() + static_cast<size_t>(k) * obs_dim_);
    e.Reset();
    ++episodes_completed_;
  }
  e.ObserveAll(ok);
}

void VecEnv::StepDiscrete(std::span<const int64_t> actions) {
  if (actions.size() != static_cast<size_t>(num_envs()) * n_agents_) {
    throw std::invalid_argument("VecEnv::StepDiscrete: got " + std::to_string(actions.size()) +
                                " actions (allowed: num_envs * num_agents = " +
                                std::to_string(num_envs() * n_agents_) + ")");
  }
  for (int k = 0; k < num_envs(); ++k) {
    envs_[k].StepDiscrete(actions.subspan(static_cast<size_t>(k) * n_agents_, n_agents_));
    AfterStep(k);
  }
}

void VecEnv::StepContinuous(std::span<const double> actions) {
  const size_t per_env = static_cast<size_t>(spec().total_continuous_dim);
  if (actions.size() != static_cast<size_t>(num_envs()) * per_env) {
    throw std::invalid_argument("VecEnv::StepContinuous: got " + std::to_string(actions.size()) +
                                " values (allowed: num_envs * total_continuous_dim = " +
                                std::to_string(num_envs() * per_env) + ")");
  }
  for (int k = 0; k < num_envs(); ++k) {
    envs_[k].StepContinuous(actions.subspan(static_cast<size_t>(k) * per_env, per_env));
    AfterStep(k);
  }
}

}  // namespace macmappo::actor::env
