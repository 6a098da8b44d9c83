// simple, simple_spread, simple_reference, simple_speaker_listener, simple_crypto (SPEC §6).
#include "actor/env/scenarios.h"
#include "actor/env/scenario_util.h"

namespace macmappo::actor::env::detail {
namespace {

EntityProps AgentProps(double size, bool collide, bool silent, bool movable = true) {
  EntityProps p;
  p.size = size;
  p.collide = collide;
  p.silent = silent;
  p.movable = movable;
  return p;
}

EntityProps LandmarkProps(double size, bool collide) {
  EntityProps p;
  p.size = size;
  p.collide = collide;
  p.movable = false;
  return p;
}

// --- simple (SPEC §6.1) ---
class Simple final : public Scenario {
 public:
  void Build(const ScenarioParams&, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 0;
    AddAgent(w, s, "agent_0", "good", "good", AgentProps(0.05, false, true));
    AddLandmark(w, s, "landmark 0", "landmark", LandmarkProps(0.05, false));
    AgentSpec& a = s.agents[0];
    ObsLayout::Add(a, ObsKind::kVelocity, 2);
    ObsLayout::Add(a, ObsKind::kRelPosition, 2);
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    SetColor(st.color[0], 0.25, 0.25, 0.25);
    SetColor(st.color[w.landmark(0)], 0.75, 0.25, 0.25);
    st.pos[0] = UniformVec(rng, -1, 1);
    st.pos[w.landmark(0)] = UniformVec(rng, -1, 1);
  }
  void Observe(const WorldSpec& w, const WorldState& st, int, double* out) const override {
    ObsWriter o{out};
    o.Put(st.vel[0]);
    o.Rel(st.pos[w.landmark(0)], st.pos[0]);
  }
  double Rewards(const WorldSpec& w, const WorldState& st, double* r) const override {
    r[0] = -Dist2(st.pos[0], st.pos[w.landmark(0)]);
    return 0.0;
  }
};

// --- simple_spread (SPEC §6.7) ---
class Spread final : public Scenario {
 public:
  explicit Spread(double local_ratio) : lr_(local_ratio) {}
  void Build(const ScenarioParams& p, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 2;
    const int n = p.n;
    for (int i = 0; i < n; ++i) {
      AddAgent(w, s, "agent_" + std::to_string(i), "good", "good", AgentProps(0.15, true, true));
    }
    for (int i = 0; i < n; ++i) {
      AddLandmark(w, s, "landmark " + std::to_string(i), "landmark", LandmarkProps(0.05, false));
    }
    for (AgentSpec& a : s.agents) {
      ObsLayout::Add(a, ObsKind::kVelocity, 2);
      ObsLayout::Add(a, ObsKind::kPosition, 2);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * n);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * (n - 1));
      ObsLayout::Add(a, ObsKind::kComm, 2 * (n - 1));
    }
    s.has_global_reward = true;
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    for (int i = 0; i < w.num_agents; ++i) SetColor(st.color[i], 0.35, 0.35, 0.85);
    for (int j = 0; j < w.num_landmarks(); ++j) SetColor(st.color[w.landmark(j)], 0.25, 0.25, 0.25);
    for (int i = 0; i < w.num_agents; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < w.num_landmarks(); ++j) st.pos[w.landmark(j)] = UniformVec(rng, -1, 1);
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    const Vec2& p = st.pos[i];
    o.Put(st.vel[i]);
    o.Put(p);
    for (int j = 0; j < w.num_landmarks(); ++j) o.Rel(st.pos[w.landmark(j)], p);
    for (int k = 0; k < w.num_agents; ++k) {
      if (k != i) o.Rel(st.pos[k], p);
    }
    for (int k = 0; k < w.num_agents; ++k) {
      if (k != i) o.PutN(st.comm.data() + k * w.dim_c, w.dim_c);
    }
  }
  double Rewards(const WorldSpec& w, const WorldState& st, double* r) const override {
    // global: 0 - sum over landmarks of the closest agent's distance
    const int n = w.num_agents;
    double g = 0.0;
    for (int j = 0; j < w.num_landmarks(); ++j) {
      const Vec2& lm = st.pos[w.landmark(j)];
      double best = Dist(st.pos[0], lm);
      for (int a = 1; a < n; ++a) {
        const double d = Dist(st.pos[a], lm);
        if (d < best) best = d;
      }
      g -= best;
    }
    // local: 0 - number of other agents touching, then the local_ratio mix
    for (int i = 0; i < n; ++i) {
      double local = 0.0;
      for (int k = 0; k < n; ++k) {
        local -= (k != i && Touch(w, st, k, i)) ? 1.0 : 0.0;
      }
      r[i] = g * (1 - lr_) + local * lr_;
    }
    return g;
  }

 private:
  double lr_;
};

// --- simple_reference (SPEC §6.5) ---
class Reference final : public Scenario {
 public:
  explicit Reference(double local_ratio) : lr_(local_ratio) {}
  void Build(const ScenarioParams&, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 10;
    for (int i = 0; i < 2; ++i) {
      AddAgent(w, s, "agent_" + std::to_string(i), "good", "good", AgentProps(0.05, false, false));
    }
    for (int j = 0; j < 3; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.05, false));
    }
    for (AgentSpec& a : s.agents) {
      ObsLayout::Add(a, ObsKind::kVelocity, 2);
      ObsLayout::Add(a, ObsKind::kRelPosition, 6);
      ObsLayout::Add(a, ObsKind::kColor, 3);
      ObsLayout::Add(a, ObsKind::kComm, 10);
    }
    s.has_global_reward = true;
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    // goals: each agent's goal_a is the other agent, goal_b a random landmark
    st.goal_a[0] = 1;
    st.goal_b[0] = w.landmark(static_cast<int>(rng.Integers(3)));
    st.goal_a[1] = 0;
    st.goal_b[1] = w.landmark(static_cast<int>(rng.Integers(3)));
    SetColor(st.color[w.landmark(0)], 0.75, 0.25, 0.25);
    SetColor(st.color[w.landmark(1)], 0.25, 0.75, 0.25);
    SetColor(st.color[w.landmark(2)], 0.25, 0.25, 0.75);
    // render only: each agent shows the landmark it must reach (its partner's goal_b)
    st.color[0] = st.color[st.goal_b[1]];
    st.color[1] = st.color[st.goal_b[0]];
    for (int i = 0; i < 2; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < 3; ++j) st.pos[w.landmark(j)] = UniformVec(rng, -1, 1);
  }
  std::string CheckAssignments(const WorldSpec& w, const WorldState& st) const override {
    std::string e;
    for (int i = 0; i < 2 && e.empty(); ++i) {
      e = ExpectAgent(w, st.goal_a[i], "goal_a[" + std::to_string(i) + "]");
      if (e.empty()) e = ExpectLandmark(w, st.goal_b[i], "goal_b[" + std::to_string(i) + "]");
    }
    return e;
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    const Vec2& p = st.pos[i];
    o.Put(st.vel[i]);
    for (int j = 0; j < 3; ++j) o.Rel(st.pos[w.landmark(j)], p);
    o.PutColor(st.color[st.goal_b[i]], 3);
    const int other = 1 - i;
    o.PutN(st.comm.data() + other * w.dim_c, w.dim_c);
  }
  double Rewards(const WorldSpec&, const WorldState& st, double* r) const override {
    double local[2];
    for (int i = 0; i < 2; ++i) local[i] = -Dist(st.pos[st.goal_a[i]], st.pos[st.goal_b[i]]);
    const double g = ((0.0 + local[0]) + local[1]) / 2;
    for (int i = 0; i < 2; ++i) r[i] = g * (1 - lr_) + local[i] * lr_;
    return g;
  }

 private:
  double lr_;
};

// --- simple_speaker_listener (SPEC §6.6) ---
class SpeakerListener final : public Scenario {
 public:
  void Build(const ScenarioParams&, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 3;
    AddAgent(w, s, "speaker_0", "good", "speaker", AgentProps(0.075, false, false, false));
    AddAgent(w, s, "listener_0", "good", "listener", AgentProps(0.075, false, true, true));
    for (int j = 0; j < 3; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.04, false));
    }
    ObsLayout::Add(s.agents[0], ObsKind::kColor, 3);
    ObsLayout::Add(s.agents[1], ObsKind::kVelocity, 2);
    ObsLayout::Add(s.agents[1], ObsKind::kRelPosition, 6);
    ObsLayout::Add(s.agents[1], ObsKind::kComm, 3);
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    st.goal_a[0] = 1;
    st.goal_b[0] = w.landmark(static_cast<int>(rng.Integers(3)));
    SetColor(st.color[0], 0.25, 0.25, 0.25);
    SetColor(st.color[1], 0.25, 0.25, 0.25);
    SetColor(st.color[w.landmark(0)], 0.65, 0.15, 0.15);
    SetColor(st.color[w.landmark(1)], 0.15, 0.65, 0.15);
    SetColor(st.color[w.landmark(2)], 0.15, 0.15, 0.65);
    const auto& g = st.color[st.goal_b[0]];
    SetColor(st.color[1], g[0] + 0.45, g[1] + 0.45, g[2] + 0.45);
    for (int i = 0; i < 2; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < 3; ++j) st.pos[w.landmark(j)] = UniformVec(rng, -1, 1);
  }
  std::string CheckAssignments(const WorldSpec& w, const WorldState& st) const override {
    std::string e = ExpectAgent(w, st.goal_a[0], "goal_a[0]");
    if (e.empty()) e = ExpectLandmark(w, st.goal_b[0], "goal_b[0]");
    return e;
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    if (i == 0) {
      o.PutColor(st.color[st.goal_b[0]], 3);
      return;
    }
    o.Put(st.vel[1]);
    for (int j = 0; j < 3; ++j) o.Rel(st.pos[w.landmark(j)], st.pos[1]);
    o.PutN(st.comm.data(), w.dim_c);
  }
  double Rewards(const WorldSpec&, const WorldState& st, double* r) const override {
    const double rew = -Dist2(st.pos[st.goal_a[0]], st.pos[st.goal_b[0]]);
    r[0] = rew;
    r[1] = rew;
    return 0.0;
  }
};

// --- simple_crypto (SPEC §6.3) ---
class Crypto final : public Scenario {
 public:
  static constexpr int kEve = 0;
  static constexpr int kBob = 1;
  static constexpr int kAlice = 2;

  void Build(const ScenarioParams&, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 4;
    AddAgent(w, s, "eve_0", "adversary", "eve", AgentProps(0.05, false, false, false));
    AddAgent(w, s, "bob_0", "good", "listener", AgentProps(0.05, false, false, false));
    AddAgent(w, s, "alice_0", "good", "speaker", AgentProps(0.05, false, false, false));
    for (int j = 0; j < 2; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.05, false));
    }
    ObsLayout::Add(s.agents[kEve], ObsKind::kComm, 4);
    ObsLayout::Add(s.agents[kBob], ObsKind::kColor, 4);
    ObsLayout::Add(s.agents[kBob], ObsKind::kComm, 4);
    ObsLayout::Add(s.agents[kAlice], ObsKind::kColor, 8);
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    st.color_dim = 4;
    SetColor(st.color[kEve], 0.75, 0.25, 0.25);
    SetColor(st.color[kBob], 0.25, 0.25, 0.25);
    SetColor(st.color[kAlice], 0.25, 0.25, 0.25);
    // landmark colours are one-hot keys
    for (int j = 0; j < 2; ++j) {
      st.color[w.landmark(j)] = {0.0, 0.0, 0.0, 0.0};
      st.color[w.landmark(j)][j] += 1;
    }
    const int goal = w.landmark(static_cast<int>(rng.Integers(2)));
    st.color[kBob] = st.color[goal];
    st.key_landmark = w.landmark(static_cast<int>(rng.Integers(2)));
    for (int i = 0; i < 3; ++i) st.goal_a[i] = goal;
    for (int i = 0; i < 3; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < 2; ++j) st.pos[w.landmark(j)] = UniformVec(rng, -1, 1);
  }
  std::string CheckAssignments(const WorldSpec& w, const WorldState& st) const override {
    std::string e = ExpectLandmark(w, st.key_landmark, "key_landmark");
    for (int i = 0; i < 3 && e.empty(); ++i) {
      e = ExpectLandmark(w, st.goal_a[i], "goal_a[" + std::to_string(i) + "]");
    }
    if (e.empty() && st.color_dim != 4) e = "color_dim must be 4";
    return e;
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    const auto& key = st.color[st.key_landmark];
    const double* alice_c = st.comm.data() + kAlice * w.dim_c;
    if (i == kAlice) {
      o.PutColor(st.color[st.goal_a[i]], 4);
      o.PutColor(key, 4);
    } else if (i == kBob) {
      o.PutColor(key, 4);
      o.PutN(alice_c, 4);
    } else {
      o.PutN(alice_c, 4);
    }
  }
  double Rewards(const WorldSpec& w, const WorldState& st, double* r) const override {
    const auto& goal = st.color[st.goal_a[0]];
    const auto sq_err = [&](int agent, bool& nonzero) {
      const double* c = st.comm.data() + agent * w.dim_c;
      nonzero = c[0] != 0.0 || c[1] != 0.0 || c[2] != 0.0 || c[3] != 0.0;
      const double d0 = c[0] - goal[0], d1 = c[1] - goal[1], d2 = c[2] - goal[2],
                   d3 = c[3] - goal[3];
      return ((d0 * d0 + d1 * d1) + d2 * d2) + d3 * d3;
    };
    bool eve_nz = false, bob_nz = false;
    const double eve_err = sq_err(kEve, eve_nz);
    const double bob_err = sq_err(kBob, bob_nz);
    // eve: 0, or minus its error; alice and bob: +eve's error - bob's error
    double eve = 0.0;
    if (eve_nz) eve -= eve_err;
    double good = 0.0;
    if (bob_nz) good -= bob_err;
    double adv = 0.0;
    if (eve_nz) adv += eve_err;
    r[kEve] = eve;
    r[kBob] = adv + good;
    r[kAlice] = adv + good;
    return 0.0;
  }
};

}  // namespace

std::unique_ptr<Scenario> MakeSimple() { return std::make_unique<Simple>(); }
std::unique_ptr<Scenario> MakeSpread(double lr) { return std::make_unique<Spread>(lr); }
std::unique_ptr<Scenario> MakeReference(double lr) { return std::make_unique<Reference>(lr); }
std::unique_ptr<Scenario> MakeSpeakerListener() { return std::make_unique<SpeakerListener>(); }
std::unique_ptr<Scenario> MakeCrypto() { return std::make_unique<Crypto>(); }

}  // namespace macmappo::actor::env::detail
