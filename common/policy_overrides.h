// `key=value` overrides of the network settings (shared by workers and the learner).
#pragma once

#include "common/kv.h"
#include "common/policy_config.h"

namespace macmappo::common {

// Applies hidden, layers, activation, feature_norm, actor_agent_id, log_std_init from `kv` to `config` and
// removes them from `kv`. Throws std::invalid_argument naming the key.
void ApplyPolicyOverrides(KeyValues& kv, PolicyConfig& config);

// The same keys, resolved, as key=value.
KeyValues PolicyConfigToKeyValues(const PolicyConfig& config);

}  // namespace macmappo::common
