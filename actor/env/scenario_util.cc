#include "actor/env/scenario_util.h"

namespace macmappo::actor::env::detail {

int AddAgent(WorldSpec& world, EnvSpec& spec, const std::string& name, const std::string& team,
             const std::string& role, const EntityProps& props) {
  const int index = world.num_agents;
  world.entities.insert(world.entities.begin() + index, props);
  ++world.num_agents;
  AgentSpec a;
  a.name = name;
  a.team = team;
  a.role = role;
  a.index = index;
  SetActionSpaces(props, world.dim_c, a);
  spec.agents.push_back(std::move(a));
  return index;
}

int AddLandmark(WorldSpec& world, EnvSpec& spec, const std::string& name, const std::string& kind,
                const EntityProps& props) {
  EntityProps p = props;
  p.movable = false;
  world.entities.push_back(p);
  LandmarkSpec l;
  l.name = name;
  l.kind = kind;
  l.size = p.size;
  l.collide = p.collide;
  spec.landmarks.push_back(std::move(l));
  return static_cast<int>(world.entities.size()) - 1;
}

}  // namespace macmappo::actor::env::detail
