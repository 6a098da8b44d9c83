#include "actor/worker/rollout_worker.h"

#include <stdexcept>

namespace macmappo::actor {

RolloutWorker::RolloutWorker(const std::string& scenario, const env::ScenarioParams& params,
                             const macro::MacroConfig& macro, const WorkerConfig& config,
                             const common::PolicyConfig& policy)
    : config_(config), scenario_(scenario), params_(params), macro_(macro) {
  if (config.num_envs < 1) throw std::invalid_argument("num_envs must be >= 1");
  if (config.worker_id < 0) throw std::invalid_argument("worker_id must be >= 0");
  for (int j = 0; j < config.num_envs; ++j) {
    const uint64_t seed = config.base_seed + static_cast<uint64_t>(config.worker_id) * config.num_envs + j;
    envs_.emplace_back(scenario, params, macro, seed, j);
  }
  policy_ = std::make_unique<common::InferencePolicy>(envs_.front().task(), policy);
  policy_->Seed(config.base_seed * 7919 + static_cast<uint64_t>(config.worker_id) + 1);
  running_.resize(envs_.size());
  obs_.resize(policy_->num_roles());
  agents_.resize(policy_->num_roles());
  who_.resize(policy_->num_roles());
}

RolloutWorker::~RolloutWorker() = default;

void RolloutWorker::LoadWeights(const common::WeightsBlob& blob) {
  policy_->Import(blob);
  version_ = blob.version;
}

void RolloutWorker::Decide(std::vector<macro::MacroEnv*>& envs, bool deterministic) {
  // gather the deciding agents of every env by role, one batched forward per role
  for (int r = 0; r < policy_->num_roles(); ++r) {
    obs_[r].clear();
    agents_[r].clear();
    who_[r].clear();
  }
  for (size_t e = 0; e < envs.size(); ++e) {
    for (int i : envs[e]->deciding()) {
      const int r = policy_->role_of(i);
      const auto o = envs[e]->observation(i);
      obs_[r].insert(obs_[r].end(), o.begin(), o.end());
      agents_[r].push_back(i);
      who_[r].emplace_back(static_cast<int>(e), i);
    }
  }
  for (int r = 0; r < policy_->num_roles(); ++r) {
    if (who_[r].empty()) continue;
    policy_->Act(r, obs_[r], agents_[r], deterministic, actions_, log_probs_);
    const int dim = task().agents[who_[r].front().second].action_dim();
    for (size_t k = 0; k < who_[r].size(); ++k) {
      const auto [e, i] = who_[r][k];
      envs[e]->SetAction(i, std::span<const float>(actions_.data() + k * dim, dim), log_probs_[k], version_);
    }
  }
}

int64_t RolloutWorker::Step(std::vector<FinishedEpisode>& out, bool start_episodes) {
  // the envs that step: all, or those inside an episode
  std::vector<macro::MacroEnv*> ptrs;
  std::vector<size_t> index;
  for (size_t j = 0; j < envs_.size(); ++j) {
    if (!start_episodes && envs_[j].env().steps() == 0) continue;
    ptrs.push_back(&envs_[j]);
    index.push_back(j);
  }
  Decide(ptrs, false);
  int64_t steps = 0;
  for (const size_t j : index) {
    batch_.Clear();
    const macro::AdvanceResult r = envs_[j].Advance(batch_);
    steps += r.primitive_steps;
    for (size_t k = 0; k < batch_.size(); ++k) running_[j].push_back(std::move(batch_[k]));
    if (r.episode_ended) {
      FinishedEpisode ep;
      ep.worker_id = config_.worker_id;
      ep.transitions = std::move(running_[j]);
      running_[j].clear();
      ep.stats = envs_[j].last_episode();
      ep.policy_version = version_;
      out.push_back(std::move(ep));
    }
  }
  env_steps_ += steps;
  return steps;
}

bool RolloutWorker::EpisodesRunning() const {
  for (const macro::MacroEnv& e : envs_) {
    if (e.env().steps() > 0) return true;
  }
  return false;
}

void RolloutWorker::Evaluate(int episodes, uint64_t eval_seed, std::vector<FinishedEpisode>& out,
                             bool deterministic) {
  macro::MacroConfig eval_macro = macro_;
  eval_macro.decision_cost = 0.0;  // a training shaping: evaluations measure the task
  macro::MacroEnv env(scenario_, params_, eval_macro, eval_seed, -1);
  std::vector<macro::MacroEnv*> ptrs{&env};
  std::vector<common::MacroTransition> running;
  int done = 0;
  common::TransitionBatch batch;
  while (done < episodes) {
    Decide(ptrs, deterministic);
    batch.Clear();
    const macro::AdvanceResult r = env.Advance(batch);
    for (const common::MacroTransition& t : batch) running.push_back(t);
    if (r.episode_ended) {
      FinishedEpisode ep;
      ep.worker_id = config_.worker_id;
      ep.transitions = std::move(running);
      running.clear();
      ep.stats = env.last_episode();
      ep.evaluation = true;
      ep.policy_version = version_;
      out.push_back(std::move(ep));
      ++done;
    }
  }
}

}  // namespace macmappo::actor
