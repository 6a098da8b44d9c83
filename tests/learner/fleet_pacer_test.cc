// FleetPacer against hand-computed grants: waves to whoever owes the least, only while the
// learner's pending data plus the live workers' unfinished grants fall short of the target.
#include "learner/fleet_pacer.h"

#include <gtest/gtest.h>

namespace macmappo::learner {
namespace {

using std::chrono::seconds;
const FleetPacer::Clock::time_point kT0{};

TEST(FleetPacerTest, OneWorkerIsGrantedWholeWavesUntilTheTargetIsCovered) {
  FleetPacer p;
  const uint32_t reg = p.Register(7, kT0);
  // target 1,000 env steps, waves of 400: three waves (1,200) cover it
  EXPECT_TRUE(p.Grant(0, 1000, 400, kT0));
  EXPECT_EQ(p.granted(7), 1200);
  EXPECT_EQ(p.registration(7), reg);
  EXPECT_FALSE(p.Grant(0, 1000, 400, kT0)) << "nothing changed: no new grant";
  // 400 arrived and wait in the learner: pending 400 + owed 800 still cover 1,000
  p.Received(7, 400);
  EXPECT_FALSE(p.Grant(400, 1000, 400, kT0));
  // the learner trained on them (pending 0): owed 800 < 1,000, one more wave
  EXPECT_TRUE(p.Grant(0, 1000, 400, kT0));
  EXPECT_EQ(p.granted(7), 1600);
  EXPECT_EQ(p.Owed(kT0), 1200);
}

TEST(FleetPacerTest, WavesGoToTheWorkerThatOwesLeastTheLongestWaitingFirst) {
  FleetPacer p;
  p.Register(0, kT0);
  p.Register(1, kT0);
  EXPECT_TRUE(p.Grant(0, 1600, 400, kT0));
  EXPECT_EQ(p.granted(0), 800);
  EXPECT_EQ(p.granted(1), 800);
  // worker 1 handed in its 800 and the learner trained on them: it owes nothing, so both new
  // waves go to it (worker 0 still owes 800)
  p.Received(1, 800);
  EXPECT_TRUE(p.Grant(0, 1600, 400, kT0));
  EXPECT_EQ(p.granted(0), 800);
  EXPECT_EQ(p.granted(1), 1600);
}

TEST(FleetPacerTest, ASilentWorkerNoLongerHoldsTheOthersBackAndCountsAgainWhenHeard) {
  FleetPacer p(seconds(3));
  p.Register(0, kT0);
  p.Register(1, kT0);
  ASSERT_TRUE(p.Grant(0, 800, 400, kT0));
  ASSERT_EQ(p.granted(0), 400);
  ASSERT_EQ(p.granted(1), 400);
  // worker 0 stays silent past 3 s (killed, say); worker 1 keeps talking
  p.Seen(1, kT0 + seconds(4));
  EXPECT_EQ(p.live(kT0 + seconds(4)), 1);
  EXPECT_EQ(p.registered(), 2);
  EXPECT_EQ(p.Owed(kT0 + seconds(4)), 400) << "only the live worker's grant is counted";
  EXPECT_TRUE(p.Grant(0, 800, 400, kT0 + seconds(4)));
  EXPECT_EQ(p.granted(0), 400) << "no grant to a silent worker";
  EXPECT_EQ(p.granted(1), 800);
  // worker 0 speaks again: its old grant counts again
  p.Seen(0, kT0 + seconds(5));
  EXPECT_EQ(p.Owed(kT0 + seconds(5)), 1200);
}

TEST(FleetPacerTest, ALeavingWorkerDropsOutAndARegistrationStartsFromNothing) {
  FleetPacer p;
  const uint32_t first = p.Register(3, kT0);
  ASSERT_TRUE(p.Grant(0, 400, 400, kT0));
  p.Leave(3);
  EXPECT_TRUE(p.Grants().empty());
  EXPECT_EQ(p.granted(3), 0);
  EXPECT_FALSE(p.Grant(0, 400, 400, kT0)) << "nobody to grant to";
  // it comes back: a new registration, nothing granted or received yet
  const uint32_t second = p.Register(3, kT0 + seconds(1));
  EXPECT_NE(second, first);
  EXPECT_EQ(p.granted(3), 0);
  EXPECT_TRUE(p.Grant(0, 400, 400, kT0 + seconds(1)));
  const std::vector<common::WorkerGrant> g = p.Grants();
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].worker_id, 3);
  EXPECT_EQ(g[0].registration, second);
  EXPECT_EQ(g[0].env_steps, 400);
}

TEST(FleetPacerTest, AnOvershootIsNotOwedAndTheNextWaveStartsFromWhatArrived) {
  FleetPacer p;
  p.Register(0, kT0);
  ASSERT_TRUE(p.Grant(0, 400, 400, kT0));
  // episodes longer than the wave estimate: 600 arrived against a grant of 400
  p.Received(0, 600);
  EXPECT_EQ(p.Owed(kT0), 0);
  EXPECT_TRUE(p.Grant(0, 400, 400, kT0));
  EXPECT_EQ(p.granted(0), 1000);
}

TEST(FleetPacerTest, ManyWorkersShareATargetSmallerThanOneWaveEach) {
  FleetPacer p;
  for (int id = 0; id < 64; ++id) p.Register(id, kT0);
  // 64 workers, waves of 400, a batch of 3,200: eight workers roll out, the rest wait
  ASSERT_TRUE(p.Grant(0, 3200, 400, kT0));
  int granted = 0;
  for (const common::WorkerGrant& g : p.Grants()) granted += g.env_steps > 0 ? 1 : 0;
  EXPECT_EQ(granted, 8);
  EXPECT_EQ(p.Owed(kT0), 3200);
}

}  // namespace
}  // namespace macmappo::learner
