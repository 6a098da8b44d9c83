#include "actor/macro/controller.h"

#include <gtest/gtest.h>

#include "actor/macro/macro_env.h"

namespace macmappo::actor::macro {
namespace {

TEST(AxisAlternatingControllerTest, AlternatesAxesAndSkipsFinishedOnes) {
  // a unit grid: every move changes the position by exactly one cell
  AxisAlternatingController c(0.5);
  AgentDynamics dyn;
  Vec2 pos{2, 2};
  const Vec2 target{3, 5};
  std::vector<int> moves;
  for (int step = 0; step < 6; ++step) {
    const int m = c.Act(target, pos, Vec2{}, step, dyn, {}).move;
    moves.push_back(m);
    if (m == 1) pos.x -= 1;
    if (m == 2) pos.x += 1;
    if (m == 3) pos.y -= 1;
    if (m == 4) pos.y += 1;
  }
  // RIGHT, UP, UP, UP, then no-op at the target
  EXPECT_EQ(moves, (std::vector<int>{2, 4, 4, 4, 0, 0}));
}

TEST(AxisAlternatingControllerTest, TurnsBackAfterOvershoot) {
  AxisAlternatingController c(0.1);
  EXPECT_EQ(c.Act(Vec2{0, 0}, Vec2{0.5, 0}, Vec2{}, 0, AgentDynamics{}, {}).move, 1);
  EXPECT_EQ(c.Act(Vec2{0, 0}, Vec2{-0.5, 0}, Vec2{}, 0, AgentDynamics{}, {}).move, 2);
  EXPECT_EQ(c.Act(Vec2{0, 0}, Vec2{0, -0.5}, Vec2{}, 0, AgentDynamics{}, {}).move, 4);
}

TEST(GreedyDiscreteControllerTest, BrakesWhenMovingTowardTheTargetFastEnough) {
  GreedyDiscreteController c;
  AgentDynamics dyn;
  // at rest, far left of the target: accelerate right
  EXPECT_EQ(c.Act(Vec2{1, 0}, Vec2{0, 0}, Vec2{}, 0, dyn, {}).move, 2);
  // fast toward a target just ahead: pushing away (-x) brakes best
  EXPECT_EQ(c.Act(Vec2{0.15, 0}, Vec2{0, 0}, Vec2{1.0, 0}, 0, dyn, {}).move, 1);
  // on target and at rest: no-op
  EXPECT_EQ(c.Act(Vec2{0, 0}, Vec2{0, 0}, Vec2{}, 0, dyn, {}).move, 0);
}

TEST(PdContinuousControllerTest, OutputIsClippedToTheActionBox) {
  PdContinuousController c(3.0, 1.0);
  const PrimitiveMove m = c.Act(Vec2{10, -10}, Vec2{0, 0}, Vec2{}, 0, AgentDynamics{}, {});
  EXPECT_TRUE(m.continuous);
  EXPECT_EQ(m.box[2], 1.0);
  EXPECT_EQ(m.box[1], 0.0);
  EXPECT_EQ(m.box[3], 1.0);
  EXPECT_EQ(m.box[4], 0.0);
}

TEST(PdContinuousControllerTest, AvoidancePushesAwayFromNeighborsWithinTheRadiusByHand) {
  // kp 3, kd 1; target (0.2, 0) from rest at the origin: u = (0.6, 0) before any push
  const PdContinuousController plain(3.0, 1.0);
  const PdContinuousController avoiding(3.0, 1.0, 0.2, 2.0);
  // ahead at d 0.4, contact 0.3: depth 0.1, push 2 * 0.1 / 0.2 = 1 along -x: u.x = -0.4.
  // above at d 0.45: depth 0.05, push 0.5 along -y. Beyond contact + radius (0.5): nothing.
  const std::vector<Neighbor> near = {{Vec2{0.4, 0.0}, Vec2{}, 0.3}, {Vec2{0.0, 0.45}, Vec2{}, 0.3}, {Vec2{-0.5, 0.0}, Vec2{}, 0.3}};
  const PrimitiveMove m = avoiding.Act(Vec2{0.2, 0}, Vec2{0, 0}, Vec2{}, 0, AgentDynamics{}, near);
  EXPECT_NEAR(m.box[1], 0.4, 1e-12);
  EXPECT_EQ(m.box[2], 0.0);
  EXPECT_NEAR(m.box[3], 0.5, 1e-12);
  EXPECT_EQ(m.box[4], 0.0);
  // without a radius, or without neighbors in range, it is the plain controller
  const PrimitiveMove p = plain.Act(Vec2{0.2, 0}, Vec2{0, 0}, Vec2{}, 0, AgentDynamics{}, near);
  EXPECT_NEAR(p.box[2], 0.6, 1e-12);
  EXPECT_EQ(p.box[1], 0.0);
  const std::vector<Neighbor> far = {{Vec2{0.5, 0.0}, Vec2{}, 0.3}};
  const PrimitiveMove f = avoiding.Act(Vec2{0.2, 0}, Vec2{0, 0}, Vec2{}, 0, AgentDynamics{}, far);
  for (int d = 0; d < 5; ++d) EXPECT_EQ(f.box[d], p.box[d]);
  // rest points: at 1 unit/s toward a neighbor 0.8 ahead, the agent would coast 0.1 / 0.25 = 0.4
  // further, to 0.4 from it: depth 0.1, push 1 back; at rest it ignores that neighbor
  const std::vector<Neighbor> ahead = {{Vec2{0.8, 0.0}, Vec2{}, 0.3}};
  const PrimitiveMove moving = avoiding.Act(Vec2{0.2, 0}, Vec2{0, 0}, Vec2{1.0, 0}, 0, AgentDynamics{}, ahead);
  // PD: 3 * 0.2 - 1 * 1 = -0.4; push -1: -1.4, clipped to -1
  EXPECT_EQ(moving.box[1], 1.0);
  const PrimitiveMove moving_plain = plain.Act(Vec2{0.2, 0}, Vec2{0, 0}, Vec2{1.0, 0}, 0, AgentDynamics{}, ahead);
  EXPECT_NEAR(moving_plain.box[1], 0.4, 1e-12);
  const PrimitiveMove resting = avoiding.Act(Vec2{0.2, 0}, Vec2{0, 0}, Vec2{}, 0, AgentDynamics{}, ahead);
  EXPECT_NEAR(resting.box[2], 0.6, 1e-12);
  // a neighbor on top of the agent: the full push along +x (then clipped)
  const std::vector<Neighbor> same = {{Vec2{0.0, 0.0}, Vec2{}, 0.3}};
  EXPECT_EQ(avoiding.Act(Vec2{0, 0}, Vec2{0, 0}, Vec2{}, 0, AgentDynamics{}, same).box[2], 1.0);
}

// Every controller reaches a reachable waypoint in simple (no collisions) within a step bound.
class ControllerReachTest : public ::testing::TestWithParam<ControllerKind> {};

TEST_P(ControllerReachTest, ReachesWaypointsWithinABound) {
  MacroConfig c;
  c.controller = GetParam();
  c.max_macro_steps = 1000;
  env::ScenarioParams p;
  p.max_cycles = 1000;
  constexpr int kStepBound = 60;  // 2 world units take ~20 steps at the ~1 unit/s cruise speed
  for (uint64_t seed = 0; seed < 20; ++seed) {
    MacroEnv e("simple", env::ResolveScenarioParams("simple", p), c, seed);
    const float tx = static_cast<float>((static_cast<int>(seed) % 5) * 0.4 - 0.8);
    const float ty = static_cast<float>((static_cast<int>(seed) % 3) * 0.7 - 0.7);
    e.SetAction(0, std::vector<float>{tx, ty});
    common::TransitionBatch out;
    e.Advance(out);
    ASSERT_EQ(out.size(), 1u);
    EXPECT_EQ(out[0].reason, common::EndReason::kReached) << ControllerName(GetParam()) << " seed " << seed;
    EXPECT_LE(out[0].duration, kStepBound) << ControllerName(GetParam()) << " seed " << seed;
  }
}

INSTANTIATE_TEST_SUITE_P(AllControllers, ControllerReachTest,
                         ::testing::Values(ControllerKind::kAxisAlternating,
                                           ControllerKind::kGreedyDiscrete,
                                           ControllerKind::kPdContinuous),
                         [](const auto& info) { return std::string(ControllerName(info.param)); });

}  // namespace
}  // namespace macmappo::actor::macro
