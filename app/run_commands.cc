#include "app/run_commands.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <thread>

#include "actor/worker/local_workers.h"
#include "actor/worker/worker_command.h"
#include "app/run_common.h"
#include "app/run_config.h"
#include "common/curve.h"
#include "common/transport.h"
#include "learner/checkpoint.h"
#include "learner/group_auth.h"
#include "learner/server.h"

namespace macmappo::app {
namespace {

namespace fs = std::filesystem;

// this process's arguments, for `worker` to hand on (SetCommandLine)
std::vector<std::string> g_args;

// Replaces this process with the worker binary, passing the arguments after `worker`; throws
// std::runtime_error when the binary is missing or exec fails.
// --auto-resume: true when `run_dir` holds a complete checkpoint (then the run resumes).
bool HasCheckpoint(const std::string& run_dir) {
  if (run_dir.empty() || !fs::exists(fs::path(run_dir) / "checkpoints")) return false;
  try {
    learner::ResolveCheckpoint(run_dir);
    return true;
  } catch (const std::runtime_error&) {
    return false;
  }
}

[[noreturn]] void ExecWorkerBinary() {
  const std::string exe = actor::WorkerExecutable();
  const auto it = std::find(g_args.begin(), g_args.end(), "worker");
  std::vector<const char*> argv = {"macmappo-worker"};
  if (it != g_args.end()) {
    for (auto a = it + 1; a != g_args.end(); ++a) argv.push_back(a->c_str());
  }
  argv.push_back(nullptr);
  std::fflush(nullptr);
  execv(exe.c_str(), const_cast<char* const*>(argv.data()));
  throw std::runtime_error("cannot run the worker binary " + exe + ": " + std::strerror(errno));
}


// A learner group's flags (learner and train).
struct GroupFlags {
  std::string address;
  int size = 1;
  int rank = 0;
  double timeout_s = 60.0;
  std::string secret_file;
};

void AddGroupOptions(CLI::App* cmd, GroupFlags& g) {
  cmd->add_option("--group", g.address,
                  "Learner group: tcp://HOST:PORT where rank 0 serves the group's store (rank 0 binds it; port 0 "
                  "on rank 0: a free one, logged)")
      ->envname("MACMAPPO_GROUP");
  cmd->add_option("--group-size", g.size, "Ranks in the learner group (1: no group)")
      ->capture_default_str()
      ->envname("MACMAPPO_GROUP_SIZE");
  cmd->add_option("--rank", g.rank, "This learner's rank in the group, 0 to --group-size - 1")
      ->capture_default_str()
      ->envname("MACMAPPO_RANK");
  cmd->add_option("--group-timeout", g.timeout_s,
                  "Seconds a rank waits for the others (joining, and every collective) before it stops "
                  "and names the lost rank")
      ->capture_default_str()
      ->envname("MACMAPPO_GROUP_TIMEOUT");
  cmd->add_option("--group-secret", g.secret_file,
                  "A file with the group's shared secret (the same on every rank, at least 16 bytes): each rank "
                  "proves it when it joins; needed for a --group address other machines can reach (or --insecure)")
      ->envname("MACMAPPO_GROUP_SECRET");
}

// The group's settings from its flags. A --group address other machines can reach needs the
// group's secret or an explicit --insecure (a trusted network), as the rollout side needs CURVE.
learner::GroupConfig ToGroupConfig(const GroupFlags& f, bool insecure) {
  learner::GroupConfig g{f.address, f.size, f.rank, f.timeout_s, ""};
  if (g.size > 1 && g.address.empty()) throw std::invalid_argument("--group-size > 1 needs --group tcp://HOST:PORT");
  if (g.size == 1 && (!g.address.empty() || g.rank != 0 || !f.secret_file.empty())) {
    throw std::invalid_argument("--group, --rank and --group-secret need --group-size > 1");
  }
  learner::ValidateGroupConfig(g);
  if (!f.secret_file.empty()) g.secret = learner::ReadGroupSecret(f.secret_file);
  if (g.enabled() && g.secret.empty() && !common::IsLocalAddress(g.address)) {
    if (!insecure) {
      throw std::invalid_argument("--group " + g.address + " can be reached from other machines: give every rank "
                                  "--group-secret FILE (the same file; e.g. `head -c 32 /dev/urandom | base64 > "
                                  "FILE`), or --insecure to let any process that reaches it join as a rank (allowed "
                                  "without either: 127.x.x.x, localhost)");
    }
    spdlog::warn("learner group: --insecure: any process that reaches {} can join the group as a rank", g.address);
  }
  return g;
}

struct TrainFlags {
  bool auto_resume = false;
  int learners = 1;
  GroupFlags group;
  std::string config;
  int workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::string run_dir;
  std::string bind;
  bool resume = false;
  bool dry_run = false;
  SecurityFlags security;
  std::vector<std::string> overrides;
};

int RunTrain(TrainFlags f) {
  if (f.auto_resume) f.resume = HasCheckpoint(f.run_dir);
  common::KeyValues kv = CollectKv(f.auto_resume && f.resume ? "" : f.config, f.overrides);
  if (f.resume) {
    if (f.run_dir.empty()) throw std::invalid_argument("--resume needs --run-dir");
    common::KeyValues saved = learner::ReadCheckpointRunConfig(learner::ResolveCheckpoint(f.run_dir));
    for (const auto& [k, v] : kv) saved[k] = v;
    kv = saved;
  }
  RunConfig rc = ParseRunConfig(kv);
  if (f.learners > 1 && f.group.size > 1) {
    throw std::invalid_argument("--learners starts a local group; --group/--group-size join one: give one of them");
  }
  rc.server.group = ToGroupConfig(f.group, f.security.insecure);
  if (f.learners > 1) {
    if (f.workers < f.learners) {
      throw std::invalid_argument("--learners " + std::to_string(f.learners) + " needs at least as many --workers (" +
                                  std::to_string(f.workers) + "): every rank serves its own");
    }
    rc.server.group = learner::GroupConfig{"tcp://127.0.0.1:0", f.learners, 0, f.group.timeout_s, ""};
  }
  if (f.dry_run) {
    for (const auto& [k, v] : rc.resolved) std::printf("%s=%s\n", k.c_str(), v.c_str());
    return 0;
  }
  const int ranks = rc.server.group.size, rank = rc.server.group.rank;
  const int total_workers = f.workers;
  // --learners W: the workers split over the ranks (the first take the remainder)
  if (f.learners > 1) f.workers = total_workers / ranks + (total_workers % ranks > 0 ? 1 : 0);
  rc.server.run_dir = f.run_dir.empty() ? DefaultRunDir(rc) : f.run_dir;
  rc.server.resume = f.resume;
  rc.server.bind = f.bind.empty() ? "tcp://127.0.0.1:0" : f.bind;
  rc.server.expected_workers = f.workers;
  if (rank == 0) SaveResolvedConfig(rc, rc.server.run_dir);
  if (ranks > 1) spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [rank " + std::to_string(rank) + "] [%^%l%$] %v");
  LocalRanks local_ranks;
  if (f.learners > 1) {
    // the other ranks: `train` processes that join this one's group with the same config
    rc.server.on_group_bound = [&](const std::string& address) {
      for (int r = 1; r < ranks; ++r) {
        const int n = total_workers / ranks + (r < total_workers % ranks ? 1 : 0);
        local_ranks.Start({"macmappo", "train", "--group", address, "--group-size", std::to_string(ranks), "--rank",
                           std::to_string(r), "--group-timeout", std::to_string(f.group.timeout_s), "--workers",
                           std::to_string(n), "--run-dir", rc.server.run_dir, "--config",
                           (fs::path(rc.server.run_dir) / "config.txt").string()});
      }
    };
  }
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
  int rc_code = learner::RunLearnerServer(rc.task, rc.learner, rc.server, tick, &g_stop);
  training = false;
  if (workers) {
    workers->StopAll();
    spdlog::info("train: done; {} worker restarts; run dir {}", workers->restarts(), rc.server.run_dir);
  }
  if (f.learners > 1) {
    // the other ranks stop with this one (or already stopped when one was lost)
    const int failed = local_ranks.Wait(rc.server.group.timeout_s + 30.0);
    if (failed > 0) {
      spdlog::error("train: {} of the {} other learner ranks did not stop cleanly", failed, ranks - 1);
      rc_code = std::max(rc_code, 1);
    }
  }
  return rc_code;
}

struct LearnerFlags {
  bool auto_resume = false;
  GroupFlags group;
  std::string bind = "tcp://0.0.0.0:5555";
  std::string run_dir;
  std::string config;
  bool resume = false;
  int expected_workers = 0;
  SecurityFlags security;
  std::vector<std::string> overrides;
};

int RunLearner(LearnerFlags f) {
  if (f.group.size > 1 && f.group.rank > 0 && (f.resume || f.auto_resume)) {
    // a group resumes from rank 0's checkpoint, which rank 0 hands to every rank
    spdlog::info("learner: rank {}: --resume / --auto-resume: the state comes from rank 0", f.group.rank);
    f.resume = f.auto_resume = false;
  }
  if (f.auto_resume) {
    f.resume = HasCheckpoint(f.run_dir);
    spdlog::info("learner: --auto-resume: {}", f.resume ? "resuming from the newest checkpoint in " + f.run_dir
                                                          : "no checkpoint in " + f.run_dir + " yet, starting");
  }
  common::KeyValues kv = CollectKv(f.auto_resume && f.resume ? "" : f.config, f.overrides);
  if (f.resume) {
    common::KeyValues saved = learner::ReadCheckpointRunConfig(learner::ResolveCheckpoint(f.run_dir));
    for (const auto& [k, v] : kv) saved[k] = v;
    kv = saved;
  }
  RunConfig rc = ParseRunConfig(kv);
  rc.server.group = ToGroupConfig(f.group, f.security.insecure);
  rc.server.run_dir = f.run_dir;
  rc.server.resume = f.resume;
  rc.server.bind = f.bind;
  rc.server.expected_workers = f.expected_workers;
  ApplyLearnerSecurity(f.bind, f.security, rc.server.transport);
  if (rc.server.group.rank == 0) SaveResolvedConfig(rc, f.run_dir);
  if (rc.server.group.enabled()) {
    spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [rank " + std::to_string(rc.server.group.rank) + "] [%^%l%$] %v");
  }
  InstallSignalHandlers();
  return learner::RunLearnerServer(rc.task, rc.learner, rc.server, nullptr, &g_stop);
}

}  // namespace

void SetCommandLine(int argc, char** argv) { g_args.assign(argv, argv + argc); }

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
  train->add_flag("--auto-resume", tf->auto_resume,
                  "Continue the run in --run-dir when it has a checkpoint, else start it (--config applies only then)");
  train->add_flag("--dry-run", tf->dry_run, "Validate the configuration, print it resolved, and exit");
  AddSecurityOptions(train, tf->security);
  train->add_option("--learners", tf->learners,
                    "Learner ranks of a local group (1: one learner); --workers are split over them")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  AddGroupOptions(train, tf->group);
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
  learner_cmd->add_flag("--auto-resume", lf->auto_resume,
                        "Continue from the newest checkpoint in --run-dir when there is one, else start the run "
                        "(--config applies only then); for services that restart")
      ->envname("MACMAPPO_AUTO_RESUME");
  AddSecurityOptions(learner_cmd, lf->security);
  AddGroupOptions(learner_cmd, lf->group);
  learner_cmd->add_option("--expected-workers", lf->expected_workers,
                          "A hint for splitting evaluation episodes over at least this many workers (pacing follows the "
                          "workers that are there; 0: the live workers)")
      ->capture_default_str();
  learner_cmd->add_option("overrides", lf->overrides, "key=value settings (as for train)");
  learner_cmd->callback([lf, &exit_code] { exit_code = RunLearner(*lf); });

  // worker: the same flags as macmappo-worker, checked here, then this process becomes that
  // LibTorch-free binary with the same arguments (the pid stays; a launcher's children are it too)
  auto wf = std::make_shared<actor::WorkerFlags>();
  CLI::App* worker = app.add_subcommand(
      "worker", "Run one rollout worker (the LibTorch-free macmappo-worker); it takes its settings from the learner");
  actor::AddWorkerOptions(worker, *wf);
  worker->callback([wf] {
    if (wf->curve_secret.empty() != wf->curve_server.empty()) {
      throw std::invalid_argument("--curve-secret and --curve-server go together (this worker's key file, and "
                                  "the learner's .pub file)");
    }
    ExecWorkerBinary();
  });
}

}  // namespace macmappo::app
