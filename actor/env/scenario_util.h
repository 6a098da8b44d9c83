// Helpers shared by the scenario implementations (internal to actor/env).
#pragma once

#include <string>

#include "actor/env/scenario.h"

namespace macmappo::actor::env::detail {

// Appends an agent entity and its AgentSpec (layout empty; the caller adds it). Returns its index.
int AddAgent(WorldSpec& world, EnvSpec& spec, const std::string& name, const std::string& team,
             const std::string& role, const EntityProps& props);

// Appends a landmark entity and its LandmarkSpec. Returns its entity index.
int AddLandmark(WorldSpec& world, EnvSpec& spec, const std::string& name, const std::string& kind,
                const EntityProps& props);

// Sequential writer of a float64 observation.
struct ObsWriter {
  double* out;
  // Appends one value.
  void Put(double v) { *out++ = v; }
  // Appends v.x, v.y.
  void Put(const Vec2& v) {
    *out++ = v.x;
    *out++ = v.y;
  }
  // Appends `other - self` componentwise.
  void Rel(const Vec2& other, const Vec2& self) {
    *out++ = other.x - self.x;
    *out++ = other.y - self.y;
  }
  // Appends the first `n` colour components.
  void PutColor(const std::array<double, 4>& c, int n) {
    for (int i = 0; i < n; ++i) *out++ = c[i];
  }
  // Appends `n` values from `p`.
  void PutN(const double* p, int n) {
    for (int i = 0; i < n; ++i) *out++ = p[i];
  }
};

// rng.uniform(lo, hi, 2): x then y.
inline Vec2 UniformVec(NumpyRng& rng, double lo, double hi) {
  Vec2 v;
  v.x = rng.Uniform(lo, hi);
  v.y = rng.Uniform(lo, hi);
  return v;
}

// Sets a colour to (r, g, b).
inline void SetColor(std::array<double, 4>& c, double r, double g, double b) { c = {r, g, b, 0.0}; }

// The out-of-bounds penalty of simple_tag / simple_world_comm (SPEC §6.8); returns 0 for x < 0.9.
inline double Bound(double x) {
  if (x < 0.9) return 0.0;
  if (x < 1.0) return (x - 0.9) * 10;
  const double e = std::exp(2 * x - 2);
  return e < 10.0 ? e : 10.0;  // Python min(e, 10): e unless 10 < e
}

// True when the two entities overlap: dist < size_a + size_b (strict).
inline bool Touch(const WorldSpec& w, const WorldState& s, int a, int b) {
  return Dist(s.pos[a], s.pos[b]) < w.entities[a].size + w.entities[b].size;
}

}  // namespace macmappo::actor::env::detail
