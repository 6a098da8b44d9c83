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

// MPE's dynamics on one axis (SPEC §2.4): the position moves with the old velocity, then the
// velocity is damped and the force added. Returns the steps until the agent is on `target` at rest.
struct Axis1D {
  double x = 0.0, v = 0.0;
  void Step(double a, const AgentDynamics& dyn) {
    x += dyn.dt_s * v;
    v = v * (1.0 - dyn.damping) + dyn.sensitivity * a / dyn.mass * dyn.dt_s;
  }
};

double CommandX(const Controller& c, const Axis1D& s, double target, const AgentDynamics& dyn) {
  const PrimitiveMove m = c.Act(Vec2{target, 0}, Vec2{s.x, 0}, Vec2{s.v, 0}, 0, dyn, {});
  EXPECT_TRUE(m.continuous);
  return m.box[2] - m.box[1];
}

TEST(MinTimeControllerTest, StoppingDistanceByHandAndItsInverse) {
  const AgentDynamics dyn;  // k = 0.75, c = dt * 5 / 1 = 0.5, dt = 0.1
  // w = 0.5 <= c / k: one fractional brake stops it after moving dt w
  EXPECT_DOUBLE_EQ(MinTimeController::StoppingDistance(0.5, dyn), 0.05);
  // w = 1: moves 0.1, brakes to 0.75 - 0.5 = 0.25, moves 0.025, a fractional brake stops it
  EXPECT_DOUBLE_EQ(MinTimeController::StoppingDistance(1.0, dyn), 0.125);
  // w = 2: 0.2, then 1.0 (0.1), then 0.25 (0.025), then stop
  EXPECT_DOUBLE_EQ(MinTimeController::StoppingDistance(2.0, dyn), 0.325);
  EXPECT_DOUBLE_EQ(MinTimeController::StoppingDistance(-2.0, dyn), -0.325);
  EXPECT_NEAR(MinTimeController::StoppingVelocity(0.125, dyn), 1.0, 1e-12);
  EXPECT_NEAR(MinTimeController::StoppingVelocity(-0.325, dyn), -2.0, 1e-12);
  EXPECT_EQ(MinTimeController::StoppingVelocity(0.0, dyn), 0.0);
  for (double d = -3.0; d <= 3.0; d += 0.0137) {
    const double w = MinTimeController::StoppingVelocity(d, dyn);
    EXPECT_NEAR(MinTimeController::StoppingDistance(w, dyn), d, 1e-12) << d;
  }
}

TEST(MinTimeControllerTest, ArrivesAtRestOnTheTargetWithoutOvershootAndSoonerThanPd) {
  const AgentDynamics dyn;
  const MinTimeController fast;
  const PdContinuousController pd(3.0, 1.0);
  for (const double target : {0.03, 0.3, 1.0, -1.7}) {
    Axis1D s;
    int arrived = -1;
    for (int t = 0; t < 60; ++t) {
      s.Step(CommandX(fast, s, target, dyn), dyn);
      // never past the target
      EXPECT_LE(s.x * (target > 0 ? 1 : -1), std::abs(target) + 1e-12) << target << " step " << t;
      if (arrived < 0 && std::abs(s.x - target) < 1e-9 && std::abs(s.v) < 1e-9) arrived = t + 1;
      if (arrived >= 0) {  // and it stays there
        EXPECT_NEAR(s.x, target, 1e-9) << target;
        EXPECT_NEAR(s.v, 0.0, 1e-9) << target;
      }
    }
    ASSERT_GT(arrived, 0) << target;
    // a lower bound: with full force every step it cannot cover the distance sooner
    Axis1D bound;
    int reach = 0;
    while (std::abs(bound.x) < std::abs(target)) {
      bound.Step(1.0, dyn);
      ++reach;
    }
    EXPECT_GE(arrived, reach) << target;
    // the PD loop is not within 0.01 and at rest by then
    Axis1D p;
    for (int t = 0; t < arrived; ++t) p.Step(CommandX(pd, p, target, dyn), dyn);
    EXPECT_GT(std::abs(p.x - target) + std::abs(p.v) * dyn.dt_s, 0.01) << target;
    if (target == 0.03) {
      // within c dt of the target from rest: two steps, 0.03 / (c dt) = 0.6, then the brake
      EXPECT_EQ(arrived, 2);
      Axis1D first;
      EXPECT_NEAR(CommandX(fast, first, target, dyn), 0.6, 1e-12);
    }
  }
}

TEST(MinTimeControllerTest, FullForceFarAwayAndAvoidancePushes) {
  const AgentDynamics dyn;
  const MinTimeController plain;
  PrimitiveMove m = plain.Act(Vec2{2, -2}, Vec2{0, 0}, Vec2{}, 0, dyn, {});
  EXPECT_EQ(m.box[2], 1.0);  // +x at full force
  EXPECT_EQ(m.box[3], 1.0);  // -y at full force
  EXPECT_EQ(m.box[1], 0.0);
  EXPECT_EQ(m.box[4], 0.0);
  // on the target at rest: nothing
  m = plain.Act(Vec2{0.5, 0.5}, Vec2{0.5, 0.5}, Vec2{}, 0, dyn, {});
  for (double b : m.box) EXPECT_EQ(b, 0.0);
  // a neighbour 0.1 to its right (contact 0.3, radius 0.2): depth 0.4 - 0.1, push 2 * 0.3 / 0.2 = 3
  // to the left on top of nothing, clipped to -1
  const MinTimeController avoiding(0.2, 2.0);
  const Neighbor n{Vec2{0.6, 0.5}, Vec2{}, 0.3};
  m = avoiding.Act(Vec2{0.5, 0.5}, Vec2{0.5, 0.5}, Vec2{}, 0, dyn, std::span<const Neighbor>(&n, 1));
  EXPECT_EQ(m.box[1], 1.0);
  EXPECT_EQ(m.box[2], 0.0);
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
                                           ControllerKind::kPdContinuous, ControllerKind::kMinTime),
                         [](const auto& info) { return std::string(ControllerName(info.param)); });

}  // namespace
}  // namespace macmappo::actor::macro
