#include "learner/learner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

#include "learner/gae.h"
#include "learner/learner_impl.h"
#include "learner/ppo_loss.h"

namespace macmappo::learner {
namespace {

using Clock = std::chrono::steady_clock;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// [B, dim] float tensor from rows gathered by `idx` out of per-transition vectors.
template <typename Get>
torch::Tensor Rows(const std::vector<const common::MacroTransition*>& ts, int dim, Get get) {
  torch::Tensor out = torch::empty({static_cast<int64_t>(ts.size()), dim});
  float* p = out.data_ptr<float>();
  for (const common::MacroTransition* t : ts) {
    const std::vector<float>& v = get(*t);
    std::copy(v.begin(), v.end(), p);
    p += dim;
  }
  return out;
}

// global state + agent-id one-hot, [B, state_dim + n]
torch::Tensor CriticInput(const std::vector<const common::MacroTransition*>& ts, int state_dim,
                          int n_agents, bool next) {
  torch::Tensor out = torch::zeros({static_cast<int64_t>(ts.size()), state_dim + n_agents});
  float* p = out.data_ptr<float>();
  for (const common::MacroTransition* t : ts) {
    const std::vector<float>& s = next ? t->next_state : t->state;
    std::copy(s.begin(), s.end(), p);
    p[state_dim + t->agent] = 1.0f;
    p += state_dim + n_agents;
  }
  return out;
}

double GradNorm(std::vector<torch::Tensor> params, double max_norm) {
  return torch::nn::utils::clip_grad_norm_(params, max_norm);
}

}  // namespace

Learner::Learner(const common::TaskSpec& task, const LearnerConfig& config)
    : task_(task), config_(config) {
  config_.Validate();
  torch::set_num_threads(config_.torch_threads);
  torch::manual_seed(config_.seed);
  policy_ = std::make_unique<common::PolicyBank>(task_, config_.policy);
  policy_->Seed(config_.seed + 1);
  impl_ = std::make_unique<Impl>();
  impl_->shuffle_gen = at::make_generator<at::CPUGeneratorImpl>(config_.seed + 2);
  const int n_critics = config_.ppo.critic_per_agent ? task_.num_agents() : 1;
  for (int c = 0; c < n_critics; ++c) {
    impl_->critics.emplace_back(task_.state_dim + task_.num_agents(), config_.policy.mlp);
    impl_->critic_opts.emplace_back(std::make_unique<torch::optim::Adam>(
        impl_->critics.back()->parameters(),
        torch::optim::AdamOptions(config_.ppo.critic_lr).eps(config_.ppo.adam_eps)));
    value_norms_.emplace_back(config_.ppo.valuenorm_beta);
  }
  for (int r = 0; r < policy_->num_roles(); ++r) {
    impl_->actor_opts.emplace_back(std::make_unique<torch::optim::Adam>(
        policy_->actor(r)->parameters(),
        torch::optim::AdamOptions(config_.ppo.lr).eps(config_.ppo.adam_eps)));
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

bool Learner::ReadyToUpdate() const {
  const int64_t have = config_.batch_unit == "env_steps" ? pending_env_steps_ : pending_transitions_;
  return have >= config_.batch_size;
}

common::WeightsBlob Learner::ExportWeights() { return policy_->Export(counters_.version); }

UpdateStats Learner::Update() {
  if (pending_.empty()) throw std::logic_error("Learner::Update with no pending episodes");
  const PpoConfig& ppo = config_.ppo;
  UpdateStats st;
  const Clock::time_point t_assembly = Clock::now();
  const int n_agents = task_.num_agents();
  const int n_critics = static_cast<int>(impl_->critics.size());

  // trajectories: per episode and agent, in seq order
  std::vector<std::vector<const common::MacroTransition*>> trajs;
  double lag_sum = 0.0;
  st.policy_lag_min = 1e300;
  for (const auto& ep : pending_) {
    std::vector<std::vector<const common::MacroTransition*>> per_agent(n_agents);
    for (const common::MacroTransition& t : ep) {
      per_agent[t.agent].push_back(&t);
      const double lag = static_cast<double>(counters_.version - t.policy_version);
      lag_sum += lag;
      st.policy_lag_min = std::min(st.policy_lag_min, lag);
      st.policy_lag_max = std::max(st.policy_lag_max, lag);
    }
    for (auto& a : per_agent) {
      std::sort(a.begin(), a.end(), [](auto* x, auto* y) { return x->seq < y->seq; });
      if (!a.empty()) trajs.push_back(std::move(a));
    }
  }
  st.batch_transitions = pending_transitions_;
  st.batch_env_steps = pending_env_steps_;
  st.batch_episodes = static_cast<int64_t>(pending_.size());
  st.policy_lag_mean = lag_sum / static_cast<double>(st.batch_transitions);

  // flat order and per-critic groups
  std::vector<const common::MacroTransition*> flat;
  for (const auto& tr : trajs) flat.insert(flat.end(), tr.begin(), tr.end());
  const auto critic_of = [&](int agent) { return ppo.critic_per_agent ? agent : 0; };
  std::vector<std::vector<int64_t>> critic_rows(n_critics);
  for (size_t i = 0; i < flat.size(); ++i) critic_rows[critic_of(flat[i]->agent)].push_back(static_cast<int64_t>(i));

  // values of s_k and s_{k+1} with the critics before the update (normalized and raw)
  std::vector<double> v_raw(flat.size()), nv_raw(flat.size());
  std::vector<float> v_norm(flat.size());
  std::vector<torch::Tensor> critic_in(n_critics);
  {
    torch::NoGradGuard no_grad;
    for (int c = 0; c < n_critics; ++c) {
      std::vector<const common::MacroTransition*> ts;
      for (int64_t i : critic_rows[c]) ts.push_back(flat[i]);
      if (ts.empty()) continue;
      critic_in[c] = CriticInput(ts, task_.state_dim, n_agents, false);
      const torch::Tensor v = impl_->critics[c]->forward(critic_in[c]).contiguous();
      const torch::Tensor nv = impl_->critics[c]->forward(CriticInput(ts, task_.state_dim, n_agents, true)).contiguous();
      for (size_t k = 0; k < ts.size(); ++k) {
        const int64_t i = critic_rows[c][k];
        v_norm[i] = v.data_ptr<float>()[k];
        const double a = v.data_ptr<float>()[k], b = nv.data_ptr<float>()[k];
        v_raw[i] = ppo.use_valuenorm ? value_norms_[c].Denormalize(a) : a;
        nv_raw[i] = ppo.use_valuenorm ? value_norms_[c].Denormalize(b) : b;
      }
    }
  }

  // per-agent gamma^tau GAE over each trajectory
  std::vector<double> adv(flat.size()), ret(flat.size());
  {
    size_t off = 0;
    std::vector<GaeStep> steps;
    for (const auto& tr : trajs) {
      steps.clear();
      for (size_t k = 0; k < tr.size(); ++k) {
        const common::MacroTransition& t = *tr[k];
        steps.push_back(GaeStep{t.reward, t.gamma_pow, t.terminated, t.truncated, v_raw[off + k], nv_raw[off + k]});
      }
      ComputeGae(steps, ppo.gae_lambda, ppo.bootstrap_on_truncation,
                 std::span<double>(adv).subspan(off, tr.size()), std::span<double>(ret).subspan(off, tr.size()));
      off += tr.size();
    }
  }
  // explained variance of the pre-update values
  {
    double mr = 0, mv = 0;
    for (size_t i = 0; i < flat.size(); ++i) mr += ret[i];
    mr /= static_cast<double>(flat.size());
    double var_r = 0, var_e = 0;
    for (size_t i = 0; i < flat.size(); ++i) {
      var_r += (ret[i] - mr) * (ret[i] - mr);
      const double e = ret[i] - v_raw[i];
      mv += e;
      var_e += e * e;
    }
    mv /= static_cast<double>(flat.size());
    var_e = var_e / static_cast<double>(flat.size()) - mv * mv;
    var_r /= static_cast<double>(flat.size());
    st.explained_variance = var_r > 0 ? 1.0 - var_e / var_r : 0.0;
  }

  // actor tensors per role
  const int n_roles = policy_->num_roles();
  std::vector<torch::Tensor> a_in(n_roles), a_act(n_roles), a_logp(n_roles), a_adv(n_roles);
  for (int r = 0; r < n_roles; ++r) {
    std::vector<const common::MacroTransition*> ts;
    std::vector<int> agents;
    std::vector<double> rows_adv;
    for (size_t i = 0; i < flat.size(); ++i) {
      if (policy_->role_of(flat[i]->agent) != r) continue;
      ts.push_back(flat[i]);
      agents.push_back(flat[i]->agent);
      rows_adv.push_back(adv[i]);
    }
    if (ts.empty()) continue;
    const int obs_dim = task_.agents[ts.front()->agent].obs_dim;
    const torch::Tensor obs = Rows(ts, obs_dim, [](const common::MacroTransition& t) -> const std::vector<float>& { return t.obs; });
    a_in[r] = policy_->MakeInput(r, std::span<const float>(obs.data_ptr<float>(), obs.numel()), agents).clone();
    a_act[r] = Rows(ts, task_.agents[ts.front()->agent].action_dim(), [](const common::MacroTransition& t) -> const std::vector<float>& { return t.action; });
    torch::Tensor lp = torch::empty({static_cast<int64_t>(ts.size())});
    for (size_t k = 0; k < ts.size(); ++k) lp[k] = ts[k]->log_prob;
    a_logp[r] = lp;
    torch::Tensor at = torch::tensor(rows_adv, torch::kFloat64).to(torch::kFloat32);
    if (ppo.advantage_norm && at.numel() > 1) at = (at - at.mean()) / (at.std() + 1e-5);
    a_adv[r] = at;
  }
  // critic tensors: old normalized values and raw returns
  std::vector<torch::Tensor> c_old(n_critics), c_ret(n_critics);
  for (int c = 0; c < n_critics; ++c) {
    if (critic_rows[c].empty()) continue;
    torch::Tensor ov = torch::empty({static_cast<int64_t>(critic_rows[c].size())});
    std::vector<double> rr;
    for (size_t k = 0; k < critic_rows[c].size(); ++k) {
      ov[static_cast<int64_t>(k)] = v_norm[critic_rows[c][k]];
      rr.push_back(ret[critic_rows[c][k]]);
    }
    c_old[c] = ov;
    c_ret[c] = torch::tensor(rr, torch::kFloat64);
  }
  st.assembly_s = Since(t_assembly);

  // PPO epochs over minibatches
  double sum_pl = 0, sum_vl = 0, sum_ent = 0, sum_kl = 0, sum_cf = 0;
  int n_terms = 0, n_vterms = 0;
  for (int epoch = 0; epoch < ppo.ppo_epochs; ++epoch) {
    std::vector<torch::Tensor> a_perm(n_roles), c_perm(n_critics);
    for (int r = 0; r < n_roles; ++r) {
      if (a_in[r].defined()) a_perm[r] = torch::randperm(a_in[r].size(0), impl_->shuffle_gen, torch::TensorOptions().dtype(torch::kLong));
    }
    for (int c = 0; c < n_critics; ++c) {
      if (c_old[c].defined()) c_perm[c] = torch::randperm(c_old[c].size(0), impl_->shuffle_gen, torch::TensorOptions().dtype(torch::kLong));
    }
    for (int mb = 0; mb < ppo.num_minibatches; ++mb) {
      // actors
      for (int r = 0; r < n_roles; ++r) {
        if (!a_in[r].defined()) continue;
        const int64_t n = a_in[r].size(0);
        const int64_t lo = n * mb / ppo.num_minibatches, hi = n * (mb + 1) / ppo.num_minibatches;
        if (hi <= lo) continue;
        const torch::Tensor idx = a_perm[r].slice(0, lo, hi);
        Clock::time_point t0 = Clock::now();
        const common::ActionEval ev = policy_->actor(r)->Evaluate(a_in[r].index_select(0, idx), a_act[r].index_select(0, idx));
        const PolicyLossTerms pl = PolicyLoss(ev.log_prob, a_logp[r].index_select(0, idx), a_adv[r].index_select(0, idx), ppo.clip);
        const torch::Tensor entropy = ev.entropy.mean();
        const torch::Tensor loss = pl.loss - ppo.entropy_coef * entropy;
        st.forward_s += Since(t0);
        t0 = Clock::now();
        impl_->actor_opts[r]->zero_grad();
        loss.backward();
        st.backward_s += Since(t0);
        t0 = Clock::now();
        st.actor_grad_norm = GradNorm(policy_->actor(r)->parameters(), ppo.max_grad_norm);
        impl_->actor_opts[r]->step();
        st.optimizer_s += Since(t0);
        sum_pl += pl.loss.item<double>();
        sum_ent += entropy.item<double>();
        sum_kl += pl.approx_kl.item<double>();
        sum_cf += pl.clip_fraction.item<double>();
        ++n_terms;
      }
      // critics
      for (int c = 0; c < n_critics; ++c) {
        if (!c_old[c].defined()) continue;
        const int64_t n = c_old[c].size(0);
        const int64_t lo = n * mb / ppo.num_minibatches, hi = n * (mb + 1) / ppo.num_minibatches;
        if (hi <= lo) continue;
        const torch::Tensor idx = c_perm[c].slice(0, lo, hi);
        const torch::Tensor returns = c_ret[c].index_select(0, idx);
        torch::Tensor targets;
        if (ppo.use_valuenorm) {
          const std::vector<double> rv(returns.data_ptr<double>(), returns.data_ptr<double>() + returns.numel());
          value_norms_[c].Update(rv);
          targets = ((returns - value_norms_[c].mean()) / std::sqrt(value_norms_[c].var())).to(torch::kFloat32);
        } else {
          targets = returns.to(torch::kFloat32);
        }
        Clock::time_point t0 = Clock::now();
        const torch::Tensor v = impl_->critics[c]->forward(critic_in[c].index_select(0, idx));
        const torch::Tensor vl = ValueLoss(v, c_old[c].index_select(0, idx), targets, ppo.clip,
                                           ppo.clip_value_loss, ppo.use_huber, ppo.huber_delta);
        st.forward_s += Since(t0);
        t0 = Clock::now();
        impl_->critic_opts[c]->zero_grad();
        (vl * ppo.value_loss_coef).backward();
        st.backward_s += Since(t0);
        t0 = Clock::now();
        st.critic_grad_norm = GradNorm(impl_->critics[c]->parameters(), ppo.max_grad_norm);
        impl_->critic_opts[c]->step();
        st.optimizer_s += Since(t0);
        sum_vl += vl.item<double>();
        ++n_vterms;
      }
    }
  }
  st.policy_loss = n_terms ? sum_pl / n_terms : 0.0;
  st.entropy = n_terms ? sum_ent / n_terms : 0.0;
  st.approx_kl = n_terms ? sum_kl / n_terms : 0.0;
  st.clip_fraction = n_terms ? sum_cf / n_terms : 0.0;
  st.value_loss = n_vterms ? sum_vl / n_vterms : 0.0;
  st.lr = ppo.lr;
  st.critic_lr = ppo.critic_lr;

  // consume the batch, bump the version
  counters_.transitions += pending_transitions_;
  ++counters_.updates;
  ++counters_.version;
  pending_.clear();
  pending_transitions_ = 0;
  pending_env_steps_ = 0;
  st.update = counters_.updates;
  st.version = counters_.version;
  return st;
}

}  // namespace macmappo::learner
