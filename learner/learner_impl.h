// Learner internals shared by learner.cc and checkpoint.cc (not a public header).
#pragma once

#include <memory>
#include <vector>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include "learner/nets/networks.h"
#include "learner/flat_adam.h"
#include "learner/learner.h"

namespace macmappo::learner {

struct Learner::Impl {
  // every critic as one ensemble: the value critics are members [0, n_critics), the
  // cost critics (cost_limit set) members [n_critics, 2 n_critics); one optimizer over them all,
  // each member clipping and stepping as a separate optimizer would (FlatAdam's members)
  learner::CriticEnsemble critics{nullptr};
  int n_critics = 0;
  std::unique_ptr<torch::optim::Adam> critic_opt;
  std::unique_ptr<FlatAdam> critic_flat;
  std::vector<std::unique_ptr<torch::optim::Adam>> actor_opts;    // one per role
  // each optimizer's parameters, gradients and moments in flat buffers (flat_adam.h); the
  // update steps through these; checkpoints save and load actor_opts, and the ensemble member by
  // member as separate critics and optimizers (checkpoint.cc)
  std::vector<std::unique_ptr<FlatAdam>> actor_flat;
  at::Generator shuffle_gen;                                      // minibatch permutations

  // the actors' optimizers, in role order
  std::vector<FlatAdam*> actor_flat_ptrs() const {
    std::vector<FlatAdam*> out;
    for (const auto& f : actor_flat) out.push_back(f.get());
    return out;
  }
  // every network's optimizer: the actors', then the critic ensemble's
  std::vector<FlatAdam*> all_flat() const {
    std::vector<FlatAdam*> out = actor_flat_ptrs();
    out.push_back(critic_flat.get());
    return out;
  }
};

}  // namespace macmappo::learner
