// Local worker processes: fork + exec of the worker binary (`macmappo-worker`, LibTorch-free),
// restarted when one dies. `train` numbers its workers (--worker-id 0..n-1); the host launcher
// (`worker --processes N`) lets the learner assign ids, so launchers on several hosts never
// collide. Single-threaded: the thread that made it calls it; the destructor stops every worker.
#pragma once

#include <sys/types.h>

#include <map>
#include <string>
#include <vector>

namespace macmappo::actor {

// The worker binary's path: $MACMAPPO_WORKER_BIN when set, else `macmappo-worker` beside the
// running executable (this one itself when it is the worker binary). Throws std::runtime_error
// naming the path when it is not an executable file.
std::string WorkerExecutable();

// The peak resident set of process `pid`'s current image [KiB]: VmHWM of /proc/PID/status, 0
// when unreadable (gone). Unlike getrusage's ru_maxrss it does not count the memory a process
// had before its exec (a forked copy of its parent).
long PeakRssKib(pid_t pid);

class LocalWorkers {
 public:
  // Starts `n` workers connecting to `connect`, each with `extra_args`; `who` names the owner in
  // logs. Throws std::runtime_error when the worker binary is missing or a fork fails.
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
  // The largest peak resident set of any worker [KiB] (PeakRssKib, sampled at every Reap,
  // ReapHost and StopAll while the workers run).
  long peak_rss_kib() const { return peak_rss_kib_; }

 private:
  void Start(int id);
  // Records the running workers' peak RSS.
  void SampleRss();

  std::string exe_;
  std::string connect_;
  std::vector<std::string> extra_args_;
  bool numbered_ = true;
  std::string who_;
  std::map<int, pid_t> pids_;
  int restarts_ = 0;
  long peak_rss_kib_ = 0;
};

}  // namespace macmappo::actor
