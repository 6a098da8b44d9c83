#include "actor/cli/commands.h"

#include <memory>
#include <string>

namespace macmappo::actor {

void RegisterActorCommands(CLI::App& app, int& exit_code) {
  // mpe-check
  struct MpeCheckFlags {
    std::string golden = "tests/data/golden";
    int show = 5;
  };
  auto mpe = std::make_shared<MpeCheckFlags>();
  CLI::App* check = app.add_subcommand(
      "mpe-check", "Replay golden MPE traces (*.json) and compare every number with the reference");
  check->add_option("--golden", mpe->golden, "Directory of golden trace files")->capture_default_str();
  check->add_option("--show-failures", mpe->show, "Mismatches printed per failing file")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  check->callback([mpe, &exit_code] { exit_code = RunMpeCheck(mpe->golden, mpe->show); });
}

}  // namespace macmappo::actor
