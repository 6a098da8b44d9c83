// The figures an update reports (UpdateStats), summed over its minibatch steps epoch by epoch in
// (minibatch, chain) order, so a run's figures do not depend on which thread ran which step:
// the means of the actors' losses, entropies, KLs and clip fractions and of the critics' losses,
// the last step's gradient norms, the time shares, and each epoch's KL for target_kl.
// Not thread-safe: one thread adds the epochs after their steps ran.
#pragma once

#include <span>

#include "learner/learner.h"
#include "learner/minibatch_steps.h"

namespace macmappo::learner {

// What one epoch's actor steps moved the policy: summed approximate KL over `steps` actor steps.
struct EpochKl {
  double sum = 0, steps = 0;
};

class UpdateFigures {
 public:
  // For an ensemble whose value critics are members [0, n_critics) (cost critics after them).
  explicit UpdateFigures(int n_critics) : n_critics_(n_critics) {}

  // Adds one epoch's steps, `steps[mb * chains + k]` (MinibatchSteps::RunEpochs' order): their
  // time shares into `st` (added to what it holds), the last gradient norms (the actors': the
  // last actor step's; the critics': the mean over the value critics of the last minibatch any
  // ran) and one to st.epochs. Returns the epoch's KL.
  EpochKl AddEpoch(std::span<const MinibatchTask> steps, size_t chains, UpdateStats& st);
  // Writes the means over every step added into `st`: policy_loss, entropy, approx_kl,
  // clip_fraction (over actor steps), value_loss, cost_value_loss (over value critic steps).
  void Finish(UpdateStats& st) const;

 private:
  int n_critics_;
  double policy_loss_ = 0, value_loss_ = 0, cost_value_loss_ = 0, entropy_ = 0, kl_ = 0, clip_fraction_ = 0;
  int actor_steps_ = 0, critic_steps_ = 0;
};

}  // namespace macmappo::learner
