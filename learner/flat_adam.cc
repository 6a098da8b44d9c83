#include "learner/flat_adam.h"

#include <cmath>
#include <memory>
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
    offsets_.push_back(offsets_.back() + p.numel());
  }
  const int64_t n = offsets_.back();
  member_size_ = n / members_;
  if (members_ > 1) {
    member_of_ = torch::empty({n}, torch::kLong);
    for (size_t k = 0; k < params_.size(); ++k) {
      const int64_t len = (offsets_[k + 1] - offsets_[k]) / members_;
      for (int m = 0; m < members_; ++m) member_of_.narrow(0, offsets_[k] + m * len, len).fill_(m);
    }
  }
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

namespace {

const std::vector<torch::Tensor>& MemberParams(torch::optim::Adam& opt, size_t expect) {
  if (opt.param_groups().size() != 1 || opt.param_groups().front().params().size() != expect) {
    throw std::invalid_argument("FlatAdam: a member's optimizer needs one group of " + std::to_string(expect) +
                                " parameters");
  }
  return opt.param_groups().front().params();
}

}  // namespace

void FlatAdam::ExportMember(int m, torch::optim::Adam& opt) const {
  torch::NoGradGuard no_grad;
  const std::vector<torch::Tensor>& ps = MemberParams(opt, params_.size());
  for (size_t k = 0; k < ps.size(); ++k) {
    const auto slice = [&](const torch::Tensor& flat) { return MemberSlice(flat, k, m).view(ps[k].sizes()); };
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
    const auto slice = [&](const torch::Tensor& flat) { return MemberSlice(flat, k, m).view(ps[k].sizes()); };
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
  SyncStates();
}

torch::Tensor FlatAdam::MemberSlice(const torch::Tensor& flat, size_t k, int m) const {
  const int64_t len = (offsets_[k + 1] - offsets_[k]) / members_;
  return flat.narrow(0, offsets_[k] + m * len, len);
}

std::vector<double> FlatAdam::ClipMemberGradNorms(double max_norm) {
  torch::NoGradGuard no_grad;
  if (members_ == 1) return {ClipGradNorm(max_norm)};
  const torch::Tensor sq = torch::zeros({members_}).index_add_(0, member_of_, grad_ * grad_).to(torch::kFloat64);
  std::vector<double> out(static_cast<size_t>(members_));
  std::vector<double> coef(out.size(), 1.0);
  bool any = false;
  for (int m = 0; m < members_; ++m) {
    out[m] = std::sqrt(sq.data_ptr<double>()[m]);
    const double c = max_norm / (out[m] + 1e-6);
    if (c < 1.0) coef[m] = c, any = true;
  }
  if (any) ScaleMemberGrads(coef);
  return out;
}

void FlatAdam::ScaleMemberGrads(const std::vector<double>& scale) {
  torch::NoGradGuard no_grad;
  if (static_cast<int>(scale.size()) != members_) throw std::invalid_argument("FlatAdam: one scale per member");
  if (members_ == 1) {
    grad_.mul_(scale.front());
    return;
  }
  std::vector<float> s(scale.begin(), scale.end());
  grad_.mul_(torch::from_blob(s.data(), {members_}, torch::kFloat32).index_select(0, member_of_));
}

namespace {

// The Adam update of one flat slice at step count `step` (already incremented).
void AdamUpdate(const torch::optim::AdamOptions& o, int64_t step, torch::Tensor param, torch::Tensor grad,
                torch::Tensor exp_avg, torch::Tensor exp_avg_sq) {
  const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
  const double bias1 = 1.0 - std::pow(beta1, static_cast<double>(step));
  const double bias2 = 1.0 - std::pow(beta2, static_cast<double>(step));
  exp_avg.mul_(beta1).add_(grad, 1.0 - beta1);
  exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1.0 - beta2);
  const torch::Tensor denom = (exp_avg_sq.sqrt() / std::sqrt(bias2)).add_(o.eps());
  param.addcdiv_(exp_avg, denom, -o.lr() / bias1);
}

}  // namespace

void FlatAdam::Step() { StepMembers(std::vector<char>(static_cast<size_t>(members_), 1)); }

void FlatAdam::StepMembers(const std::vector<char>& active) {
  torch::NoGradGuard no_grad;
  if (static_cast<int>(active.size()) != members_) throw std::invalid_argument("FlatAdam: one flag per member");
  const torch::optim::AdamOptions& o = Options(opt_);
  bool all = true;
  for (int m = 0; m < members_; ++m) all = all && active[m] && steps_[m] == steps_[0];
  if (all) {  // the common case: every member at one step count, in whole-buffer ops
    for (int64_t& s : steps_) ++s;
    AdamUpdate(o, steps_[0], param_, grad_, exp_avg_, exp_avg_sq_);
  } else {
    for (int m = 0; m < members_; ++m) {
      if (!active[m]) continue;
      ++steps_[m];
      for (size_t k = 0; k < params_.size(); ++k) {
        AdamUpdate(o, steps_[m], MemberSlice(param_, k, m), MemberSlice(grad_, k, m), MemberSlice(exp_avg_, k, m),
                   MemberSlice(exp_avg_sq_, k, m));
      }
    }
  }
  SyncStates();
}

}  // namespace macmappo::learner
