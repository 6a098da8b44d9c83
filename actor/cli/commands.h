// Registers the actor-side subcommands of `macmappo` (mpe-check, and later rollout / worker).
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo::actor {

// Adds the actor subcommands to `app`; a subcommand that runs stores its exit code in
// `exit_code` (0 ok, 1 runtime failure). Bad input throws std::invalid_argument.
void RegisterActorCommands(CLI::App& app, int& exit_code);

// `macmappo mpe-check --golden DIR`: replays every golden trace in DIR, prints one line per file
// and the closing line "N passed, M failed" (episodes). Returns 0 when every episode matched.
int RunMpeCheck(const std::string& dir, int verbose_failures);

}  // namespace macmappo::actor
