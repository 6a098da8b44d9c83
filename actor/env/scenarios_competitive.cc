// simple_adversary, simple_push, simple_tag, simple_world_comm (SPEC §6).
#include <vector>

#include "actor/env/scenario_util.h"
#include "actor/env/scenarios.h"

namespace macmappo::actor::env::detail {
namespace {

EntityProps Props(double size, bool collide, bool silent, double accel = -1.0,
                  double max_speed = -1.0) {
  EntityProps p;
  p.size = size;
  p.collide = collide;
  p.silent = silent;
  p.movable = true;
  p.accel = accel;
  p.max_speed = max_speed;
  return p;
}

EntityProps LandmarkProps(double size, bool collide) {
  EntityProps p;
  p.size = size;
  p.collide = collide;
  p.movable = false;
  return p;
}

// --- simple_adversary (SPEC §6.2): agent 0 is the adversary ---
// every agent's goal_a must be a landmark (simple_adversary, simple_push)
std::string CheckGoalLandmarks(const WorldSpec& w, const WorldState& st) {
  std::string e;
  for (int i = 0; i < w.num_agents && e.empty(); ++i) {
    e = ExpectLandmark(w, st.goal_a[i], "goal_a[" + std::to_string(i) + "]");
  }
  return e;
}

class Adversary final : public Scenario {
 public:
  std::string CheckAssignments(const WorldSpec& w, const WorldState& st) const override {
    return CheckGoalLandmarks(w, st);
  }
  void Build(const ScenarioParams& p, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 2;
    const int n = p.n;
    AddAgent(w, s, "adversary_0", "adversary", "adversary", Props(0.15, false, true));
    for (int i = 0; i < n; ++i) {
      AddAgent(w, s, "agent_" + std::to_string(i), "good", "good", Props(0.15, false, true));
    }
    for (int j = 0; j < n; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.08, false));
    }
    for (AgentSpec& a : s.agents) {
      if (a.index != 0) ObsLayout::Add(a, ObsKind::kRelPosition, 2);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * n);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * n);
    }
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    SetColor(st.color[0], 0.85, 0.35, 0.35);
    for (int i = 1; i < w.num_agents; ++i) SetColor(st.color[i], 0.35, 0.35, 0.85);
    for (int j = 0; j < w.num_landmarks(); ++j) SetColor(st.color[w.landmark(j)], 0.15, 0.15, 0.15);
    const int goal = w.landmark(static_cast<int>(rng.Integers(w.num_landmarks())));
    SetColor(st.color[goal], 0.15, 0.65, 0.15);
    for (int i = 0; i < w.num_agents; ++i) st.goal_a[i] = goal;
    for (int i = 0; i < w.num_agents; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < w.num_landmarks(); ++j) st.pos[w.landmark(j)] = UniformVec(rng, -1, 1);
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    const Vec2& p = st.pos[i];
    if (i != 0) o.Rel(st.pos[st.goal_a[i]], p);
    for (int j = 0; j < w.num_landmarks(); ++j) o.Rel(st.pos[w.landmark(j)], p);
    for (int k = 0; k < w.num_agents; ++k) {
      if (k != i) o.Rel(st.pos[k], p);
    }
  }
  double Rewards(const WorldSpec& w, const WorldState& st, double* r) const override {
    const Vec2& goal = st.pos[st.goal_a[0]];
    // adversary: minus its distance to the goal
    const double adv_dist = Dist(st.pos[0], goal);
    r[0] = -adv_dist;
    // good agents: -(closest good agent's distance) + (0 + sum of adversary distances)
    double best = Dist(st.pos[1], st.pos[st.goal_a[1]]);
    for (int i = 2; i < w.num_agents; ++i) {
      const double d = Dist(st.pos[i], st.pos[st.goal_a[i]]);
      if (d < best) best = d;
    }
    const double adv_rew = 0.0 + adv_dist;
    const double good = -best + adv_rew;
    for (int i = 1; i < w.num_agents; ++i) r[i] = good;
    return 0.0;
  }
};

// --- simple_push (SPEC §6.4): agent 0 is the adversary ---
class Push final : public Scenario {
 public:
  std::string CheckAssignments(const WorldSpec& w, const WorldState& st) const override {
    return CheckGoalLandmarks(w, st);
  }
  void Build(const ScenarioParams&, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 2;
    AddAgent(w, s, "adversary_0", "adversary", "adversary", Props(0.05, true, true));
    AddAgent(w, s, "agent_0", "good", "good", Props(0.05, true, true));
    for (int j = 0; j < 2; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.05, false));
    }
    AgentSpec& adv = s.agents[0];
    ObsLayout::Add(adv, ObsKind::kVelocity, 2);
    ObsLayout::Add(adv, ObsKind::kRelPosition, 4);
    ObsLayout::Add(adv, ObsKind::kRelPosition, 2);
    AgentSpec& good = s.agents[1];
    ObsLayout::Add(good, ObsKind::kVelocity, 2);
    ObsLayout::Add(good, ObsKind::kRelPosition, 2);
    ObsLayout::Add(good, ObsKind::kColor, 3);
    ObsLayout::Add(good, ObsKind::kRelPosition, 4);
    ObsLayout::Add(good, ObsKind::kColor, 6);
    ObsLayout::Add(good, ObsKind::kRelPosition, 2);
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    for (int j = 0; j < 2; ++j) {
      auto& c = st.color[w.landmark(j)];
      SetColor(c, 0.1, 0.1, 0.1);
      c[j + 1] += 0.8;
    }
    const int goal_j = static_cast<int>(rng.Integers(2));
    const int goal = w.landmark(goal_j);
    for (int i = 0; i < 2; ++i) {
      st.goal_a[i] = goal;
      SetColor(st.color[i], 0.25, 0.25, 0.25);
    }
    SetColor(st.color[0], 0.75, 0.25, 0.25);
    st.color[1][goal_j + 1] += 0.5;
    for (int i = 0; i < 2; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < 2; ++j) st.pos[w.landmark(j)] = UniformVec(rng, -1, 1);
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    const Vec2& p = st.pos[i];
    o.Put(st.vel[i]);
    if (i == 1) {
      o.Rel(st.pos[st.goal_a[i]], p);
      o.PutColor(st.color[i], 3);
    }
    for (int j = 0; j < 2; ++j) o.Rel(st.pos[w.landmark(j)], p);
    if (i == 1) {
      for (int j = 0; j < 2; ++j) o.PutColor(st.color[w.landmark(j)], 3);
    }
    o.Rel(st.pos[1 - i], p);
  }
  double Rewards(const WorldSpec&, const WorldState& st, double* r) const override {
    const double good_dist = Dist(st.pos[1], st.pos[st.goal_a[1]]);
    r[1] = -good_dist;
    r[0] = good_dist - Dist(st.pos[st.goal_a[0]], st.pos[0]);
    return 0.0;
  }
};

// --- simple_tag (SPEC §6.8): adversaries first ---
class Tag final : public Scenario {
 public:
  void Build(const ScenarioParams& p, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 2;
    for (int i = 0; i < p.num_adversaries; ++i) {
      AddAgent(w, s, "adversary_" + std::to_string(i), "adversary", "adversary",
               Props(0.075, true, true, 3.0, 1.0));
    }
    for (int i = 0; i < p.num_good; ++i) {
      AddAgent(w, s, "agent_" + std::to_string(i), "good", "good", Props(0.05, true, true, 4.0, 1.3));
    }
    for (int j = 0; j < p.num_obstacles; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.2, true));
    }
    const int n = w.num_agents;
    for (AgentSpec& a : s.agents) {
      const int good_others = p.num_good - (a.team == "good" ? 1 : 0);
      ObsLayout::Add(a, ObsKind::kVelocity, 2);
      ObsLayout::Add(a, ObsKind::kPosition, 2);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * p.num_obstacles);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * (n - 1));
      // other good agents' velocities: bounded by the good agents' max speed
      const double own = a.max_speed;
      a.max_speed = 1.3;
      ObsLayout::Add(a, ObsKind::kVelocity, 2 * good_others);
      a.max_speed = own;
    }
    num_adv_ = p.num_adversaries;
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    for (int i = 0; i < w.num_agents; ++i) {
      if (i < num_adv_) SetColor(st.color[i], 0.85, 0.35, 0.35);
      else SetColor(st.color[i], 0.35, 0.85, 0.35);
    }
    for (int j = 0; j < w.num_landmarks(); ++j) SetColor(st.color[w.landmark(j)], 0.25, 0.25, 0.25);
    for (int i = 0; i < w.num_agents; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    for (int j = 0; j < w.num_landmarks(); ++j) st.pos[w.landmark(j)] = UniformVec(rng, -0.9, 0.9);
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
    for (int k = num_adv_; k < w.num_agents; ++k) {
      if (k != i) o.Put(st.vel[k]);
    }
  }
  double Rewards(const WorldSpec& w, const WorldState& st, double* r) const override {
    const int n = w.num_agents;
    // adversaries: +10 for every touching (good, adversary) pair, the same for all of them
    double catch_rew = 0.0;
    for (int g = num_adv_; g < n; ++g) {
      for (int a = 0; a < num_adv_; ++a) {
        if (Touch(w, st, g, a)) catch_rew += 10;
      }
    }
    for (int a = 0; a < num_adv_; ++a) r[a] = catch_rew;
    // good agents: -10 per touching adversary, then the out-of-bounds penalty per axis
    for (int g = num_adv_; g < n; ++g) {
      double rew = 0.0;
      for (int a = 0; a < num_adv_; ++a) {
        if (Touch(w, st, a, g)) rew -= 10;
      }
      rew -= Bound(std::abs(st.pos[g].x));
      rew -= Bound(std::abs(st.pos[g].y));
      r[g] = rew;
    }
    return 0.0;
  }

 private:
  int num_adv_ = 0;
};

// --- simple_world_comm (SPEC §6.9): leader, adversaries, good agents ---
class WorldComm final : public Scenario {
 public:
  void Build(const ScenarioParams& p, WorldSpec& w, EnvSpec& s) override {
    w.dim_c = 4;
    num_adv_ = p.num_adversaries;
    num_good_ = p.num_good;
    num_obstacles_ = p.num_obstacles;
    num_food_ = p.num_food;
    num_forests_ = p.num_forests;
    AddAgent(w, s, "leadadversary_0", "adversary", "leader", Props(0.075, true, false, 3.0, 1.0));
    for (int i = 0; i < num_adv_ - 1; ++i) {
      AddAgent(w, s, "adversary_" + std::to_string(i), "adversary", "adversary",
               Props(0.075, true, true, 3.0, 1.0));
    }
    for (int i = 0; i < num_good_; ++i) {
      AddAgent(w, s, "agent_" + std::to_string(i), "good", "good",
               Props(0.045, true, true, 4.0, 1.3));
    }
    for (int j = 0; j < num_obstacles_; ++j) {
      AddLandmark(w, s, "landmark " + std::to_string(j), "landmark", LandmarkProps(0.2, true));
    }
    for (int j = 0; j < num_food_; ++j) {
      AddLandmark(w, s, "food " + std::to_string(j), "food", LandmarkProps(0.03, false));
    }
    for (int j = 0; j < num_forests_; ++j) {
      AddLandmark(w, s, "forest " + std::to_string(j), "forest", LandmarkProps(0.3, false));
    }
    const int n = w.num_agents;
    const int n_lm = w.num_landmarks();
    for (AgentSpec& a : s.agents) {
      const bool adv = a.team == "adversary";
      const double own = a.max_speed;
      ObsLayout::Add(a, ObsKind::kVelocity, 2);
      ObsLayout::Add(a, ObsKind::kPosition, 2);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * n_lm);
      ObsLayout::Add(a, ObsKind::kRelPosition, 2 * (n - 1));
      a.max_speed = 1.3;
      if (adv) {
        ObsLayout::Add(a, ObsKind::kVelocity, 2 * num_good_);
        ObsLayout::Add(a, ObsKind::kFlag, num_forests_);
        ObsLayout::Add(a, ObsKind::kComm, w.dim_c);
      } else {
        ObsLayout::Add(a, ObsKind::kFlag, num_forests_);
        ObsLayout::Add(a, ObsKind::kVelocity, 2 * (num_good_ - 1));
      }
      a.max_speed = own;
    }
  }
  void Reset(const WorldSpec& w, NumpyRng& rng, WorldState& st) const override {
    for (int i = 0; i < w.num_agents; ++i) {
      if (i < num_adv_) SetColor(st.color[i], 0.95, 0.45, 0.45);
      else SetColor(st.color[i], 0.45, 0.95, 0.45);
    }
    SetColor(st.color[0], 0.95 - 0.3, 0.45 - 0.3, 0.45 - 0.3);
    for (int j = 0; j < w.num_landmarks(); ++j) {
      const int e = w.landmark(j);
      if (j < num_obstacles_) SetColor(st.color[e], 0.25, 0.25, 0.25);
      else if (j < num_obstacles_ + num_food_) SetColor(st.color[e], 0.15, 0.15, 0.65);
      else SetColor(st.color[e], 0.6, 0.9, 0.6);
    }
    for (int i = 0; i < w.num_agents; ++i) st.pos[i] = UniformVec(rng, -1, 1);
    // every landmark (food and forests included), then food again, then forests again
    for (int j = 0; j < w.num_landmarks(); ++j) st.pos[w.landmark(j)] = UniformVec(rng, -0.9, 0.9);
    for (int f = 0; f < num_food_; ++f) st.pos[Food(w, f)] = UniformVec(rng, -0.9, 0.9);
    for (int f = 0; f < num_forests_; ++f) st.pos[Forest(w, f)] = UniformVec(rng, -0.9, 0.9);
  }
  void Observe(const WorldSpec& w, const WorldState& st, int i, double* out) const override {
    ObsWriter o{out};
    const Vec2& p = st.pos[i];
    const bool is_adv = i < num_adv_;
    const bool is_leader = i == 0;
    // forest membership of self and of every agent
    uint64_t in_f_self = InForestMask(w, st, i);
    o.Put(st.vel[i]);
    o.Put(p);
    for (int j = 0; j < w.num_landmarks(); ++j) o.Rel(st.pos[w.landmark(j)], p);
    double* vel_out = nullptr;
    // other agents' positions (hidden -> 0); other good agents' velocities collected after
    double vel_buf[2 * kMaxAgents];
    int n_vel = 0;
    for (int k = 0; k < w.num_agents; ++k) {
      if (k == i) continue;
      const uint64_t in_f_k = InForestMask(w, st, k);
      const bool visible = (in_f_self & in_f_k) != 0 || (in_f_self == 0 && in_f_k == 0) || is_leader;
      if (visible) o.Rel(st.pos[k], p);
      else {
        o.Put(0.0);
        o.Put(0.0);
      }
      if (k >= num_adv_) {
        vel_buf[n_vel++] = visible ? st.vel[k].x : 0.0;
        vel_buf[n_vel++] = visible ? st.vel[k].y : 0.0;
      }
    }
    (void)vel_out;
    if (is_adv) {
      o.PutN(vel_buf, n_vel);
      for (int f = 0; f < num_forests_; ++f) o.Put((in_f_self >> f) & 1 ? 1.0 : -1.0);
      o.PutN(st.comm.data(), w.dim_c);  // the leader's comm
    } else {
      for (int f = 0; f < num_forests_; ++f) o.Put((in_f_self >> f) & 1 ? 1.0 : -1.0);
      o.PutN(vel_buf, n_vel);
    }
  }
  double Rewards(const WorldSpec& w, const WorldState& st, double* r) const override {
    const int n = w.num_agents;
    // catches over all (good, adversary) pairs, shared by every adversary
    int catches = 0;
    for (int g = num_adv_; g < n; ++g) {
      for (int a = 0; a < num_adv_; ++a) {
        if (Touch(w, st, g, a)) ++catches;
      }
    }
    for (int a = 0; a < num_adv_; ++a) {
      // 0 - 0.1 * min distance to a good agent, then +5 per catch
      double best = Dist(st.pos[num_adv_], st.pos[a]);
      for (int g = num_adv_ + 1; g < n; ++g) {
        const double d = Dist(st.pos[g], st.pos[a]);
        if (d < best) best = d;
      }
      double rew = 0.0;
      rew -= 0.1 * best;
      for (int c = 0; c < catches; ++c) rew += 5;
      r[a] = rew;
    }
    for (int g = num_adv_; g < n; ++g) {
      double rew = 0.0;
      for (int a = 0; a < num_adv_; ++a) {
        if (Touch(w, st, a, g)) rew -= 5;
      }
      rew -= 2 * Bound(std::abs(st.pos[g].x));
      rew -= 2 * Bound(std::abs(st.pos[g].y));
      for (int f = 0; f < num_food_; ++f) {
        if (Touch(w, st, g, Food(w, f))) rew += 2;
      }
      double best = Dist(st.pos[Food(w, 0)], st.pos[g]);
      for (int f = 1; f < num_food_; ++f) {
        const double d = Dist(st.pos[Food(w, f)], st.pos[g]);
        if (d < best) best = d;
      }
      rew -= 0.05 * best;
      r[g] = rew;
    }
    return 0.0;
  }

 private:
  static constexpr int kMaxAgents = 512;
  int Food(const WorldSpec& w, int f) const { return w.landmark(num_obstacles_ + f); }
  int Forest(const WorldSpec& w, int f) const {
    return w.landmark(num_obstacles_ + num_food_ + f);
  }
  // bit f set when agent `i` is inside forest f: d < size_i + size_forest (strict)
  uint64_t InForestMask(const WorldSpec& w, const WorldState& st, int i) const {
    uint64_t m = 0;
    for (int f = 0; f < num_forests_; ++f) {
      if (Touch(w, st, i, Forest(w, f))) m |= uint64_t{1} << f;
    }
    return m;
  }
  int num_adv_ = 0, num_good_ = 0, num_obstacles_ = 0, num_food_ = 0, num_forests_ = 0;
};

}  // namespace

std::unique_ptr<Scenario> MakeAdversary() { return std::make_unique<Adversary>(); }
std::unique_ptr<Scenario> MakePush() { return std::make_unique<Push>(); }
std::unique_ptr<Scenario> MakeTag() { return std::make_unique<Tag>(); }
std::unique_ptr<Scenario> MakeWorldComm() { return std::make_unique<WorldComm>(); }

}  // namespace macmappo::actor::env::detail
