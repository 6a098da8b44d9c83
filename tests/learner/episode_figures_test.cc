// The episodes between two updates as a metrics row (learner/episode_figures.h), by hand.
#include "learner/episode_figures.h"

#include <gtest/gtest.h>

#include <cmath>

namespace macmappo::learner {
namespace {

common::EpisodeSummary Episode(std::vector<double> returns, int length, std::vector<int> macros) {
  common::EpisodeSummary s;
  s.returns = std::move(returns);
  s.costs = std::vector<double>(s.returns.size(), 1.0);
  s.length = length;
  s.macro_actions = std::move(macros);
  s.team_return = -1.0;
  s.collisions = 2;
  return s;
}

TEST(TrainingEpisodesTest, ARowHoldsTheMeansOfTheEpisodesSinceTheLastOne) {
  TrainingEpisodes t;
  UpdateRow row;
  t.Fill(row);
  EXPECT_TRUE(std::isnan(row.train_return)) << "no episode: no figure";
  t.Add(Episode({1.0, 3.0}, 25, {5, 5}));   // mean return 2, 10 macro-actions of 25 x 2 / 10 = 5 steps
  t.Add(Episode({-2.0, 0.0}, 50, {10, 15}));  // mean return -1, 25 macro-actions of 50 x 2 / 25 = 4 steps
  t.Fill(row);
  EXPECT_DOUBLE_EQ(row.train_return, 0.5);
  EXPECT_DOUBLE_EQ(row.team_return, -1.0);
  EXPECT_DOUBLE_EQ(row.cost, 1.0);
  EXPECT_DOUBLE_EQ(row.collisions, 2.0);
  EXPECT_DOUBLE_EQ(row.macro_actions, 17.5);
  EXPECT_DOUBLE_EQ(row.episode_length, 37.5);
  EXPECT_DOUBLE_EQ(row.macro_duration, 4.5);
  t.Clear();
  EXPECT_TRUE(std::isnan(t.MeanReturn()));
}

TEST(EvaluationRoundsTest, ARowLogsTheNewestRoundWithTheEnvStepsItsWeightsWereTrainedOn) {
  EvaluationRounds e(100, 40);  // rounds at 140, 240, ... episodes
  EXPECT_FALSE(e.MaybeStart(139, 1000));
  EXPECT_TRUE(e.MaybeStart(150, 2000));
  EXPECT_EQ(e.round(), 1u);
  common::EpisodeSummary s = Episode({4.0}, 25, {1});
  s.evaluation = true;
  s.eval_round = 1;
  e.Add(s);
  e.Settle();
  UpdateRow row;
  e.Fill(row);
  EXPECT_EQ(row.eval_return, 4.0);
  EXPECT_EQ(row.eval_env_steps, 2000);
  EXPECT_TRUE(row.eval_fresh);
  e.Fill(row);
  EXPECT_FALSE(row.eval_fresh) << "logged once";
  EXPECT_EQ(row.eval_return, 4.0) << "the latest evaluation stays in the row";
  // round 2 starts; a straggler of round 0 is dropped, round 2's episodes replace round 1's
  EXPECT_TRUE(e.MaybeStart(240, 3000));
  common::EpisodeSummary old = s;
  old.eval_round = 0;
  old.returns = {100.0};
  e.Add(old);
  s.eval_round = 2;
  s.returns = {6.0};
  e.Add(s);
  e.Settle();
  e.Fill(row);
  EXPECT_EQ(row.eval_return, 6.0);
  EXPECT_EQ(row.eval_env_steps, 3000);
  EvaluationRounds off(0, 0);
  EXPECT_FALSE(off.MaybeStart(1000000, 0)) << "every_episodes 0: no rounds";
}

}  // namespace
}  // namespace macmappo::learner
