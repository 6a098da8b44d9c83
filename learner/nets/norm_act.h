// The activation a fused LayerNorm applies before it normalizes (act_norm.h's ops and
// norm_rows.h's row kernels); no LibTorch, so that the row kernels build without it.
#pragma once

namespace macmappo::learner {

enum class NormAct { kNone, kTanh, kRelu };

}  // namespace macmappo::learner
