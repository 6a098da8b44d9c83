#include "common/nets/networks.h"

#include <dlfcn.h>

#include <cmath>
#include <stdexcept>

namespace macmappo::common {
namespace {

constexpr double kLog2Pi = 1.8378770664093453;  // log(2 pi)

// nn.init.calculate_gain: tanh 5/3, relu sqrt(2)
double HiddenGain(bool relu) { return relu ? std::sqrt(2.0) : 5.0 / 3.0; }

void InitLinear(torch::nn::Linear& l, double gain) {
  torch::NoGradGuard no_grad;
  torch::nn::init::orthogonal_(l->weight, gain);
  torch::nn::init::zeros_(l->bias);
}

}  // namespace

MlpTrunkImpl::MlpTrunkImpl(int in_dim, const MlpConfig& config)
    : relu(config.activation == "relu"), use_feature_norm(config.feature_norm) {
  config.Validate();
  if (use_feature_norm) {
    feature_norm = register_module("feature_norm",
                                   torch::nn::LayerNorm(torch::nn::LayerNormOptions({in_dim})));
  }
  linears = register_module("linears", torch::nn::ModuleList());
  norms = register_module("norms", torch::nn::ModuleList());
  int d = in_dim;
  for (int i = 0; i < config.layers; ++i) {
    torch::nn::Linear l(d, config.hidden);
    InitLinear(l, HiddenGain(relu));
    linears->push_back(l);
    norms->push_back(torch::nn::LayerNorm(torch::nn::LayerNormOptions({config.hidden})));
    d = config.hidden;
  }
}

torch::Tensor MlpTrunkImpl::forward(torch::Tensor x) {
  if (use_feature_norm) x = feature_norm->forward(x);
  for (size_t i = 0; i < linears->size(); ++i) {
    x = linears[i]->as<torch::nn::Linear>()->forward(x);
    x = relu ? torch::relu(x) : torch::tanh(x);
    x = norms[i]->as<torch::nn::LayerNorm>()->forward(x);
  }
  return x;
}

torch::Tensor GaussianLogProb(const torch::Tensor& x, const torch::Tensor& mean,
                              const torch::Tensor& log_std) {
  const torch::Tensor z = (x - mean) * torch::exp(-log_std);
  return (-0.5 * z * z - log_std - 0.5 * kLog2Pi).sum(-1);
}

torch::Tensor GaussianEntropy(const torch::Tensor& log_std, int64_t batch) {
  return (0.5 + 0.5 * kLog2Pi + log_std).sum().expand({batch});
}

ActorImpl::ActorImpl(int in_dim, const std::vector<ActionHead>& h, const MlpConfig& config, double log_std_init)
    : heads(h) {
  trunk = register_module("trunk", MlpTrunk(in_dim, config));
  outputs = register_module("outputs", torch::nn::ModuleList());
  for (size_t k = 0; k < heads.size(); ++k) {
    const ActionHead& head = heads[k];
    torch::nn::Linear l(config.hidden, head.size);
    InitLinear(l, 0.01);
    outputs->push_back(l);
    if (head.kind == HeadKind::kGaussian) {
      log_stds.push_back(register_parameter("log_std" + std::to_string(k), torch::full({head.size}, log_std_init)));
      action_dim += head.size;
    } else {
      log_stds.emplace_back();
      action_dim += 1;
    }
  }
}

std::pair<torch::Tensor, torch::Tensor> ActorImpl::Act(const torch::Tensor& obs, bool deterministic,
                                                       c10::optional<at::Generator> gen) {
  const torch::Tensor f = trunk->forward(obs);
  std::vector<torch::Tensor> parts;
  torch::Tensor log_prob = torch::zeros({obs.size(0)});
  for (size_t k = 0; k < heads.size(); ++k) {
    const torch::Tensor out = outputs[k]->as<torch::nn::Linear>()->forward(f);
    if (heads[k].kind == HeadKind::kGaussian) {
      torch::Tensor a = out;
      if (!deterministic) {
        const torch::Tensor std = torch::exp(log_stds[k]).expand_as(out);
        a = at::normal(out, std, gen);
      }
      log_prob = log_prob + GaussianLogProb(a, out, log_stds[k]);
      parts.push_back(a);
    } else {
      const torch::Tensor logp = torch::log_softmax(out, -1);
      torch::Tensor idx = deterministic ? logp.argmax(-1, true)
                                        : at::multinomial(logp.exp(), 1, true, gen);
      log_prob = log_prob + logp.gather(-1, idx).squeeze(-1);
      parts.push_back(idx.to(torch::kFloat32));
    }
  }
  return {torch::cat(parts, -1), log_prob};
}

ActionEval ActorImpl::Evaluate(const torch::Tensor& obs, const torch::Tensor& actions) {
  const torch::Tensor f = trunk->forward(obs);
  const int64_t b = obs.size(0);
  torch::Tensor log_prob = torch::zeros({b});
  torch::Tensor entropy = torch::zeros({b});
  int64_t col = 0;
  for (size_t k = 0; k < heads.size(); ++k) {
    const torch::Tensor out = outputs[k]->as<torch::nn::Linear>()->forward(f);
    if (heads[k].kind == HeadKind::kGaussian) {
      const torch::Tensor a = actions.narrow(1, col, heads[k].size);
      log_prob = log_prob + GaussianLogProb(a, out, log_stds[k]);
      entropy = entropy + GaussianEntropy(log_stds[k], b);
      col += heads[k].size;
    } else {
      const torch::Tensor logp = torch::log_softmax(out, -1);
      const torch::Tensor idx = actions.narrow(1, col, 1).to(torch::kLong);
      log_prob = log_prob + logp.gather(-1, idx).squeeze(-1);
      entropy = entropy - (logp.exp() * logp).sum(-1);
      col += 1;
    }
  }
  return {log_prob, entropy};
}

CriticImpl::CriticImpl(int in_dim, const MlpConfig& config) {
  trunk = register_module("trunk", MlpTrunk(in_dim, config));
  value = register_module("value", torch::nn::Linear(config.hidden, 1));
  InitLinear(value, 1.0);
}

torch::Tensor CriticImpl::forward(torch::Tensor x) {
  return value->forward(trunk->forward(x)).squeeze(-1);
}

void SetComputeThreads(int n) {
  if (n < 1) throw std::invalid_argument("compute threads must be >= 1, got " + std::to_string(n));
  torch::set_num_threads(n);
  // looked up at run time: LibTorch may be linked against another BLAS, which keeps its own
  using SetThreads = void (*)(int);
  if (void* f = dlsym(RTLD_DEFAULT, "openblas_set_num_threads")) reinterpret_cast<SetThreads>(f)(n);
}

std::vector<float> FlattenParameters(torch::nn::Module& module) {
  torch::NoGradGuard no_grad;
  std::vector<float> flat;
  for (const torch::Tensor& p : module.parameters()) {
    const torch::Tensor c = p.detach().to(torch::kFloat32).contiguous().view(-1);
    flat.insert(flat.end(), c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  }
  return flat;
}

void LoadFlatParameters(torch::nn::Module& module, const std::vector<float>& flat) {
  torch::NoGradGuard no_grad;
  int64_t total = 0;
  for (const torch::Tensor& p : module.parameters()) total += p.numel();
  if (total != static_cast<int64_t>(flat.size())) {
    throw std::invalid_argument("weights have " + std::to_string(flat.size()) +
                                " values, the network needs " + std::to_string(total));
  }
  int64_t off = 0;
  for (torch::Tensor p : module.parameters()) {
    const int64_t n = p.numel();
    p.copy_(torch::from_blob(const_cast<float*>(flat.data() + off), {n}, torch::kFloat32).view_as(p));
    off += n;
  }
}

}  // namespace macmappo::common
