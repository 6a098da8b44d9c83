// `macmappo bench fleet`: one standalone learner and fleets of K worker processes joining it over
// loopback (fleet_bench.cc).
#pragma once

#include <CLI/CLI.hpp>

namespace macmappo::app {

// Adds `fleet` to the `bench` command `bench`; a run stores its exit code in `exit_code`.
void RegisterFleetBench(CLI::App* bench, int& exit_code);

}  // namespace macmappo::app
