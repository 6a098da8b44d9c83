#include "common/policy_overrides.h"

#include <cstdio>

namespace macmappo::common {

void ApplyPolicyOverrides(KeyValues& kv, PolicyConfig& c) {
  for (auto it = kv.begin(); it != kv.end();) {
    const std::string& k = it->first;
    const std::string& v = it->second;
    bool used = true;
    if (k == "hidden") c.mlp.hidden = static_cast<int>(ParseInt(k, v, 1, 65536));
    else if (k == "layers") c.mlp.layers = static_cast<int>(ParseInt(k, v, 1, 64));
    else if (k == "activation") c.mlp.activation = ParseChoice(k, v, {"tanh", "relu"});
    else if (k == "feature_norm") c.mlp.feature_norm = ParseBool(k, v);
    else if (k == "actor_agent_id") c.actor_agent_id = ParseBool(k, v);
    else if (k == "log_std_init") c.log_std_init = ParseDouble(k, v, -5.0, 2.0);
    else used = false;
    it = used ? kv.erase(it) : std::next(it);
  }
  c.Validate();
}

KeyValues PolicyConfigToKeyValues(const PolicyConfig& c) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.17g", c.log_std_init);
  return {{"hidden", std::to_string(c.mlp.hidden)},
          {"layers", std::to_string(c.mlp.layers)},
          {"activation", c.mlp.activation},
          {"feature_norm", c.mlp.feature_norm ? "true" : "false"},
          {"actor_agent_id", c.actor_agent_id ? "true" : "false"},
          {"log_std_init", buf}};
}

}  // namespace macmappo::common
