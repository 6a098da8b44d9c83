// Running normalization of value targets, as the reference MAPPO's ValueNorm
// (on-policy repo, algorithms/utils/valuenorm.py): exponential moving mean and mean-of-squares with
// a debiasing term. No LibTorch; single-threaded.
#pragma once

#include <span>

namespace macmappo::learner {

class ValueNorm {
 public:
  // `beta` in (0, 1): weight of the old statistics per update (reference: 0.99999).
  explicit ValueNorm(double beta = 0.99999);

  // Folds a batch into the running statistics:
  // m = beta m + (1 - beta) mean(x); m2 = beta m2 + (1 - beta) mean(x^2); d = beta d + (1 - beta).
  void Update(std::span<const double> x);
  // The same fold from a batch's mean and mean of squares (a learner group's, summed over ranks).
  void UpdateMoments(double mean, double mean_sq);
  // Debiased mean m / max(d, 1e-5).
  double mean() const;
  // Debiased variance max(m2 / max(d, 1e-5) - mean^2, 1e-2).
  double var() const;
  // (x - mean) / sqrt(var).
  double Normalize(double x) const;
  // x sqrt(var) + mean.
  double Denormalize(double x) const;

  // Raw state, for checkpoints.
  double running_mean = 0.0;
  double running_mean_sq = 0.0;
  double debiasing_term = 0.0;
  double beta;
};

}  // namespace macmappo::learner
