// The episodes a learner took in between two updates, as the figures of the next metrics row:
// the training episodes' means (returns, cost, collisions, macro-actions, lengths, macro
// durations) and the evaluation rounds (each round's deterministic episodes may arrive over
// several updates; a row logs the mean of the newest round so far, with the env steps its
// weights were trained on). Not thread-safe: the server's thread owns them.
#pragma once

#include <cstdint>
#include <map>
#include <vector>

#include "common/transition.h"
#include "learner/run_record.h"

namespace macmappo::learner {

// Mean of `v`; NaN when empty.
double Mean(const std::vector<double>& v);

class TrainingEpisodes {
 public:
  // Adds one training episode's summary.
  void Add(const common::EpisodeSummary& s);
  // Mean agent return and cost of the episodes added (NaN: none).
  double MeanReturn() const { return Mean(returns_); }
  double MeanCost() const { return Mean(costs_); }
  double MeanMacroActions() const { return Mean(macros_); }
  // Writes the means into `row` (train_return, team_return, cost, collisions, macro_actions,
  // episode_length, macro_duration).
  void Fill(UpdateRow& row) const;
  // Forgets the episodes added (after a row).
  void Clear();

 private:
  std::vector<double> returns_, team_, costs_, collisions_, macros_, lengths_, durations_;
};

class EvaluationRounds {
 public:
  // Rounds start every `every_episodes` accepted episodes from `episodes_now` (0: never).
  EvaluationRounds(int64_t every_episodes, int64_t episodes_now);
  // The round the workers are asked to evaluate (0: none yet).
  uint32_t round() const { return round_; }
  // After an update: starts the next round once `episodes` reached it; its weights were
  // trained on `env_steps_trained`. Returns true when a round started.
  bool MaybeStart(int64_t episodes, int64_t env_steps_trained);
  // Adds one evaluation episode (a straggler of an older round than the newest seen is dropped).
  void Add(const common::EpisodeSummary& s);
  // After an update: takes what arrived since the last row as the latest evaluation.
  void Settle();
  // Writes the latest evaluation into `row` (eval_return, eval_team_return, eval_env_steps,
  // eval_fresh) and marks it logged.
  void Fill(UpdateRow& row);
  double last_return() const { return last_return_; }

 private:
  int64_t every_, next_at_;
  uint32_t round_ = 0;
  std::map<uint32_t, int64_t> round_env_steps_;  // the env steps each round's weights were trained on
  uint32_t newest_ = 0;                          // the newest round episodes arrived from
  std::vector<double> returns_, team_;           // its episodes so far
  bool fresh_ = false;                           // episodes arrived since the last row
  double last_return_, last_team_;
  int64_t last_env_steps_ = -1;
};

}  // namespace macmappo::learner
