// Learner internals shared by learner.cc and checkpoint.cc (not a public header).
#pragma once

#include <memory>
#include <vector>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include "common/nets/networks.h"
#include "learner/flat_adam.h"
#include "learner/learner.h"

namespace macmappo::learner {

struct Learner::Impl {
  std::vector<common::Critic> critics;                            // one per critic
  std::vector<std::unique_ptr<torch::optim::Adam>> critic_opts;   // one per critic
  std::vector<std::unique_ptr<torch::optim::Adam>> actor_opts;    // one per role
  std::vector<common::Critic> cost_critics;                       // cost_limit set: one per critic
  std::vector<std::unique_ptr<torch::optim::Adam>> cost_critic_opts;
  // each optimizer's parameters, gradients and moments in flat buffers (flat_adam.h); the
  // update steps through these, checkpoints save and load the optimizers above
  std::vector<std::unique_ptr<FlatAdam>> actor_flat, critic_flat, cost_critic_flat;
  at::Generator shuffle_gen;                                      // minibatch permutations

  // every network's optimizer: actors (role order), critics, cost critics
  std::vector<FlatAdam*> all_flat() const {
    std::vector<FlatAdam*> out;
    for (const auto* list : {&actor_flat, &critic_flat, &cost_critic_flat}) {
      for (const auto& f : *list) out.push_back(f.get());
    }
    return out;
  }
};

}  // namespace macmappo::learner
