#include "learner/update_batch.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <future>
#include <map>
#include <span>

#include "learner/gae.h"

namespace macmappo::learner {
namespace {

// [B, dim] float tensor of one per-transition vector of each of `ts`.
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
torch::Tensor CriticInput(const std::vector<const common::MacroTransition*>& ts, int state_dim, int n_agents,
                          bool next) {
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

// Every member of the ensemble on its critic's rows of s_k and s_{k+1} (rows padded to the
// largest critic's); out[signal] for the value critics (0) and cost critics (1).
std::vector<CriticValues> EvaluateCritics(CriticEnsemble& critics, int n_critics,
                                          const std::vector<const std::vector<ValueNorm>*>& norms, bool use_valuenorm,
                                          const std::vector<std::vector<int64_t>>& rows,
                                          const std::vector<torch::Tensor>& in,
                                          const std::vector<torch::Tensor>& next_in, size_t n, int threads) {
  const int members = critics->members();
  std::vector<CriticValues> out(static_cast<size_t>(members / n_critics));
  for (CriticValues& cv : out) {
    cv.v_raw.resize(n);
    cv.nv_raw.resize(n);
    cv.v_norm.resize(n);
  }
  int64_t most = 0, dim = 0;
  for (int c = 0; c < n_critics; ++c) {
    most = std::max<int64_t>(most, static_cast<int64_t>(rows[c].size()));
    if (in[c].defined()) dim = in[c].size(1);
  }
  if (most == 0) return out;
  // s_k and s_{k+1} as two passes, side by side on two threads where the update has them (the
  // same two passes with any number of threads, so the same values)
  torch::Tensor x = torch::zeros({members, most, dim}), next_x = torch::zeros({members, most, dim});
  for (int m = 0; m < members; ++m) {
    const int c = m % n_critics;
    if (rows[c].empty()) continue;
    const int64_t r = static_cast<int64_t>(rows[c].size());
    x[m].narrow(0, 0, r).copy_(in[c]);
    next_x[m].narrow(0, 0, r).copy_(next_in[c]);
  }
  const auto pass = [&critics](const torch::Tensor& input) {
    torch::NoGradGuard no_grad;
    return critics->forward(input).contiguous();
  };
  torch::Tensor v, next_v;
  if (threads > 1) {
    std::future<torch::Tensor> other = std::async(std::launch::async, pass, std::cref(next_x));
    v = pass(x);
    next_v = other.get();
  } else {
    v = pass(x);
    next_v = pass(next_x);
  }
  // back to batch rows, de-normalized
  const float *pv = v.data_ptr<float>(), *pn = next_v.data_ptr<float>();
  for (int m = 0; m < members; ++m) {
    const int sig = m / n_critics, c = m % n_critics;
    const ValueNorm& norm = (*norms[sig])[c];
    CriticValues& cv = out[sig];
    for (size_t k = 0; k < rows[c].size(); ++k) {
      const int64_t i = rows[c][k];
      const double a = pv[m * most + static_cast<int64_t>(k)], b = pn[m * most + static_cast<int64_t>(k)];
      cv.v_norm[i] = static_cast<float>(a);
      cv.v_raw[i] = use_valuenorm ? norm.Denormalize(a) : a;
      cv.nv_raw[i] = use_valuenorm ? norm.Denormalize(b) : b;
    }
  }
  return out;
}

// Per-agent gamma^tau GAE over each trajectory (trajectories are consecutive in the row order)
// of the signal `get` (reward or cost).
template <typename Get>
void TrajectoryGae(const std::vector<std::vector<const common::MacroTransition*>>& trajs, const CriticValues& cv,
                   const PpoConfig& ppo, Get get, std::vector<double>& adv, std::vector<double>& ret) {
  size_t off = 0;
  std::vector<GaeStep> steps;
  for (const auto& tr : trajs) {
    steps.clear();
    for (size_t k = 0; k < tr.size(); ++k) {
      const common::MacroTransition& t = *tr[k];
      steps.push_back(GaeStep{get(t), t.gamma_pow, t.terminated, t.truncated, cv.v_raw[off + k], cv.nv_raw[off + k]});
    }
    ComputeGae(steps, ppo.gae_lambda, ppo.bootstrap_on_truncation, std::span<double>(adv).subspan(off, tr.size()),
               std::span<double>(ret).subspan(off, tr.size()));
    off += tr.size();
  }
}

// Old normalized values and raw returns per critic, in critic_rows order.
void CriticTargets(const std::vector<std::vector<int64_t>>& rows, SignalTargets& signal) {
  signal.old_value.assign(rows.size(), torch::Tensor());
  signal.returns.assign(rows.size(), torch::Tensor());
  for (size_t c = 0; c < rows.size(); ++c) {
    if (rows[c].empty()) continue;
    torch::Tensor ov = torch::empty({static_cast<int64_t>(rows[c].size())});
    std::vector<double> rr;
    rr.reserve(rows[c].size());
    for (size_t k = 0; k < rows[c].size(); ++k) {
      ov.data_ptr<float>()[k] = signal.values.v_norm[rows[c][k]];
      rr.push_back(signal.ret[rows[c][k]]);
    }
    signal.old_value[c] = ov;
    signal.returns[c] = torch::tensor(rr, torch::kFloat64);
  }
}

// Standardized over `x`'s own rows, or with agreed moments (the mean and the unbiased std).
torch::Tensor Standardize(const torch::Tensor& x, const Moments* agreed) {
  if (agreed == nullptr) return x.numel() > 1 ? (x - x.mean()) / (x.std() + 1e-5) : x;
  if (agreed->n <= 1.0) return x;
  const double mean = agreed->sum / agreed->n;
  const double var = std::max(0.0, (agreed->sum_sq - agreed->n * mean * mean) / (agreed->n - 1.0));
  return (x - mean) / (std::sqrt(var) + 1e-5);
}

}  // namespace

int64_t UpdateBatch::CriticRows(int c) const {
  const torch::Tensor& old = signals[0].old_value[static_cast<size_t>(c)];
  return old.defined() ? old.size(0) : 0;
}

BatchFigures MeasureBatch(const Episodes& episodes, int64_t version, int64_t env_steps) {
  BatchFigures f;
  double lag_sum = 0.0;
  f.lag_min = 1e300;
  for (const auto& ep : episodes) {
    for (const common::MacroTransition& t : ep) {
      const double lag = static_cast<double>(version - t.policy_version);
      lag_sum += lag;
      f.lag_min = std::min(f.lag_min, lag);
      f.lag_max = std::max(f.lag_max, lag);
      f.cost_sum += t.cost_undiscounted;
      ++f.transitions;
    }
  }
  f.env_steps = env_steps;
  f.episodes = static_cast<int64_t>(episodes.size());
  f.lag_mean = f.transitions > 0 ? lag_sum / static_cast<double>(f.transitions) : 0.0;
  if (f.transitions == 0) f.lag_min = 0.0;
  return f;
}

std::vector<std::vector<const common::MacroTransition*>> AgentTrajectories(const Episodes& episodes, int n_agents) {
  std::vector<std::vector<const common::MacroTransition*>> trajs;
  for (const auto& ep : episodes) {
    std::vector<std::vector<const common::MacroTransition*>> per_agent(static_cast<size_t>(n_agents));
    for (const common::MacroTransition& t : ep) per_agent[t.agent].push_back(&t);
    for (auto& a : per_agent) {
      std::sort(a.begin(), a.end(), [](auto* x, auto* y) { return x->seq < y->seq; });
      if (!a.empty()) trajs.push_back(std::move(a));
    }
  }
  return trajs;
}

UpdateBatch AssembleBatch(const Episodes& episodes, const common::TaskSpec& task, const PpoConfig& ppo,
                          CriticEnsemble& critics, int n_critics, const std::vector<ValueNorm>& value_norms,
                          const std::vector<ValueNorm>& cost_value_norms, int threads) {
  UpdateBatch b;
  const int n_agents = task.num_agents();
  b.trajectories = AgentTrajectories(episodes, n_agents);
  for (const auto& tr : b.trajectories) b.rows.insert(b.rows.end(), tr.begin(), tr.end());
  // each critic's rows and its inputs
  b.critic_rows.assign(static_cast<size_t>(n_critics), {});
  for (size_t i = 0; i < b.rows.size(); ++i) {
    b.critic_rows[ppo.critic_per_agent ? b.rows[i]->agent : 0].push_back(static_cast<int64_t>(i));
  }
  b.critic_dim = task.state_dim + n_agents;
  b.critic_in.resize(static_cast<size_t>(n_critics));
  b.critic_next_in.resize(static_cast<size_t>(n_critics));
  for (int c = 0; c < n_critics; ++c) {
    std::vector<const common::MacroTransition*> ts;
    for (int64_t i : b.critic_rows[c]) ts.push_back(b.rows[i]);
    if (ts.empty()) continue;
    b.critic_in[c] = CriticInput(ts, task.state_dim, n_agents, false);
    b.critic_next_in[c] = CriticInput(ts, task.state_dim, n_agents, true);
  }
  // values before the update, then per-agent gamma^tau GAE of reward (and cost) and the targets
  std::vector<CriticValues> values =
      EvaluateCritics(critics, n_critics, {&value_norms, &cost_value_norms}, ppo.use_valuenorm, b.critic_rows,
                      b.critic_in, b.critic_next_in, b.rows.size(), threads);
  b.signals.resize(ppo.constrained() ? 2 : 1);
  for (size_t sig = 0; sig < b.signals.size(); ++sig) {
    SignalTargets& s = b.signals[sig];
    s.values = std::move(values[sig]);
    s.advantage.resize(b.rows.size());
    s.ret.resize(b.rows.size());
    if (sig == 0) {
      TrajectoryGae(b.trajectories, s.values, ppo, [](const common::MacroTransition& t) { return t.reward; },
                    s.advantage, s.ret);
    } else {
      TrajectoryGae(b.trajectories, s.values, ppo, [](const common::MacroTransition& t) { return t.cost; },
                    s.advantage, s.ret);
    }
    CriticTargets(b.critic_rows, s);
  }
  b.explained_variance = ExplainedVariance(b.signals[0].ret, b.signals[0].values.v_raw);
  return b;
}

double ExplainedVariance(const std::vector<double>& ret, const std::vector<double>& predicted) {
  if (ret.empty()) return 0.0;
  const double n = static_cast<double>(ret.size());
  double mr = 0, mv = 0;
  for (double r : ret) mr += r;
  mr /= n;
  double var_r = 0, var_e = 0;
  for (size_t i = 0; i < ret.size(); ++i) {
    var_r += (ret[i] - mr) * (ret[i] - mr);
    const double e = ret[i] - predicted[i];
    mv += e;
    var_e += e * e;
  }
  mv /= n;
  var_e = var_e / n - mv * mv;
  var_r /= n;
  return var_r > 0 ? 1.0 - var_e / var_r : 0.0;
}

std::vector<UpdateRecord::Row*> RecordBatch(const UpdateBatch& batch, const Episodes& episodes, UpdateRecord& record) {
  // where each batch row came from: (episode, index in it)
  record.rows.assign(episodes.size(), {});
  std::map<const common::MacroTransition*, UpdateRecord::Row*> where;
  for (size_t e = 0; e < episodes.size(); ++e) {
    record.rows[e].resize(episodes[e].size());
    for (size_t j = 0; j < episodes[e].size(); ++j) where[&episodes[e][j]] = &record.rows[e][j];
  }
  std::vector<UpdateRecord::Row*> out;
  for (const common::MacroTransition* t : batch.rows) out.push_back(where.at(t));
  // what each row's signals computed
  const bool constrained = batch.signals.size() > 1;
  for (size_t i = 0; i < batch.rows.size(); ++i) {
    UpdateRecord::Row& r = *out[i];
    const SignalTargets& reward = batch.signals[0];
    r.value = reward.values.v_raw[i];
    r.next_value = reward.values.nv_raw[i];
    r.advantage = reward.advantage[i];
    r.ret = reward.ret[i];
    if (constrained) {
      const SignalTargets& cost = batch.signals[1];
      r.cost_value = cost.values.v_raw[i];
      r.cost_next_value = cost.values.nv_raw[i];
      r.cost_advantage = cost.advantage[i];
      r.cost_ret = cost.ret[i];
    }
  }
  return out;
}

std::vector<RoleBatch> BuildRoleBatches(const UpdateBatch& batch, const PolicyBank& policy,
                                        const common::TaskSpec& task, const PpoConfig& ppo, double lagrange,
                                        const std::vector<Moments>* agreed_moments,
                                        const std::vector<UpdateRecord::Row*>& record_rows) {
  const int n_roles = policy.num_roles();
  const size_t n_signals = batch.signals.size();
  std::vector<RoleBatch> roles(static_cast<size_t>(n_roles));
  for (int r = 0; r < n_roles; ++r) {
    RoleBatch& rb = roles[r];
    // the role's rows
    std::vector<const common::MacroTransition*> ts;
    std::vector<int> agents;
    std::vector<std::vector<double>> raw(n_signals);
    for (size_t i = 0; i < batch.rows.size(); ++i) {
      if (policy.role_of(batch.rows[i]->agent) != r) continue;
      ts.push_back(batch.rows[i]);
      rb.rows.push_back(i);
      agents.push_back(batch.rows[i]->agent);
      for (size_t sig = 0; sig < n_signals; ++sig) raw[sig].push_back(batch.signals[sig].advantage[i]);
    }
    if (ts.empty()) continue;
    // inputs, actions and behaviour log-probabilities
    const common::AgentTaskSpec& spec = task.agents[ts.front()->agent];
    const torch::Tensor obs =
        Rows(ts, spec.obs_dim, [](const common::MacroTransition& t) -> const std::vector<float>& { return t.obs; });
    rb.input = policy.MakeInput(r, std::span<const float>(obs.data_ptr<float>(), obs.numel()), agents).clone();
    rb.action =
        Rows(ts, spec.action_dim(), [](const common::MacroTransition& t) -> const std::vector<float>& { return t.action; });
    rb.log_prob = torch::empty({static_cast<int64_t>(ts.size())});
    for (size_t k = 0; k < ts.size(); ++k) rb.log_prob.data_ptr<float>()[k] = ts[k]->log_prob;
    // reward and cost advantages each standardized, then combined; nothing is rescaled after it
    const auto standardized = [&](size_t sig) {
      const torch::Tensor x = torch::tensor(raw[sig], torch::kFloat64);
      if (!ppo.advantage_norm) return x;
      return Standardize(x, agreed_moments == nullptr ? nullptr : &(*agreed_moments)[r * n_signals + sig]);
    };
    torch::Tensor adv = standardized(0);
    if (n_signals > 1) adv = (adv - lagrange * standardized(1)) / (1.0 + lagrange);
    if (!record_rows.empty()) {
      const torch::Tensor c = adv.contiguous();
      for (size_t k = 0; k < rb.rows.size(); ++k) record_rows[rb.rows[k]]->policy_advantage = c.data_ptr<double>()[k];
    }
    rb.advantage = adv.to(torch::kFloat32);
  }
  return roles;
}

std::vector<int64_t> RoleRows(const UpdateBatch& batch, const PolicyBank& policy) {
  std::vector<int64_t> out(static_cast<size_t>(policy.num_roles()), 0);
  for (const common::MacroTransition* t : batch.rows) ++out[policy.role_of(t->agent)];
  return out;
}

Permutations DrawPermutations(const std::vector<int64_t>& role_rows, const UpdateBatch& batch, int epochs,
                              at::Generator& gen) {
  Permutations p;
  const int n_critics = static_cast<int>(batch.critic_rows.size());
  const torch::TensorOptions longs = torch::TensorOptions().dtype(torch::kLong);
  p.actor.resize(static_cast<size_t>(epochs));
  p.critic.resize(static_cast<size_t>(epochs));
  for (int e = 0; e < epochs; ++e) {
    p.actor[e].resize(role_rows.size());
    p.critic[e].resize(static_cast<size_t>(n_critics));
    for (size_t r = 0; r < role_rows.size(); ++r) {
      if (role_rows[r] > 0) p.actor[e][r] = torch::randperm(role_rows[r], gen, longs);
    }
    for (int c = 0; c < n_critics; ++c) {
      if (batch.CriticRows(c) > 0) p.critic[e][c] = torch::randperm(batch.CriticRows(c), gen, longs);
    }
  }
  return p;
}

}  // namespace macmappo::learner
