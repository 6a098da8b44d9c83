#include "actor/cli/overrides.h"

#include <stdexcept>

namespace macmappo::actor {

EnvAndMacroConfig ParseEnvAndMacro(const std::string& scenario, const common::KeyValues& kv) {
  EnvAndMacroConfig out;
  common::KeyValues rest = kv;
  macro::ApplyMacroOverrides(rest, out.macro);
  try {
    out.params = env::ParseScenarioParams(scenario, rest);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string(e.what()) +
                                "; macro settings: " + common::Join(macro::MacroKeys()));
  }
  return out;
}

}  // namespace macmappo::actor
