#include "learner/nets/dense_blocks.h"

#include <mutex>
#include <stdexcept>
#include <string>

namespace macmappo::learner {
namespace {

std::atomic<bool> g_block_kernels{true};

void InitXsmm() {
  static std::once_flag once;
  std::call_once(once, [] { libxsmm_init(); });
}

__attribute__((target("avx"))) void ZeroUpperAvx() { __builtin_ia32_vzeroupper(); }
const bool kHasAvx = __builtin_cpu_supports("avx");

}  // namespace

std::atomic<bool> g_time_blocks{false};
std::atomic<double> g_matmul_s{0.0}, g_rows_s{0.0};

BlockKernels KernelsFor(int64_t o, int64_t k, int64_t n) {
  InitXsmm();
  BlockKernels ks;
  const float one = 1.0f, zero = 0.0f;
  const int plain = LIBXSMM_GEMM_FLAG_NONE, trans_b = LIBXSMM_GEMM_FLAG_TRANS_B;
  const libxsmm_blasint O = o, K = k, N = n;
  ks.z = libxsmm_smmdispatch(O, N, K, &O, &K, &O, &one, &zero, &plain, nullptr);
  ks.gx = libxsmm_smmdispatch(K, N, O, &K, &O, &K, &one, &zero, &plain, nullptr);
  ks.gw = libxsmm_smmdispatch(O, K, N, &O, &K, &O, &one, &one, &trans_b, nullptr);
  return ks;
}

// Whether libxsmm has the block kernels for this layer (and there are rows to compute).
bool BlockKernelsFor(const torch::Tensor& x, const torch::Tensor& weight) {
  const int64_t rows = x.size(-2), o = weight.size(-2), k = weight.size(-1);
  return g_block_kernels.load(std::memory_order_relaxed) && rows > 0 && Complete(KernelsFor(o, k, kBlock)) && (rows % kBlock == 0 || Complete(KernelsFor(o, k, rows % kBlock)));
}

void ZeroUpper() {
  if (kHasAvx) ZeroUpperAvx();
}

void CheckDenseShapes(const char* op, const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                      const std::vector<torch::Tensor>& affine) {
  const bool grouped = weight.dim() == 3;
  bool fits = x.scalar_type() == torch::kFloat32 && weight.scalar_type() == torch::kFloat32 &&
              bias.scalar_type() == torch::kFloat32 && (weight.dim() == 2 || grouped) && x.dim() == weight.dim() &&
              (!grouped || x.size(0) == weight.size(0)) && x.size(-1) == weight.size(-1) &&
              bias.sizes() == weight.sizes().slice(0, weight.dim() - 1) && x.device().is_cpu();
  std::string names;
  for (const torch::Tensor& t : affine) {
    fits = fits && t.sizes() == bias.sizes() && t.scalar_type() == torch::kFloat32;
    names += ", " + c10::str(t.sizes());
  }
  if (!fits) {
    throw std::invalid_argument(std::string(op) + ": x " + c10::str(x.sizes()) + " with weight " +
                                c10::str(weight.sizes()) + ", bias " + c10::str(bias.sizes()) + names +
                                " (float32 on the CPU; x [R, K] with weight [O, K], or x [G, R, K] with weight "
                                "[G, O, K]; bias" + (affine.empty() ? "" : ", w, b") + " [O] or [G, O])");
  }
}

void TimeBlocks(bool on) { g_time_blocks.store(on, std::memory_order_relaxed); }

BlockTimes TakeBlockTimes() {
  return {g_matmul_s.exchange(0.0, std::memory_order_relaxed),
          g_rows_s.exchange(0.0, std::memory_order_relaxed)};
}

void UseBlockKernels(bool on) { g_block_kernels.store(on, std::memory_order_relaxed); }

}  // namespace macmappo::learner
