#include "common/transition.h"

namespace macmappo::common {

const char* EndReasonName(EndReason r) {
  switch (r) {
    case EndReason::kReached:
      return "reached";
    case EndReason::kTimedOut:
      return "timed_out";
    case EndReason::kEpisodeEnd:
      return "episode_end";
    case EndReason::kEvent:
      return "event";
    case EndReason::kUnspecified:
      break;
  }
  return "unspecified";
}

}  // namespace macmappo::common
