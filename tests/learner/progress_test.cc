// The progress line's figures (learner/progress.h): the ETA as a user reads it, rates over the
// sliding window, and the line itself.
#include "learner/progress.h"

#include <gtest/gtest.h>

#include <cmath>

namespace macmappo::learner {
namespace {

TEST(ProgressTest, TheEtaReadsAsHoursMinutesAndSeconds) {
  EXPECT_EQ(FormatEta(3725.0), "1:02:05");
  EXPECT_EQ(FormatEta(16.4087), "0:16");
  EXPECT_EQ(FormatEta(59.6), "1:00") << "rounded to the second";
  EXPECT_EQ(FormatEta(36000.0), "10:00:00");
  EXPECT_EQ(FormatEta(std::nan("")), "?");
  EXPECT_EQ(FormatEta(-1.0), "?");
}

TEST(ProgressTest, RatesAreOverTheWindowAskedFor) {
  RateWindow w;
  w.Add(0.0, 0);
  w.Add(50.0, 5000);
  w.Add(55.0, 6000);
  w.Add(60.0, 8000);
  EXPECT_DOUBLE_EQ(w.Rate(60.0, 10.0), (8000.0 - 5000.0) / 10.0) << "from the oldest point within 10 s";
  EXPECT_DOUBLE_EQ(w.Rate(60.0, 60.0), 8000.0 / 60.0);
  RateWindow one;
  one.Add(1.0, 10);
  EXPECT_EQ(one.Rate(1.0, 10.0), 0.0) << "one point gives no rate";
}

TEST(ProgressTest, TheLineNamesTheUpdateTheFleetAndTheEta) {
  Progress p;
  p.stats.update = 12;
  p.env_steps_trained = 48000;
  p.rate_10s = 1000.4;
  p.fleet = 3;
  p.eta_s = 3725;
  p.eval_return = std::nan("");
  const std::string line = ProgressLine(p);
  EXPECT_EQ(line.rfind("update 12 | env steps 48000 (1000/s 10s", 0), 0u) << line;
  EXPECT_NE(line.find("eval  |"), std::string::npos) << "no evaluation yet: an empty figure: " << line;
  EXPECT_NE(line.find("| fleet 3 | ETA 1:02:05"), std::string::npos) << line;
  EXPECT_EQ(line.find("lambda"), std::string::npos) << "no constraint, no multiplier";
  p.constrained = true;
  p.stats.lagrange_multiplier = 0.25;
  EXPECT_NE(ProgressLine(p).find("lambda 0.250"), std::string::npos);
}

}  // namespace
}  // namespace macmappo::learner
