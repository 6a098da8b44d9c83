// The run configuration of `macmappo train` / `learner`: scenario, scenario parameters, macro
// settings, learner and network settings and the runtime budget, all as `key=value` (config
// files hold one per line). This composition root is the one place that sees both actor and
// learner settings.
#pragma once

#include <string>
#include <vector>

#include "actor/env/env_spec.h"
#include "actor/macro/macro_config.h"
#include "common/kv.h"
#include "common/task_spec.h"
#include "learner/config.h"
#include "learner/server.h"

namespace macmappo::app {

struct RunConfig {
  std::string scenario = "simple_spread";
  actor::env::ScenarioParams params;
  actor::macro::MacroConfig macro;
  learner::LearnerConfig learner;
  learner::ServerConfig server;    // budget, envs per worker, seeds, evaluation schedule
  common::KeyValues resolved;      // every setting, resolved (saved as RUN_DIR/config.txt)
  common::KeyValues worker;        // the subset workers need
  common::TaskSpec task;           // what workers will report
};

// Reads `key=value` lines from `path` ('#' starts a comment; blank lines ignored) into `kv`.
// Throws std::invalid_argument naming the file and line of a bad line or a duplicate key.
void ReadConfigFile(const std::string& path, common::KeyValues& kv);

// Builds the run configuration from `kv` (later keys override a config file's). Unknown keys or
// bad values throw std::invalid_argument naming the key and listing the allowed ones.
RunConfig ParseRunConfig(const common::KeyValues& kv);

// The runtime keys (besides scenario, scenario parameters, macro and learner keys).
const std::vector<std::string>& RuntimeKeys();

}  // namespace macmappo::app
