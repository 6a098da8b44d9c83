// Low-level controllers: turn a macro-action's target waypoint into one primitive action per
// step. Each is a pure function of (target, agent state, steps taken): no clock, no RNG, no state.
#pragma once

#include <memory>
#include <span>

#include "actor/env/world.h"
#include "actor/macro/macro_config.h"

namespace macmappo::actor::macro {

using env::Vec2;

// The agent's physical constants the controllers predict with (MPE dynamics, SPEC §2.4).
struct AgentDynamics {
  double sensitivity = 5.0;  // force per unit action (accel, else 5)
  double mass = 1.0;         // [kg]
  double max_speed = -1.0;   // [world units / s]; < 0: unclamped
  double dt_s = 0.1;         // [s]
  double damping = 0.25;     // velocity damping per step
};

// One primitive movement command. Discrete: `move` in 0..4 = no-op, -x, +x, -y, +y (SPEC §3).
// Continuous: `box` = [noop, -x, +x, -y, +y], each in [0, 1].
struct PrimitiveMove {
  bool continuous = false;
  int move = 0;
  double box[5] = {0, 0, 0, 0, 0};
};

// Another agent the moving agent could collide with (pd_continuous / min_time avoidance).
struct Neighbor {
  Vec2 pos;              // its position [world units]
  Vec2 vel;              // its velocity [world units / s]
  double contact = 0.0;  // the centre distance at which the two touch: the sum of the sizes
};

// A controller. Implementations are stateless and thread-compatible.
class Controller {
 public:
  virtual ~Controller() = default;
  // The command for this step toward `target`, given position `pos`, velocity `vel` and the
  // number of primitive steps this macro-action has already taken. `neighbors`: the other agents
  // it can collide with (only pd_continuous and min_time with avoidance look at them).
  virtual PrimitiveMove Act(const Vec2& target, const Vec2& pos, const Vec2& vel, int steps_taken,
                            const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const = 0;
};

// `axis_alternating` (the research's controller). MPE agents keep momentum, so the rule works on
// the rest point r = pos + vel * dt / damping, where the agent would stop if it coasted from now
// (sum of dt v (1 - damping)^k); at rest r = pos. With e = target - r and tolerance tol:
//   - an axis is "open" when |e_axis| > tol (strictly);
//   - on even steps_taken the x axis is preferred, on odd steps the y axis;
//   - the preferred axis moves if open, otherwise the other axis moves if open, otherwise no-op;
//   - the move is one unit toward the target on that axis: +x if e.x > 0, else -x (same for y).
// At overshoot (of the rest point) the sign of e flips, so the next move on that axis points back
// toward the target, which brakes; the macro-action's reach test (on the real position) and
// max_macro_steps end it.
// From (2, 2) toward (3, 5) on a unit grid (tol < 1) it moves +x, +y, +y, +y.
class AxisAlternatingController final : public Controller {
 public:
  // `axis_tolerance` >= 0 [world units].
  explicit AxisAlternatingController(double axis_tolerance) : tol_(axis_tolerance) {}
  PrimitiveMove Act(const Vec2& target, const Vec2& pos, const Vec2& vel, int steps_taken,
                    const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const override;

 private:
  double tol_;
};

// `greedy_discrete`: picks the discrete move (no-op first, so it can brake) that minimises the
// distance to the target one step ahead of the action's effect under MPE dynamics: with
// v' = clamp((1 - damping) v + dt sensitivity dir / mass), the predicted position is
// pos + dt v + dt v' (positions move with the old velocity, so an action shows after two
// steps). Ties go to the lower move index. Contact forces are not predicted.
class GreedyDiscreteController final : public Controller {
 public:
  PrimitiveMove Act(const Vec2& target, const Vec2& pos, const Vec2& vel, int steps_taken,
                    const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const override;
};

// `pd_continuous`: a = kp (target - pos) - kd vel per axis, clipped to [-1, 1], sent through the
// continuous action path as box = [0, max(0, -a.x), max(0, a.x), max(0, -a.y), max(0, a.y)].
// Avoidance (avoid_radius R > 0), on rest points (pos + vel dt / damping: where each agent would
// stop if it coasted from now; MPE agents keep momentum): every neighbor whose rest point is
// closer than its contact distance c + R to the agent's adds avoid_gain * (c + R - d) / R, along
// the unit vector from its rest point to the agent's (d: their distance; at d = 0 along +x), to
// the clipped a, which is then clipped again. The push grows linearly from 0 at clearance R to
// avoid_gain at contact. R = 0 (default) ignores the neighbors.
class PdContinuousController final : public Controller {
 public:
  PdContinuousController(double kp, double kd, double avoid_radius = 0.0, double avoid_gain = 0.0)
      : kp_(kp), kd_(kd), avoid_radius_(avoid_radius), avoid_gain_(avoid_gain) {}
  PrimitiveMove Act(const Vec2& target, const Vec2& pos, const Vec2& vel, int steps_taken,
                    const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const override;

 private:
  double kp_, kd_, avoid_radius_, avoid_gain_;
};

// `min_time`: per axis, full force toward the target and full braking so that the agent stops on
// it, as soon as MPE's dynamics allow (SPEC §2.4: x' = x + dt v, then v' = (1 - damping) v +
// dt sensitivity a / mass, |a| <= 1 per axis). With k = 1 - damping and c = dt sensitivity / mass,
// B(w) is the distance an agent moving at w >= 0 still travels if it brakes with a = -1 from the
// next step on, the last brake a fraction that leaves it at rest: B(w) = dt (w_0 + ... + w_m) with
// w_0 = w, w_{i+1} = k w_i - c, and m the first i with k w_i <= c (B(0) = 0; B is continuous and
// strictly increasing, odd-extended to w < 0). This step's position change dt v is fixed, so the
// velocity that stops exactly on the target is w* = B^-1(e - dt v) (e = target - pos), and the
// command is a = clip((w* - k v) / c, -1, 1): 1 far away, -1 on the braking curve, a fraction on
// the steps that join it. From rest at distance e <= c dt it arrives in two steps (a = e / (c dt),
// then the fraction that stops it). Axes are independent; the speed clamp (max_speed) and
// contact forces are not predicted, which the next step's command corrects. Avoidance
// (avoid_radius > 0) adds the pd_continuous push to a, then clips again.
class MinTimeController final : public Controller {
 public:
  explicit MinTimeController(double avoid_radius = 0.0, double avoid_gain = 0.0)
      : avoid_radius_(avoid_radius), avoid_gain_(avoid_gain) {}
  PrimitiveMove Act(const Vec2& target, const Vec2& pos, const Vec2& vel, int steps_taken,
                    const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const override;
  // B^-1: the velocity w (signed like `distance`) from which braking as above travels `distance`.
  static double StoppingVelocity(double distance, const AgentDynamics& dyn);
  // B: the signed distance braking from velocity w travels.
  static double StoppingDistance(double w, const AgentDynamics& dyn);

 private:
  double avoid_radius_, avoid_gain_;
};

// The controller `config.controller` selects, with its parameters from `config`.
std::unique_ptr<Controller> MakeController(const MacroConfig& config);

}  // namespace macmappo::actor::macro
