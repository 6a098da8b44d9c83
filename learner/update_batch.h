// The batch one update trains on, assembled from the pending episodes: each agent's trajectory in
// seq order, the critics' values before the update, per-agent gamma^tau GAE of the reward (and the
// cost) with its returns, the critics' targets, each role's actor inputs and the minibatch
// permutations of every epoch. Each step is a function of its inputs (the episodes, the networks
// before the update, the shuffling generator); Learner::UpdateStep runs them in order. Nothing here
// talks to a learner group: a group's agreed advantage moments come in as an argument.
// Not thread-safe: one thread assembles a batch (EvaluateCritics may use a second one itself).
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include <ATen/core/Generator.h>
#include <torch/torch.h>

#include "common/task_spec.h"
#include "common/transition.h"
#include "learner/config.h"
#include "learner/learner.h"
#include "learner/nets/networks.h"
#include "learner/nets/policy_bank.h"
#include "learner/value_norm.h"

namespace macmappo::learner {

// A learner's pending episodes: each one env's whole episode, every agent's transitions.
using Episodes = std::vector<std::vector<common::MacroTransition>>;

// What the batch's episodes measure before any network sees them.
struct BatchFigures {
  int64_t transitions = 0, env_steps = 0, episodes = 0;
  double lag_min = 0, lag_mean = 0, lag_max = 0;  // policy lag [versions] of its transitions
  double cost_sum = 0;  // undiscounted cost summed over every transition (every agent)
};

// Values of s_k and s_{k+1} for every row of the batch from one signal's critics (before the
// update): normalized V(s_k) (the clipping anchor) and both de-normalized.
struct CriticValues {
  std::vector<double> v_raw, nv_raw;
  std::vector<float> v_norm;
};

// One signal (reward, or cost with cost_limit) over the batch: per row its values, advantage and
// return; per critic its rows' old normalized values ([rows] float) and raw returns ([rows]
// double), in critic_rows order (undefined for a critic without rows).
struct SignalTargets {
  CriticValues values;
  std::vector<double> advantage, ret;
  std::vector<torch::Tensor> old_value, returns;
};

// The batch in the row order every later step uses: the trajectories one after another.
struct UpdateBatch {
  std::vector<std::vector<const common::MacroTransition*>> trajectories;  // per episode and agent
  std::vector<const common::MacroTransition*> rows;
  std::vector<std::vector<int64_t>> critic_rows;  // per critic: its rows of `rows`, in order
  // per critic: [its rows, state_dim + n_agents] of s_k and s_{k+1} (undefined without rows)
  std::vector<torch::Tensor> critic_in, critic_next_in;
  int critic_dim = 0;  // a critic's input: state_dim + n_agents
  std::vector<SignalTargets> signals;  // [0] reward, [1] cost (cost_limit set)
  double explained_variance = 0;       // of the reward critics' values before the update

  // Rows critic c trains on (0 for a critic without rows).
  int64_t CriticRows(int c) const;
};

// One role's actor inputs, its rows of the batch in batch order; tensors are undefined when the
// role has no rows.
struct RoleBatch {
  torch::Tensor input;      // [rows, actor input] (PolicyBank::MakeInput)
  torch::Tensor action;     // [rows, action_dim]
  torch::Tensor log_prob;   // [rows] of the behaviour policy
  torch::Tensor advantage;  // [rows] float: what the policy loss weighs (BuildRoleBatches)
  std::vector<size_t> rows;  // its rows of the batch

  int64_t size() const { return input.defined() ? input.size(0) : 0; }
};

// Moments of one value over a set of rows.
struct Moments {
  double n = 0, sum = 0, sum_sq = 0;
};

// Every epoch's minibatch permutations: actor[epoch][role] over the role's rows, critic[epoch][c]
// over critic c's rows (undefined where there are none).
struct Permutations {
  std::vector<std::vector<torch::Tensor>> actor, critic;
};

// Rows [first, second) of `n` that minibatch `mb` of `n_minibatches` takes.
inline std::pair<int64_t, int64_t> MinibatchRange(int64_t n, int mb, int n_minibatches) {
  return {n * mb / n_minibatches, n * (mb + 1) / n_minibatches};
}

// Counts, policy lag against `version` and summed cost of `episodes`, which took `env_steps`.
BatchFigures MeasureBatch(const Episodes& episodes, int64_t version, int64_t env_steps);

// Each episode's agents' trajectories (transitions in seq order), episode by episode, agents in
// index order; agents without transitions in an episode give none.
std::vector<std::vector<const common::MacroTransition*>> AgentTrajectories(const Episodes& episodes, int n_agents);

// The batch with every critic's values before the update and both signals' GAE and targets:
// critic c = agent with ppo.critic_per_agent, else 0; `critics` holds the value critics as
// members [0, n_critics) and the cost critics after them; `value_norms` / `cost_value_norms` are
// the critics' ValueNorms. Runs the critics' two passes on two threads when `threads` > 1 (the
// same values either way).
UpdateBatch AssembleBatch(const Episodes& episodes, const common::TaskSpec& task, const PpoConfig& ppo,
                          CriticEnsemble& critics, int n_critics, const std::vector<ValueNorm>& value_norms,
                          const std::vector<ValueNorm>& cost_value_norms, int threads);

// 1 - Var(ret - predicted) / Var(ret) over the rows (population variances); 0 when Var(ret) is 0
// or there are no rows.
double ExplainedVariance(const std::vector<double>& ret, const std::vector<double>& predicted);

// Sizes `record` to the episodes and writes every row's values, advantages and returns; returns
// each batch row's record row (for BuildRoleBatches' policy advantages).
std::vector<UpdateRecord::Row*> RecordBatch(const UpdateBatch& batch, const Episodes& episodes, UpdateRecord& record);

// Each role's actor inputs. A role's advantages of each signal are standardized over its rows
// (with ppo.advantage_norm): over this learner's rows, or with `agreed_moments` (a group's,
// [role * signals + signal]) with the mean and the unbiased std those moments give; then with
// cost_limit combined as (A - lagrange A_c) / (1 + lagrange) (Ray et al. 2019; config.h).
// `record_rows` (empty: none) get their policy_advantage.
std::vector<RoleBatch> BuildRoleBatches(const UpdateBatch& batch, const PolicyBank& policy,
                                        const common::TaskSpec& task, const PpoConfig& ppo, double lagrange,
                                        const std::vector<Moments>* agreed_moments,
                                        const std::vector<UpdateRecord::Row*>& record_rows);

// Rows of the batch each role of `policy` acts for.
std::vector<int64_t> RoleRows(const UpdateBatch& batch, const PolicyBank& policy);

// Every epoch's permutations of each role's `role_rows` and each critic's rows, drawn from `gen`
// in (epoch, role, critic) order.
Permutations DrawPermutations(const std::vector<int64_t>& role_rows, const UpdateBatch& batch, int epochs,
                              at::Generator& gen);

}  // namespace macmappo::learner
