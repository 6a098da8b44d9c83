// macmappo-worker: the rollout worker alone, without LibTorch (the actor runs in Eigen). Takes
// the flags of `macmappo worker`, which execs this binary. Exit codes: 0 clean stop, 1 runtime
// failure (learner gone or refusing), 2 bad usage.
#include <malloc.h>

#include <cstdio>
#include <exception>
#include <stdexcept>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "actor/worker/worker_command.h"
#include "common/build_info.h"

int main(int argc, char** argv) {
  // wire batches reuse their memory instead of paying page faults on every batch (as macmappo)
  mallopt(M_MMAP_THRESHOLD, 16 << 20);
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
  // logs go to stderr, as for every macmappo command
  spdlog::set_default_logger(spdlog::stderr_color_mt("macmappo"));
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");

  CLI::App app{"macmappo-worker: one rollout worker (or, with --processes, a host's launcher of them); "
               "it takes its settings from the learner. `macmappo worker` runs this binary."};
  macmappo::actor::WorkerFlags flags;
  macmappo::actor::AddWorkerOptions(&app, flags);
  app.set_version_flag("--version", macmappo::common::BuildVersion());
  int exit_code = 0;
  try {
    app.parse(argc, argv);
    exit_code = macmappo::actor::RunWorkerCommand(flags);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  } catch (const std::invalid_argument& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::critical("{}", e.what());
    return 1;
  }
  return exit_code;
}
