// The Macro-Action MAPPO learner: takes whole episodes of macro-transitions, forms update
// batches, computes per-agent gamma^tau GAE with ValueNorm, runs the PPO update over one actor
// per role and the centralized critics (one per agent, or one shared: critic_per_agent; cost
// critics beside them with cost_limit), and exports versioned actor weights. Not thread-safe:
// one thread calls it (the runtime's update thread); an update itself runs on update_threads
// LibTorch threads.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "learner/nets/networks.h"
#include "learner/nets/policy_bank.h"
#include "common/task_spec.h"
#include "common/transition.h"
#include "learner/config.h"
#include "learner/update_stats.h"
#include "learner/value_norm.h"

namespace macmappo::learner {

class BatchAgreement;
class LearnerGroup;
struct BatchFigures;
struct EpochKl;
struct Permutations;
struct UpdateBatch;

// What the run around a learner keeps in its checkpoints beside the learner's own state
// (state.json "run_config" and "fleet"): the run's key=value settings (scenario, params, macro),
// and the first worker id not yet handed out, so that a resumed learner gives a new worker an id
// that no returning worker holds.
struct RunState {
  common::KeyValues run_config;
  int next_worker_id = 0;
};

// Counters kept across checkpoints.
struct LearnerCounters {
  int64_t env_steps = 0;     // primitive env steps in accepted episodes
  int64_t transitions = 0;   // macro-transitions used in updates
  int64_t updates = 0;
  int64_t episodes = 0;      // accepted episodes
  int64_t version = 0;       // policy version, +1 per update
  int64_t dropped_stale = 0; // transitions dropped for policy lag > max_policy_lag
};

class Learner {
 public:
  // Builds actors (one per role), critics and optimizers for `task`; throws
  // std::invalid_argument on a bad config.
  Learner(const common::TaskSpec& task, const LearnerConfig& config);
  ~Learner();

  const common::TaskSpec& task() const { return task_; }
  const LearnerConfig& config() const { return config_; }
  const LearnerCounters& counters() const { return counters_; }

  // Adds one finished episode of one env: every agent's macro-transitions (any order) and the
  // primitive steps it took. An episode with a transition older than max_policy_lag versions is
  // dropped whole (GAE needs whole trajectories) and counted. Returns the transitions accepted.
  // Throws std::invalid_argument when a transition does not fit the task.
  int AddEpisode(std::span<const common::MacroTransition> transitions, int env_steps);
  // The batch the next update waits for (in batch_unit; in a learner group of W, this rank's
  // share: the group's batch / W, rounded up): batch_size, or with batch_size_end the
  // linear ramp at the env steps trained before the pending episodes; in env steps, the rest of
  // the env-steps budget (schedule_env_steps) once less than half a batch would be left after
  // it, so the last batch ends at the budget.
  int64_t CurrentBatchSize() const;
  // True once the pending episodes reach CurrentBatchSize().
  bool ReadyToUpdate() const;
  // Runs PPO on the pending episodes and bumps the version. Requires pending data. With `record`,
  // also reports what it computed for every transition (UpdateRecord).
  UpdateStats Update(UpdateRecord* record = nullptr);
  // Pending (not yet used) transitions and env steps.
  int64_t pending_transitions() const { return pending_transitions_; }
  int64_t pending_env_steps() const { return pending_env_steps_; }

  // The PPO-Lagrangian multiplier (lagrange_init until the first update; 0 when unconstrained).
  double lagrange_multiplier() const { return lagrange_; }
  // Its integral term alone (equal to the multiplier when lagrange_kp = lagrange_kd = 0).
  double lagrange_integral() const { return lagrange_integral_; }

  // Critic c (value critics; one per agent with critic_per_agent, else one) and its ValueNorm,
  // e.g. to evaluate states by hand. c in [0, num_critics()).
  int num_critics() const { return static_cast<int>(value_norms_.size()); }
  // The critic ensemble's shards (config critic_shards, at most one per member).
  int CriticShards() const;
  // A copy of critic c as a module of its own (the critics train as one ensemble).
  learner::Critic critic(int c);
  const ValueNorm& value_norm(int c) const { return value_norms_.at(static_cast<size_t>(c)); }

  // Actor weights at the current version.
  common::WeightsBlob ExportWeights();
  // The actors (role order) for in-process inference or evaluation.
  learner::PolicyBank& policy() { return *policy_; }

  // Makes this learner one rank of `group` (which must outlive it): opens a collective channel
  // per update thread and takes rank 0's whole training state (weights, optimizer moments and steps,
  // ValueNorms, the multiplier, counters), so every rank starts the same. Every rank calls it
  // once, before its first episode (rank 0 after LoadFrom when resuming). From then on every
  // update averages each network's gradients over the ranks every minibatch step (weighted by
  // the rows each rank had), agrees ValueNorm statistics, advantage normalization, the episode
  // cost, target_kl stopping and the env-step counters, so the weights stay bit-identical and
  // counters() are the group's (env steps, episodes, transitions summed over ranks). Throws
  // GroupError (group.h) when a rank is lost; an update that fails so is undone first.
  void JoinGroup(LearnerGroup* group);
  LearnerGroup* group() const { return group_; }
  // Removes the pending episodes from the counters and drops them; returns the transitions
  // dropped (a group's final checkpoint holds only what the group trained on).
  int64_t DiscardPending();
  // FNV-1a over the bytes of every network's parameters (actors, critics, cost critics): the
  // same on every rank of a group after every update.
  uint64_t WeightsChecksum();
  // Parameters of every network (actors in role order, critics, cost critics): what a group
  // all-reduces per minibatch step, each with one weight slot more.
  std::vector<int64_t> NetworkSizes() const;

  // The run's state that checkpoints carry (SaveTo writes it, LoadFrom restores it).
  RunState& run_state() { return run_state_; }

  // Writes a checkpoint into the new directory `dir` (must not exist): actors, critics,
  // optimizers, ValueNorms, counters, config, task, the run's state and the shuffling RNG
  // (checkpoint.cc).
  void SaveTo(const std::string& dir);
  // Restores everything SaveTo wrote; throws std::runtime_error when the checkpoint is torn,
  // fails verification or belongs to another task.
  void LoadFrom(const std::string& dir);

 private:
  struct Impl;
  common::TaskSpec task_;
  LearnerConfig config_;
  LearnerCounters counters_;
  RunState run_state_;
  std::unique_ptr<learner::PolicyBank> policy_;
  std::unique_ptr<Impl> impl_;
  LearnerGroup* group_ = nullptr;
  // One update, as its steps (learner.cc): the schedules, the batch, the group's agreement, the
  // multiplier, the actors' inputs, the PPO epochs, the batch consumed.
  UpdateStats UpdateStep(UpdateRecord* record);
  // Sets the optimizers' rates after lr_schedule; writes the rates into `st` and returns the
  // entropy weight after entropy_schedule.
  double ApplySchedules(UpdateStats& st);
  // A group's agreement on the batch (nothing for a single learner).
  std::optional<BatchAgreement> AgreeOnBatch(const BatchFigures& figures, const UpdateBatch& batch,
                                             const Permutations& perms, UpdateStats& st);
  // The batch's figures into `st`: this learner's, or the group's `agreement`'s counts and cost.
  void WriteBatchFigures(const BatchFigures& figures, const BatchAgreement* agreement, const UpdateBatch& batch,
                         UpdateStats& st) const;
  // The PID Lagrange multiplier's step on the measured episode cost (with cost_limit).
  void UpdateMultiplier(double episode_cost);
  // True when an epoch's mean KL (a group's: every rank's) exceeds target_kl.
  bool MovedTooFar(const EpochKl& kl, UpdateStats& st);
  // Counts the batch (a group's: every rank's), bumps the version and drops the pending episodes.
  void ConsumeBatch(UpdateStats& st);
  std::vector<ValueNorm> value_norms_;  // one per critic
  std::vector<ValueNorm> cost_value_norms_;  // one per cost critic (cost_limit set)
  double lagrange_ = 0.0;           // the multiplier the next update uses
  double lagrange_integral_ = 0.0;  // PID: the integral term (lagrange_lr x summed cost excess)
  double lagrange_prev_cost_ = -1.0;  // PID: the last update's episode cost (< 0: none yet)
  std::vector<std::vector<common::MacroTransition>> pending_;  // whole episodes
  int64_t pending_transitions_ = 0;
  int64_t pending_env_steps_ = 0;
};

}  // namespace macmappo::learner
