// Adam over one contiguous buffer per network: the parameters, their gradients and both Adam
// moments of a torch::optim::Adam are re-pointed into flat buffers, so zeroing, gradient clipping
// and the Adam step are a few whole-buffer ops instead of several per parameter tensor (the
// networks here have 12-13 small tensors each, and per-op overhead dominated those phases).
#pragma once

#include <torch/torch.h>

#include <vector>

namespace macmappo::learner {

class FlatAdam {
 public:
  // `opt` (one parameter group, no weight decay, no amsgrad; else std::invalid_argument) keeps
  // its per-parameter state objects, now views of the flat moments, so saving and loading it
  // works as before; it must outlive this object. Call before its first step.
  explicit FlatAdam(torch::optim::Adam& opt);

  void ZeroGrad();
  // Scales the gradients so their global 2-norm is at most `max_norm` (as
  // torch::nn::utils::clip_grad_norm_); returns the norm before scaling.
  double ClipGradNorm(double max_norm);
  // One Adam step (the formulas of torch::optim::Adam, with the group's current lr), and every
  // parameter's step count + 1.
  void Step();
  // After the parameters were loaded (Module::load replaces their storage) and the optimizer's
  // state was loaded: copies both into the flat buffers and re-points them.
  void Relink();

  // The gradient buffer with one slot more at its end, for a learner group's weighted average:
  // [gradients..., weight] all-reduced as one tensor (learner.cc).
  torch::Tensor& grad_with_weight() { return grad_all_; }
  torch::Tensor& grad() { return grad_; }
  // The flat parameters and both moments (a group's rank 0 broadcasts them), and the step count.
  std::vector<torch::Tensor*> state_buffers() { return {&param_, &exp_avg_, &exp_avg_sq_}; }
  int64_t step() const;
  void set_step(int64_t step);

  // A copy of the parameters, moments and step count, and its restoration (a learner group puts
  // an update back when a rank is lost in the middle of it).
  struct Saved {
    torch::Tensor param, exp_avg, exp_avg_sq;
    int64_t step = 0;
  };
  Saved Save() const;
  void Restore(const Saved& s);

 private:
  void Link(bool copy_state);

  torch::optim::Adam& opt_;
  std::vector<torch::Tensor> params_;
  std::vector<int64_t> offsets_;  // params_[k] is [offsets_[k], offsets_[k + 1])
  std::vector<torch::optim::AdamParamState*> states_;  // params_[k]'s state in opt_ (set by Link)
  torch::Tensor param_, grad_all_, grad_, exp_avg_, exp_avg_sq_;  // grad_: grad_all_ but its last slot
};

}  // namespace macmappo::learner
