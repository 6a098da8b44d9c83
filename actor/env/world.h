// MPE world state and physics: one world step exactly as PettingZoo/MPE2 (SPEC §2).
// Scalar double math in the reference's evaluation order; this library builds with
// -ffp-contract=off so no multiply-add is fused (SPEC §9.2).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace macmappo::actor::env {

// A 2-vector in the world frame [world units, or world units / s for velocities].
struct Vec2 {
  double x = 0.0;
  double y = 0.0;
};

// Euclidean distance as upstream computes it: sqrt(dx*dx + dy*dy), never hypot (SPEC §9.2).
inline double Dist(const Vec2& a, const Vec2& b) {
  const double dx = a.x - b.x;
  const double dy = a.y - b.y;
  return std::sqrt(dx * dx + dy * dy);
}

// Squared distance dx*dx + dy*dy (simple, simple_speaker_listener rewards).
inline double Dist2(const Vec2& a, const Vec2& b) {
  const double dx = a.x - b.x;
  const double dy = a.y - b.y;
  return dx * dx + dy * dy;
}

// Fixed properties of one entity (SPEC §1). Agents come first, then landmarks.
struct EntityProps {
  double size = 0.05;       // radius [world units]
  double mass = 1.0;        // [kg]
  bool movable = false;     // integrates and receives forces
  bool collide = true;      // takes part in contact forces
  bool silent = true;       // agents only: comm state stays zero
  double accel = -1.0;      // agents only: action sensitivity; < 0 means unset (5.0 is used)
  double max_speed = -1.0;  // speed clamp [world units / s]; < 0 means unset
};

// World constants and entity properties; immutable after the scenario builds it.
struct WorldSpec {
  double dt_s = 0.1;             // integration step [s]
  double damping = 0.25;         // velocity damping per step
  double contact_force = 1e2;    // contact stiffness
  double contact_margin = 1e-3;  // softplus width k [world units]
  int dim_c = 0;                 // comm vector size
  int num_agents = 0;            // entities [0, num_agents) are agents
  std::vector<EntityProps> entities;             // agents then landmarks
  std::vector<std::pair<int, int>> collide_pairs;  // (a, b), a < b, both collide, loop order

  // Number of landmarks.
  int num_landmarks() const { return static_cast<int>(entities.size()) - num_agents; }
  // Entity index of landmark `j`.
  int landmark(int j) const { return num_agents + j; }
  // Fills `collide_pairs` from `entities` in the reference loop order (SPEC §2.3).
  void BuildCollidePairs();
};

// Everything that changes during an episode, plus the per-episode assignments a scenario makes
// at reset (goals, colours, key). Copyable; `Env::SetState` loads one exactly.
struct WorldState {
  std::vector<Vec2> pos;      // per entity, world frame [world units]
  std::vector<Vec2> vel;      // per entity [world units / s]; landmarks stay zero
  std::vector<double> comm;   // [num_agents * dim_c] comm state c
  std::vector<int> goal_a;    // per agent: entity index of goal_a, or -1
  std::vector<int> goal_b;    // per agent: entity index of goal_b, or -1
  std::vector<std::array<double, 4>> color;  // per entity; `color_dim` entries used
  int color_dim = 3;          // 3 (RGB), or 4 in simple_crypto (one-hot keys)
  int key_landmark = -1;      // simple_crypto: landmark whose colour is alice's key, else -1
  int steps = 0;              // world steps taken in this episode

  // Resizes every per-entity array for `spec` and zeroes them.
  void Resize(const WorldSpec& spec);
};

// Decoded physical actions for one world step (SPEC §3), per agent.
struct WorldActions {
  std::vector<Vec2> u;       // per agent force after sensitivity; unused for immovable agents
  std::vector<double> c;     // [num_agents * dim_c] comm action

  // Resizes for `spec` and zeroes.
  void Resize(const WorldSpec& spec);
};

// Advances `state` one world step (SPEC §2 step 2): action forces, contact forces over
// `spec.collide_pairs`, integration (move with the old velocity, damp, accelerate, clamp), comm.
// `force` is scratch of size num_agents (no allocation here). Never throws.
void StepWorld(const WorldSpec& spec, const WorldActions& actions, std::vector<Vec2>& force,
               WorldState& state);

// The softplus penetration logaddexp(0, z) with numpy's branch structure (SPEC §9.2).
double LogAddExpZero(double z);

}  // namespace macmappo::actor::env
