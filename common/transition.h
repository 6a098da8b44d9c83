// A macro-transition: one agent's macro-action from its start to its end, with everything the
// learner needs for gamma^tau returns and GAE (DESIGN "MacroTransition").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace macmappo::common {

// Why a macro-action ended.
enum class EndReason : uint8_t {
  kUnspecified = 0,
  kReached = 1,     // within reach_tolerance of its waypoint
  kTimedOut = 2,    // ran max_macro_steps (or a comm-only hold / primitive step ran out)
  kEpisodeEnd = 3,  // unfinished when the episode ended: the terminal flush
  kEvent = 4,       // an event ended it (end_on_comm_change, end_on_teammate_waypoint)
};

// Name used in dumps and logs: "reached", "timed_out", "episode_end", "event".
const char* EndReasonName(EndReason r);

// Agent `agent`'s macro-action that started at primitive step `start_t` of its episode and lasted
// `duration` (tau) steps. Rewards and costs cover steps start_t .. start_t + duration - 1.
struct MacroTransition {
  // ids
  int32_t env_id = 0;       // env index within the worker
  int64_t episode_id = 0;   // per env, counts from 0
  int32_t agent = 0;        // world order
  int32_t seq = 0;          // this agent's macro-action index within the episode, from 0
  int64_t policy_version = 0;  // version of the weights that chose `action`

  // timing
  int32_t start_t = 0;      // 0-based primitive step index within the episode
  int32_t duration = 0;     // tau >= 1

  // what the agent saw and did at start_t
  std::vector<float> obs;       // [obs_dim]
  std::vector<float> state;     // [state_dim] global state (joint observation)
  std::vector<float> action;    // [action_dim] raw policy output (unclipped)
  float log_prob = 0.0f;        // behaviour log-probability of `action`

  // what it got
  double reward = 0.0;               // sum_k gamma^k r_{start_t + k}
  double reward_undiscounted = 0.0;  // sum_k r_{start_t + k}
  double cost = 0.0;                 // sum_k gamma^k c_{start_t + k}
  double cost_undiscounted = 0.0;    // sum_k c_{start_t + k}
  double gamma_pow = 1.0;            // gamma^tau

  // how it ended
  bool terminated = false;  // the episode terminated at start_t + tau (no bootstrap)
  bool truncated = false;   // the episode hit its time limit at start_t + tau
  EndReason reason = EndReason::kUnspecified;

  // what it saw at start_t + tau (for bootstrapping)
  std::vector<float> next_obs;    // [obs_dim]
  std::vector<float> next_state;  // [state_dim]

  // True when this is the agent's last transition of its episode.
  bool done() const { return terminated || truncated; }
};

}  // namespace macmappo::common

namespace macmappo::common {

// Totals of one finished episode of one env.
struct EpisodeSummary {
  int32_t env_id = 0;
  int64_t episode_id = 0;
  int length = 0;                     // primitive steps
  bool terminated = false;
  bool truncated = false;
  bool evaluation = false;            // deterministic evaluation episode
  uint32_t eval_round = 0;            // evaluation episodes: the round they belong to
  std::vector<double> returns;        // per agent: sum of the macro layer's rewards
  std::vector<double> env_returns;    // per agent: sum of the plain env's rewards
  std::vector<double> costs;          // per agent: sum of costs
  std::vector<int> macro_actions;     // per agent: macro-transitions emitted
  double team_return = 0.0;           // sum of the global reward (spread, reference), else the
                                      // mean over agents of env_returns
  int64_t collisions = 0;             // (step, agent pair) contacts
};

// One whole episode: its macro-transitions (every agent, emission order) and totals.
struct EpisodeRecord {
  std::vector<MacroTransition> transitions;  // empty for evaluation episodes on the wire
  EpisodeSummary stats;
};

// A reusable batch of transitions: Clear() keeps every element's buffers, so refilling it in a
// steady state allocates nothing. Single-threaded.
class TransitionBatch {
 public:
  // Appends a transition (reusing an old element's storage) and returns it for filling.
  MacroTransition& Add() {
    if (size_ == items_.size()) items_.emplace_back();
    return items_[size_++];
  }
  // Forgets the contents, keeping capacity.
  void Clear() { size_ = 0; }
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  // Element i; may be moved from (the next Add() refills it).
  const MacroTransition& operator[](size_t i) const { return items_[i]; }
  MacroTransition& operator[](size_t i) { return items_[i]; }
  const MacroTransition* begin() const { return items_.data(); }
  const MacroTransition* end() const { return items_.data() + size_; }

 private:
  std::vector<MacroTransition> items_;
  size_t size_ = 0;
};

}  // namespace macmappo::common
