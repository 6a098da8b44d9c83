// Paces a fleet of rollout workers that come and go, with no count declared in advance.
//
// The learner trains on-policy batches; data a worker rolls out far ahead of the learner ages
// past max_policy_lag and is thrown away. So each registered worker may finish only the env
// steps of training episodes it was granted (cumulative since its registration), and the pacer
// grants more whenever what the fleet owes the learner falls short: the learner's pending data
// plus every live worker's unfinished grant is kept at the batch being filled (plus `ahead`
// batches). Grants go out one wave at a time (a worker's envs start together and end their
// fixed-length episodes together: num_envs x episode length env steps), to the live worker
// that owes the least, the longest-waiting first among equals. A worker that falls silent stops
// counting after `silence` (its grant would otherwise hold the others back until it is
// declared gone); one that registers again starts from nothing.
//
// Single-threaded: the learner server's thread owns it.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <vector>

#include "common/codec.h"

namespace macmappo::learner {

class FleetPacer {
 public:
  using Clock = std::chrono::steady_clock;

  // `silence`: a worker not heard from this long no longer counts as live for pacing (workers
  // send a heartbeat every second).
  explicit FleetPacer(Clock::duration silence = std::chrono::seconds(3)) : silence_(silence) {}

  // Registers worker `id` (again): a new registration number, nothing granted or received.
  uint32_t Register(int id, Clock::time_point now);
  // Notes that worker `id` was heard from (any message). Unknown ids are ignored.
  void Seen(int id, Clock::time_point now);
  // Env steps of training episodes that arrived from worker `id` (used, stale or rejected: each
  // was rolled out against its grant). Unknown ids are ignored.
  void Received(int id, int64_t env_steps);
  // Worker `id` left (said goodbye, or was declared gone): it no longer counts or gets grants.
  void Leave(int id);

  // Grants waves of `wave_env_steps` (>= 1) to live workers while the learner's pending env steps
  // plus their unfinished grants are below `target_env_steps`. Returns true when any grant grew.
  bool Grant(int64_t pending_env_steps, int64_t target_env_steps, int64_t wave_env_steps, Clock::time_point now);

  // Every registered worker's grant (those that left are not in it).
  std::vector<common::WorkerGrant> Grants() const;
  // Worker `id`'s grant and registration number (0, 0 when unknown or left).
  int64_t granted(int id) const;
  uint32_t registration(int id) const;
  // What live workers were granted and have not handed in yet [env steps].
  int64_t Owed(Clock::time_point now) const;
  // Workers registered and not left; of those, heard from within `silence`.
  int registered() const;
  int live(Clock::time_point now) const;

 private:
  struct Worker {
    uint32_t registration = 0;
    int64_t granted = 0;        // env steps, since the registration
    int64_t received = 0;       // env steps of training episodes that arrived, since the registration
    int64_t last_grant = 0;     // grant sequence number of its latest wave (0: none yet)
    Clock::time_point last_seen{};
    bool left = false;
    int64_t owed() const { return granted > received ? granted - received : 0; }
  };
  bool Live(const Worker& w, Clock::time_point now) const { return !w.left && now - w.last_seen <= silence_; }

  Clock::duration silence_;
  std::map<int, Worker> workers_;
  uint32_t next_registration_ = 1;
  int64_t grant_seq_ = 0;
};

}  // namespace macmappo::learner
