// The learner process: binds the runtime's sockets, registers workers (checking their spec),
// validates and accounts every incoming transition, runs PPO updates, broadcasts versioned
// weights, schedules evaluation rounds, logs progress, writes RUN_DIR/metrics.csv,
// RUN_DIR/checkpoints/ and RUN_DIR/accounting.json, and stops at its budget.
// One thread: receive, validate and append between updates (ZeroMQ queues what arrives during an
// update, bounded by the high-water marks).
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "common/kv.h"
#include "common/task_spec.h"
#include "common/transport.h"
#include "learner/config.h"
#include "learner/group_config.h"

namespace macmappo::learner {

struct ServerConfig {
  std::string bind = "tcp://0.0.0.0:5555";  // learner address (see common/transport.h; port 0: any free)
  std::string run_dir = "runs/run";          // metrics, checkpoints, accounting
  bool resume = false;                       // continue from the newest checkpoint in run_dir
  int64_t env_steps_budget = 2000000;        // stop after this many env steps (0: no limit)
  int64_t updates_budget = 0;                // stop after this many updates (0: no limit)
  double wall_clock_s = 0.0;                 // stop after this long (0: no limit)
  int num_envs_per_worker = 16;              // envs each worker steps
  uint64_t base_seed = 0;                    // worker w env j seed = base + w * K + j
  int64_t eval_every_episodes = 5000;        // an evaluation round after this many episodes (0: off)
  int eval_episodes = 10;                    // deterministic episodes per round, all workers
  double worker_timeout_s = 30.0;            // a silent worker is declared gone
  double drain_s = 5.0;                      // at stop, wait this long for workers' goodbyes
  int expected_workers = 0;                  // a hint for the evaluation split (0: the live workers)
  bool pace = true;                          // grant workers what the learner will train on (fleet_pacer.h)
  double pace_ahead = 0.0;                   // batches the fleet may roll out beyond the one being filled
  bool learning = true;                      // false: receive and discard (pipeline benchmark)
  common::TransportConfig transport;
  common::KeyValues worker_config;           // what workers need: scenario, params, macro, policy
  common::KeyValues run_config;              // everything, saved with checkpoints
  // called once on the server's thread with the address bound (a tcp:// port 0 resolved), before
  // the first on_tick; may be empty
  std::function<void(const std::string&)> on_bound;
  // a learner group (group.enabled(): size > 1): this server is one rank; rank 0 writes the run's
  // record (metrics.csv, events, checkpoints, accounting.json with every rank's counts), the other
  // ranks write nothing; their workers get seeds of their own (base_seed + rank x 2^32)
  GroupConfig group;
  // called once with the group address (its port bound) when rank 0 serves the group's store,
  // before it waits for the other ranks (e.g. to start them); may be empty
  std::function<void(const std::string&)> on_group_bound;
};

// What a run measured (for `macmappo bench pipeline`).
struct ServerResult {
  int64_t env_steps = 0;          // env steps of episodes received (learning on or off)
  double first_data_s = -1.0;     // when the first episode arrived [s since start]
  double wall_s = 0.0;            // until the stop [s]
  int64_t updates = 0;
  double update_s = 0.0;          // total time in updates [s]
  double assembly_s = 0.0, forward_s = 0.0, backward_s = 0.0, optimizer_s = 0.0;
  double allreduce_s = 0.0;       // learner group: thread time in collectives
  int64_t trained_env_steps = 0;  // env steps of the batches trained on (a group's: every rank's)
  std::string group_error;        // learner group: why the group stopped early (a lost rank); "" if not
  double receive_s = 0.0;         // time in receiving, decoding and appending workers' messages [s]
  double policy_lag_sum = 0.0;    // the updates' mean policy lags, summed (over `updates`)
  // when the live fleet first reached expected_workers (> 0), and what had been trained by then
  double full_fleet_s = -1.0;
  int64_t trained_at_full_fleet = 0;
  int64_t created_transitions = 0;  // the accounting's total created (after the workers' goodbyes)
  int64_t dropped_stale = 0;        // ... of which dropped as stale
};

// Runs until a budget is reached or `stop` becomes true (then a final checkpoint is written).
// `on_tick` (may be empty) is called about every 100 ms on this thread, e.g. to restart dead
// local workers. Returns 0 on a normal stop, 1 when a learner group lost a rank (the survivors
// stop; rank 0 first writes a checkpoint of the last complete update). Throws std::runtime_error on setup failures (bind,
// unreadable checkpoint for --resume).
int RunLearnerServer(const common::TaskSpec& task, const LearnerConfig& config,
                     const ServerConfig& server, const std::function<void()>& on_tick,
                     const std::atomic<bool>* stop, ServerResult* result = nullptr);

}  // namespace macmappo::learner
