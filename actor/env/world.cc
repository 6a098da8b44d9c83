#include "actor/env/world.h"

namespace macmappo::actor::env {
namespace {

// exp(z) is exactly 0 in double below about -745.13; a pair farther apart than this contributes
// exactly +-0 force, which leaves the accumulated force bit-identical (it never holds -0.0).
constexpr double kNoContactZ = -746.0;

}  // namespace

void WorldSpec::BuildCollidePairs() {
  collide_pairs.clear();
  const int n = static_cast<int>(entities.size());
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      if (entities[a].collide && entities[b].collide) collide_pairs.emplace_back(a, b);
    }
  }
}

void WorldState::Resize(const WorldSpec& spec) {
  const size_t n = spec.entities.size();
  pos.assign(n, Vec2{});
  vel.assign(n, Vec2{});
  comm.assign(static_cast<size_t>(spec.num_agents) * spec.dim_c, 0.0);
  goal_a.assign(spec.num_agents, -1);
  goal_b.assign(spec.num_agents, -1);
  color.assign(n, std::array<double, 4>{});
  key_landmark = -1;
  steps = 0;
}

void WorldActions::Resize(const WorldSpec& spec) {
  u.assign(spec.num_agents, Vec2{});
  c.assign(static_cast<size_t>(spec.num_agents) * spec.dim_c, 0.0);
}

double LogAddExpZero(double z) {
  // numpy npy_logaddexp(0, z)
  if (z == 0.0) return 0.69314718055994530942;  // ln 2
  if (z < 0.0) return std::log1p(std::exp(z));
  return z + std::log1p(std::exp(-z));
}

void StepWorld(const WorldSpec& spec, const WorldActions& actions, std::vector<Vec2>& force,
               WorldState& state) {
  const int n_agents = spec.num_agents;

  // action force: f_i = u_i + 0.0 (no noise), only movable agents have an entry
  for (int i = 0; i < n_agents; ++i) {
    force[i] = spec.entities[i].movable ? actions.u[i] : Vec2{};
  }

  // contact forces, pair loop order; only agents can be movable, landmarks never get a force
  for (const auto& [a, b] : spec.collide_pairs) {
    const EntityProps& ea = spec.entities[a];
    const EntityProps& eb = spec.entities[b];
    const double dx = state.pos[a].x - state.pos[b].x;
    const double dy = state.pos[a].y - state.pos[b].y;
    const double dist = std::sqrt(dx * dx + dy * dy);
    const double dist_min = ea.size + eb.size;
    const double z = -(dist - dist_min) / spec.contact_margin;
    if (z < kNoContactZ) continue;
    const double pen = LogAddExpZero(z) * spec.contact_margin;
    const double fx = ((spec.contact_force * dx) / dist) * pen;
    const double fy = ((spec.contact_force * dy) / dist) * pen;
    if (ea.movable) {
      force[a].x = fx + force[a].x;
      force[a].y = fy + force[a].y;
    }
    if (eb.movable) {
      force[b].x = (-fx) + force[b].x;
      force[b].y = (-fy) + force[b].y;
    }
  }

  // integration: move with the old velocity, damp, accelerate, clamp speed (SPEC §2.4)
  const double keep = 1.0 - spec.damping;
  for (int i = 0; i < n_agents; ++i) {
    const EntityProps& e = spec.entities[i];
    if (!e.movable) continue;
    Vec2& p = state.pos[i];
    Vec2& v = state.vel[i];
    p.x += v.x * spec.dt_s;
    p.y += v.y * spec.dt_s;
    v.x = v.x * keep;
    v.y = v.y * keep;
    v.x += (force[i].x / e.mass) * spec.dt_s;
    v.y += (force[i].y / e.mass) * spec.dt_s;
    if (e.max_speed >= 0.0) {
      const double s = std::sqrt(v.x * v.x + v.y * v.y);
      if (s > e.max_speed) {
        v.x = (v.x / s) * e.max_speed;
        v.y = (v.y / s) * e.max_speed;
      }
    }
  }

  // comm state: a copy of the comm action, zeros when silent
  const int dc = spec.dim_c;
  for (int i = 0; i < n_agents; ++i) {
    double* c = state.comm.data() + static_cast<size_t>(i) * dc;
    const double* ac = actions.c.data() + static_cast<size_t>(i) * dc;
    const bool silent = spec.entities[i].silent;
    for (int k = 0; k < dc; ++k) c[k] = silent ? 0.0 : ac[k] + 0.0;  // + 0.0 as upstream (-0 -> +0)
  }
  ++state.steps;
}

}  // namespace macmappo::actor::env
