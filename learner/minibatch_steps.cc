#include "learner/minibatch_steps.h"

#include <ATen/record_function.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <future>
#include <mutex>
#include <numeric>

#include "learner/group.h"
#include "learner/ppo_loss.h"

namespace macmappo::learner {
namespace {

using Clock = std::chrono::steady_clock;
// profiler scopes (RECORD_USER_SCOPE; free while no profiler runs): what `bench update` counts as
// the loss and as the optimizer
constexpr const char* kLossScope = "macmappo::loss";
constexpr const char* kOptimizerScope = "macmappo::optimizer";
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// One network's part of a group step's bucket: members [lo, lo + rows.size()) of `opt` (an
// actor: its one member), with this rank's rows of the minibatch for each.
struct BucketPart {
  FlatAdam* opt;
  int lo;
  std::vector<double> rows;
};

// A group step's bucket: the networks one update thread steps at one minibatch step. Their
// gradients, each member's scaled by this rank's rows for it, and those rows (each member's
// weight slot) go through one all-reduce; the sum over ranks divided by the summed rows is each
// member's gradient of the mean loss over every rank's minibatch rows. Then each member with
// rows on any rank clips and steps. `grad_norms[i][j]` gets part i's member j's norm before
// clipping (0 for a member that did not step).
void GroupBucketStep(const std::vector<BucketPart>& parts, LearnerGroup& group, int channel, double max_grad_norm,
                     std::vector<std::vector<double>>& grad_norms, UpdateStats& st) {
  torch::NoGradGuard no_grad;
  Clock::time_point t0 = Clock::now();
  std::vector<torch::Tensor> views;  // per part: its gradients, then its weight slots
  for (const BucketPart& p : parts) {
    const int n = static_cast<int>(p.rows.size());
    p.opt->ScaleMemberGrads(p.rows, p.lo);
    torch::Tensor w = p.opt->MemberWeights(p.lo, n);
    for (int j = 0; j < n; ++j) w.data_ptr<float>()[j] = static_cast<float>(p.rows[j]);
    views.push_back(p.opt->MemberGrads(p.lo, n));
    views.push_back(w);
  }
  torch::Tensor bucket = torch::cat(views);
  const Clock::time_point t_ar = Clock::now();
  group.AllReduceSum(bucket, channel);
  st.allreduce_s += Since(t_ar);
  int64_t at = 0;
  for (torch::Tensor& v : views) {
    v.copy_(bucket.narrow(0, at, v.numel()));
    at += v.numel();
  }
  grad_norms.assign(parts.size(), {});
  for (size_t i = 0; i < parts.size(); ++i) {
    const BucketPart& p = parts[i];
    const int n = static_cast<int>(p.rows.size());
    const torch::Tensor w = p.opt->MemberWeights(p.lo, n);
    std::vector<double> scale(static_cast<size_t>(n), 1.0);
    std::vector<char> active(static_cast<size_t>(n), 0);
    bool any = false;
    for (int j = 0; j < n; ++j) {
      const double total = w.data_ptr<float>()[j];
      if (total <= 0) continue;  // no rank had rows for this member at this step
      scale[j] = 1.0 / total, active[j] = 1, any = true;
    }
    grad_norms[i].assign(static_cast<size_t>(n), 0.0);
    if (!any) continue;
    p.opt->ScaleMemberGrads(scale, p.lo);
    const std::vector<double> norms = p.opt->ClipMemberGradNorms(max_grad_norm, p.lo, n);
    for (int j = 0; j < n; ++j) {
      if (active[j]) grad_norms[i][j] = norms[j];
    }
    p.opt->StepMembers(active, p.lo);
  }
  st.optimizer_s += Since(t0);
}

// Runs `chain_steps[k]` steps of each chain k on `threads` threads (the caller's included): the
// steps of one chain run in order, one at a time; steps of different chains run at once. A free
// thread takes the next step of the idle chain with the most work left (steps left x
// `step_cost[k]`), so the longest chain never waits behind the short ones. Rethrows the first
// exception a step threw, after every thread has stopped.
void RunChains(const std::vector<int64_t>& chain_steps, const std::vector<double>& step_cost, int threads,
               const std::function<void(size_t, int64_t)>& step) {
  const size_t n = chain_steps.size();
  std::mutex mu;
  std::condition_variable cv;
  std::vector<int64_t> next(n, 0);
  std::vector<char> busy(n, 0);
  int64_t left = std::accumulate(chain_steps.begin(), chain_steps.end(), int64_t{0});
  std::exception_ptr error;
  const auto work = [&] {
    std::unique_lock<std::mutex> lock(mu);
    for (;;) {
      if (error || left == 0) return;
      size_t best = n;
      double best_work = -1.0;
      for (size_t k = 0; k < n; ++k) {
        if (busy[k] || next[k] >= chain_steps[k]) continue;
        const double w = static_cast<double>(chain_steps[k] - next[k]) * step_cost[k];
        if (w > best_work) best = k, best_work = w;
      }
      if (best == n) {  // every chain with steps left is running: wait for one to finish
        cv.wait(lock);
        continue;
      }
      busy[best] = 1;
      const int64_t s = next[best];
      lock.unlock();
      std::exception_ptr failed;
      try {
        step(best, s);
      } catch (...) {
        failed = std::current_exception();
      }
      lock.lock();
      busy[best] = 0;
      ++next[best];
      --left;
      if (failed && !error) error = failed;
      cv.notify_all();
    }
  };
  const int64_t most = std::min<int64_t>(threads, static_cast<int64_t>(n));
  std::vector<std::future<void>> helpers;
  for (int64_t h = 1; h < most; ++h) helpers.push_back(std::async(std::launch::async, work));
  work();
  for (std::future<void>& f : helpers) f.get();
  if (error) std::rethrow_exception(error);
}

// A learner group's RunChains: chain k runs on thread k % threads, and each thread takes one
// step of all its chains at a time (`step(its chains, s)`, s in order: one bucket, one
// all-reduce). Every rank then issues each thread's collectives in the same order (a
// work-taking schedule could leave every thread of one rank waiting on networks the other
// rank's threads have not started). Rethrows the first exception a step threw, after every
// thread has stopped.
void RunChainsInFixedOrder(size_t n_chains, int64_t steps, int threads,
                           const std::function<void(const std::vector<size_t>&, int64_t)>& step) {
  const size_t t_count = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(threads), n_chains));
  std::vector<std::exception_ptr> errors(t_count);
  const auto run = [&](size_t t) {
    try {
      std::vector<size_t> mine;
      for (size_t k = t; k < n_chains; k += t_count) mine.push_back(k);
      for (int64_t s = 0; s < steps; ++s) step(mine, s);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  std::vector<std::future<void>> helpers;
  for (size_t t = 1; t < t_count; ++t) helpers.push_back(std::async(std::launch::async, run, t));
  run(0);
  for (std::future<void>& f : helpers) f.get();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
}

}  // namespace

MinibatchSteps::MinibatchSteps(UpdateNetworks networks, const UpdateBatch& batch, const std::vector<RoleBatch>& roles,
                               const Permutations& permutations, const PpoConfig& ppo, double entropy_coef,
                               int critic_shards, int threads, const BatchAgreement* agreement, LearnerGroup* group)
    : nets_(networks),
      batch_(batch),
      roles_(roles),
      perms_(permutations),
      ppo_(ppo),
      entropy_coef_(entropy_coef),
      threads_(threads),
      agreement_(agreement),
      group_(group) {
  // the chains: actors first, then the ensemble's members in shards, disjoint member ranges of
  // the one module and optimizer (ForwardMembers, FlatAdam's member ranges), so the critics' work
  // spreads over the update threads beside the actors'
  const int members = nets_.critics->members();
  for (size_t r = 0; r < roles_.size(); ++r) {
    if (roles_[r].size() > 0 || group_ != nullptr) chains_.emplace_back(MinibatchTask::kActor, static_cast<int>(r));
  }
  int64_t all_critic_rows = 0;
  for (int m = 0; m < members; ++m) all_critic_rows += batch_.CriticRows(m % nets_.n_critics);
  if (all_critic_rows > 0 || group_ != nullptr) {
    for (int k = 0; k < critic_shards; ++k) {
      const int lo = members * k / critic_shards, hi = members * (k + 1) / critic_shards;
      chains_.emplace_back(MinibatchTask::kCritics, k, lo, hi - lo);
    }
  }
  // every critic's inputs at once, and the zero row
  std::vector<torch::Tensor> parts;
  critic_base_.assign(static_cast<size_t>(nets_.n_critics), 0);
  for (int c = 0; c < nets_.n_critics; ++c) {
    critic_base_[c] = zero_row_;
    if (batch_.critic_in[c].defined()) parts.push_back(batch_.critic_in[c]), zero_row_ += batch_.critic_in[c].size(0);
  }
  parts.push_back(torch::zeros({1, batch_.critic_dim}));
  critic_all_ = torch::cat(parts);
}

int64_t MinibatchSteps::RowsOf(const MinibatchTask& task) const {
  if (task.kind == MinibatchTask::kActor) return roles_[task.index].size();
  int64_t rows = 0;
  for (int m = task.member_lo; m < task.member_lo + task.member_count; ++m) rows += batch_.CriticRows(m % nets_.n_critics);
  return rows;
}

std::vector<MinibatchTask> MinibatchSteps::RunEpochs(int first, int last) {
  const int n_mb = ppo_.num_minibatches;
  const int64_t steps = static_cast<int64_t>(last - first) * n_mb;
  std::vector<MinibatchTask> results;
  results.reserve(static_cast<size_t>(steps) * chains_.size());
  for (int64_t s = 0; s < steps; ++s) results.insert(results.end(), chains_.begin(), chains_.end());
  const auto task_at = [&](size_t k, int64_t step) -> MinibatchTask& {
    return results[static_cast<size_t>(step) * chains_.size() + k];
  };
  if (group_ == nullptr) {
    // each chain's steps, one network's gradients and step at a time
    std::vector<double> step_rows;
    for (const MinibatchTask& t : chains_) step_rows.push_back(static_cast<double>(RowsOf(t)) / n_mb);
    RunChains(std::vector<int64_t>(chains_.size(), steps), step_rows, threads_, [&](size_t k, int64_t step) {
      MinibatchTask& task = task_at(k, step);
      Gradients(task, first + static_cast<int>(step / n_mb), static_cast<int>(step % n_mb));
      StepAlone(task);
    });
  } else {
    // each thread's networks at one step: their gradients, then one bucket on the thread's
    // channel (thread t runs chains t, t + threads, ...: channel 1 + t)
    RunChainsInFixedOrder(chains_.size(), steps, threads_, [&](const std::vector<size_t>& ks, int64_t step) {
      std::vector<MinibatchTask*> tasks;
      for (size_t k : ks) {
        tasks.push_back(&task_at(k, step));
        Gradients(*tasks.back(), first + static_cast<int>(step / n_mb), static_cast<int>(step % n_mb));
      }
      StepAsGroup(tasks, 1 + static_cast<int>(ks.front()));
    });
  }
  return results;
}

void MinibatchSteps::Gradients(MinibatchTask& task, int epoch, int mb) {
  if (task.kind == MinibatchTask::kActor) {
    ActorGradients(task, epoch, mb);
  } else {
    CriticGradients(task, epoch, mb);
  }
}

void MinibatchSteps::ActorGradients(MinibatchTask& task, int epoch, int mb) {
  const auto [lo, hi] = MinibatchRange(RowsOf(task), mb, ppo_.num_minibatches);
  const int r = task.index;
  FlatAdam& opt = *nets_.actor_opts[r];
  task.rows = static_cast<double>(std::max<int64_t>(0, hi - lo));
  if (hi <= lo) {  // no rows for this step (a group's rank still takes the group's step)
    opt.ZeroGrad();
    return;
  }
  task.ran = true;
  UpdateStats& ts = task.stats;
  const RoleBatch& role = roles_[r];
  // the heads' log-probabilities, entropies, the surrogate and the bonus in one op
  const torch::Tensor idx = perms_.actor[epoch][r].slice(0, lo, hi);
  Clock::time_point t0 = Clock::now();
  Actor& actor = nets_.policy.actor(r);
  const auto [outputs, log_std] = actor->HeadOutputs(role.input.index_select(0, idx));
  ActorLossTerms pl;
  {
    RECORD_USER_SCOPE(kLossScope);  // for `bench update`'s split by op kind
    pl = ActorLoss(actor->heads, outputs, log_std, role.action.index_select(0, idx), role.log_prob.index_select(0, idx),
                   role.advantage.index_select(0, idx), ppo_.clip, entropy_coef_);
  }
  ts.forward_s += Since(t0);
  // its gradients
  t0 = Clock::now();
  {
    RECORD_USER_SCOPE(kOptimizerScope);
    opt.ZeroGrad();
  }
  pl.loss.backward();
  ts.backward_s += Since(t0);
  task.loss = pl.policy_loss;
  task.entropy = pl.entropy;
  task.approx_kl = pl.approx_kl;
  task.clip_fraction = pl.clip_fraction;
}

void MinibatchSteps::FoldReturnsIntoValueNorms(const MinibatchTask& task, int epoch, int mb) {
  for (int j = 0; j < task.member_count; ++j) {
    const int m = task.member_lo + j, sig = m / nets_.n_critics, c = m % nets_.n_critics;
    ValueNorm& norm = (sig == 0 ? nets_.value_norms : nets_.cost_value_norms)[c];
    if (agreement_ != nullptr) {  // every rank's minibatch
      const Moments mo = agreement_->ReturnMoments(sig, epoch, mb, c);
      if (mo.n > 0) norm.UpdateMoments(mo.sum / mo.n, mo.sum_sq / mo.n);
      continue;
    }
    const auto [lo, hi] = MinibatchRange(batch_.CriticRows(c), mb, ppo_.num_minibatches);
    if (hi <= lo) continue;
    const int64_t* perm = perms_.critic[epoch][c].data_ptr<int64_t>();
    const double* rv = batch_.signals[sig].returns[c].data_ptr<double>();
    std::vector<double> mb_ret;
    for (int64_t k = lo; k < hi; ++k) mb_ret.push_back(rv[perm[k]]);
    norm.Update(mb_ret);
  }
}

// One minibatch step of a shard's critics and cost critics at once: member m (critic c = m %
// n_critics) on rows [lo, hi) of its critic's permutation, padded to the most rows any member
// has; its loss is the mean over its own rows (as a separate critic's), their sum is
// backpropagated (members share no parameter).
void MinibatchSteps::CriticGradients(MinibatchTask& task, int epoch, int mb) {
  UpdateStats& ts = task.stats;
  const int first = task.member_lo, count = task.member_count, members = nets_.critics->members();
  // this step's rows of each member, padded to the most rows ANY member has at this step, so
  // every shard layout computes each member on the same shapes: the same bits with any number
  // of update threads
  std::vector<int64_t> lo(count), cnt(count);
  int64_t most = 0, mine = 0;
  for (int m = 0; m < members; ++m) {
    const auto [l, h] = MinibatchRange(batch_.CriticRows(m % nets_.n_critics), mb, ppo_.num_minibatches);
    most = std::max(most, h - l);
    if (m >= first && m < first + count) lo[m - first] = l, cnt[m - first] = h - l, mine = std::max(mine, h - l);
  }
  task.member_rows.assign(count, 0.0);
  task.member_loss.assign(count, 0.0);
  task.member_norm.assign(count, 0.0);
  task.member_ran.assign(count, 0);
  // each member's ValueNorm folds its minibatch's returns in first
  if (ppo_.use_valuenorm) FoldReturnsIntoValueNorms(task, epoch, mb);
  FlatAdam& opt = nets_.critic_opt;
  if (mine == 0) {  // no rows for this step (a group's rank still takes the group's step)
    opt.ZeroMemberGrads(first, count);
    return;
  }
  task.ran = true;
  // the members' rows, old values and normalized targets
  Clock::time_point t0 = Clock::now();
  torch::Tensor idx = torch::empty({count * most}, torch::kLong), old_v = torch::zeros({count, most}),
                target = torch::zeros({count, most});
  int64_t* pi = idx.data_ptr<int64_t>();
  float *po = old_v.data_ptr<float>(), *pt = target.data_ptr<float>();
  for (int j = 0; j < count; ++j) {
    const int m = first + j, sig = m / nets_.n_critics, c = m % nets_.n_critics;
    task.member_rows[j] = static_cast<double>(cnt[j]);
    task.member_ran[j] = cnt[j] > 0;
    std::fill(pi + j * most, pi + (j + 1) * most, zero_row_);
    if (cnt[j] == 0) continue;
    const ValueNorm& norm = (sig == 0 ? nets_.value_norms : nets_.cost_value_norms)[c];
    const double mean = ppo_.use_valuenorm ? norm.mean() : 0.0, sd = ppo_.use_valuenorm ? std::sqrt(norm.var()) : 1.0;
    const int64_t* perm = perms_.critic[epoch][c].data_ptr<int64_t>();
    const float* ov = batch_.signals[sig].old_value[c].data_ptr<float>();
    const double* rv = batch_.signals[sig].returns[c].data_ptr<double>();
    for (int64_t k = 0; k < cnt[j]; ++k) {
      const int64_t at = j * most + k, row = perm[lo[j] + k];
      pi[at] = critic_base_[c] + row;
      po[at] = ov[row];
      pt[at] = static_cast<float>((rv[row] - mean) / sd);
    }
  }
  // the members' values and losses
  const CriticEnsembleImpl::MemberPass pass =
      nets_.critics->ForwardMembers(critic_all_.index_select(0, idx).view({count, most, -1}), first, count);
  torch::Tensor per_member;
  {
    RECORD_USER_SCOPE(kLossScope);
    per_member = EnsembleValueLoss(pass.values, old_v, target, cnt, ppo_.clip, ppo_.clip_value_loss, ppo_.use_huber,
                                   ppo_.huber_delta);
  }
  ts.forward_s += Since(t0);
  // their gradients
  t0 = Clock::now();
  (per_member.sum() * ppo_.value_loss_coef).backward();
  std::vector<torch::Tensor> grads;
  for (const torch::Tensor& leaf : pass.leaves) grads.push_back(leaf.grad());
  {
    RECORD_USER_SCOPE(kOptimizerScope);
    opt.SetMemberGrads(first, grads);
  }
  ts.backward_s += Since(t0);
  const torch::Tensor pl = per_member.detach().to(torch::kFloat64).contiguous();
  for (int j = 0; j < count; ++j) task.member_loss[j] = pl.data_ptr<double>()[j];
}

void MinibatchSteps::StepAlone(MinibatchTask& task) {
  if (!task.ran) return;
  const Clock::time_point t0 = Clock::now();
  RECORD_USER_SCOPE(kOptimizerScope);
  if (task.kind == MinibatchTask::kActor) {
    FlatAdam& opt = *nets_.actor_opts[task.index];
    task.grad_norm = opt.ClipGradNorm(ppo_.max_grad_norm);
    opt.Step();
  } else {
    FlatAdam& opt = nets_.critic_opt;
    const std::vector<double> norms = opt.ClipMemberGradNorms(ppo_.max_grad_norm, task.member_lo, task.member_count);
    for (int j = 0; j < task.member_count; ++j) task.member_norm[j] = task.member_ran[j] ? norms[j] : 0.0;
    opt.StepMembers(task.member_ran, task.member_lo);
  }
  task.stats.optimizer_s += Since(t0);
}

void MinibatchSteps::StepAsGroup(const std::vector<MinibatchTask*>& tasks, int channel) {
  std::vector<BucketPart> parts;
  for (const MinibatchTask* task : tasks) {
    if (task->kind == MinibatchTask::kActor) {
      parts.push_back({nets_.actor_opts[task->index], 0, {task->rows}});
    } else {
      std::vector<double> r = task->member_rows;
      if (r.empty()) r.assign(static_cast<size_t>(task->member_count), 0.0);
      parts.push_back({&nets_.critic_opt, task->member_lo, r});
    }
  }
  std::vector<std::vector<double>> norms;
  GroupBucketStep(parts, *group_, channel, ppo_.max_grad_norm, norms, tasks.front()->stats);
  for (size_t i = 0; i < tasks.size(); ++i) {
    if (tasks[i]->kind == MinibatchTask::kActor) {
      tasks[i]->grad_norm = norms[i][0];
    } else {
      tasks[i]->member_norm = norms[i];
    }
  }
}

}  // namespace macmappo::learner
