#include "common/policy/inference_policy.h"

#include <algorithm>
#include <stdexcept>

namespace macmappo::common {

InferencePolicy::InferencePolicy(const TaskSpec& task, const PolicyConfig& config)
    : task_(task), config_(config), rng_(0) {
  config_.Validate();
  RoleLayout layout = AssignRoles(task, config_.actor_agent_id);
  roles_ = std::move(layout.roles);
  role_of_ = std::move(layout.role_of);
  for (size_t r = 0; r < roles_.size(); ++r) {
    // a fixed seed per role: until the learner's weights arrive, every worker starts alike
    actors_.emplace_back(layout.input_dims[r], task.agents[layout.first_agent[r]].heads, config_.mlp,
                         config_.log_std_init, 1000003ULL * (r + 1));
  }
}

void InferencePolicy::Seed(uint64_t seed) { rng_.seed(seed); }

std::span<const float> InferencePolicy::MakeInput(int role, std::span<const float> obs, std::span<const int> agents) {
  if (!config_.actor_agent_id) return obs;
  const size_t b = agents.size();
  const int n = task_.num_agents();
  const size_t obs_dim = static_cast<size_t>(input_dim(role) - n);
  if (obs.size() != b * obs_dim) {
    throw std::invalid_argument("observations have " + std::to_string(obs.size()) + " floats, expected " +
                                std::to_string(b) + " x " + std::to_string(obs_dim));
  }
  input_.assign(b * (obs_dim + n), 0.0f);
  for (size_t k = 0; k < b; ++k) {
    std::copy_n(obs.data() + k * obs_dim, obs_dim, input_.data() + k * (obs_dim + n));
    input_[k * (obs_dim + n) + obs_dim + agents[k]] = 1.0f;
  }
  return input_;
}

void InferencePolicy::Act(int role, std::span<const float> obs, std::span<const int> agents, bool deterministic,
                          std::vector<float>& actions, std::vector<float>& log_probs) {
  const std::span<const float> x = MakeInput(role, obs, agents);
  actors_[role].Act(x, static_cast<int64_t>(agents.size()), deterministic, rng_, actions, log_probs);
}

void InferencePolicy::Import(const WeightsBlob& blob) {
  if (blob.roles != roles_) throw std::invalid_argument("weights blob roles do not match this task's roles");
  if (blob.params.size() != actors_.size()) {
    throw std::invalid_argument("weights blob has " + std::to_string(blob.params.size()) + " parameter sets for " +
                                std::to_string(actors_.size()) + " roles");
  }
  // check every role before loading any, so a bad blob leaves the policy as it was
  for (size_t r = 0; r < actors_.size(); ++r) {
    if (static_cast<int64_t>(blob.params[r].size()) != actors_[r].num_params()) {
      throw std::invalid_argument("weights for role " + roles_[r] + " have " + std::to_string(blob.params[r].size()) +
                                  " values, the network needs " + std::to_string(actors_[r].num_params()));
    }
  }
  for (size_t r = 0; r < actors_.size(); ++r) actors_[r].Load(blob.params[r]);
}

WeightsBlob InferencePolicy::Export(int64_t version) const {
  WeightsBlob b;
  b.version = version;
  b.roles = roles_;
  for (const EigenActor& a : actors_) b.params.push_back(a.flat());
  return b;
}

}  // namespace macmappo::common
