#include "common/policy/actor_layout.h"

#include <algorithm>
#include <stdexcept>

namespace macmappo::common {

int64_t ParamShape::numel() const {
  int64_t n = 1;
  for (int64_t d : shape) n *= d;
  return n;
}

std::vector<ParamShape> ActorParamLayout(int in_dim, const std::vector<ActionHead>& heads, const MlpConfig& mlp) {
  mlp.Validate();
  std::vector<ParamShape> out;
  // the actor's own parameters: one log-std per Gaussian head
  for (size_t k = 0; k < heads.size(); ++k) {
    if (heads[k].kind == HeadKind::kGaussian) out.push_back({"log_std" + std::to_string(k), {heads[k].size}});
  }
  // the trunk: input norm, then the linears, then their norms (ModuleList order)
  if (mlp.feature_norm) {
    out.push_back({"trunk.feature_norm.weight", {in_dim}});
    out.push_back({"trunk.feature_norm.bias", {in_dim}});
  }
  int d = in_dim;
  for (int i = 0; i < mlp.layers; ++i) {
    out.push_back({"trunk.linears." + std::to_string(i) + ".weight", {mlp.hidden, d}});
    out.push_back({"trunk.linears." + std::to_string(i) + ".bias", {mlp.hidden}});
    d = mlp.hidden;
  }
  for (int i = 0; i < mlp.layers; ++i) {
    out.push_back({"trunk.norms." + std::to_string(i) + ".weight", {mlp.hidden}});
    out.push_back({"trunk.norms." + std::to_string(i) + ".bias", {mlp.hidden}});
  }
  // one output layer per head
  for (size_t k = 0; k < heads.size(); ++k) {
    out.push_back({"outputs." + std::to_string(k) + ".weight", {heads[k].size, mlp.hidden}});
    out.push_back({"outputs." + std::to_string(k) + ".bias", {heads[k].size}});
  }
  return out;
}

int64_t LayoutSize(const std::vector<ParamShape>& layout) {
  int64_t n = 0;
  for (const ParamShape& p : layout) n += p.numel();
  return n;
}

RoleLayout AssignRoles(const TaskSpec& task, bool actor_agent_id) {
  RoleLayout out;
  out.role_of.assign(task.num_agents(), -1);
  for (int i = 0; i < task.num_agents(); ++i) {
    const AgentTaskSpec& a = task.agents[i];
    const auto it = std::find(out.roles.begin(), out.roles.end(), a.role);
    const int r = static_cast<int>(it - out.roles.begin());
    if (it == out.roles.end()) {
      out.roles.push_back(a.role);
      out.first_agent.push_back(i);
      out.input_dims.push_back(a.obs_dim + (actor_agent_id ? task.num_agents() : 0));
    } else {
      // agents that share an actor must share its layout
      const AgentTaskSpec& first = task.agents[out.first_agent[r]];
      if (first.obs_dim != a.obs_dim || first.action_dim() != a.action_dim()) {
        throw std::invalid_argument("agents " + first.name + " and " + a.name + " share role " + a.role +
                                    " but not their layouts");
      }
    }
    out.role_of[i] = r;
  }
  return out;
}

}  // namespace macmappo::common
