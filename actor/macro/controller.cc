#include "actor/macro/controller.h"

#include <algorithm>
#include <cmath>

namespace macmappo::actor::macro {
namespace {

// discrete move directions (SPEC §3): 0 no-op, 1 -x, 2 +x, 3 -y, 4 +y
constexpr double kDirX[5] = {0, -1, 1, 0, 0};
constexpr double kDirY[5] = {0, 0, 0, -1, 1};

// Where an agent would stop if it coasted from now: pos + vel dt / damping (the sum of
// dt v (1 - damping)^k); MPE agents keep momentum.
Vec2 RestPoint(const Vec2& pos, const Vec2& vel, const AgentDynamics& dyn) {
  const double coast = dyn.dt_s / dyn.damping;
  return {pos.x + vel.x * coast, pos.y + vel.y * coast};
}

// The avoidance push of pd_continuous and min_time (controller.h), added to (ux, uy).
void AddAvoidancePush(const Vec2& pos, const Vec2& vel, const AgentDynamics& dyn,
                      std::span<const Neighbor> neighbors, double radius, double gain, double& ux,
                      double& uy) {
  if (radius <= 0.0) return;
  const Vec2 rest = RestPoint(pos, vel, dyn);
  for (const Neighbor& n : neighbors) {
    const Vec2 other = RestPoint(n.pos, n.vel, dyn);
    const double dx = rest.x - other.x;
    const double dy = rest.y - other.y;
    const double d = std::sqrt(dx * dx + dy * dy);
    const double depth = n.contact + radius - d;
    if (depth <= 0.0) continue;
    const double push = gain * depth / radius;
    if (d > 0.0) {
      ux += push * dx / d;
      uy += push * dy / d;
    } else {
      ux += push;
    }
  }
}

PrimitiveMove ContinuousMove(double ux, double uy) {
  PrimitiveMove m;
  m.continuous = true;
  const double ax = std::clamp(ux, -1.0, 1.0);
  const double ay = std::clamp(uy, -1.0, 1.0);
  m.box[0] = 0.0;
  m.box[1] = std::max(0.0, -ax);
  m.box[2] = std::max(0.0, ax);
  m.box[3] = std::max(0.0, -ay);
  m.box[4] = std::max(0.0, ay);
  return m;
}

}  // namespace

PrimitiveMove AxisAlternatingController::Act(const Vec2& target, const Vec2& pos, const Vec2& vel,
                                             int steps_taken, const AgentDynamics& dyn,
                                             std::span<const Neighbor>) const {
  PrimitiveMove m;
  // error of the rest point: where coasting from here would stop
  const Vec2 rest = RestPoint(pos, vel, dyn);
  const double ex = target.x - rest.x;
  const double ey = target.y - rest.y;
  const bool open_x = std::abs(ex) > tol_;
  const bool open_y = std::abs(ey) > tol_;
  const bool prefer_x = steps_taken % 2 == 0;
  // preferred axis if open, else the other one, else no-op
  if (open_x && (prefer_x || !open_y)) {
    m.move = ex > 0 ? 2 : 1;
  } else if (open_y) {
    m.move = ey > 0 ? 4 : 3;
  }
  return m;
}

PrimitiveMove GreedyDiscreteController::Act(const Vec2& target, const Vec2& pos, const Vec2& vel,
                                            int, const AgentDynamics& dyn, std::span<const Neighbor>) const {
  PrimitiveMove m;
  double best = 0.0;
  const double keep = 1.0 - dyn.damping;
  for (int a = 0; a < 5; ++a) {
    // one-step prediction of the action's effect
    double vx = vel.x * keep + (kDirX[a] * dyn.sensitivity / dyn.mass) * dyn.dt_s;
    double vy = vel.y * keep + (kDirY[a] * dyn.sensitivity / dyn.mass) * dyn.dt_s;
    if (dyn.max_speed >= 0.0) {
      const double s = std::sqrt(vx * vx + vy * vy);
      if (s > dyn.max_speed) {
        vx = vx / s * dyn.max_speed;
        vy = vy / s * dyn.max_speed;
      }
    }
    const double px = pos.x + vel.x * dyn.dt_s + vx * dyn.dt_s;
    const double py = pos.y + vel.y * dyn.dt_s + vy * dyn.dt_s;
    const double d = (px - target.x) * (px - target.x) + (py - target.y) * (py - target.y);
    if (a == 0 || d < best) {
      best = d;
      m.move = a;
    }
  }
  return m;
}

PrimitiveMove PdContinuousController::Act(const Vec2& target, const Vec2& pos, const Vec2& vel,
                                          int, const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const {
  double ux = std::clamp(kp_ * (target.x - pos.x) - kd_ * vel.x, -1.0, 1.0);
  double uy = std::clamp(kp_ * (target.y - pos.y) - kd_ * vel.y, -1.0, 1.0);
  AddAvoidancePush(pos, vel, dyn, neighbors, avoid_radius_, avoid_gain_, ux, uy);
  return ContinuousMove(ux, uy);
}

double MinTimeController::StoppingDistance(double w, const AgentDynamics& dyn) {
  const double k = 1.0 - dyn.damping;
  const double c = dyn.dt_s * dyn.sensitivity / dyn.mass;
  double speed = std::abs(w);
  double travelled = 0.0;
  // k < 1 and c > 0: the speed falls by at least c per step once it is above c / k
  for (int i = 0; i < 100000 && speed > 0.0; ++i) {
    travelled += dyn.dt_s * speed;
    const double next = k * speed - c;
    speed = next > 0.0 ? next : 0.0;
  }
  return w < 0.0 ? -travelled : travelled;
}

double MinTimeController::StoppingVelocity(double distance, const AgentDynamics& dyn) {
  const double k = 1.0 - dyn.damping;
  const double c = dyn.dt_s * dyn.sensitivity / dyn.mass;
  const double h = dyn.dt_s;
  const double want = std::abs(distance);
  // With m more brakes (w_m > 0, k w_m <= c): w_i = k^i w - c (1 - k^i) / (1 - k), and
  // B(w) = h (sum_i k^i) w - h c / (1 - k) sum_i (1 - k^i), linear in w on that piece.
  double sum_k = 0.0;    // sum_{i<=m} k^i
  double k_m = 1.0;      // k^m
  double w = 0.0;
  for (int m = 0; m < 10000; ++m) {
    sum_k += k_m;
    const double offset = c * ((m + 1) - sum_k) / (1.0 - k);  // c / (1 - k) sum_{i<=m} (1 - k^i)
    // the piece ends where w_m = c / k: w = (c / k + c (1 - k^m) / (1 - k)) / k^m
    const double w_end = (c / k + c * (1.0 - k_m) / (1.0 - k)) / k_m;
    const double b_end = h * (sum_k * w_end - offset);
    w = (want / h + offset) / sum_k;
    if (b_end >= want) break;
    k_m *= k;
  }
  return distance < 0.0 ? -w : w;
}

PrimitiveMove MinTimeController::Act(const Vec2& target, const Vec2& pos, const Vec2& vel, int,
                                     const AgentDynamics& dyn, std::span<const Neighbor> neighbors) const {
  const double k = 1.0 - dyn.damping;
  const double c = dyn.dt_s * dyn.sensitivity / dyn.mass;
  // this step moves the agent by dt v whatever it commands; the command sets the next velocity
  const double wx = StoppingVelocity(target.x - pos.x - dyn.dt_s * vel.x, dyn);
  const double wy = StoppingVelocity(target.y - pos.y - dyn.dt_s * vel.y, dyn);
  double ux = std::clamp((wx - k * vel.x) / c, -1.0, 1.0);
  double uy = std::clamp((wy - k * vel.y) / c, -1.0, 1.0);
  AddAvoidancePush(pos, vel, dyn, neighbors, avoid_radius_, avoid_gain_, ux, uy);
  return ContinuousMove(ux, uy);
}

std::unique_ptr<Controller> MakeController(const MacroConfig& config) {
  switch (config.controller) {
    case ControllerKind::kAxisAlternating:
      return std::make_unique<AxisAlternatingController>(config.EffectiveAxisTolerance());
    case ControllerKind::kGreedyDiscrete:
      return std::make_unique<GreedyDiscreteController>();
    case ControllerKind::kPdContinuous:
      return std::make_unique<PdContinuousController>(config.pd_kp, config.pd_kd, config.avoid_radius,
                                                      config.avoid_gain);
    case ControllerKind::kMinTime:
      return std::make_unique<MinTimeController>(config.avoid_radius, config.avoid_gain);
  }
  return nullptr;
}

}  // namespace macmappo::actor::macro
