// What the ranks of a learner group agree before an update's minibatch steps, in one sum over
// the ranks: the batch's env steps, episodes, transitions and summed cost; per role and signal
// the moments of the advantages (advantage normalization over every rank's rows); per signal,
// epoch, minibatch and critic the moments of the returns (each ValueNorm folds in every rank's
// minibatch). A single learner has nothing to agree and builds none. Pure data: the sum itself
// is the caller's (LearnerGroup::SumDoubles).
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "learner/update_batch.h"

namespace macmappo::learner {

class BatchAgreement {
 public:
  // The sum over the ranks of each rank's vector of doubles (all of one length).
  using SumOverRanks = std::function<std::vector<double>(const std::vector<double>&)>;

  // This rank's figures, advantages (each row counts for role `role_of_row[i]`) and minibatch
  // returns (critic c's epoch-e permutation split into `minibatches`), summed with every other
  // rank's by `sum`. Throws what `sum` throws (GroupError when a rank is lost).
  static BatchAgreement Reach(const BatchFigures& figures, const UpdateBatch& batch,
                              const std::vector<int>& role_of_row, int n_roles, const Permutations& permutations,
                              int minibatches, const SumOverRanks& sum);

  // The group's batch: env steps, episodes, transitions, cost summed over every transition.
  int64_t env_steps() const;
  int64_t episodes() const;
  int64_t transitions() const;
  double cost_sum() const { return agreed_[3]; }
  // Moments of signal `sig`'s advantages over every rank's rows of each role, [role * signals + sig].
  const std::vector<Moments>& advantage_moments() const { return advantage_; }
  // Moments of signal `sig`'s returns over every rank's rows of minibatch `mb` of epoch `epoch`
  // of critic `c`.
  Moments ReturnMoments(int sig, int epoch, int mb, int c) const;

 private:
  BatchAgreement(int n_roles, int n_signals, int epochs, int minibatches, int n_critics);
  size_t RoleAt(int role, int sig) const;
  size_t MinibatchAt(int sig, int epoch, int mb, int c) const;
  int n_roles_, n_signals_, epochs_, minibatches_, n_critics_;
  std::vector<double> agreed_;  // the figures, then (n, sum, sum_sq) per role, then per minibatch
  std::vector<Moments> advantage_;
};

}  // namespace macmappo::learner
