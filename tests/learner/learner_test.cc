// PPO loss pieces on tiny tensors; checkpoint round trip.
#include "learner/learner.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "actor/worker/rollout_worker.h"
#include "learner/checkpoint.h"
#include "learner/ppo_loss.h"

namespace macmappo::learner {
namespace {

namespace fs = std::filesystem;
constexpr double kTol = 1e-6;  // float32

TEST(PpoLossTest, ClippedSurrogateByHand) {
  // ratios e^{0.5} = 1.6487 (clipped to 1.2 for A > 0) and e^{-0.5} = 0.6065 (clipped to 0.8,
  // but min() keeps the unclipped 0.6065 * -1 ... for A < 0 the clipped -0.8 is smaller)
  const torch::Tensor new_lp = torch::tensor({0.5f, -0.5f});
  const torch::Tensor old_lp = torch::tensor({0.0f, 0.0f});
  const torch::Tensor adv = torch::tensor({2.0f, -1.0f});
  const PolicyLossTerms t = PolicyLoss(new_lp, old_lp, adv, 0.2);
  // min(1.6487*2, 1.2*2) = 2.4; min(0.6065*-1, 0.8*-1) = -0.8; loss = -(2.4 - 0.8)/2
  EXPECT_NEAR(t.loss.item<double>(), -0.8, kTol);
  EXPECT_NEAR(t.approx_kl.item<double>(), 0.0, kTol);
  EXPECT_NEAR(t.clip_fraction.item<double>(), 1.0, kTol);
}

TEST(PpoLossTest, HuberAndClippedValueLossByHand) {
  const torch::Tensor e = torch::tensor({0.5f, -3.0f, 20.0f});
  const torch::Tensor h = Huber(e, 10.0);
  EXPECT_NEAR(h[0].item<double>(), 0.125, kTol);
  EXPECT_NEAR(h[1].item<double>(), 4.5, kTol);
  EXPECT_NEAR(h[2].item<double>(), 10.0 * (20.0 - 5.0), kTol);
  // v moves 1.0 from old 0.0 toward target 2.0; clipped prediction 0.2 has the larger loss
  const torch::Tensor v = torch::tensor({1.0f});
  const torch::Tensor old = torch::tensor({0.0f});
  const torch::Tensor target = torch::tensor({2.0f});
  EXPECT_NEAR(ValueLoss(v, old, target, 0.2, true, true, 10.0).item<double>(), 0.5 * 1.8 * 1.8, kTol);
  EXPECT_NEAR(ValueLoss(v, old, target, 0.2, false, true, 10.0).item<double>(), 0.5, kTol);
  EXPECT_NEAR(ValueLoss(v, old, target, 0.2, false, false, 10.0).item<double>(), 0.5, kTol);
}

// A learner that has done a few updates on simple_spread.
struct Trained {
  std::unique_ptr<actor::RolloutWorker> worker;
  std::unique_ptr<Learner> learner;
};

Trained TrainSome(int updates, uint64_t seed) {
  Trained t;
  actor::env::ScenarioParams p = actor::env::ResolveScenarioParams("simple_spread", {});
  LearnerConfig lc;
  lc.batch_size = 500;
  lc.ppo.ppo_epochs = 2;
  lc.seed = seed;
  actor::WorkerConfig wc;
  wc.num_envs = 4;
  t.worker = std::make_unique<actor::RolloutWorker>("simple_spread", p, actor::macro::MacroConfig{}, wc, lc.policy);
  t.learner = std::make_unique<Learner>(t.worker->task(), lc);
  std::vector<actor::FinishedEpisode> eps;
  while (t.learner->counters().updates < updates) {
    eps.clear();
    t.worker->Step(eps);
    for (const auto& e : eps) t.learner->AddEpisode(e.transitions, e.stats.length);
    if (t.learner->ReadyToUpdate()) {
      t.learner->Update();
      t.worker->LoadWeights(t.learner->ExportWeights());
    }
  }
  return t;
}

TEST(CheckpointTest, RoundTripRestoresParametersOptimizerStateAndCounters) {
  const fs::path dir = fs::temp_directory_path() / ("ckpt_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Trained a = TrainSome(2, 1);
  const std::string path = WriteCheckpoint(*a.learner, dir.string(), 2);
  EXPECT_EQ(VerifyCheckpoint(path), "");
  EXPECT_EQ(ResolveCheckpoint(dir.string()), path);

  // a fresh learner with other weights, then loaded
  Trained b = TrainSome(1, 77);
  b.learner->LoadFrom(path);
  EXPECT_EQ(b.learner->counters().updates, a.learner->counters().updates);
  EXPECT_EQ(b.learner->counters().env_steps, a.learner->counters().env_steps);
  EXPECT_EQ(b.learner->counters().version, a.learner->counters().version);
  EXPECT_EQ(b.learner->counters().episodes, a.learner->counters().episodes);
  EXPECT_EQ(b.learner->ExportWeights().params, a.learner->ExportWeights().params);

  // identical state: the same next update on the same data gives identical weights
  std::vector<actor::FinishedEpisode> eps;
  while (!a.learner->ReadyToUpdate()) {
    eps.clear();
    a.worker->Step(eps);
    for (const auto& e : eps) {
      a.learner->AddEpisode(e.transitions, e.stats.length);
      b.learner->AddEpisode(e.transitions, e.stats.length);
    }
  }
  const UpdateStats sa = a.learner->Update();
  const UpdateStats sb = b.learner->Update();
  EXPECT_EQ(sa.policy_loss, sb.policy_loss);
  EXPECT_EQ(sa.value_loss, sb.value_loss);
  EXPECT_EQ(b.learner->ExportWeights().params, a.learner->ExportWeights().params)
      << "optimizer moments, ValueNorm and RNG were restored";
  fs::remove_all(dir);
}

TEST(CheckpointTest, TornCheckpointsAreNeverLoadedAndOldOnesArePruned) {
  const fs::path dir = fs::temp_directory_path() / ("ckpt_torn_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  Trained a = TrainSome(1, 3);
  const std::string first = WriteCheckpoint(*a.learner, dir.string(), 2);
  // a newer checkpoint whose model file was cut short by a crash
  const fs::path torn = dir / "ckpt_99999999";
  fs::copy(first, torn);
  fs::resize_file(torn / "model.pt", 100);
  EXPECT_NE(VerifyCheckpoint(torn.string()), "");
  EXPECT_EQ(ResolveCheckpoint(dir.string()), first) << "the torn newer one is skipped";
  EXPECT_THROW(a.learner->LoadFrom(torn.string()), std::runtime_error);
  fs::remove_all(torn);
  // keep=2 prunes the oldest
  Trained b = TrainSome(3, 3);
  WriteCheckpoint(*b.learner, dir.string(), 2);
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.is_directory() ? 1 : 0;
  EXPECT_EQ(n, 2);
  fs::remove_all(dir);
}

TEST(LearnerTest, StaleEpisodesAreDroppedAndCounted) {
  Trained a = TrainSome(0, 4);
  LearnerConfig lc;
  lc.max_policy_lag = 0;
  Learner l(a.worker->task(), lc);
  std::vector<actor::FinishedEpisode> eps;
  while (eps.empty()) a.worker->Step(eps);
  std::vector<common::MacroTransition> ts = eps[0].transitions;
  for (auto& t : ts) t.policy_version = -1;  // one version behind
  EXPECT_EQ(l.AddEpisode(ts, 25), 0);
  EXPECT_EQ(l.counters().dropped_stale, static_cast<int64_t>(ts.size()));
  ts[0].obs.pop_back();
  EXPECT_THROW(l.AddEpisode(ts, 25), std::invalid_argument);
}

}  // namespace
}  // namespace macmappo::learner
