// What one update reports: its figures (UpdateStats, a metrics row's learner columns) and, on
// request, what it computed for each transition (UpdateRecord). Plain data without LibTorch, so
// that the run record and the progress line build without it.
#pragma once

#include <cstdint>
#include <vector>

namespace macmappo::learner {

// Diagnostics of one update.
struct UpdateStats {
  int64_t update = 0;            // updates done, this one included
  int64_t version = 0;           // policy version after the update
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0;
  int epochs = 0;                // PPO epochs run (fewer than ppo_epochs when target_kl stopped it)
  double explained_variance = 0;
  double cost_value_loss = 0;      // cost critics' loss (0 unless cost_limit is set)
  double episode_cost = 0;         // mean over the batch's episodes of half the summed agent
                                   // costs (= collisions); what the multiplier is updated from
  double lagrange_multiplier = 0;  // lambda used in this update (0 unless cost_limit is set)
  double actor_grad_norm = 0, critic_grad_norm = 0;  // last minibatch, mean over networks
  double lr = 0, critic_lr = 0;  // the rates this update used (after lr_schedule)
  double entropy_coef = 0;        // the entropy weight this update used (after entropy_schedule)
  int64_t batch_transitions = 0;
  int64_t batch_env_steps = 0;
  int64_t batch_episodes = 0;
  double policy_lag_min = 0, policy_lag_mean = 0, policy_lag_max = 0;
  double assembly_s = 0, forward_s = 0, backward_s = 0, optimizer_s = 0;  // time shares [s]
  double allreduce_s = 0;  // learner group: thread time in collectives (inside the shares above too)
};

// What one update computed for each transition of its batch (for tests and diagnostics), filled
// by Update(record). Index [e][j]: the j-th transition of the e-th pending episode, in the order
// AddEpisode received them.
struct UpdateRecord {
  struct Row {
    double value = 0, next_value = 0;  // V(s), V(s') before the update, de-normalized (raw units)
    double advantage = 0, ret = 0;     // per-agent gamma^tau GAE of the reward, and its return
                                       // (the critic's target before ValueNorm)
    double cost_value = 0, cost_next_value = 0, cost_advantage = 0, cost_ret = 0;  // cost_limit set
    double policy_advantage = 0;       // what the policy loss weighs: normalized, and with
                                       // cost_limit (A - lambda A_c) / (1 + lambda)
  };
  std::vector<std::vector<Row>> rows;
};

}  // namespace macmappo::learner
