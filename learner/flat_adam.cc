#include "learner/flat_adam.h"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>

#include "common/target_clones.h"

namespace macmappo::learner {
namespace {

// torch::optim's key of a parameter's state
std::string StateKey(const torch::Tensor& p) { return c10::guts::to_string(p.unsafeGetTensorImpl()); }

torch::optim::AdamOptions& Options(torch::optim::Adam& opt) {
  return static_cast<torch::optim::AdamOptions&>(opt.param_groups().front().options());
}

// The Adam update of n values, in one pass (in place of LibTorch's seven ops and their
// temporaries): torch::optim::Adam's arithmetic, in float as its kernels do, element by element.
MACMAPPO_TARGET_CLONES("arch=x86-64-v4", "arch=x86-64-v3", "default")
void AdamValues(float* __restrict p, const float* __restrict g, float* __restrict m, float* __restrict v, int64_t n,
                float beta1, float one_minus_beta1, float beta2, float one_minus_beta2, float sqrt_bias2, float eps,
                float step_size) {
#pragma omp simd
  for (int64_t i = 0; i < n; ++i) {
    const float mi = m[i] * beta1 + one_minus_beta1 * g[i];
    const float vi = v[i] * beta2 + one_minus_beta2 * g[i] * g[i];
    m[i] = mi;
    v[i] = vi;
    p[i] -= step_size * (mi / (std::sqrt(vi) / sqrt_bias2 + eps));
  }
}

// The Adam update of one flat slice at step count `step` (already incremented).
void AdamUpdate(const torch::optim::AdamOptions& o, int64_t step, torch::Tensor param, const torch::Tensor& grad,
                torch::Tensor exp_avg, torch::Tensor exp_avg_sq) {
  const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
  const double bias1 = 1.0 - std::pow(beta1, static_cast<double>(step));
  const double bias2 = 1.0 - std::pow(beta2, static_cast<double>(step));
  AdamValues(param.data_ptr<float>(), grad.data_ptr<float>(), exp_avg.data_ptr<float>(), exp_avg_sq.data_ptr<float>(),
             param.numel(), static_cast<float>(beta1), static_cast<float>(1.0 - beta1), static_cast<float>(beta2),
             static_cast<float>(1.0 - beta2), static_cast<float>(std::sqrt(bias2)), static_cast<float>(o.eps()),
             static_cast<float>(o.lr() / bias1));
}

const std::vector<torch::Tensor>& MemberParams(torch::optim::Adam& opt, size_t expect) {
  if (opt.param_groups().size() != 1 || opt.param_groups().front().params().size() != expect) {
    throw std::invalid_argument("FlatAdam: a member's optimizer needs one group of " + std::to_string(expect) +
                                " parameters");
  }
  return opt.param_groups().front().params();
}

}  // namespace

FlatAdam::FlatAdam(torch::optim::Adam& opt, int members) : opt_(opt), members_(members) {
  if (opt_.param_groups().size() != 1) throw std::invalid_argument("FlatAdam needs one parameter group");
  const torch::optim::AdamOptions& o = Options(opt_);
  if (o.weight_decay() != 0.0 || o.amsgrad()) throw std::invalid_argument("FlatAdam supports plain Adam only");
  if (members_ < 1) throw std::invalid_argument("FlatAdam needs at least one member, got " + std::to_string(members_));
  params_ = opt_.param_groups().front().params();
  offsets_.push_back(0);
  for (const torch::Tensor& p : params_) {
    if (members_ > 1 && (p.dim() < 1 || p.size(0) != members_)) {
      throw std::invalid_argument("FlatAdam: a parameter of shape " + c10::str(p.sizes()) + " is not stacked over " +
                                  std::to_string(members_) + " members");
    }
    offsets_.push_back(offsets_.back() + p.numel() / members_);
  }
  member_size_ = offsets_.back();
  const int64_t n = member_size_ * members_;
  param_ = torch::empty({n});
  grad_all_ = torch::zeros({n + members_});
  grad_ = grad_all_.narrow(0, 0, n);
  exp_avg_ = torch::zeros({n});
  exp_avg_sq_ = torch::zeros({n});
  steps_.assign(static_cast<size_t>(members_), 0);
  Link(false);
}

void FlatAdam::Link(bool copy_state) {
  torch::NoGradGuard no_grad;
  auto& state = opt_.state();
  states_.clear();
  for (size_t k = 0; k < params_.size(); ++k) {
    torch::Tensor& p = params_[k];
    const int64_t lo = offsets_[k], len = offsets_[k + 1] - offsets_[k];
    // member-major: [members, member_size] with this parameter's columns [lo, lo + len)
    const auto view = [&](const torch::Tensor& flat) {
      return flat.view({members_, member_size_}).narrow(1, lo, len).view(p.sizes());
    };
    view(param_).copy_(p.detach());
    p.set_data(view(param_));
    // an ensemble's gradients come in through SetMemberGrads (a step of some members beside one
    // of others shares no gradient tensor); one network's accumulate here
    if (members_ == 1) p.mutable_grad() = view(grad_);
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
  // one member: the optimizer's state (what checkpoints load) holds the step count
  if (members_ == 1 && !states_.empty()) steps_[0] = states_.front()->step();
}

void FlatAdam::Relink() { Link(true); }

void FlatAdam::SyncStates() {
  for (torch::optim::AdamParamState* s : states_) s->step(steps_.front());
}

void FlatAdam::set_steps(const std::vector<int64_t>& steps) {
  if (steps.size() != steps_.size()) {
    throw std::invalid_argument("FlatAdam: " + std::to_string(steps.size()) + " step counts for " +
                                std::to_string(steps_.size()) + " members");
  }
  steps_ = steps;
  SyncStates();
}

FlatAdam::Saved FlatAdam::Save() const {
  return Saved{param_.clone(), exp_avg_.clone(), exp_avg_sq_.clone(), steps_};
}

void FlatAdam::Restore(const Saved& s) {
  torch::NoGradGuard no_grad;
  param_.copy_(s.param);
  exp_avg_.copy_(s.exp_avg);
  exp_avg_sq_.copy_(s.exp_avg_sq);
  set_steps(s.steps);
}

void FlatAdam::ZeroGrad() { grad_.zero_(); }

double FlatAdam::ClipGradNorm(double max_norm) {
  torch::NoGradGuard no_grad;
  const double total = grad_.norm().item<double>();
  const double coef = max_norm / (total + 1e-6);
  if (coef < 1.0) grad_.mul_(coef);
  return total;
}

void FlatAdam::Step() { StepMembers(std::vector<char>(static_cast<size_t>(members_), 1)); }

int FlatAdam::RangeEnd(int lo, int n) const {
  const int hi = n < 0 ? members_ : lo + n;
  if (lo < 0 || hi > members_ || hi < lo) {
    throw std::out_of_range("FlatAdam: members [" + std::to_string(lo) + ", " + std::to_string(hi) + ") of " +
                            std::to_string(members_));
  }
  return hi;
}

void FlatAdam::ZeroMemberGrads(int lo, int n) {
  const int hi = RangeEnd(lo, n);
  MemberGrads(lo, hi - lo).zero_();
}

void FlatAdam::SetMemberGrads(int lo, const std::vector<torch::Tensor>& grads) {
  torch::NoGradGuard no_grad;
  if (grads.size() != params_.size()) throw std::invalid_argument("FlatAdam: one gradient per parameter");
  const int n = grads.empty() ? 0 : static_cast<int>(grads.front().size(0));
  const int hi = RangeEnd(lo, n);
  const torch::Tensor g = MemberGrads(lo, hi - lo).view({hi - lo, member_size_});
  for (size_t k = 0; k < grads.size(); ++k) {
    const torch::Tensor dst = g.narrow(1, offsets_[k], offsets_[k + 1] - offsets_[k]);
    if (grads[k].defined()) {
      dst.copy_(grads[k].reshape({hi - lo, -1}));
    } else {
      dst.zero_();  // a parameter the loss does not reach
    }
  }
}

std::vector<double> FlatAdam::ClipMemberGradNorms(double max_norm, int lo, int n) {
  torch::NoGradGuard no_grad;
  const int hi = RangeEnd(lo, n);
  const torch::Tensor g = MemberGrads(lo, hi - lo).view({hi - lo, member_size_});
  const torch::Tensor norms = g.norm(2, 1).to(torch::kFloat64).contiguous();
  std::vector<double> out(norms.data_ptr<double>(), norms.data_ptr<double>() + (hi - lo));
  std::vector<double> coef(out.size(), 1.0);
  bool any = false;
  for (size_t j = 0; j < out.size(); ++j) {
    const double c = max_norm / (out[j] + 1e-6);
    if (c < 1.0) coef[j] = c, any = true;
  }
  if (any) ScaleMemberGrads(coef, lo);
  return out;
}

void FlatAdam::ScaleMemberGrads(const std::vector<double>& scale, int lo) {
  torch::NoGradGuard no_grad;
  const int n = static_cast<int>(scale.size());
  RangeEnd(lo, n);
  if (n == 1) {
    MemberGrads(lo, 1).mul_(scale.front());
    return;
  }
  std::vector<float> s(scale.begin(), scale.end());
  MemberGrads(lo, n).view({n, member_size_}).mul_(torch::from_blob(s.data(), {n, 1}, torch::kFloat32));
}

void FlatAdam::StepMembers(const std::vector<char>& active, int lo) {
  torch::NoGradGuard no_grad;
  const int n = static_cast<int>(active.size());
  RangeEnd(lo, n);
  const torch::optim::AdamOptions& o = Options(opt_);
  const auto range = [&](const torch::Tensor& t, int from, int count) {
    return t.narrow(0, from * member_size_, count * member_size_);
  };
  bool all = true;
  for (int j = 0; j < n; ++j) all = all && active[j] && steps_[lo + j] == steps_[lo];
  if (all && n > 0) {  // the common case: the range's members at one step count, in whole-range ops
    for (int j = 0; j < n; ++j) ++steps_[lo + j];
    AdamUpdate(o, steps_[lo], range(param_, lo, n), range(grad_, lo, n), range(exp_avg_, lo, n),
               range(exp_avg_sq_, lo, n));
  } else {
    for (int j = 0; j < n; ++j) {
      if (!active[j]) continue;
      const int m = lo + j;
      AdamUpdate(o, ++steps_[m], range(param_, m, 1), range(grad_, m, 1), range(exp_avg_, m, 1), range(exp_avg_sq_, m, 1));
    }
  }
  if (members_ == 1) SyncStates();
}

void FlatAdam::ExportMember(int m, torch::optim::Adam& opt) const {
  torch::NoGradGuard no_grad;
  const std::vector<torch::Tensor>& ps = MemberParams(opt, params_.size());
  for (size_t k = 0; k < ps.size(); ++k) {
    const auto slice = [&](const torch::Tensor& flat) {
      return flat.narrow(0, m * member_size_ + offsets_[k], offsets_[k + 1] - offsets_[k]).view(ps[k].sizes());
    };
    torch::Tensor p = ps[k];
    p.copy_(slice(param_));
    auto st = std::make_unique<torch::optim::AdamParamState>();
    st->step(steps_.at(static_cast<size_t>(m)));
    st->exp_avg(slice(exp_avg_).clone());
    st->exp_avg_sq(slice(exp_avg_sq_).clone());
    opt.state()[StateKey(p)] = std::move(st);
  }
}

void FlatAdam::ImportMember(int m, torch::optim::Adam& opt) {
  torch::NoGradGuard no_grad;
  const std::vector<torch::Tensor>& ps = MemberParams(opt, params_.size());
  int64_t step = 0;
  for (size_t k = 0; k < ps.size(); ++k) {
    const auto slice = [&](const torch::Tensor& flat) {
      return flat.narrow(0, m * member_size_ + offsets_[k], offsets_[k + 1] - offsets_[k]).view(ps[k].sizes());
    };
    slice(param_).copy_(ps[k]);
    const auto it = opt.state().find(StateKey(ps[k]));
    const auto* st = it == opt.state().end() ? nullptr : static_cast<const torch::optim::AdamParamState*>(it->second.get());
    if (st != nullptr && st->exp_avg().defined()) {
      slice(exp_avg_).copy_(st->exp_avg());
      slice(exp_avg_sq_).copy_(st->exp_avg_sq());
      step = st->step();
    } else {
      slice(exp_avg_).zero_();
      slice(exp_avg_sq_).zero_();
    }
  }
  steps_.at(static_cast<size_t>(m)) = step;
  if (members_ == 1) SyncStates();
}

}  // namespace macmappo::learner
