#include "common/nets/policy_bank.h"

#include <stdexcept>

#include <ATen/CPUGeneratorImpl.h>

namespace macmappo::common {

PolicyBank::PolicyBank(const TaskSpec& task, const PolicyConfig& config)
    : task_(task), config_(config), gen_(at::make_generator<at::CPUGeneratorImpl>(0)) {
  config_.Validate();
  role_of_.assign(task.num_agents(), -1);
  for (int i = 0; i < task.num_agents(); ++i) {
    const AgentTaskSpec& a = task.agents[i];
    int r = 0;
    while (r < num_roles() && roles_[r] != a.role) ++r;
    if (r == num_roles()) {
      roles_.push_back(a.role);
      const int in_dim = a.obs_dim + (config_.actor_agent_id ? task.num_agents() : 0);
      input_dims_.push_back(in_dim);
      actors_.emplace_back(in_dim, a.heads, config_.mlp, config_.log_std_init);
    } else {
      // agents that share an actor must share its layout
      const AgentTaskSpec& first = task.agents[std::distance(role_of_.begin(),
                                                            std::find(role_of_.begin(), role_of_.end(), r))];
      if (first.obs_dim != a.obs_dim || first.action_dim() != a.action_dim()) {
        throw std::invalid_argument("agents " + first.name + " and " + a.name + " share role " +
                                    a.role + " but not their layouts");
      }
    }
    role_of_[i] = r;
  }
}

void PolicyBank::Seed(uint64_t seed) { gen_ = at::make_generator<at::CPUGeneratorImpl>(seed); }

torch::Tensor PolicyBank::MakeInput(int role, std::span<const float> obs,
                                    std::span<const int> agents) const {
  const int64_t b = static_cast<int64_t>(agents.size());
  const int obs_dim = input_dims_[role] - (config_.actor_agent_id ? task_.num_agents() : 0);
  torch::Tensor x = torch::from_blob(const_cast<float*>(obs.data()), {b, obs_dim}, torch::kFloat32);
  if (!config_.actor_agent_id) return x;
  torch::Tensor onehot = torch::zeros({b, task_.num_agents()});
  for (int64_t k = 0; k < b; ++k) onehot[k][agents[k]] = 1.0f;
  return torch::cat({x, onehot}, 1);
}

void PolicyBank::Act(int role, std::span<const float> obs, std::span<const int> agents,
                     bool deterministic, std::vector<float>& actions,
                     std::vector<float>& log_probs) {
  torch::NoGradGuard no_grad;
  const torch::Tensor x = MakeInput(role, obs, agents);
  auto [a, lp] = actors_[role]->Act(x, deterministic, gen_);
  a = a.contiguous();
  lp = lp.contiguous();
  actions.assign(a.data_ptr<float>(), a.data_ptr<float>() + a.numel());
  log_probs.assign(lp.data_ptr<float>(), lp.data_ptr<float>() + lp.numel());
}

WeightsBlob PolicyBank::Export(int64_t version) {
  WeightsBlob b;
  b.version = version;
  b.roles = roles_;
  for (Actor& a : actors_) b.params.push_back(FlattenParameters(*a));
  return b;
}

void PolicyBank::Import(const WeightsBlob& blob) {
  if (blob.roles != roles_) {
    throw std::invalid_argument("weights blob roles do not match this task's roles");
  }
  for (size_t r = 0; r < actors_.size(); ++r) LoadFlatParameters(*actors_[r], blob.params[r]);
}

}  // namespace macmappo::common
