// Network settings shared by the actors and critics (no LibTorch here, so configs can be parsed
// and validated without it).
#pragma once

#include <string>

namespace macmappo::common {

// MLP trunk settings (reference MAPPO for MPE: hidden 64, 2 layers, Tanh, feature norm).
struct MlpConfig {
  int hidden = 64;                // units per hidden layer, >= 1
  int layers = 2;                 // hidden layers, >= 1
  std::string activation = "tanh";  // "tanh" or "relu"
  bool feature_norm = true;       // LayerNorm on the input

  // Throws std::invalid_argument naming the bad field.
  void Validate() const;
};

// Settings shared by every actor.
struct PolicyConfig {
  MlpConfig mlp;                 // trunk settings
  bool actor_agent_id = false;   // append the agent-id one-hot to actor inputs
  double log_std_init = 0.0;     // initial log-std of every Gaussian head, in [-5, 2]

  void Validate() const;
};

}  // namespace macmappo::common
