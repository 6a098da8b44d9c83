// The fused activation + LayerNorm (common/nets/act_norm.h) against LibTorch's own ops: values
// and the gradients of z, w and b, for every activation, one affine group or several.
#include "common/nets/act_norm.h"

#include <gtest/gtest.h>

#include <string>

namespace macmappo::common {
namespace {

struct Case {
  NormAct act;
  int groups;
};

class ActLayerNormTest : public ::testing::TestWithParam<Case> {};

TEST_P(ActLayerNormTest, ValuesAndGradientsAreThoseOfTheSeparateOps) {
  const Case c = GetParam();
  torch::manual_seed(7 + c.groups);
  const int64_t rows = 13, h = 24;
  const auto leaf = [](torch::Tensor t) { return t.detach().requires_grad_(true); };
  const torch::Tensor z0 = 2.0 * torch::randn({c.groups, rows, h});
  const torch::Tensor w0 = 1.0 + 0.3 * torch::randn({c.groups, h}), b0 = 0.3 * torch::randn({c.groups, h});
  const torch::Tensor gy = torch::randn({c.groups, rows, h});
  // fused: one group ([H] affine) or several ([G, H])
  torch::Tensor z = leaf(z0.clone()), w = leaf(c.groups == 1 ? w0[0].clone() : w0.clone()),
                b = leaf(c.groups == 1 ? b0[0].clone() : b0.clone());
  const torch::Tensor y = ActLayerNorm(c.groups == 1 ? z.view({rows, h}) : z, w, b, c.act);
  y.backward(gy.view(y.sizes()));
  // reference: LibTorch's activation and layer_norm, group by group
  for (int g = 0; g < c.groups; ++g) {
    torch::Tensor zr = leaf(z0[g].clone()), wr = leaf(w0[g].clone()), br = leaf(b0[g].clone());
    const torch::Tensor a = c.act == NormAct::kTanh ? torch::tanh(zr) : c.act == NormAct::kRelu ? torch::relu(zr) : zr;
    const torch::Tensor yr = torch::layer_norm(a, {h}, wr, br, 1e-5);
    yr.backward(gy[g]);
    const torch::Tensor yg = c.groups == 1 ? y : y[g];
    EXPECT_LT((yg - yr).abs().max().item<double>(), 2e-5) << "values, group " << g;
    EXPECT_LT((z.grad()[g] - zr.grad()).abs().max().item<double>(), 2e-5) << "dz, group " << g;
    const torch::Tensor gw = c.groups == 1 ? w.grad() : w.grad()[g], gb = c.groups == 1 ? b.grad() : b.grad()[g];
    EXPECT_LT((gw - wr.grad()).abs().max().item<double>(), 2e-5) << "dw, group " << g;
    EXPECT_LT((gb - br.grad()).abs().max().item<double>(), 2e-5) << "db, group " << g;
  }
}

INSTANTIATE_TEST_SUITE_P(Acts, ActLayerNormTest,
                         ::testing::Values(Case{NormAct::kNone, 1}, Case{NormAct::kTanh, 1}, Case{NormAct::kRelu, 1},
                                           Case{NormAct::kNone, 3}, Case{NormAct::kTanh, 3}, Case{NormAct::kRelu, 3}),
                         [](const ::testing::TestParamInfo<Case>& i) {
                           const char* a = i.param.act == NormAct::kNone ? "none" : i.param.act == NormAct::kTanh ? "tanh" : "relu";
                           return std::string(a) + "_" + std::to_string(i.param.groups) + "_groups";
                         });

TEST(ActLayerNormShapeTest, ShapesThatDoNotFitAreRefused) {
  const torch::Tensor z = torch::randn({5, 8});
  EXPECT_THROW(ActLayerNorm(z, torch::ones({7}), torch::zeros({7}), NormAct::kTanh), std::invalid_argument);
  EXPECT_THROW(ActLayerNorm(z, torch::ones({2, 8}), torch::zeros({2, 8}), NormAct::kTanh), std::invalid_argument)
      << "2 groups do not divide 5 rows";
  EXPECT_THROW(ActLayerNorm(z.to(torch::kFloat64), torch::ones({8}), torch::zeros({8}), NormAct::kTanh),
               std::invalid_argument);
}

}  // namespace
}  // namespace macmappo::common
