// The runtime's subcommands: `train`, `learner`, `worker` (and its host launcher), `keygen`
// (run_commands.cc); `eval` and `bench pipeline` (eval_commands.cc).
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo::app {

// Adds train, learner, worker and keygen to `app`; a subcommand that runs stores its exit code
// in `exit_code`.
void RegisterRunCommands(CLI::App& app, int& exit_code);
// Adds eval, and pipeline to the `bench` command when the bench library registered it.
void RegisterEvalCommands(CLI::App& app, int& exit_code);

}  // namespace macmappo::app
