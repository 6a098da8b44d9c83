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

void PolicyConfig::Validate() const {
  mlp.Validate();
  if (!(log_std_init >= -5.0 && log_std_init <= 2.0)) {
    throw std::invalid_argument("log_std_init must be in [-5, 2]");
  }
}

}  // namespace macmappo::common
