#include "common/policy/eigen_actor.h"

#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace macmappo::common {
namespace {

constexpr float kLog2Pi = 1.8378770664093453f;  // log(2 pi)
constexpr float kLayerNormEps = 1e-5f;          // torch.nn.LayerNorm's default

using ConstRowMap = Eigen::Map<const RowMatrix>;
using ConstRowVec = Eigen::Map<const Eigen::RowVectorXf>;

// nn.init.orthogonal_ (Saxe et al. 2014): QR of a Gaussian matrix, signs fixed by diag(R),
// scaled by `gain`; `out` [rows, cols] row-major.
void Orthogonal(int rows, int cols, double gain, PolicyRng& rng, float* out) {
  const bool wide = rows < cols;
  const int m = wide ? cols : rows, n = wide ? rows : cols;
  std::normal_distribution<float> normal(0.0f, 1.0f);
  Eigen::MatrixXf a(m, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < m; ++i) a(i, j) = normal(rng);
  }
  const Eigen::HouseholderQR<Eigen::MatrixXf> qr(a);
  Eigen::MatrixXf q = qr.householderQ() * Eigen::MatrixXf::Identity(m, n);
  const Eigen::MatrixXf r = qr.matrixQR().topRows(n).triangularView<Eigen::Upper>();
  for (int j = 0; j < n; ++j) {
    if (r(j, j) < 0) q.col(j) *= -1.0f;
  }
  Eigen::Map<RowMatrix> w(out, rows, cols);
  if (wide) w = static_cast<float>(gain) * q.transpose();
  else w = static_cast<float>(gain) * q;
}

// y = x W^T + b for every row.
void ApplyLinear(const RowMatrix& x, const float* w, const float* b, int in, int out, RowMatrix& y) {
  y.resize(x.rows(), out);
  y.noalias() = x * ConstRowMap(w, out, in).transpose();
  y.rowwise() += ConstRowVec(b, out);
}

// LayerNorm over each row in place: (x - mean) / sqrt(var + eps) * g + b (biased variance).
void ApplyLayerNorm(const float* g, const float* b, int n, RowMatrix& x) {
  const Eigen::VectorXf mean = x.rowwise().mean();
  x.colwise() -= mean;
  const Eigen::VectorXf rstd = (x.array().square().rowwise().mean() + kLayerNormEps).rsqrt();
  x.array().colwise() *= rstd.array();
  x.array().rowwise() *= ConstRowVec(g, n).array();
  x.rowwise() += ConstRowVec(b, n);
}

}  // namespace

EigenActor::EigenActor(int in_dim, const std::vector<ActionHead>& heads, const MlpConfig& mlp, double log_std_init,
                       uint64_t init_seed)
    : heads_(heads), mlp_(mlp), in_dim_(in_dim), layout_(ActorParamLayout(in_dim, heads, mlp)) {
  if (in_dim < 1) throw std::invalid_argument("actor input width must be >= 1, got " + std::to_string(in_dim));
  for (const ActionHead& h : heads_) {
    if (h.size < 1) throw std::invalid_argument("action head '" + h.meaning + "' has size " + std::to_string(h.size));
    action_dim_ += h.kind == HeadKind::kGaussian ? h.size : 1;
    out_dim_ += h.size;
  }
  flat_.assign(static_cast<size_t>(LayoutSize(layout_)), 0.0f);
  Bind();
  // the learner's initialization scheme (networks.cc): orthogonal with gains, zero biases
  PolicyRng rng(init_seed);
  const double hidden_gain = mlp_.activation == "relu" ? std::sqrt(2.0) : 5.0 / 3.0;
  for (const Linear& l : linears_) Orthogonal(l.out, l.in, hidden_gain, rng, at(l.w));
  for (const Linear& l : outputs_) Orthogonal(l.out, l.in, 0.01, rng, at(l.w));
  const auto ones = [this](const Norm& n) { std::fill(at(n.g), at(n.g) + n.n, 1.0f); };
  if (mlp_.feature_norm) ones(feature_norm_);
  for (const Norm& n : norms_) ones(n);
  for (size_t k = 0; k < heads_.size(); ++k) {
    if (heads_[k].kind == HeadKind::kGaussian) {
      std::fill(at(log_stds_[k]), at(log_stds_[k]) + heads_[k].size, static_cast<float>(log_std_init));
    }
  }
}

void EigenActor::Bind() {
  size_t off = 0, i = 0;
  const auto next = [&] {
    const size_t here = off;
    off += static_cast<size_t>(layout_[i++].numel());
    return here;
  };
  log_stds_.assign(heads_.size(), 0);
  for (size_t k = 0; k < heads_.size(); ++k) {
    if (heads_[k].kind == HeadKind::kGaussian) log_stds_[k] = next();
  }
  if (mlp_.feature_norm) {
    feature_norm_.n = in_dim_;
    feature_norm_.g = next();
    feature_norm_.b = next();
  }
  linears_.assign(mlp_.layers, Linear{});
  int d = in_dim_;
  for (Linear& l : linears_) {
    l.in = d;
    l.out = mlp_.hidden;
    l.w = next();
    l.b = next();
    d = mlp_.hidden;
  }
  norms_.assign(mlp_.layers, Norm{});
  for (Norm& n : norms_) {
    n.n = mlp_.hidden;
    n.g = next();
    n.b = next();
  }
  outputs_.assign(heads_.size(), Linear{});
  for (size_t k = 0; k < heads_.size(); ++k) {
    outputs_[k].in = mlp_.hidden;
    outputs_[k].out = heads_[k].size;
    outputs_[k].w = next();
    outputs_[k].b = next();
  }
}

void EigenActor::Load(std::span<const float> flat) {
  if (flat.size() != flat_.size()) {
    throw std::invalid_argument("weights have " + std::to_string(flat.size()) + " values, the network needs " +
                                std::to_string(flat_.size()));
  }
  std::copy(flat.begin(), flat.end(), flat_.begin());
}

const RowMatrix& EigenActor::Forward(std::span<const float> x, int64_t batch) {
  if (static_cast<int64_t>(x.size()) != batch * in_dim_) {
    throw std::invalid_argument("actor input has " + std::to_string(x.size()) + " floats, expected " +
                                std::to_string(batch) + " x " + std::to_string(in_dim_));
  }
  // trunk: input norm, then Linear -> activation -> LayerNorm per layer
  h_ = ConstRowMap(x.data(), batch, in_dim_);
  if (mlp_.feature_norm) ApplyLayerNorm(at(feature_norm_.g), at(feature_norm_.b), feature_norm_.n, h_);
  for (size_t i = 0; i < linears_.size(); ++i) {
    ApplyLinear(h_, at(linears_[i].w), at(linears_[i].b), linears_[i].in, linears_[i].out, tmp_);
    if (mlp_.activation == "relu") h_ = tmp_.cwiseMax(0.0f);
    else h_ = tmp_.array().tanh();
    ApplyLayerNorm(at(norms_[i].g), at(norms_[i].b), norms_[i].n, h_);
  }
  // heads side by side
  out_.resize(batch, out_dim_);
  int col = 0;
  for (const Linear& l : outputs_) {
    ApplyLinear(h_, at(l.w), at(l.b), l.in, l.out, tmp_);
    out_.middleCols(col, l.out) = tmp_;
    col += l.out;
  }
  return out_;
}

void EigenActor::Act(std::span<const float> x, int64_t batch, bool deterministic, PolicyRng& rng,
                     std::vector<float>& actions, std::vector<float>& log_probs) {
  const RowMatrix& out = Forward(x, batch);
  actions.assign(static_cast<size_t>(batch * action_dim_), 0.0f);
  log_probs.assign(static_cast<size_t>(batch), 0.0f);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<float> logp;
  for (int64_t b = 0; b < batch; ++b) {
    float* a = actions.data() + b * action_dim_;
    float lp = 0.0f;
    int col = 0, acol = 0;
    for (size_t k = 0; k < heads_.size(); ++k) {
      const int n = heads_[k].size;
      const float* o = out.data() + b * out_dim_ + col;
      if (heads_[k].kind == HeadKind::kGaussian) {
        // N(mean, exp(log_std)^2) per dimension, log-density summed (networks.cc GaussianLogProb)
        for (int j = 0; j < n; ++j) {
          const float ls = at(log_stds_[k])[j];
          const float v = deterministic ? o[j] : o[j] + std::exp(ls) * normal(rng);
          const float z = (v - o[j]) * std::exp(-ls);
          lp += -0.5f * z * z - ls - 0.5f * kLog2Pi;
          a[acol + j] = v;
        }
        acol += n;
      } else {
        // log-softmax, then argmax or inverse-CDF sampling
        const float mx = *std::max_element(o, o + n);
        float sum = 0.0f;
        for (int j = 0; j < n; ++j) sum += std::exp(o[j] - mx);
        const float lse = std::log(sum);
        logp.resize(n);
        for (int j = 0; j < n; ++j) logp[j] = o[j] - mx - lse;
        int idx = 0;
        if (deterministic) {
          idx = static_cast<int>(std::max_element(logp.begin(), logp.end()) - logp.begin());
        } else {
          const float u = uniform(rng);
          float cum = 0.0f;
          idx = n - 1;
          for (int j = 0; j < n; ++j) {
            cum += std::exp(logp[j]);
            if (u < cum) {
              idx = j;
              break;
            }
          }
        }
        lp += logp[idx];
        a[acol] = static_cast<float>(idx);
        acol += 1;
      }
      col += n;
    }
    log_probs[b] = lp;
  }
}

std::vector<float> EigenActor::LogProb(std::span<const float> x, int64_t batch, std::span<const float> actions) {
  if (static_cast<int64_t>(actions.size()) != batch * action_dim_) {
    throw std::invalid_argument("actions have " + std::to_string(actions.size()) + " floats, expected " +
                                std::to_string(batch) + " x " + std::to_string(action_dim_));
  }
  const RowMatrix& out = Forward(x, batch);
  std::vector<float> lps(static_cast<size_t>(batch), 0.0f);
  for (int64_t b = 0; b < batch; ++b) {
    const float* a = actions.data() + b * action_dim_;
    int col = 0, acol = 0;
    for (size_t k = 0; k < heads_.size(); ++k) {
      const int n = heads_[k].size;
      const float* o = out.data() + b * out_dim_ + col;
      if (heads_[k].kind == HeadKind::kGaussian) {
        for (int j = 0; j < n; ++j) {
          const float ls = at(log_stds_[k])[j];
          const float z = (a[acol + j] - o[j]) * std::exp(-ls);
          lps[b] += -0.5f * z * z - ls - 0.5f * kLog2Pi;
        }
        acol += n;
      } else {
        const float mx = *std::max_element(o, o + n);
        float sum = 0.0f;
        for (int j = 0; j < n; ++j) sum += std::exp(o[j] - mx);
        const int idx = static_cast<int>(a[acol]);
        if (idx < 0 || idx >= n) {
          throw std::invalid_argument("categorical action " + std::to_string(a[acol]) + " outside [0, " +
                                      std::to_string(n) + ")");
        }
        lps[b] += o[idx] - mx - std::log(sum);
        acol += 1;
      }
      col += n;
    }
  }
  return lps;
}

}  // namespace macmappo::common
