#include "app/run_common.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "common/curve.h"

namespace macmappo::app {
namespace {

namespace fs = std::filesystem;

}  // namespace

void LocalRanks::Start(const std::vector<std::string>& args) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    std::vector<const char*> argv;
    for (const std::string& a : args) argv.push_back(a.c_str());
    argv.push_back(nullptr);
    execv("/proc/self/exe", const_cast<char* const*>(argv.data()));
    _exit(127);
  }
  if (pid < 0) throw std::runtime_error("fork failed for a learner rank");
  pids_.push_back(pid);
}

int LocalRanks::Wait(double seconds) {
  int failed = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  for (pid_t& pid : pids_) {
    int status = 0;
    while (pid > 0) {
      const pid_t r = ::waitpid(pid, &status, WNOHANG);
      if (r == pid || r < 0) {
        if (r < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failed;
        pid = -1;
      } else if (std::chrono::steady_clock::now() > until) {
        ::kill(pid, SIGKILL);
        ::waitpid(pid, nullptr, 0);
        ++failed;
        pid = -1;
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));  // polling a child's exit, bounded
      }
    }
  }
  return failed;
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

}  // namespace macmappo::app
