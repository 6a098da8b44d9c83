// `macmappo train`, `macmappo learner` and `macmappo worker`.
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo {

// Adds the runtime subcommands to `app`; a subcommand that runs stores its exit code in
// `exit_code`.
void RegisterRunCommands(CLI::App& app, int& exit_code);

}  // namespace macmappo
