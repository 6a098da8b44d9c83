#include "app/run_common.h"

#include <signal.h>
#include <sys/wait.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <ctime>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "common/curve.h"

namespace macmappo::app {
namespace {

namespace fs = std::filesystem;

void OnSignal(int) { g_stop.store(true); }

}  // namespace

std::atomic<bool> g_stop{false};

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

LocalWorkers::LocalWorkers(std::string connect, int n, std::vector<std::string> extra_args, bool numbered,
                           std::string who)
    : connect_(std::move(connect)), extra_args_(std::move(extra_args)), numbered_(numbered), who_(std::move(who)) {
  for (int i = 0; i < n; ++i) Start(i);
}

LocalWorkers::~LocalWorkers() { StopAll(); }

void LocalWorkers::Reap(bool restart) {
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

int LocalWorkers::ReapHost(bool& failed) {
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

void LocalWorkers::SignalAll(int sig) {
  for (const auto& [id, pid] : pids_) {
    if (pid > 0) ::kill(pid, sig);
  }
}

void LocalWorkers::StopAll() {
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

void LocalWorkers::Start(int id) {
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

}  // namespace macmappo::app
