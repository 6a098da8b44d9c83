#include "app/run_commands.h"

#include <signal.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>

#include "actor/worker/worker_process.h"
#include "app/run_common.h"
#include "app/run_config.h"
#include "common/curve.h"
#include "common/transport.h"
#include "learner/checkpoint.h"
#include "learner/server.h"

namespace macmappo::app {
namespace {

namespace fs = std::filesystem;

struct TrainFlags {
  std::string config;
  int workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::string run_dir;
  std::string bind;
  bool resume = false;
  bool dry_run = false;
  SecurityFlags security;
  std::vector<std::string> overrides;
};

int RunTrain(const TrainFlags& f) {
  common::KeyValues kv = CollectKv(f.config, f.overrides);
  if (f.resume) {
    if (f.run_dir.empty()) throw std::invalid_argument("--resume needs --run-dir");
    common::KeyValues saved = learner::ReadCheckpointRunConfig(learner::ResolveCheckpoint(f.run_dir));
    for (const auto& [k, v] : kv) saved[k] = v;
    kv = saved;
  }
  RunConfig rc = ParseRunConfig(kv);
  if (f.dry_run) {
    for (const auto& [k, v] : rc.resolved) std::printf("%s=%s\n", k.c_str(), v.c_str());
    return 0;
  }
  rc.server.run_dir = f.run_dir.empty() ? DefaultRunDir(rc) : f.run_dir;
  rc.server.resume = f.resume;
  rc.server.bind = f.bind.empty() ? "tcp://127.0.0.1:0" : f.bind;
  rc.server.expected_workers = f.workers;
  rc.SetPacing(f.workers);
  SaveResolvedConfig(rc, rc.server.run_dir);
  spdlog::info("train: {} ({}), {} workers x {} envs, budget {} env steps, run dir {}", rc.scenario,
               rc.macro.primitive ? "primitive" : "macro", f.workers, rc.server.num_envs_per_worker,
               rc.server.env_steps_budget, rc.server.run_dir);
  for (const auto& [k, v] : rc.resolved) spdlog::debug("config {}={}", k, v);
  ApplyLearnerSecurity(rc.server.bind, f.security, rc.server.transport);
  std::vector<std::string> worker_args;
  if (rc.server.transport.curve.enabled()) {
    // the local workers get a key pair of their own, allowed next to the listed ones
    const fs::path keys = fs::path(rc.server.run_dir) / "keys";
    const common::CurveKeyPair local = common::GenerateCurveKeyPair();
    common::WriteCurveKeyFiles((keys / "local_workers").string(), local, true);
    common::WriteCurvePublicFile((keys / "learner.pub").string(), rc.server.transport.curve.public_key);
    rc.server.transport.curve.allowed_keys.push_back(local.public_key);
    worker_args = {"--curve-secret", (keys / "local_workers.key").string(), "--curve-server",
                   (keys / "learner.pub").string()};
  }
  InstallSignalHandlers();
  // the workers connect where the learner bound (its port chosen by the kernel by default)
  std::string connect;
  rc.server.on_bound = [&](const std::string& bound) {
    connect = bound;
    if (connect.rfind("tcp://0.0.0.0:", 0) == 0) connect = "tcp://127.0.0.1:" + connect.substr(14);
  };
  std::unique_ptr<LocalWorkers> workers;
  bool training = true;
  const auto tick = [&] {
    if (!workers) workers = std::make_unique<LocalWorkers>(connect, f.workers, worker_args);
    workers->Reap(training);
  };
  const int rc_code = learner::RunLearnerServer(rc.task, rc.learner, rc.server, tick, &g_stop);
  training = false;
  if (workers) {
    workers->StopAll();
    spdlog::info("train: done; {} worker restarts; run dir {}", workers->restarts(), rc.server.run_dir);
  }
  return rc_code;
}

// `macmappo worker --processes N`: this host's share of workers, N processes (0: one per core)
// with the same flags and one CURVE identity. Restarts one that dies (counted), leaves down those
// the learner stopped or that gave up on it, and on SIGINT / SIGTERM stops them all (each sends
// its goodbye) before it exits. Exit code 0 when every worker stopped cleanly, else 1.
int RunHostLauncher(const actor::WorkerProcessConfig& wc, int processes, const std::pair<std::string, std::string>& curve) {
  const int n = processes > 0 ? processes : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::vector<std::string> args = {
      "--connect-deadline", std::to_string(wc.connect_deadline_s), "--learner-timeout", std::to_string(wc.learner_timeout_s),
      "--flush-transitions", std::to_string(wc.flush_transitions), "--flush-ms", std::to_string(wc.flush_ms),
      "--max-pending-transitions", std::to_string(wc.max_pending_transitions), "--send-hwm",
      std::to_string(wc.transport.send_hwm)};
  if (!curve.first.empty()) {
    for (const std::string& a : {std::string("--curve-secret"), curve.first, std::string("--curve-server"), curve.second}) {
      args.push_back(a);
    }
  }
  spdlog::info("worker launcher: {} worker processes -> {}{}", n, wc.connect,
               curve.first.empty() ? "" : " (CURVE key " + curve.first + ")");
  InstallSignalHandlers();
  LocalWorkers workers(wc.connect, n, args, false, "worker launcher");
  bool failed = false;
  while (!g_stop.load()) {
    if (workers.ReapHost(failed) == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the reaping period
  }
  if (g_stop.load()) {
    spdlog::info("worker launcher: stopping {} worker processes", n);
    workers.SignalAll(SIGTERM);
  }
  workers.StopAll();
  spdlog::info("worker launcher: done; {} worker restarts", workers.restarts());
  return failed ? 1 : 0;
}

struct LearnerFlags {
  std::string bind = "tcp://0.0.0.0:5555";
  std::string run_dir;
  std::string config;
  bool resume = false;
  int expected_workers = 0;
  SecurityFlags security;
  std::vector<std::string> overrides;
};

int RunLearner(const LearnerFlags& f) {
  common::KeyValues kv = CollectKv(f.config, f.overrides);
  if (f.resume) {
    common::KeyValues saved = learner::ReadCheckpointRunConfig(learner::ResolveCheckpoint(f.run_dir));
    for (const auto& [k, v] : kv) saved[k] = v;
    kv = saved;
  }
  RunConfig rc = ParseRunConfig(kv);
  rc.server.run_dir = f.run_dir;
  rc.server.resume = f.resume;
  rc.server.bind = f.bind;
  rc.server.expected_workers = f.expected_workers;
  rc.SetPacing(f.expected_workers);
  ApplyLearnerSecurity(f.bind, f.security, rc.server.transport);
  SaveResolvedConfig(rc, f.run_dir);
  InstallSignalHandlers();
  return learner::RunLearnerServer(rc.task, rc.learner, rc.server, nullptr, &g_stop);
}

}  // namespace

void RegisterRunCommands(CLI::App& app, int& exit_code) {
  // keygen
  auto kf = std::make_shared<std::pair<std::string, bool>>();  // prefix, force
  CLI::App* keygen = app.add_subcommand("keygen", "Write a CURVE key pair: PREFIX.key (secret, 0600) and PREFIX.pub");
  keygen->add_option("--out", kf->first, "Path prefix, e.g. keys/worker1")->required();
  keygen->add_flag("--force", kf->second, "Overwrite existing files");
  keygen->callback([kf, &exit_code] {
    const common::CurveKeyPair k = common::GenerateCurveKeyPair();
    common::WriteCurveKeyFiles(kf->first, k, kf->second);
    std::printf("wrote %s.key (secret, keep it on this machine) and %s.pub (public: %s)\n", kf->first.c_str(),
                kf->first.c_str(), k.public_key.c_str());
    exit_code = 0;
  });

  // train
  auto tf = std::make_shared<TrainFlags>();
  CLI::App* train = app.add_subcommand(
      "train", "Train: one learner plus N local worker processes on loopback (the main job)");
  train->add_option("--config", tf->config, "key=value config file (see configs/)");
  train->add_option("--workers", tf->workers, "Local worker processes (default: number of cores)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1024));
  train->add_option("--run-dir", tf->run_dir, "Run directory (default: runs/<scenario>_<mode>_<time>)");
  train->add_option("--bind", tf->bind, "Learner address (default: tcp://127.0.0.1:0, a free loopback port; port 0 anywhere lets the kernel choose)");
  train->add_flag("--resume", tf->resume, "Continue the run in --run-dir from its newest checkpoint");
  train->add_flag("--dry-run", tf->dry_run, "Validate the configuration, print it resolved, and exit");
  AddSecurityOptions(train, tf->security);
  train->add_option("overrides", tf->overrides,
                    "key=value settings: scenario, scenario parameters, macro, learner and runtime keys "
                    "(e.g. scenario=simple_spread N=3 mode=macro env_steps=2000000 lr=7e-4)");
  train->callback([tf, &exit_code] { exit_code = RunTrain(*tf); });

  // learner
  auto lf = std::make_shared<LearnerFlags>();
  CLI::App* learner_cmd = app.add_subcommand("learner", "Run the learner alone; workers connect to --bind");
  learner_cmd->add_option("--bind", lf->bind, "Address to bind (ports P, P+1, P+2)")
      ->capture_default_str()
      ->envname("MACMAPPO_BIND");
  learner_cmd->add_option("--run-dir", lf->run_dir, "Run directory")->required()->envname("MACMAPPO_RUN_DIR");
  learner_cmd->add_option("--config", lf->config, "key=value config file (see configs/)")->envname("MACMAPPO_CONFIG");
  learner_cmd->add_flag("--resume", lf->resume, "Continue from the newest checkpoint in --run-dir");
  AddSecurityOptions(learner_cmd, lf->security);
  learner_cmd->add_option("--expected-workers", lf->expected_workers,
                          "Workers that will join (splits evaluation episodes; 0: those registered)")
      ->capture_default_str();
  learner_cmd->add_option("overrides", lf->overrides, "key=value settings (as for train)");
  learner_cmd->callback([lf, &exit_code] { exit_code = RunLearner(*lf); });

  // worker
  auto wf = std::make_shared<actor::WorkerProcessConfig>();
  CLI::App* worker = app.add_subcommand("worker", "Run one rollout worker; it takes its settings from the learner");
  worker->add_option("--connect", wf->connect, "The learner's address")
      ->capture_default_str()
      ->envname("MACMAPPO_LEARNER");
  worker->add_option("--worker-id", wf->worker_id, "Worker id (-1: assigned by the learner)")->capture_default_str();
  worker->add_option("--connect-deadline", wf->connect_deadline_s, "Give up after this many seconds without the learner")
      ->capture_default_str()
      ->check(CLI::Range(0.1, 1e6));
  worker->add_option("--learner-timeout", wf->learner_timeout_s,
                     "Register again after this many seconds without a broadcast from the learner")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 1e6));
  worker->add_option("--flush-transitions", wf->flush_transitions, "Push a batch at this many pending transitions")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000000));
  worker->add_option("--max-pending-transitions", wf->max_pending_transitions,
                     "Bounded outgoing buffer: beyond this many unsent transitions the oldest episodes are "
                     "dropped (and counted)")
      ->capture_default_str()
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40));
  worker->add_option("--send-hwm", wf->transport.send_hwm,
                     "Batches ZeroMQ may queue toward the learner before sending blocks (then the buffer above "
                     "fills)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  worker->add_option("--flush-ms", wf->flush_ms, "... or this long after the first pending episode [ms]")
      ->capture_default_str()
      ->check(CLI::Range(0, 600000));
  auto processes = std::make_shared<int>(-1);
  worker->add_option("--processes", *processes,
                     "Host launcher: run N worker processes with these flags (0: one per core), restart one "
                     "that dies, stop all on SIGINT/SIGTERM (default: this process is the one worker)")
      ->check(CLI::Range(0, 4096));
  auto wsec = std::make_shared<std::pair<std::string, std::string>>();  // key file, learner's .pub
  worker->add_option("--curve-secret", wsec->first, "This worker's CURVE key file (macmappo keygen)")
      ->envname("MACMAPPO_CURVE_SECRET");
  worker->add_option("--curve-server", wsec->second, "The learner's CURVE public key file (.pub)")
      ->envname("MACMAPPO_CURVE_SERVER");
  worker->callback([wf, wsec, processes, &exit_code] {
    if (wsec->first.empty() != wsec->second.empty()) {
      throw std::invalid_argument("--curve-secret and --curve-server go together (this worker's key file, and "
                                  "the learner's .pub file)");
    }
    if (*processes >= 0) {
      if (wf->worker_id >= 0) {
        throw std::invalid_argument("--worker-id names one worker; with --processes the learner assigns each its id");
      }
      common::DeriveEndpoints(wf->connect);  // a bad address fails here, not in every child
      if (!wsec->first.empty()) common::ReadCurveSecretFile(wsec->first);
      exit_code = RunHostLauncher(*wf, *processes, *wsec);
      return;
    }
    if (!wsec->first.empty()) {
      const common::CurveKeyPair k = common::ReadCurveSecretFile(wsec->first);
      wf->transport.curve.public_key = k.public_key;
      wf->transport.curve.secret_key = k.secret_key;
      wf->transport.curve.server_key = common::ReadCurvePublicFile(wsec->second);
    }
    InstallSignalHandlers();
    exit_code = actor::RunWorkerProcess(*wf, &g_stop);
  });
}

}  // namespace macmappo::app
