// A child process for tests, with every wait bounded: `sh -c command` in its own process group,
// its stdout and stderr read into a log by a thread of its own (so a chatty child never blocks
// on a full pipe), and killed with its whole group at destruction.
#pragma once

#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

namespace macmappo::testing {

// How long a test waits, by default, for a child's line or exit before it fails.
constexpr std::chrono::seconds kChildWait{120};

class ChildProcess {
 public:
  explicit ChildProcess(const std::string& command) {
    int fds[2];
    if (::pipe(fds) != 0) {
      log_ = "[test: pipe() failed]\n";
      eof_ = exited_ = true;
      return;
    }
    pid_ = ::fork();
    if (pid_ == 0) {
      ::setpgid(0, 0);
      ::dup2(fds[1], 1);
      ::dup2(fds[1], 2);
      ::close(fds[0]);
      ::close(fds[1]);
      execl("/bin/sh", "sh", "-c", ("exec " + command).c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    ::close(fds[1]);
    fd_ = fds[0];
    if (pid_ < 0) {
      log_ = "[test: fork() failed]\n";
      eof_ = exited_ = true;
      return;
    }
    // the reader drains the pipe into log_ until EOF (every process of the group closed it)
    reader_ = std::thread([this] { ReadLoop(); });
    // the reaper waits for the exit and records the status
    reaper_ = std::thread([this] {
      int status = 0;
      ::waitpid(pid_, &status, 0);
      std::lock_guard<std::mutex> lock(mu_);
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      exited_ = true;
      cv_.notify_all();
    });
  }
  ~ChildProcess() {
    Signal(SIGKILL);
    {
      std::unique_lock<std::mutex> lock(mu_);
      // after SIGKILL to the group both come at once; bounded all the same
      cv_.wait_for(lock, std::chrono::seconds(30), [&] { return exited_ && eof_; });
      stop_ = true;
    }
    if (reaper_.joinable()) reaper_.join();
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) ::close(fd_);
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // Waits up to `timeout` for output containing `needle` after the previous match; true when it
  // came, false (and a note in the log) when the output ended or the time ran out first.
  bool ReadUntil(const std::string& needle, std::chrono::seconds timeout = kChildWait) {
    std::unique_lock<std::mutex> lock(mu_);
    size_t at = std::string::npos;
    const bool found = cv_.wait_for(lock, timeout, [&] {
      at = log_.find(needle, cursor_);
      return at != std::string::npos || eof_;
    });
    if (found && at != std::string::npos) {
      cursor_ = at + needle.size();
      return true;
    }
    log_ += "\n[test: " + std::string(eof_ ? "output ended" : "timed out after " + std::to_string(timeout.count()) + " s") +
            " waiting for '" + needle + "']\n";
    return false;
  }
  // Waits for the learner's "bound ADDRESS" line and returns ADDRESS ("" when it never came).
  std::string BoundAddress(std::chrono::seconds timeout = kChildWait) {
    const std::string key = "learner: bound ";
    if (!ReadUntil(key, timeout)) return "";
    std::lock_guard<std::mutex> lock(mu_);
    const size_t end = log_.find_first_of(" \n", cursor_);
    return log_.substr(cursor_, end == std::string::npos ? std::string::npos : end - cursor_);
  }
  // The child's pid (the command's own: `sh -c exec command`).
  pid_t pid() const { return pid_; }
  // Sends `sig` to the child's process group.
  void Signal(int sig) {
    if (pid_ > 0) ::kill(-pid_, sig);
  }
  // Sends `sig` to the child alone (not its process group).
  void SignalLeader(int sig) {
    if (pid_ > 0) ::kill(pid_, sig);
  }
  // Sends `sig` and waits (bounded) for the exit.
  void Kill(int sig) {
    Signal(sig);
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait_for(lock, std::chrono::seconds(30), [&] { return exited_; });
  }
  // Waits up to `timeout` for the exit (without killing it); true when it has exited.
  bool ExitsWithin(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mu_);
    return cv_.wait_for(lock, timeout, [&] { return exited_; });
  }
  // Waits up to `timeout` for the exit and the end of its output; returns the exit code, or -1
  // when it was killed by a signal or ran past the timeout (then it is killed, and the log says so).
  int Finish(std::chrono::seconds timeout = kChildWait) {
    std::unique_lock<std::mutex> lock(mu_);
    if (!cv_.wait_for(lock, timeout, [&] { return exited_ && eof_; })) {
      log_ += "\n[test: still running after " + std::to_string(timeout.count()) + " s; killed]\n";
      lock.unlock();
      Kill(SIGKILL);
      return -1;
    }
    return exit_code_;
  }
  // Finish() under the name the tests read best for a child whose output nobody inspects.
  int Wait(std::chrono::seconds timeout = kChildWait) { return Finish(timeout); }
  std::string log() const {
    std::lock_guard<std::mutex> lock(mu_);
    return log_;
  }

 private:
  void ReadLoop() {
    char buf[4096];
    for (;;) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (stop_) break;
      }
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, 100) <= 0) continue;  // 100 ms, so a stop is seen even with no EOF
      const ssize_t n = ::read(fd_, buf, sizeof(buf));
      std::lock_guard<std::mutex> lock(mu_);
      if (n <= 0) break;
      log_.append(buf, static_cast<size_t>(n));
      cv_.notify_all();
    }
    std::lock_guard<std::mutex> lock(mu_);
    eof_ = true;
    cv_.notify_all();
  }

  pid_t pid_ = -1;
  int fd_ = -1;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::string log_;
  size_t cursor_ = 0;
  bool eof_ = false, exited_ = false, stop_ = false;
  int exit_code_ = -1;
  std::thread reader_, reaper_;
};

}  // namespace macmappo::testing
