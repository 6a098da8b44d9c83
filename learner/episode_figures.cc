#include "learner/episode_figures.h"

#include <cmath>

namespace macmappo::learner {

double Mean(const std::vector<double>& v) {
  if (v.empty()) return std::nan("");
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

void TrainingEpisodes::Add(const common::EpisodeSummary& s) {
  returns_.push_back(Mean(s.returns));
  team_.push_back(s.team_return);
  costs_.push_back(Mean(s.costs));
  collisions_.push_back(static_cast<double>(s.collisions));
  double macros = 0;
  for (int k : s.macro_actions) macros += k;
  macros_.push_back(macros);
  lengths_.push_back(s.length);
  // every agent's macro-actions tile the episode: their mean duration is length x agents / count
  if (macros > 0) durations_.push_back(static_cast<double>(s.length) * static_cast<double>(s.macro_actions.size()) / macros);
}

void TrainingEpisodes::Fill(UpdateRow& row) const {
  row.train_return = Mean(returns_);
  row.team_return = Mean(team_);
  row.cost = Mean(costs_);
  row.collisions = Mean(collisions_);
  row.macro_actions = Mean(macros_);
  row.episode_length = Mean(lengths_);
  row.macro_duration = Mean(durations_);
}

void TrainingEpisodes::Clear() {
  for (auto* v : {&returns_, &team_, &costs_, &collisions_, &macros_, &lengths_, &durations_}) v->clear();
}

EvaluationRounds::EvaluationRounds(int64_t every_episodes, int64_t episodes_now)
    : every_(every_episodes),
      next_at_(every_episodes > 0 ? episodes_now + every_episodes : -1),
      last_return_(std::nan("")),
      last_team_(std::nan("")) {}

bool EvaluationRounds::MaybeStart(int64_t episodes, int64_t env_steps_trained) {
  if (next_at_ < 0 || episodes < next_at_) return false;
  ++round_;
  next_at_ += every_;
  round_env_steps_[round_] = env_steps_trained;
  return true;
}

void EvaluationRounds::Add(const common::EpisodeSummary& s) {
  if (s.eval_round < newest_) return;
  if (s.eval_round > newest_) {
    newest_ = s.eval_round;
    returns_.clear();
    team_.clear();
  }
  returns_.push_back(Mean(s.returns));
  team_.push_back(s.team_return);
  fresh_ = true;
}

void EvaluationRounds::Settle() {
  if (!fresh_) return;
  last_return_ = Mean(returns_);
  last_team_ = Mean(team_);
  const auto at = round_env_steps_.find(newest_);
  last_env_steps_ = at != round_env_steps_.end() ? at->second : -1;
  round_env_steps_.erase(round_env_steps_.begin(), round_env_steps_.lower_bound(newest_));
}

void EvaluationRounds::Fill(UpdateRow& row) {
  row.eval_return = last_return_;
  row.eval_team_return = last_team_;
  row.eval_env_steps = last_env_steps_;
  row.eval_fresh = fresh_;
  fresh_ = false;
}

}  // namespace macmappo::learner
