#include "learner/fleet_pacer.h"

#include <algorithm>

namespace macmappo::learner {

uint32_t FleetPacer::Register(int id, Clock::time_point now) {
  Worker& w = workers_[id];
  w = Worker{};
  w.registration = next_registration_++;
  w.last_seen = now;
  return w.registration;
}

void FleetPacer::Seen(int id, Clock::time_point now) {
  const auto it = workers_.find(id);
  if (it != workers_.end() && !it->second.left) it->second.last_seen = now;
}

void FleetPacer::Received(int id, int64_t env_steps) {
  const auto it = workers_.find(id);
  if (it != workers_.end()) it->second.received += env_steps;
}

void FleetPacer::Leave(int id) {
  const auto it = workers_.find(id);
  if (it != workers_.end()) it->second.left = true;
}

bool FleetPacer::Grant(int64_t pending_env_steps, int64_t target_env_steps, int64_t wave_env_steps,
                       Clock::time_point now) {
  const int64_t wave = std::max<int64_t>(1, wave_env_steps);
  int64_t have = pending_env_steps + Owed(now);
  bool grew = false;
  while (have < target_env_steps) {
    // the live worker that owes the least; the longest-waiting (then the lowest id) among equals
    Worker* pick = nullptr;
    for (auto& [id, w] : workers_) {
      if (!Live(w, now)) continue;
      if (pick == nullptr || w.owed() < pick->owed() || (w.owed() == pick->owed() && w.last_grant < pick->last_grant)) {
        pick = &w;
      }
    }
    if (pick == nullptr) break;  // nobody to grant to
    pick->granted = std::max(pick->granted, pick->received) + wave;  // an overshoot is not owed
    pick->last_grant = ++grant_seq_;
    have += wave;
    grew = true;
  }
  return grew;
}

std::vector<common::WorkerGrant> FleetPacer::Grants() const {
  std::vector<common::WorkerGrant> out;
  for (const auto& [id, w] : workers_) {
    if (!w.left) out.push_back({id, w.registration, w.granted});
  }
  return out;
}

int64_t FleetPacer::granted(int id) const {
  const auto it = workers_.find(id);
  return it == workers_.end() || it->second.left ? 0 : it->second.granted;
}

uint32_t FleetPacer::registration(int id) const {
  const auto it = workers_.find(id);
  return it == workers_.end() || it->second.left ? 0 : it->second.registration;
}

int64_t FleetPacer::Owed(Clock::time_point now) const {
  int64_t owed = 0;
  for (const auto& [id, w] : workers_) {
    if (Live(w, now)) owed += w.owed();
  }
  return owed;
}

int FleetPacer::registered() const {
  int n = 0;
  for (const auto& [id, w] : workers_) n += w.left ? 0 : 1;
  return n;
}

int FleetPacer::live(Clock::time_point now) const {
  int n = 0;
  for (const auto& [id, w] : workers_) n += Live(w, now) ? 1 : 0;
  return n;
}

}  // namespace macmappo::learner
