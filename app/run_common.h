// What the composition root's commands share: config collection and the learner's CURVE settings
// (the stop flag and local worker processes live in common/ and actor/worker/, where the
// LibTorch-free worker binary uses them too).
#pragma once

#include <sys/types.h>

#include <atomic>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "actor/worker/local_workers.h"
#include "common/kv.h"
#include "common/stop_signal.h"
#include "common/transport.h"
#include "app/run_config.h"

namespace macmappo::app {

using common::g_stop;
using common::InstallSignalHandlers;
using actor::LocalWorkers;

// Learner ranks started by this process (`train --learners W`, `bench pipeline --learners W`):
// processes of this binary with the given arguments, killed with SIGTERM if this process dies.
class LocalRanks {
 public:
  LocalRanks() = default;
  LocalRanks(const LocalRanks&) = delete;
  LocalRanks& operator=(const LocalRanks&) = delete;
  ~LocalRanks() { Wait(0.0); }
  // Starts `args` (args[0] is the process name); throws std::runtime_error when fork fails.
  void Start(const std::vector<std::string>& args);
  // Waits up to `seconds` for every rank to exit, then kills the rest; returns how many exited
  // with a code other than 0 (or were killed).
  int Wait(double seconds);

 private:
  std::vector<pid_t> pids_;
};

// Writes RUN_DIR/config.txt: the resolved settings, a valid --config file.
void SaveResolvedConfig(const RunConfig& rc, const std::string& run_dir);

// The config file's pairs with the command line's key=value overrides on top; throws
// std::invalid_argument on an unreadable file or a malformed pair.
common::KeyValues CollectKv(const std::string& config_file, const std::vector<std::string>& overrides);

// runs/<scenario>_<mode>_<time>_<pid>
std::string DefaultRunDir(const RunConfig& rc);

// The learner's CURVE settings. Binding an address other machines can reach needs CURVE
// (--curve-secret + --curve-allow) or an explicit --insecure.
struct SecurityFlags {
  std::string curve_secret;  // the learner's .key file
  std::string curve_allow;   // a .pub file or a directory of them
  bool insecure = false;
};

// Fills `t`'s CURVE settings from `f`; throws std::invalid_argument when the keys do not go
// together, or when `bind` is reachable from other machines without keys or --insecure.
void ApplyLearnerSecurity(const std::string& bind, const SecurityFlags& f, common::TransportConfig& t);
// Adds --curve-secret, --curve-allow and --insecure (with their environment variables) to `cmd`.
void AddSecurityOptions(CLI::App* cmd, SecurityFlags& f);

}  // namespace macmappo::app
