// Factories of the nine scenario implementations (internal to actor/env).
#pragma once

#include <memory>

#include "actor/env/scenario.h"

namespace macmappo::actor::env::detail {

std::unique_ptr<Scenario> MakeSimple();
std::unique_ptr<Scenario> MakeSpread(double local_ratio);
std::unique_ptr<Scenario> MakeReference(double local_ratio);
std::unique_ptr<Scenario> MakeSpeakerListener();
std::unique_ptr<Scenario> MakeCrypto();
std::unique_ptr<Scenario> MakeAdversary();
std::unique_ptr<Scenario> MakePush();
std::unique_ptr<Scenario> MakeTag();
std::unique_ptr<Scenario> MakeWorldComm();

}  // namespace macmappo::actor::env::detail
