#include "common/policy/actor_layout.h"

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

}  // namespace macmappo::common
