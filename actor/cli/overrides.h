// Splitting `key=value` overrides between scenario parameters and macro settings.
#pragma once

#include <string>

#include "actor/env/env_spec.h"
#include "actor/macro/macro_config.h"
#include "common/kv.h"

namespace macmappo::actor {

struct EnvAndMacroConfig {
  env::ScenarioParams params;
  macro::MacroConfig macro;
};

// Applies the macro keys and the scenario parameter keys of `kv` on top of the defaults. A key
// that is neither throws std::invalid_argument listing the keys `scenario` accepts.
EnvAndMacroConfig ParseEnvAndMacro(const std::string& scenario, const common::KeyValues& kv);

}  // namespace macmappo::actor
