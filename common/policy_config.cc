#include "common/policy_config.h"

#include <stdexcept>

namespace macmappo::common {

void MlpConfig::Validate() const {
  if (hidden < 1) throw std::invalid_argument("hidden must be >= 1");
  if (layers < 1) throw std::invalid_argument("layers must be >= 1");
  if (activation != "tanh" && activation != "relu") {
    throw std::invalid_argument("activation='" + activation + "' (allowed: tanh, relu)");
  }
}

}  // namespace macmappo::common
