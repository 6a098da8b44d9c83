#include "learner/learner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <span>
#include <stdexcept>

#include "learner/batch_agreement.h"
#include "learner/group.h"
#include "learner/learner_impl.h"
#include "learner/minibatch_steps.h"
#include "learner/update_batch.h"
#include "learner/update_statistics.h"

namespace macmappo::learner {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

}  // namespace

Learner::Learner(const common::TaskSpec& task, const LearnerConfig& config)
    : task_(task), config_(config) {
  config_.Validate();
  learner::SetComputeThreads(config_.torch_threads);
  torch::manual_seed(config_.seed);
  policy_ = std::make_unique<learner::PolicyBank>(task_, config_.policy);
  policy_->Seed(config_.seed + 1);
  impl_ = std::make_unique<Impl>();
  impl_->shuffle_gen = at::make_generator<at::CPUGeneratorImpl>(config_.seed + 2);
  // the critics are built one by one in the order of separate critics (value c, then its cost
  // critic), so the ensemble starts from the same draws
  const int n_critics = config_.ppo.critic_per_agent ? task_.num_agents() : 1;
  const int critic_in = task_.state_dim + task_.num_agents();
  std::vector<learner::Critic> values, costs;
  for (int c = 0; c < n_critics; ++c) {
    values.emplace_back(critic_in, config_.policy.mlp);
    value_norms_.emplace_back(config_.ppo.valuenorm_beta);
    if (config_.ppo.constrained()) {
      costs.emplace_back(critic_in, config_.policy.mlp);
      cost_value_norms_.emplace_back(config_.ppo.valuenorm_beta);
    }
  }
  values.insert(values.end(), costs.begin(), costs.end());
  impl_->n_critics = n_critics;
  impl_->critics = learner::CriticEnsemble(values, critic_in, config_.policy.mlp);
  impl_->critic_opt = std::make_unique<torch::optim::Adam>(
      impl_->critics->parameters(), torch::optim::AdamOptions(config_.ppo.critic_lr).eps(config_.ppo.adam_eps));
  impl_->critic_flat = std::make_unique<FlatAdam>(*impl_->critic_opt, impl_->critics->members());
  lagrange_ = config_.ppo.constrained() ? config_.ppo.lagrange_init : 0.0;
  lagrange_integral_ = lagrange_;
  for (int r = 0; r < policy_->num_roles(); ++r) {
    impl_->actor_opts.emplace_back(std::make_unique<torch::optim::Adam>(
        policy_->actor(r)->parameters(),
        torch::optim::AdamOptions(config_.ppo.lr).eps(config_.ppo.adam_eps)));
    impl_->actor_flat.push_back(std::make_unique<FlatAdam>(*impl_->actor_opts.back()));
  }
}

Learner::~Learner() = default;

int Learner::AddEpisode(std::span<const common::MacroTransition> ts, int env_steps) {
  // validate sizes against the task before anything enters a batch
  for (const common::MacroTransition& t : ts) {
    if (t.agent < 0 || t.agent >= task_.num_agents()) {
      throw std::invalid_argument("transition agent " + std::to_string(t.agent) + " out of range");
    }
    const common::AgentTaskSpec& a = task_.agents[t.agent];
    if (static_cast<int>(t.obs.size()) != a.obs_dim || static_cast<int>(t.next_obs.size()) != a.obs_dim ||
        static_cast<int>(t.state.size()) != task_.state_dim ||
        static_cast<int>(t.next_state.size()) != task_.state_dim ||
        static_cast<int>(t.action.size()) != a.action_dim()) {
      throw std::invalid_argument("transition of " + a.name + " has sizes that do not fit the task");
    }
  }
  for (const common::MacroTransition& t : ts) {
    if (counters_.version - t.policy_version > config_.max_policy_lag) {
      counters_.dropped_stale += static_cast<int64_t>(ts.size());
      return 0;
    }
  }
  pending_.emplace_back(ts.begin(), ts.end());
  pending_transitions_ += static_cast<int64_t>(ts.size());
  pending_env_steps_ += env_steps;
  counters_.env_steps += env_steps;
  ++counters_.episodes;
  return static_cast<int>(ts.size());
}

int64_t Learner::CurrentBatchSize() const {
  if (config_.schedule_env_steps <= 0) return config_.batch_size;
  const int64_t trained = counters_.env_steps - pending_env_steps_;
  int64_t batch = config_.batch_size;
  if (config_.batch_size_end > 0) {
    const double done = std::min(1.0, static_cast<double>(trained) / static_cast<double>(config_.schedule_env_steps));
    batch = std::llround(config_.batch_size + (config_.batch_size_end - config_.batch_size) * done);
  }
  // the last batch takes the rest of the budget (so every env step of it is trained on) once less
  // than half a batch would be left after this one: it holds 0.5 to 1.5 batches, never a sliver
  const int64_t left = config_.schedule_env_steps - trained;
  if (config_.batch_unit == BatchUnit::kEnvSteps && left > 0 && left < batch + batch / 2) batch = left;
  if (group_ != nullptr) batch = (batch + group_->size() - 1) / group_->size();
  return batch;
}

void Learner::JoinGroup(LearnerGroup* group) {
  group_ = group;
  const std::vector<FlatAdam*> flat = impl_->all_flat();
  // the control channel, and one per update thread that has a chain (each thread's bucket, see
  // Update: the actors' chains and the critic ensemble's shards)
  const int chains = policy_->num_roles() + CriticShards();
  group_->OpenChannels(1 + std::min(config_.update_threads, chains));
  // rank 0's state, to every rank: the flat weights and moments, then the scalars
  for (FlatAdam* f : flat) {
    for (torch::Tensor* t : f->state_buffers()) group_->Broadcast(*t, 0);
  }
  std::vector<double> s;
  for (FlatAdam* f : flat) {
    for (int64_t step : f->steps()) s.push_back(static_cast<double>(step));
  }
  for (const std::vector<ValueNorm>* norms : {&value_norms_, &cost_value_norms_}) {
    for (const ValueNorm& n : *norms) s.insert(s.end(), {n.running_mean, n.running_mean_sq, n.debiasing_term});
  }
  s.insert(s.end(), {lagrange_, lagrange_integral_, lagrange_prev_cost_});
  LearnerCounters& c = counters_;
  for (int64_t v : {c.env_steps, c.transitions, c.updates, c.episodes, c.version, c.dropped_stale}) {
    s.push_back(static_cast<double>(v));
  }
  torch::Tensor t = torch::tensor(s, torch::kFloat64);
  group_->Broadcast(t, 0);
  const double* p = t.data_ptr<double>();
  for (FlatAdam* f : flat) {
    std::vector<int64_t> steps(static_cast<size_t>(f->members()));
    for (int64_t& step : steps) step = std::llround(*p++);
    f->set_steps(steps);
  }
  for (std::vector<ValueNorm>* norms : {&value_norms_, &cost_value_norms_}) {
    for (ValueNorm& n : *norms) {
      n.running_mean = *p++;
      n.running_mean_sq = *p++;
      n.debiasing_term = *p++;
    }
  }
  lagrange_ = *p++;
  lagrange_integral_ = *p++;
  lagrange_prev_cost_ = *p++;
  for (int64_t* v : {&c.env_steps, &c.transitions, &c.updates, &c.episodes, &c.version, &c.dropped_stale}) {
    *v = std::llround(*p++);
  }
}

int64_t Learner::DiscardPending() {
  const int64_t dropped = pending_transitions_;
  counters_.env_steps -= pending_env_steps_;
  counters_.episodes -= static_cast<int64_t>(pending_.size());
  pending_.clear();
  pending_transitions_ = 0;
  pending_env_steps_ = 0;
  return dropped;
}

std::vector<int64_t> Learner::NetworkSizes() const {
  std::vector<int64_t> out;
  for (FlatAdam* f : impl_->all_flat()) out.push_back(f->state_buffers().front()->numel());
  return out;
}

uint64_t Learner::WeightsChecksum() {
  uint64_t h = 1469598103934665603ULL;
  for (FlatAdam* f : impl_->all_flat()) {
    const torch::Tensor& w = *f->state_buffers().front();
    const auto* b = static_cast<const unsigned char*>(w.data_ptr());
    for (int64_t i = 0; i < w.numel() * static_cast<int64_t>(w.element_size()); ++i) h = (h ^ b[i]) * 1099511628211ULL;
  }
  return h;
}

bool Learner::ReadyToUpdate() const {
  const int64_t have = config_.batch_unit == BatchUnit::kEnvSteps ? pending_env_steps_ : pending_transitions_;
  return have >= CurrentBatchSize();
}

common::WeightsBlob Learner::ExportWeights() { return policy_->Export(counters_.version); }

int Learner::CriticShards() const { return std::min(impl_->critics->members(), config_.critic_shards); }

learner::Critic Learner::critic(int c) {
  if (c < 0 || c >= impl_->n_critics) throw std::out_of_range("critic " + std::to_string(c) + " of " + std::to_string(impl_->n_critics));
  return impl_->critics->Member(c);
}

UpdateStats Learner::Update(UpdateRecord* record) {
  if (pending_.empty() && group_ == nullptr) throw std::logic_error("Learner::Update with no pending episodes");
  if (group_ == nullptr) return UpdateStep(record);
  // a rank lost in the middle of the update leaves this one with the state before it
  std::vector<FlatAdam::Saved> saved;
  for (FlatAdam* f : impl_->all_flat()) saved.push_back(f->Save());
  const std::vector<ValueNorm> norms = value_norms_, cost_norms = cost_value_norms_;
  const double lagrange = lagrange_, integral = lagrange_integral_, prev_cost = lagrange_prev_cost_;
  const at::Tensor gen_state = impl_->shuffle_gen.get_state();
  try {
    return UpdateStep(record);
  } catch (const GroupError&) {
    const std::vector<FlatAdam*> flat = impl_->all_flat();
    for (size_t k = 0; k < flat.size(); ++k) flat[k]->Restore(saved[k]);
    value_norms_ = norms;
    cost_value_norms_ = cost_norms;
    lagrange_ = lagrange;
    lagrange_integral_ = integral;
    lagrange_prev_cost_ = prev_cost;
    impl_->shuffle_gen.set_state(gen_state);
    throw;
  }
}

UpdateStats Learner::UpdateStep(UpdateRecord* record) {
  const PpoConfig& ppo = config_.ppo;
  UpdateStats st;
  const Clock::time_point t_assembly = Clock::now();
  const double entropy_coef = ApplySchedules(st);
  // the batch: trajectories, the critics' values, GAE and the critics' targets
  const BatchFigures figures = MeasureBatch(pending_, counters_.version, pending_env_steps_);
  const UpdateBatch batch = AssembleBatch(pending_, task_, ppo, impl_->critics, impl_->n_critics, value_norms_,
                                          cost_value_norms_, config_.update_threads);
  const std::vector<UpdateRecord::Row*> record_rows =
      record != nullptr ? RecordBatch(batch, pending_, *record) : std::vector<UpdateRecord::Row*>{};
  // the minibatch permutations of every epoch, drawn up front (a group agrees the ValueNorm
  // statistics of every minibatch before the first step)
  const Permutations perms = DrawPermutations(RoleRows(batch, *policy_), batch, ppo.ppo_epochs, impl_->shuffle_gen);
  // a group agrees the batch's figures and moments; the multiplier follows the (agreed) cost
  const std::optional<BatchAgreement> agreement = AgreeOnBatch(figures, batch, perms, st);
  WriteBatchFigures(figures, agreement ? &*agreement : nullptr, batch, st);
  UpdateMultiplier(st.episode_cost);
  st.lagrange_multiplier = lagrange_;
  // the actors' inputs, with the advantages they weigh
  const std::vector<RoleBatch> roles =
      BuildRoleBatches(batch, *policy_, task_, ppo, lagrange_, agreement ? &agreement->advantage_moments() : nullptr,
                       record_rows);
  st.assembly_s = Since(t_assembly);
  // PPO epochs over minibatches: with target_kl the chains meet after every epoch (its KL
  // decides whether the next runs); without, they run through all epochs with no barrier
  MinibatchSteps steps(UpdateNetworks{*policy_, impl_->critics, impl_->n_critics, impl_->actor_flat_ptrs(), *impl_->critic_flat,
                                      value_norms_, cost_value_norms_},
                       batch, roles, perms, ppo, entropy_coef, CriticShards(), config_.update_threads,
                       agreement ? &*agreement : nullptr, group_);
  UpdateFigures update_figures(impl_->n_critics);
  const bool per_epoch = ppo.target_kl > 0;
  const size_t chains = steps.chains().size(), per_epoch_steps = chains * static_cast<size_t>(ppo.num_minibatches);
  for (int first = 0; first < ppo.ppo_epochs;) {
    const int last = per_epoch ? first + 1 : ppo.ppo_epochs;
    const std::vector<MinibatchTask> results = steps.RunEpochs(first, last);
    EpochKl kl;
    for (int e = first; e < last; ++e) {
      kl = update_figures.AddEpoch(std::span(results).subspan((e - first) * per_epoch_steps, per_epoch_steps), chains, st);
    }
    if (per_epoch && MovedTooFar(kl, st)) break;
    first = last;
  }
  update_figures.Finish(st);
  ConsumeBatch(st);
  return st;
}

double Learner::ApplySchedules(UpdateStats& st) {
  // linear schedules: the share of the budget left before this batch (the reference MAPPO's
  // use_linear_lr_decay, per env step instead of per episode)
  const PpoConfig& ppo = config_.ppo;
  const double left =
      config_.schedule_env_steps > 0
          ? std::max(0.0, 1.0 - static_cast<double>(counters_.env_steps - pending_env_steps_) /
                                    static_cast<double>(config_.schedule_env_steps))
          : 1.0;
  const double lr_scale = ppo.lr_schedule == Schedule::kLinear ? left : 1.0;
  const auto set_lr = [](torch::optim::Adam& opt, double lr) {
    for (torch::optim::OptimizerParamGroup& g : opt.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
    }
  };
  for (auto& o : impl_->actor_opts) set_lr(*o, ppo.lr * lr_scale);
  set_lr(*impl_->critic_opt, ppo.critic_lr * lr_scale);
  st.lr = ppo.lr * lr_scale;
  st.critic_lr = ppo.critic_lr * lr_scale;
  st.entropy_coef = ppo.entropy_schedule == Schedule::kLinear ? ppo.entropy_coef * left : ppo.entropy_coef;
  return st.entropy_coef;
}

std::optional<BatchAgreement> Learner::AgreeOnBatch(const BatchFigures& figures, const UpdateBatch& batch,
                                                    const Permutations& perms, UpdateStats& st) {
  if (group_ == nullptr) return std::nullopt;
  const Clock::time_point t0 = Clock::now();
  std::vector<int> role_of_row;
  for (const common::MacroTransition* t : batch.rows) role_of_row.push_back(policy_->role_of(t->agent));
  BatchAgreement agreement =
      BatchAgreement::Reach(figures, batch, role_of_row, policy_->num_roles(), perms, config_.ppo.num_minibatches,
                            [this](const std::vector<double>& v) { return group_->SumDoubles(v); });
  st.allreduce_s += Since(t0);
  return agreement;
}

void Learner::WriteBatchFigures(const BatchFigures& figures, const BatchAgreement* agreement, const UpdateBatch& batch,
                                UpdateStats& st) const {
  // this learner's lag and explained variance; the group's counts and cost
  st.policy_lag_min = figures.lag_min;
  st.policy_lag_mean = figures.lag_mean;
  st.policy_lag_max = figures.lag_max;
  st.explained_variance = batch.explained_variance;
  st.batch_env_steps = agreement ? agreement->env_steps() : figures.env_steps;
  st.batch_episodes = agreement ? agreement->episodes() : figures.episodes;
  st.batch_transitions = agreement ? agreement->transitions() : figures.transitions;
  const double cost_sum = agreement ? agreement->cost_sum() : figures.cost_sum;
  st.episode_cost = st.batch_episodes > 0 ? 0.5 * cost_sum / static_cast<double>(st.batch_episodes) : 0.0;
}

void Learner::UpdateMultiplier(double episode_cost) {
  // a PID controller on the cost error (config.h); the integral term alone is projected
  // gradient ascent on the Lagrangian
  const PpoConfig& ppo = config_.ppo;
  if (!ppo.constrained()) return;
  const double error = episode_cost - ppo.cost_limit;
  lagrange_integral_ = std::max(0.0, lagrange_integral_ + ppo.lagrange_lr * error);
  const double rise = lagrange_prev_cost_ >= 0.0 ? std::max(0.0, episode_cost - lagrange_prev_cost_) : 0.0;
  lagrange_ = std::max(0.0, lagrange_integral_ + ppo.lagrange_kp * error + ppo.lagrange_kd * rise);
  lagrange_prev_cost_ = episode_cost;
}

bool Learner::MovedTooFar(const EpochKl& kl, UpdateStats& st) {
  // this epoch moved the policy further than target_kl from the behaviour policy (in a group:
  // the mean over every rank's minibatches, so all ranks stop together)
  EpochKl mean = kl;
  if (group_ != nullptr) {
    const Clock::time_point t0 = Clock::now();
    const std::vector<double> g = group_->SumDoubles({kl.sum, kl.steps});
    st.allreduce_s += Since(t0);
    mean = EpochKl{g[0], g[1]};
  }
  return mean.steps > 0 && mean.sum / mean.steps > config_.ppo.target_kl;
}

void Learner::ConsumeBatch(UpdateStats& st) {
  // the counters count the batch (a group's: every rank's), the version moves on
  counters_.env_steps += st.batch_env_steps - pending_env_steps_;
  counters_.episodes += st.batch_episodes - static_cast<int64_t>(pending_.size());
  counters_.transitions += st.batch_transitions;
  ++counters_.updates;
  ++counters_.version;
  pending_.clear();
  pending_transitions_ = 0;
  pending_env_steps_ = 0;
  st.update = counters_.updates;
  st.version = counters_.version;
}

}  // namespace macmappo::learner
