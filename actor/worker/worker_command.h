// The `worker` command: its flags and what it runs (one worker process, or with --processes the
// host launcher of N). Shared by the LibTorch-free `macmappo-worker` binary, which runs it, and
// `macmappo worker`, which validates the same flags and then becomes macmappo-worker (exec), so
// no worker process carries LibTorch.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

#include "actor/worker/worker_process.h"

namespace macmappo::actor {

struct WorkerFlags {
  WorkerProcessConfig process;
  int processes = -1;         // >= 0: host launcher of that many workers (0: one per core)
  std::string curve_secret;   // this worker's CURVE key file
  std::string curve_server;   // the learner's CURVE public key file
};

// Adds the worker's options (with their environment variables) to `cmd`.
void AddWorkerOptions(CLI::App* cmd, WorkerFlags& f);

// Runs what the flags ask for and returns the exit code (0 clean stop, 1 learner gone, refused
// or a worker of the launcher failed). Throws std::invalid_argument on flags that do not go
// together or unreadable key files.
int RunWorkerCommand(WorkerFlags& f);

}  // namespace macmappo::actor
