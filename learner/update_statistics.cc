#include "learner/update_statistics.h"

namespace macmappo::learner {

EpochKl UpdateFigures::AddEpoch(std::span<const MinibatchTask> steps, size_t chains, UpdateStats& st) {
  EpochKl epoch;
  ++st.epochs;
  for (size_t at = 0; at < steps.size(); at += chains) {
    double norm_sum = 0;  // the value critics' gradient norms at this step (mean over them)
    int ran = 0;
    for (size_t k = 0; k < chains; ++k) {
      const MinibatchTask& task = steps[at + k];
      if (!task.ran) continue;
      st.forward_s += task.stats.forward_s;
      st.backward_s += task.stats.backward_s;
      st.optimizer_s += task.stats.optimizer_s;
      st.allreduce_s += task.stats.allreduce_s;
      switch (task.kind) {
        case MinibatchTask::kActor:
          st.actor_grad_norm = task.grad_norm;
          policy_loss_ += task.loss;
          entropy_ += task.entropy;
          kl_ += task.approx_kl;
          clip_fraction_ += task.clip_fraction;
          ++actor_steps_;
          epoch.sum += task.approx_kl;
          epoch.steps += 1;
          break;
        case MinibatchTask::kCritics:
          for (int j = 0; j < task.member_count; ++j) {
            if (!task.member_ran[j]) continue;
            if (task.member_lo + j < n_critics_) {
              value_loss_ += task.member_loss[j];
              ++critic_steps_;
              norm_sum += task.member_norm[j];
              ++ran;
            } else {
              cost_value_loss_ += task.member_loss[j];
            }
          }
          break;
      }
    }
    if (ran > 0) st.critic_grad_norm = norm_sum / ran;
  }
  return epoch;
}

void UpdateFigures::Finish(UpdateStats& st) const {
  st.policy_loss = actor_steps_ ? policy_loss_ / actor_steps_ : 0.0;
  st.entropy = actor_steps_ ? entropy_ / actor_steps_ : 0.0;
  st.approx_kl = actor_steps_ ? kl_ / actor_steps_ : 0.0;
  st.clip_fraction = actor_steps_ ? clip_fraction_ / actor_steps_ : 0.0;
  st.value_loss = critic_steps_ ? value_loss_ / critic_steps_ : 0.0;
  st.cost_value_loss = critic_steps_ ? cost_value_loss_ / critic_steps_ : 0.0;
}

}  // namespace macmappo::learner
