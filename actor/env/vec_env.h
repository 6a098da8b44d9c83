// K environments of one scenario stepped together, with auto-reset and contiguous buffers, so a
// worker thread can step hundreds of envs with no per-step allocation. Single-threaded.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "actor/env/env.h"

namespace macmappo::actor::env {

// A batch of `num_envs` Envs. Env j is seeded with `seed + j` on the first Reset(); later episodes
// continue each env's own RNG stream. Buffers are row-major per env:
//   obs        [K, total_obs_dim] float32 (the agents' observations concatenated, world order)
//   rewards    [K, num_agents]    float64
//   done flags [K]                1 when that env's episode ended at the last step
// After an env's episode ends, Step() writes its final observation to final_obs() and resets it,
// so obs() already holds the new episode's first observation.
class VecEnv {
 public:
  // Throws std::invalid_argument for bad scenario parameters or num_envs < 1.
  VecEnv(const std::string& scenario, const ScenarioParams& params, int num_envs, uint64_t seed);

  // Shared spec of every env.
  const EnvSpec& spec() const { return envs_.front().spec(); }
  // K.
  int num_envs() const { return static_cast<int>(envs_.size()); }

  // Resets env j with seed + j and writes every first observation into obs().
  void Reset();
  // Steps every env with discrete actions [K, num_agents] (world order within each env).
  // Throws std::invalid_argument on a wrong size or an out-of-range index (envs before the bad
  // one have already stepped).
  void StepDiscrete(std::span<const int64_t> actions);
  // Steps every env with continuous actions [K, total_continuous_dim]; throws as above.
  void StepContinuous(std::span<const double> actions);

  // [K, total_obs_dim] current observations.
  std::span<const float> obs() const { return obs_; }
  // [K, total_obs_dim] final observation of envs whose `dones()` flag is set; stale elsewhere.
  std::span<const float> final_obs() const { return final_obs_; }
  // [K, num_agents] rewards of the last step.
  std::span<const double> rewards() const { return rewards_; }
  // [K] episode ended at the last step (truncated or terminated).
  std::span<const uint8_t> dones() const { return dones_; }
  // [K] episode ended by the time limit at the last step.
  std::span<const uint8_t> truncated() const { return truncated_; }
  // [K] episode ended early (non-finite state) at the last step.
  std::span<const uint8_t> terminated() const { return terminated_; }
  // Episodes finished since construction, all envs together.
  int64_t episodes_completed() const { return episodes_completed_; }
  // Env `k` (for state inspection).
  Env& env(int k) { return envs_[k]; }
  const Env& env(int k) const { return envs_[k]; }

 private:
  void AfterStep(int k);

  std::vector<Env> envs_;
  uint64_t seed_;
  int obs_dim_;
  int n_agents_;
  std::vector<float> obs_;
  std::vector<float> final_obs_;
  std::vector<double> rewards_;
  std::vector<uint8_t> dones_, truncated_, terminated_;
  int64_t episodes_completed_ = 0;
};

}  // namespace macmappo::actor::env
