// Registers `macmappo bench ...` subcommands.
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo::bench {

// Adds `bench` with its subcommands to `app`; a subcommand that runs stores its process exit
// code in `exit_code`.
void RegisterBenchCommands(CLI::App& app, int& exit_code);

}  // namespace macmappo::bench
