// What the composition root's commands share: the stop flag and its signal handlers, config
// collection, the learner's CURVE settings, and local worker processes (train, the host launcher).
#pragma once

#include <sys/types.h>

#include <atomic>
#include <map>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "common/kv.h"
#include "common/transport.h"
#include "app/run_config.h"

namespace macmappo::app {

// Set by SIGINT / SIGTERM once InstallSignalHandlers ran; every long-running command polls it.
extern std::atomic<bool> g_stop;

// Routes SIGINT and SIGTERM to g_stop (no other effect).
void InstallSignalHandlers();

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

// Local worker processes: fork + exec of this binary's `worker` command; restarted when one dies.
// `train` numbers its workers (--worker-id 0..n-1); the host launcher (`worker --processes N`)
// lets the learner assign ids, so launchers on several hosts never collide. Single-threaded: the
// thread that made it calls it; the destructor stops every worker (StopAll).
class LocalWorkers {
 public:
  // Starts `n` workers connecting to `connect`, each with `extra_args`; `who` names the owner in
  // logs. Throws std::runtime_error when a fork fails.
  LocalWorkers(std::string connect, int n, std::vector<std::string> extra_args = {}, bool numbered = true,
               std::string who = "train");
  ~LocalWorkers();
  LocalWorkers(const LocalWorkers&) = delete;
  LocalWorkers& operator=(const LocalWorkers&) = delete;

  // Reaps exited workers; with `restart` (while training runs) starts each again, counted.
  void Reap(bool restart);
  // Host launcher: reaps exited workers; restarts one that died (a signal, or an exit code other
  // than 0 = stopped by the learner and 1 = the learner gone or refusing), and keeps the others
  // down. Returns how many are still running; `failed` becomes true once one exited with 1.
  int ReapHost(bool& failed);
  // Sends `sig` to every running worker.
  void SignalAll(int sig);
  // Waits up to 10 s for every worker to exit (they stop on the learner's broadcast or a
  // signal), then kills the leftovers.
  void StopAll();
  // Workers restarted so far.
  int restarts() const { return restarts_; }

 private:
  void Start(int id);

  std::string connect_;
  std::vector<std::string> extra_args_;
  bool numbered_ = true;
  std::string who_;
  std::map<int, pid_t> pids_;
  int restarts_ = 0;
};

}  // namespace macmappo::app
