// `macmappo bench macro`: the plain env and the macro wrapper over it, measured in one run.
#pragma once

#include <string>
#include <vector>

#include "actor/env/env_spec.h"
#include "actor/macro/macro_config.h"

namespace macmappo::bench {

struct MacroBenchConfig {
  std::string scenario = "simple_spread";
  actor::env::ScenarioParams params;   // resolved
  actor::macro::MacroConfig macro;     // controller etc.
  int num_envs = 64;                   // envs stepped in turn, >= 1
  double seconds = 3.0;                // measuring time per side [s]
  int runs = 5;                        // timed runs per side; medians are reported
};

struct MacroBenchResult {
  double env_steps_per_second = 0.0;        // plain VecEnv, random primitive actions
  double macro_env_steps_per_second = 0.0;  // primitive steps/s through the wrapper
  double decisions_per_second = 0.0;        // macro-actions started per second
  double transitions_per_second = 0.0;      // macro-transitions emitted per second
  std::vector<double> env_runs, macro_runs;
};

// Measures both sides with random (macro-)actions drawn before timing. Single thread.
MacroBenchResult RunMacroBench(const MacroBenchConfig& config);

}  // namespace macmappo::bench
