// The PPO epochs of one update: every network (each actor role, the critic ensemble's shards) is
// a chain of minibatch steps that must run in order; different networks share no network,
// optimizer, ValueNorm or random draw (the permutations are drawn before), so `threads` threads
// run the chains side by side and the result is the same bit for bit with any thread count.
// A step computes its network's gradients on its minibatch; a single learner then clips and
// steps that network at once, while a learner group gathers one update thread's networks at one
// step into a bucket, all-reduces it and steps them all (GroupBucketStep): every rank issues
// each thread's collectives in the same order, so a thread blocked in an all-reduce always waits
// for one its peer's same thread will reach.
// Not thread-safe: one thread calls RunEpochs (which runs the update threads itself).
#pragma once

#include <cstdint>
#include <vector>

#include <torch/torch.h>

#include "learner/batch_agreement.h"
#include "learner/config.h"
#include "learner/flat_adam.h"
#include "learner/learner.h"
#include "learner/nets/networks.h"
#include "learner/nets/policy_bank.h"
#include "learner/update_batch.h"
#include "learner/value_norm.h"

namespace macmappo::learner {

class LearnerGroup;

// One network's step on one minibatch, and what it reports: an actor role, or a shard of the
// critic ensemble (its members' figures apart).
struct MinibatchTask {
  enum Kind { kActor, kCritics };
  MinibatchTask(Kind k, int i, int lo = 0, int n = 1) : kind(k), index(i), member_lo(lo), member_count(n) {}
  Kind kind;
  int index;                    // role (actors), shard (critics)
  int member_lo, member_count;  // the critic ensemble's members [lo, lo + count) this chain steps
  bool ran = false;  // false when this network's share of the minibatch is empty
  double rows = 0;   // this rank's rows of the minibatch (a group's bucket weighs by them)
  double loss = 0, entropy = 0, approx_kl = 0, clip_fraction = 0, grad_norm = 0;
  // the critic ensemble, per member of the shard: rows, loss, gradient norm before clipping,
  // whether it ran
  std::vector<double> member_rows, member_loss, member_norm;
  std::vector<char> member_ran;
  UpdateStats stats;  // its forward / backward / optimizer / all-reduce seconds
};

// What an update steps: the actors (one optimizer per role), the critic ensemble (value critics
// as members [0, n_critics), cost critics after them) with its optimizer, and their ValueNorms.
struct UpdateNetworks {
  PolicyBank& policy;
  CriticEnsemble& critics;
  int n_critics;
  std::vector<FlatAdam*> actor_opts;
  FlatAdam& critic_opt;
  std::vector<ValueNorm>& value_norms;
  std::vector<ValueNorm>& cost_value_norms;
};

class MinibatchSteps {
 public:
  // Steps `networks` on `batch` (its critic targets) and `roles` (the actors' inputs) in the
  // order of `permutations`, with ppo's losses and `entropy_coef`; the ensemble in
  // `critic_shards` chains. A learner group passes its `agreement` (ValueNorms fold in every
  // rank's minibatch returns) and `group` (whose channel 1 + t thread t all-reduces on); a single
  // learner passes neither. The arguments must outlive this object.
  MinibatchSteps(UpdateNetworks networks, const UpdateBatch& batch, const std::vector<RoleBatch>& roles,
                 const Permutations& permutations, const PpoConfig& ppo, double entropy_coef, int critic_shards,
                 int threads, const BatchAgreement* agreement, LearnerGroup* group);

  // The chains: every role with rows (a group: every role, since a rank without rows still joins
  // its all-reduces), then the ensemble's shards.
  const std::vector<MinibatchTask>& chains() const { return chains_; }
  // Runs epochs [first, last) of every chain; the results are [((epoch - first) * minibatches +
  // mb) * chains + k]. Throws GroupError when a rank is lost (the networks are then mid-update).
  std::vector<MinibatchTask> RunEpochs(int first, int last);

 private:
  int64_t RowsOf(const MinibatchTask& task) const;
  void Gradients(MinibatchTask& task, int epoch, int mb);
  void ActorGradients(MinibatchTask& task, int epoch, int mb);
  void FoldReturnsIntoValueNorms(const MinibatchTask& task, int epoch, int mb);
  void CriticGradients(MinibatchTask& task, int epoch, int mb);
  void StepAlone(MinibatchTask& task);
  void StepAsGroup(const std::vector<MinibatchTask*>& tasks, int channel);

  UpdateNetworks nets_;
  const UpdateBatch& batch_;
  const std::vector<RoleBatch>& roles_;
  const Permutations& perms_;
  const PpoConfig& ppo_;
  double entropy_coef_;
  int threads_;
  const BatchAgreement* agreement_;
  LearnerGroup* group_;
  std::vector<MinibatchTask> chains_;
  // every critic's inputs in one tensor (critic c's rows from critic_base_[c]) and a zero row at
  // zero_row_, the padding of a member with fewer rows than the largest
  torch::Tensor critic_all_;
  std::vector<int64_t> critic_base_;
  int64_t zero_row_ = 0;
};

}  // namespace macmappo::learner
