#include "actor/worker/local_workers.h"

#include <sys/prctl.h>

#include <signal.h>
#include <sys/wait.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <thread>

namespace macmappo::actor {

namespace fs = std::filesystem;

std::string WorkerExecutable() {
  std::string exe;
  if (const char* env = std::getenv("MACMAPPO_WORKER_BIN"); env && *env) {
    exe = env;
  } else {
    // beside the running binary (its real path, so a symlinked install finds its sibling)
    char self[4096] = {};
    const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
    if (n <= 0) throw std::runtime_error("cannot read /proc/self/exe to find the worker binary");
    const fs::path me(std::string(self, static_cast<size_t>(n)));
    exe = me.filename() == "macmappo-worker" ? me.string() : (me.parent_path() / "macmappo-worker").string();
  }
  if (::access(exe.c_str(), X_OK) != 0) {
    throw std::runtime_error("the worker binary " + exe + " is not an executable file: build it with the CLI "
                             "(target macmappo-worker; it is installed beside macmappo) or set MACMAPPO_WORKER_BIN");
  }
  return exe;
}

LocalWorkers::LocalWorkers(std::string connect, int n, std::vector<std::string> extra_args, bool numbered,
                           std::string who)
    : exe_(WorkerExecutable()),
      connect_(std::move(connect)),
      extra_args_(std::move(extra_args)),
      numbered_(numbered),
      who_(std::move(who)) {
  for (int i = 0; i < n; ++i) Start(i);
}

LocalWorkers::~LocalWorkers() { StopAll(); }

long PeakRssKib(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  }
  return 0;
}

void LocalWorkers::SampleRss() {
  for (const auto& [id, pid] : pids_) {
    if (pid > 0) peak_rss_kib_ = std::max(peak_rss_kib_, PeakRssKib(pid));
  }
}

void LocalWorkers::Reap(bool restart) {
  SampleRss();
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
  SampleRss();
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
  SampleRss();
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
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // a local worker does not outlive its owner
    const std::string wid = std::to_string(id);
    std::vector<const char*> argv = {"macmappo-worker", "--connect", connect_.c_str()};
    if (numbered_) {
      argv.push_back("--worker-id");
      argv.push_back(wid.c_str());
    }
    for (const std::string& a : extra_args_) argv.push_back(a.c_str());
    argv.push_back(nullptr);
    execv(exe_.c_str(), const_cast<char* const*>(argv.data()));
    _exit(127);
  }
  if (pid < 0) throw std::runtime_error("fork failed for worker " + std::to_string(id));
  pids_[id] = pid;
}

}  // namespace macmappo::actor
