#include "learner/value_norm.h"

#include <algorithm>
#include <cmath>

namespace macmappo::learner {
namespace {
constexpr double kEpsilon = 1e-5;   // debiasing clamp (reference)
constexpr double kMinVar = 1e-2;    // variance clamp (reference)
}  // namespace

ValueNorm::ValueNorm(double b) : beta(b) {}

void ValueNorm::Update(std::span<const double> x) {
  if (x.empty()) return;
  double sum = 0.0, sum_sq = 0.0;
  for (double v : x) {
    sum += v;
    sum_sq += v * v;
  }
  const double n = static_cast<double>(x.size());
  UpdateMoments(sum / n, sum_sq / n);
}

void ValueNorm::UpdateMoments(double mean, double mean_sq) {
  running_mean = running_mean * beta + mean * (1.0 - beta);
  running_mean_sq = running_mean_sq * beta + mean_sq * (1.0 - beta);
  debiasing_term = debiasing_term * beta + 1.0 * (1.0 - beta);
}

double ValueNorm::mean() const { return running_mean / std::max(debiasing_term, kEpsilon); }

double ValueNorm::var() const {
  const double m = mean();
  return std::max(running_mean_sq / std::max(debiasing_term, kEpsilon) - m * m, kMinVar);
}

double ValueNorm::Normalize(double x) const { return (x - mean()) / std::sqrt(var()); }

double ValueNorm::Denormalize(double x) const { return x * std::sqrt(var()) + mean(); }

}  // namespace macmappo::learner
