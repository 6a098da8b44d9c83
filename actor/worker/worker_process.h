// `macmappo worker`: one rollout-worker process. It asks the learner at `connect` for the run's
// settings, builds its envs, says hello with its spec (the learner checks it), receives the
// current weights at once, then steps episodes, pushes them in batches and applies every new
// weights version between steps. When the learner restarts (a new learner id in its heartbeat)
// or falls silent, the worker registers again by itself and goes on; it stops on the learner's
// stop broadcast, or exits with an error when no learner answers within connect_deadline_s.
#pragma once

#include <atomic>
#include <chrono>
#include <string>

#include "common/transport.h"

namespace macmappo::actor {

struct WorkerProcessConfig {
  std::string connect = "tcp://127.0.0.1:5555";  // the learner's address
  int worker_id = -1;                 // -1: the learner assigns one
  double connect_deadline_s = 60.0;   // give up when the learner does not answer for this long
  int flush_transitions = 512;        // push a batch once this many transitions are pending
  int flush_ms = 200;                 // ... or this long after the first pending episode
  int64_t max_pending_transitions = 200000;  // bounded outgoing buffer; beyond it, drop + count
  double heartbeat_s = 1.0;           // heartbeat period
  double learner_timeout_s = 10.0;    // no broadcast (the learner sends one a second) this long:
                                      // register again, retrying until connect_deadline_s
  common::TransportConfig transport;
};

// Runs the worker until the learner says stop, `stop` becomes true, or the learner is
// unreachable past the deadline. Returns 0 on a clean stop, 1 when the learner was unreachable
// or rejected this worker. Throws std::invalid_argument on a bad config from the learner.
int RunWorkerProcess(const WorkerProcessConfig& config, const std::atomic<bool>* stop);

}  // namespace macmappo::actor
