#include "run_commands.h"

#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <thread>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "actor/worker/rollout_worker.h"
#include "common/curve.h"
#include "common/transport.h"
#include "actor/worker/worker_process.h"
#include "learner/checkpoint.h"
#include "learner/server.h"
#include "run_config.h"

namespace macmappo {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop.store(true); }

void InstallSignalHandlers() {
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

void SaveResolvedConfig(const RunConfig& rc, const std::string& run_dir) {
  fs::create_directories(run_dir);
  std::ofstream out(fs::path(run_dir) / "config.txt");
  out << "# resolved configuration of this run (macmappo train --config accepts this file)\n";
  for (const auto& [k, v] : rc.resolved) out << k << '=' << v << '\n';
}

// The learner's CURVE settings. Binding an address other machines can reach needs CURVE
// (--curve-secret + --curve-allow) or an explicit --insecure.
struct SecurityFlags {
  std::string curve_secret;  // the learner's .key file
  std::string curve_allow;   // a .pub file or a directory of them
  bool insecure = false;
};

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

// Local worker processes: fork + exec of this binary's `worker` command; restarted when one dies.
// `train` numbers its workers (--worker-id 0..n-1); the host launcher (`worker --processes N`)
// lets the learner assign ids, so launchers on several hosts never collide.
class LocalWorkers {
 public:
  LocalWorkers(std::string connect, int n, std::vector<std::string> extra_args = {}, bool numbered = true,
               std::string who = "train")
      : connect_(std::move(connect)), extra_args_(std::move(extra_args)), numbered_(numbered), who_(std::move(who)) {
    for (int i = 0; i < n; ++i) Start(i);
  }
  ~LocalWorkers() { StopAll(); }

  // Restarts workers that exited while training runs.
  void Reap(bool restart) {
    for (auto& [id, pid] : pids_) {
      int status = 0;
      if (pid > 0 && ::waitpid(pid, &status, WNOHANG) == pid) {
        pid = -1;
        if (restart) {
          spdlog::warn("{}: worker {} exited (status {}), restarting", who_, id, status);
          ++restarts_;
          Start(id);
        }
      }
    }
  }
  // Host launcher: reaps exited workers; restarts one that died (a signal, or an exit code other
  // than 0 = stopped by the learner and 1 = the learner gone or refusing), and keeps the others
  // down. Returns how many are still running; `failed` becomes true once one exited with 1.
  int ReapHost(bool& failed) {
    int running = 0;
    for (auto& [id, pid] : pids_) {
      int status = 0;
      if (pid > 0 && ::waitpid(pid, &status, WNOHANG) == pid) {
        pid = -1;
        const bool exited = WIFEXITED(status);
        const int code = exited ? WEXITSTATUS(status) : -1;
        if (exited && (code == 0 || code == 1)) {
          failed = failed || code == 1;
          spdlog::info("{}: worker process {} exited with {}", who_, id, code);
        } else {
          spdlog::warn("{}: worker process {} died ({}), restarting", who_, id,
                       exited ? "exit " + std::to_string(code) : std::string("signal ") + std::to_string(WTERMSIG(status)));
          ++restarts_;
          Start(id);
        }
      }
      running += pid > 0;
    }
    return running;
  }
  // Sends `sig` to every running worker.
  void SignalAll(int sig) {
    for (const auto& [id, pid] : pids_) {
      if (pid > 0) ::kill(pid, sig);
    }
  }
  // Waits for every worker to exit (they stop on the learner's broadcast), then kills leftovers.
  void StopAll() {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    for (auto& [id, pid] : pids_) {
      while (pid > 0 && std::chrono::steady_clock::now() < deadline) {
        int status = 0;
        if (::waitpid(pid, &status, WNOHANG) == pid) pid = -1;
        else std::this_thread::sleep_for(std::chrono::milliseconds(20));  // polling a child's exit
      }
      if (pid > 0) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, nullptr, 0);
        pid = -1;
      }
    }
  }
  int restarts() const { return restarts_; }

 private:
  void Start(int id) {
    // the real path of this binary, so the workers show up as `macmappo` in ps / pkill
    char self[4096] = {};
    const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
    const std::string exe = n > 0 ? std::string(self, static_cast<size_t>(n)) : "/proc/self/exe";
    const pid_t pid = ::fork();
    if (pid == 0) {
      const std::string wid = std::to_string(id);
      std::vector<const char*> argv = {"macmappo", "worker", "--connect", connect_.c_str()};
      if (numbered_) {
        argv.push_back("--worker-id");
        argv.push_back(wid.c_str());
      }
      for (const std::string& a : extra_args_) argv.push_back(a.c_str());
      argv.push_back(nullptr);
      execv(exe.c_str(), const_cast<char* const*>(argv.data()));
      _exit(127);
    }
    if (pid < 0) throw std::runtime_error("fork failed for worker " + std::to_string(id));
    pids_[id] = pid;
  }

  std::string connect_;
  std::vector<std::string> extra_args_;
  bool numbered_ = true;
  std::string who_;
  std::map<int, pid_t> pids_;
  int restarts_ = 0;
};

common::KeyValues CollectKv(const std::string& config_file, const std::vector<std::string>& overrides) {
  common::KeyValues kv;
  if (!config_file.empty()) ReadConfigFile(config_file, kv);
  common::KeyValues over;
  common::ParseKeyValues(overrides, over);
  for (const auto& [k, v] : over) kv[k] = v;
  return kv;
}

std::string DefaultRunDir(const RunConfig& rc) {
  char stamp[32];
  const std::time_t t = std::time(nullptr);
  std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", std::localtime(&t));
  return "runs/" + rc.scenario + "_" + (rc.macro.primitive ? "primitive" : "macro") + "_" + stamp + "_" +
         std::to_string(::getpid());
}

void ApplyLearnerSecurity(const std::string& bind, const SecurityFlags& f, common::TransportConfig& t) {
  if (f.curve_secret.empty() != f.curve_allow.empty()) {
    throw std::invalid_argument("--curve-secret and --curve-allow go together (the learner's key file, and the "
                                "workers' .pub file or a directory of them)");
  }
  if (!f.curve_secret.empty()) {
    if (f.insecure) throw std::invalid_argument("--insecure and --curve-secret contradict each other");
    const common::CurveKeyPair k = common::ReadCurveSecretFile(f.curve_secret);
    t.curve.public_key = k.public_key;
    t.curve.secret_key = k.secret_key;
    t.curve.allowed_keys = common::ReadCurveAllowList(f.curve_allow);
    spdlog::info("learner: CURVE on, {} worker key(s) allowed", t.curve.allowed_keys.size());
    return;
  }
  if (common::IsLocalAddress(bind)) return;
  if (!f.insecure) {
    throw std::invalid_argument("--bind " + bind + " can be reached from other machines: give --curve-secret FILE "
                                "and --curve-allow PATH (keys from `macmappo keygen`), or --insecure to accept "
                                "unauthenticated workers (allowed without either: 127.x.x.x, localhost, ipc://)");
  }
  spdlog::warn("learner: --insecure: {} accepts data from anyone who can reach it, unauthenticated and unencrypted",
               bind);
}

void AddSecurityOptions(CLI::App* cmd, SecurityFlags& f) {
  cmd->add_option("--curve-secret", f.curve_secret, "The learner's CURVE key file (macmappo keygen)")
      ->envname("MACMAPPO_CURVE_SECRET");
  cmd->add_option("--curve-allow", f.curve_allow, "Workers allowed in: a .pub file or a directory of .pub files")
      ->envname("MACMAPPO_CURVE_ALLOW");
  cmd->add_flag("--insecure", f.insecure, "Bind a non-loopback address without CURVE (warns)")
      ->envname("MACMAPPO_INSECURE");
}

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

struct PipelineFlags {
  int workers = 2;
  double seconds = 5.0;
  int runs = 3;
  bool json = false;
  std::string config;
  std::vector<std::string> overrides;
};

double MedianOf(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  if (v.empty()) return 0.0;
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// `bench pipeline`: the in-process rollout loop (baseline), then learner + N worker processes with
// learning off and on, each for --seconds, --runs times; medians.
int RunPipelineBench(const PipelineFlags& f) {
  RunConfig rc = ParseRunConfig(CollectKv(f.config, f.overrides));
  common::SetComputeThreads(1);
  std::vector<double> base, off, on, share, fwd, bwd, opt, asm_s;
  for (int r = 0; r < f.runs; ++r) {
    // baseline: env + batched inference in this process, no transport
    {
      actor::WorkerConfig wc;
      wc.num_envs = rc.server.num_envs_per_worker;
      actor::RolloutWorker w(rc.scenario, rc.params, rc.macro, wc, rc.learner.policy);
      std::vector<actor::FinishedEpisode> eps;
      const auto t0 = std::chrono::steady_clock::now();
      double el = 0.0;
      int64_t steps = 0;
      while (el < f.seconds) {
        eps.clear();
        steps += w.Step(eps);
        el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      }
      base.push_back(static_cast<double>(steps) / el);
      spdlog::info("bench pipeline: run {}/{}, baseline: {:.0f} env steps/s", r + 1, f.runs, base.back());
    }
    for (bool learning : {false, true}) {
      RunConfig c = rc;
      const fs::path dir = fs::temp_directory_path() / ("macmappo_pipeline_" + std::to_string(::getpid()));
      fs::remove_all(dir);
      c.server.run_dir = dir.string();
      c.server.bind = "tcp://127.0.0.1:0";
      std::string bound;
      c.server.on_bound = [&](const std::string& b) { bound = b; };
      c.server.learning = learning;
      c.server.env_steps_budget = 0;
      c.server.updates_budget = 0;
      c.server.wall_clock_s = f.seconds + 1.5;  // workers take about a second to start
      c.server.eval_every_episodes = 0;
      c.server.drain_s = 2.0;
      c.server.expected_workers = f.workers;
      c.SetPacing(learning ? f.workers : 0);
      std::unique_ptr<LocalWorkers> workers;
      const auto tick = [&] {
        if (!workers) workers = std::make_unique<LocalWorkers>(bound, f.workers);
        workers->Reap(false);
      };
      learner::ServerResult res;
      learner::RunLearnerServer(c.task, c.learner, c.server, tick, nullptr, &res);
      workers.reset();
      fs::remove_all(dir);
      const double span = res.wall_s - std::max(0.0, res.first_data_s);
      const double rate = span > 0 ? static_cast<double>(res.env_steps) / span : 0.0;
      (learning ? on : off).push_back(rate);
      spdlog::info("bench pipeline: run {}/{}, learning {}: {:.0f} env steps/s", r + 1, f.runs, learning ? "on" : "off", rate);
      if (learning) {
        share.push_back(span > 0 ? res.update_s / span : 0.0);
        fwd.push_back(res.forward_s / std::max(1e-9, res.update_s));
        bwd.push_back(res.backward_s / std::max(1e-9, res.update_s));
        opt.push_back(res.optimizer_s / std::max(1e-9, res.update_s));
        asm_s.push_back(res.assembly_s / std::max(1e-9, res.update_s));
      }
    }
  }
  nlohmann::json j;
  j["bench"] = "pipeline";
  j["scenario"] = rc.scenario;
  j["mode"] = rc.macro.primitive ? "primitive" : "macro";
  j["workers"] = f.workers;
  j["num_envs_per_worker"] = rc.server.num_envs_per_worker;
  j["baseline_env_steps_per_second"] = MedianOf(base);
  j["learning_off_env_steps_per_second"] = MedianOf(off);
  j["learning_on_env_steps_per_second"] = MedianOf(on);
  j["transport_efficiency"] = MedianOf(off) / (f.workers * MedianOf(base));
  j["learner_update_share_of_wall"] = MedianOf(share);
  j["update_time_split"] = {{"forward", MedianOf(fwd)}, {"backward", MedianOf(bwd)},
                            {"optimizer", MedianOf(opt)}, {"batch_assembly", MedianOf(asm_s)}};
  j["runs"] = {{"baseline", base}, {"learning_off", off}, {"learning_on", on}};
  if (f.json) {
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("bench pipeline: %s %s, %d workers: baseline %.0f env steps/s (1 process), learning off "
                "%.0f (%.0f%% of %dx baseline), learning on %.0f; learner busy %.0f%% of wall\n",
                rc.scenario.c_str(), j["mode"].get<std::string>().c_str(), f.workers, MedianOf(base),
                MedianOf(off), 100.0 * j["transport_efficiency"].get<double>(), f.workers, MedianOf(on),
                100.0 * MedianOf(share));
  }
  return 0;
}

struct EvalFlags {
  std::string checkpoint;
  int episodes = 100;
  bool stochastic = false;
  bool deterministic = false;
  uint64_t seed = 2000000000ULL;
  bool json = false;
};

std::pair<double, double> MeanStd(const std::vector<double>& v) {
  double m = 0.0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return {m, std::sqrt(s / static_cast<double>(v.size()))};
}

// `eval`: episodes with a saved policy; the scenario and settings come from the checkpoint.
int RunEval(const EvalFlags& f) {
  if (f.stochastic && f.deterministic) {
    throw std::invalid_argument("--deterministic and --stochastic exclude each other");
  }
  const std::string ckpt = learner::ResolveCheckpoint(f.checkpoint);
  const auto [task, lcfg] = learner::ReadCheckpointSetup(ckpt);
  RunConfig rc = ParseRunConfig(learner::ReadCheckpointRunConfig(ckpt));
  learner::LearnerConfig quiet = lcfg;
  learner::Learner l(task, quiet);
  l.LoadFrom(ckpt);
  actor::WorkerConfig wc;
  wc.num_envs = 1;
  actor::RolloutWorker w(rc.scenario, rc.params, rc.macro, wc, rc.learner.policy);
  w.LoadWeights(l.ExportWeights());
  std::vector<actor::FinishedEpisode> eps;
  const bool tty = ::isatty(STDERR_FILENO) != 0;
  for (int e = 0; e < f.episodes; ++e) {
    w.Evaluate(1, f.seed + static_cast<uint64_t>(e), eps, !f.stochastic);
    if (tty) std::fprintf(stderr, "\reval: %d/%d episodes", e + 1, f.episodes);
    else if ((e + 1) % 10 == 0 || e + 1 == f.episodes) spdlog::info("eval: {}/{} episodes", e + 1, f.episodes);
  }
  if (tty) std::fprintf(stderr, "\n");
  std::vector<double> ret, train_ret, team, cost, coll, len, macros;
  // per team (good / adversary): the mean over its agents of the upstream rewards
  std::map<std::string, std::vector<double>> by_team;
  for (const auto& ep : eps) {
    const auto& s = ep.stats;
    std::map<std::string, std::pair<double, int>> sums;
    for (size_t i = 0; i < s.env_returns.size(); ++i) {
      auto& [sum, count] = sums[task.agents[i].team];
      sum += s.env_returns[i];
      ++count;
    }
    for (const auto& [name, sc] : sums) by_team[name].push_back(sc.first / sc.second);
    double r = 0, tr = 0, c = 0, m = 0;
    for (size_t i = 0; i < s.returns.size(); ++i) {
      r += s.env_returns[i];
      tr += s.returns[i];
      c += s.costs[i];
      m += s.macro_actions[i];
    }
    const double n = static_cast<double>(s.returns.size());
    ret.push_back(r / n);
    train_ret.push_back(tr / n);
    team.push_back(s.team_return);
    cost.push_back(c / n);
    coll.push_back(static_cast<double>(s.collisions));
    len.push_back(s.length);
    macros.push_back(m);
  }
  nlohmann::json j;
  j["checkpoint"] = ckpt;
  j["scenario"] = rc.scenario;
  j["mode"] = rc.macro.primitive ? "primitive" : "macro";
  j["deterministic"] = !f.stochastic;
  j["episodes"] = f.episodes;
  j["seed"] = f.seed;
  j["policy_version"] = l.counters().version;
  j["env_steps_trained"] = l.counters().env_steps;
  const auto put = [&](const char* name, const std::vector<double>& v) {
    const auto [m, sd] = MeanStd(v);
    j[std::string(name) + "_mean"] = m;
    j[std::string(name) + "_std"] = sd;
  };
  put("return", ret);             // upstream per-agent rewards, mean over agents
  put("train_return", train_ret); // what the macro layer trained on (collisions moved to cost)
  put("team_return", team);
  put("cost", cost);
  put("collisions", coll);
  put("length", len);
  put("macro_actions", macros);
  for (const auto& [name, v] : by_team) {
    const auto [m, sd] = MeanStd(v);
    j["team_returns"][name] = {{"mean", m}, {"std", sd}};
  }
  if (f.json) {
    std::printf("%s\n", j.dump().c_str());
  } else {
    std::printf("eval %s (%s, %s, %d episodes, version %lld):\n", ckpt.c_str(), rc.scenario.c_str(),
                f.stochastic ? "stochastic" : "deterministic", f.episodes,
                static_cast<long long>(l.counters().version));
    for (const char* k : {"return", "train_return", "team_return", "cost", "collisions", "length", "macro_actions"}) {
      std::printf("  %-14s %10.4f +- %.4f\n", k, j[std::string(k) + "_mean"].get<double>(),
                  j[std::string(k) + "_std"].get<double>());
    }
    for (const auto& [name, v] : j["team_returns"].items()) {
      std::printf("  return of team %-8s %.4f +- %.4f\n", name.c_str(), v["mean"].get<double>(), v["std"].get<double>());
    }
  }
  return 0;
}

}  // namespace

void RegisterRunCommands(CLI::App& app, int& exit_code) {
  // eval
  auto ef = std::make_shared<EvalFlags>();
  CLI::App* eval = app.add_subcommand("eval", "Evaluate a saved policy (checkpoint or run directory)");
  eval->add_option("--checkpoint", ef->checkpoint, "Checkpoint directory, or a run directory (its newest)")
      ->required();
  eval->add_option("--episodes", ef->episodes, "Episodes")->capture_default_str()->check(CLI::Range(1, 10000000));
  eval->add_flag("--deterministic", ef->deterministic, "Means / argmax (the default)");
  eval->add_flag("--stochastic", ef->stochastic, "Sample actions");
  eval->add_option("--seed", ef->seed, "First evaluation seed (episode e uses seed + e; disjoint from training)")
      ->capture_default_str();
  eval->add_flag("--json", ef->json, "Print one JSON object");
  eval->callback([ef, &exit_code] { exit_code = RunEval(*ef); });

  // bench pipeline (joins the `bench` command the bench library registered)
  if (CLI::App* bench = app.get_subcommand("bench")) {
    auto pf = std::make_shared<PipelineFlags>();
    CLI::App* p = bench->add_subcommand(
        "pipeline", "Env steps/s consumed by the learner from N worker processes, learning off and on");
    p->add_option("--workers", pf->workers, "Worker processes")->capture_default_str()->check(CLI::Range(1, 256));
    p->add_option("--seconds", pf->seconds, "Measuring time per phase and run [s]")
        ->capture_default_str()
        ->check(CLI::Range(0.5, 3600.0));
    p->add_option("--runs", pf->runs, "Runs; medians are reported")->capture_default_str()->check(CLI::Range(1, 100));
    p->add_option("--config", pf->config, "key=value config file");
    p->add_flag("--json", pf->json, "Print one JSON object");
    p->add_option("overrides", pf->overrides, "key=value settings (as for train)");
    p->callback([pf, &exit_code] { exit_code = RunPipelineBench(*pf); });
  }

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

}  // namespace macmappo
