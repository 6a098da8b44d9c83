#include "learner/batch_agreement.h"

#include <cmath>

namespace macmappo::learner {
namespace {

constexpr size_t kFigures = 4;  // env steps, episodes, transitions, cost

void Add(double* moments, double x) { moments[0] += 1.0, moments[1] += x, moments[2] += x * x; }

}  // namespace

BatchAgreement::BatchAgreement(int n_roles, int n_signals, int epochs, int minibatches, int n_critics)
    : n_roles_(n_roles), n_signals_(n_signals), epochs_(epochs), minibatches_(minibatches), n_critics_(n_critics) {
  agreed_.assign(MinibatchAt(n_signals, 0, 0, 0), 0.0);
}

size_t BatchAgreement::RoleAt(int role, int sig) const {
  return kFigures + (static_cast<size_t>(role) * n_signals_ + sig) * 3;
}

size_t BatchAgreement::MinibatchAt(int sig, int epoch, int mb, int c) const {
  const size_t first = kFigures + static_cast<size_t>(n_roles_) * 3 * n_signals_;
  return first + ((static_cast<size_t>(sig) * epochs_ + epoch) * minibatches_ * n_critics_ +
                  static_cast<size_t>(mb) * n_critics_ + c) * 3;
}

BatchAgreement BatchAgreement::Reach(const BatchFigures& figures, const UpdateBatch& batch,
                                     const std::vector<int>& role_of_row, int n_roles,
                                     const Permutations& permutations, int minibatches, const SumOverRanks& sum) {
  const int n_signals = static_cast<int>(batch.signals.size());
  const int epochs = static_cast<int>(permutations.critic.size());
  const int n_critics = static_cast<int>(batch.critic_rows.size());
  BatchAgreement a(n_roles, n_signals, epochs, minibatches, n_critics);
  std::vector<double>& v = a.agreed_;
  // the figures
  v[0] = static_cast<double>(figures.env_steps);
  v[1] = static_cast<double>(figures.episodes);
  v[2] = static_cast<double>(figures.transitions);
  v[3] = figures.cost_sum;
  // per role and signal, the advantages
  for (size_t i = 0; i < batch.rows.size(); ++i) {
    for (int sig = 0; sig < n_signals; ++sig) Add(&v[a.RoleAt(role_of_row[i], sig)], batch.signals[sig].advantage[i]);
  }
  // per signal, epoch, critic and minibatch, the returns
  for (int sig = 0; sig < n_signals; ++sig) {
    const std::vector<torch::Tensor>& rets = batch.signals[sig].returns;
    for (int e = 0; e < epochs; ++e) {
      for (int c = 0; c < n_critics; ++c) {
        if (batch.CriticRows(c) == 0) continue;
        const int64_t* perm = permutations.critic[e][c].data_ptr<int64_t>();
        const double* rv = rets[c].data_ptr<double>();
        for (int mb = 0; mb < minibatches; ++mb) {
          const auto [lo, hi] = MinibatchRange(batch.CriticRows(c), mb, minibatches);
          double* m = &v[a.MinibatchAt(sig, e, mb, c)];
          for (int64_t k = lo; k < hi; ++k) Add(m, rv[perm[k]]);
        }
      }
    }
  }
  // summed over the ranks
  v = sum(v);
  for (int r = 0; r < n_roles; ++r) {
    for (int sig = 0; sig < n_signals; ++sig) {
      const double* m = &v[a.RoleAt(r, sig)];
      a.advantage_.push_back(Moments{m[0], m[1], m[2]});
    }
  }
  return a;
}

int64_t BatchAgreement::env_steps() const { return std::llround(agreed_[0]); }
int64_t BatchAgreement::episodes() const { return std::llround(agreed_[1]); }
int64_t BatchAgreement::transitions() const { return std::llround(agreed_[2]); }

Moments BatchAgreement::ReturnMoments(int sig, int epoch, int mb, int c) const {
  const double* m = &agreed_[MinibatchAt(sig, epoch, mb, c)];
  return Moments{m[0], m[1], m[2]};
}

}  // namespace macmappo::learner
