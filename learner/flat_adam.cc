#include "learner/flat_adam.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace macmappo::learner {
namespace {

// torch::optim's key of a parameter's state
std::string StateKey(const torch::Tensor& p) { return c10::guts::to_string(p.unsafeGetTensorImpl()); }

torch::optim::AdamOptions& Options(torch::optim::Adam& opt) {
  return static_cast<torch::optim::AdamOptions&>(opt.param_groups().front().options());
}

}  // namespace

FlatAdam::FlatAdam(torch::optim::Adam& opt) : opt_(opt) {
  if (opt_.param_groups().size() != 1) throw std::invalid_argument("FlatAdam needs one parameter group");
  const torch::optim::AdamOptions& o = Options(opt_);
  if (o.weight_decay() != 0.0 || o.amsgrad()) throw std::invalid_argument("FlatAdam supports plain Adam only");
  params_ = opt_.param_groups().front().params();
  offsets_.push_back(0);
  for (const torch::Tensor& p : params_) offsets_.push_back(offsets_.back() + p.numel());
  const int64_t n = offsets_.back();
  param_ = torch::empty({n});
  grad_all_ = torch::zeros({n + 1});
  grad_ = grad_all_.narrow(0, 0, n);
  exp_avg_ = torch::zeros({n});
  exp_avg_sq_ = torch::zeros({n});
  Link(false);
}

void FlatAdam::Link(bool copy_state) {
  torch::NoGradGuard no_grad;
  auto& state = opt_.state();
  states_.clear();
  for (size_t k = 0; k < params_.size(); ++k) {
    torch::Tensor& p = params_[k];
    const int64_t lo = offsets_[k], len = offsets_[k + 1] - offsets_[k];
    const auto view = [&](const torch::Tensor& flat) { return flat.narrow(0, lo, len).view(p.sizes()); };
    view(param_).copy_(p.detach());
    p.set_data(view(param_));
    p.mutable_grad() = view(grad_);
    const std::string key = StateKey(p);
    auto it = state.find(key);
    if (it == state.end()) {
      auto s = std::make_unique<torch::optim::AdamParamState>();
      s->step(0);
      it = state.emplace(key, std::move(s)).first;
    }
    auto& s = static_cast<torch::optim::AdamParamState&>(*it->second);
    if (copy_state && s.exp_avg().defined()) {
      view(exp_avg_).copy_(s.exp_avg());
      view(exp_avg_sq_).copy_(s.exp_avg_sq());
    } else {
      view(exp_avg_).zero_();
      view(exp_avg_sq_).zero_();
    }
    s.exp_avg(view(exp_avg_));
    s.exp_avg_sq(view(exp_avg_sq_));
    states_.push_back(&s);
  }
}

void FlatAdam::Relink() { Link(true); }

int64_t FlatAdam::step() const { return states_.empty() ? 0 : states_.front()->step(); }

void FlatAdam::set_step(int64_t step) {
  for (torch::optim::AdamParamState* s : states_) s->step(step);
}

FlatAdam::Saved FlatAdam::Save() const {
  return Saved{param_.clone(), exp_avg_.clone(), exp_avg_sq_.clone(), step()};
}

void FlatAdam::Restore(const Saved& s) {
  torch::NoGradGuard no_grad;
  param_.copy_(s.param);
  exp_avg_.copy_(s.exp_avg);
  exp_avg_sq_.copy_(s.exp_avg_sq);
  set_step(s.step);
}

void FlatAdam::ZeroGrad() { grad_.zero_(); }

double FlatAdam::ClipGradNorm(double max_norm) {
  torch::NoGradGuard no_grad;
  const double total = grad_.norm().item<double>();
  const double coef = max_norm / (total + 1e-6);
  if (coef < 1.0) grad_.mul_(coef);
  return total;
}

void FlatAdam::Step() {
  torch::NoGradGuard no_grad;
  const torch::optim::AdamOptions& o = Options(opt_);
  int64_t step = 0;
  for (torch::optim::AdamParamState* s : states_) {
    s->step(s->step() + 1);
    step = s->step();
  }
  const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
  const double bias1 = 1.0 - std::pow(beta1, static_cast<double>(step));
  const double bias2 = 1.0 - std::pow(beta2, static_cast<double>(step));
  exp_avg_.mul_(beta1).add_(grad_, 1.0 - beta1);
  exp_avg_sq_.mul_(beta2).addcmul_(grad_, grad_, 1.0 - beta2);
  const torch::Tensor denom = (exp_avg_sq_.sqrt() / std::sqrt(bias2)).add_(o.eps());
  param_.addcdiv_(exp_avg_, denom, -o.lr() / bias1);
}

}  // namespace macmappo::learner
